"""Throughput: the MJX env and plain MuJoCo, the trainer's agent at several lane counts, the
sweep's sharded program over devices."""

from __future__ import annotations

import json
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.benchmarks.workload import LAUNCH, LAUNCH_SPEED_MPS, TRIALS, bench_run
from airhockey_jax.config import ROBOT_BASE_WORLD_X_M, EnvConfig
from airhockey_jax.task.env import AirHockeyEnv, make_task


def bench_mjx_env(lanes: int, n_steps: int, cfg: EnvConfig):
    env = AirHockeyEnv(cfg)
    task = make_task(cfg, x_m=LAUNCH.x_m, y_m=LAUNCH.y_m, speed_min_mps=LAUNCH.speed_min_mps,
                     speed_max_mps=LAUNCH.speed_max_mps)

    def run(key):
        _, state = env.reset(key, task)

        def body(s, t):
            a = (jax.random.uniform(jax.random.fold_in(key, t)) < 0.5).astype(jnp.int32)
            _, s, r, _, _ = env.step(s, a, task)
            return s, r

        return jax.lax.scan(body, state, jnp.arange(n_steps))[1].sum()

    f = jax.jit(jax.vmap(run))
    keys = jax.random.split(jax.random.key(0), lanes)
    t0 = time.perf_counter()
    f = f.lower(keys).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(f(keys))
    t0 = time.perf_counter()
    jax.block_until_ready(f(jax.random.split(jax.random.key(1), lanes)))
    dt = time.perf_counter() - t0
    return lanes * n_steps / dt, compile_s


def bench_mujoco_rollout(lanes: int, n_steps: int, cfg: EnvConfig):
    import mujoco
    from mujoco import rollout

    from airhockey_jax.physics.table import make_model

    m = make_model(cfg)
    nsub = cfg.n_substeps
    d0 = mujoco.MjData(m)
    env = AirHockeyEnv(cfg)
    d0.qpos[:3] = env.home_q
    d0.qpos[3:5] = LAUNCH.x_m - ROBOT_BASE_WORLD_X_M, LAUNCH.y_m  # world frame = robot frame + base
    d0.qvel[4] = -LAUNCH_SPEED_MPS
    state0 = np.zeros(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, d0, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    init = np.tile(state0, (lanes, 1))
    ctrl = np.random.default_rng(0).uniform(-5, 5, (lanes, n_steps * nsub, m.nu))
    datas = [mujoco.MjData(m) for _ in range(os.cpu_count() or 1)]
    with rollout.Rollout(nthread=len(datas)) as r:
        r.rollout([m] * lanes, datas, init, ctrl)  # warm-up
        t0 = time.perf_counter()
        r.rollout([m] * lanes, datas, init, ctrl)
        dt = time.perf_counter() - t0
    return lanes * n_steps / dt


def bench_agent(lanes: int, n_updates: int, n_neurons: int, overrides=()):
    """Trainer throughput of the sweep's own program (`runner.Runner`: the lanes sharded over the
    visible devices as the sweep shards them, the sweep's XLA options for the platform), so it
    times what a run runs: lanes = seeds x trials_per_update of one condition."""
    from airhockey_jax.running.runner import Runner

    runner = Runner(bench_run(lanes, n_updates, n_neurons, overrides))
    state, conds = runner.init(runner.keys, runner.conditions), runner.conditions
    t0 = time.perf_counter()
    mode = (runner.eval_key, runner.training)
    lowered = runner.chunk.lower(state, conds, *mode)  # tracing and lowering (JAX 0.11.2 compiles Pallas Triton kernels in compile())
    lower_s = time.perf_counter() - t0
    f = lowered.compile()
    compile_s = time.perf_counter() - t0  # lowering and XLA's compile together
    t0 = time.perf_counter()
    state, _, _ = f(state, conds, *mode)  # the first call also loads (Warp backend: compiles) the physics kernels
    jax.block_until_ready(state)
    first_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    state, m, _ = f(state, conds, *mode)
    jax.block_until_ready(m)
    dt = time.perf_counter() - t0
    steps = int(np.asarray(jax.device_get(m["length"])).sum())  # control steps of the episodes (not padding)
    return steps / dt, compile_s, dt / n_updates, first_s, lower_s


def bench_scaling(lanes_per_device: int, n_updates: int, n_neurons: int, overrides=()):
    """The sweep's own sharded program (`runner.Runner`, lanes over a 1-D device mesh)
    on 1, 2, 4, ... of the visible devices with the same lanes per device; rows with agent
    steps/s per device and the scaling efficiency against one device."""
    from airhockey_jax.running.runner import Runner

    counts, n = [], 1
    while n <= jax.device_count():
        counts.append(n)
        n *= 2
    rows = []
    for d in counts:
        seeds_per_device = max(lanes_per_device // TRIALS, 1)  # whole seeds, so the lanes divide over d
        run = bench_run(seeds_per_device * TRIALS * d, n_updates, n_neurons, overrides, n_devices=d)
        runner = Runner(run)
        state = runner.init(runner.keys, runner.conditions)
        # called as the sweep calls it (jit re-places outputs whose sharding XLA chose differently)
        t0 = time.perf_counter()
        state, _ = runner.run_chunk(state, runner.conditions)
        jax.block_until_ready(state)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        state, m = runner.run_chunk(state, runner.conditions)
        jax.block_until_ready(m)
        dt = time.perf_counter() - t0
        compile_s = first - dt  # the first call compiles and runs
        steps = int(np.asarray(jax.device_get(m["length"])).sum())
        row = {"devices": d, "lanes": run.n_seeds * TRIALS, "agent_steps_per_s": steps / dt,
               "agent_steps_per_s_per_device": steps / dt / d, "s_per_update": dt / n_updates, "compile_s": compile_s}
        row["efficiency"] = row["agent_steps_per_s_per_device"] / (rows[0]["agent_steps_per_s_per_device"] if rows
                                                                    else row["agent_steps_per_s_per_device"])
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows



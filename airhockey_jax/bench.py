"""Benchmarks (figures, not tests): `python -m airhockey_jax.bench {env,agent} [--lanes ...]`.

env   : environment control steps per second (each 20 physics substeps with primitives, IK and
        the joint controller) of the MJX env at several lane counts, side by side with the same
        MJCF stepped by plain MuJoCo: `mujoco.rollout` on every core (physics only, open-loop
        torques: an upper bound for plain MuJoCo) and a plain Python loop with the same
        controller written in NumPy.
agent : full-agent control steps per second (encoder, 20 ms reservoir, readout, e-prop,
        20 physics substeps) of the trainer at several lane counts, its compile time, and the
        extrapolated wall time of the whole paper (8 conditions x 10 seeds x 2000 episodes).
        `--set env.table.solver_iterations=1` (repeatable) overrides any env/agent config key.
levers: the speed levers of `experiments/benchmarks/levers.md`, each an `agent` run in its own
        process (so XLA flags can differ) at one lane count, as ratios to the first variant.
kernels: the kernels (top-level instructions: fusions, library calls, copies) of one compiled
        physics substep per `levers` variant, on this backend: what a latency-bound substep costs.
scaling: the sweep's sharded program on 1, 2, 4, ... visible devices at a fixed number of lanes
        per device: steps/s per device and the efficiency against one device.
Prints a table last; `--json PATH` also writes the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.config import ConfigError, EnvConfig, ReservoirConfig
from airhockey_jax.env import AirHockeyEnv, make_task


def _device() -> str:
    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', '')} ({os.cpu_count()} CPU cores)"


def _commit() -> str:
    """HEAD's short hash, with "-dirty" when the tracked files differ from it (a copied tree
    with a stale .git reads as dirty rather than as that commit)."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        git = lambda *a: subprocess.run(["git", *a], capture_output=True, text=True, cwd=here).stdout.strip()
        head = git("rev-parse", "--short", "HEAD")
        if not head:
            return "unknown"
        return head + ("-dirty" if git("status", "--porcelain", "--untracked-files=no") else "")
    except OSError:
        return "unknown"


def bench_mjx_env(lanes: int, n_steps: int, cfg: EnvConfig):
    env = AirHockeyEnv(cfg)
    task = make_task(cfg, x_m=1.0, y_m=0.45, speed_min_mps=1.0, speed_max_mps=1.5)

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
    d0.qvel[4] = -1.2
    d0.qpos[3] = 1.0 - 1.51
    d0.qpos[4] = 0.45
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


def _ik_np(p, arm):
    """NumPy copy of arm.inverse_kinematics, as a user without JAX would write it."""
    l1, l2, l3 = arm.link_lengths_m
    r = np.hypot(*p)
    p = p / max(r, 1e-9) * np.clip(r, arm.ik_min_radius_m, arm.ik_max_radius_m)
    r2 = p @ p
    a, b, c = 4 * l1 * l3, 2 * l2 * (l1 + l3), l1**2 + l2**2 + l3**2 - 2 * l1 * l3 - r2
    cb = np.clip((-b + np.sqrt(max(b * b - 4 * a * c, 0))) / (2 * a), -1, 1)
    q2 = np.arccos(cb)
    psi = np.arctan2(l2 * np.sin(q2) + l3 * np.sin(2 * q2), l1 + l2 * cb + l3 * np.cos(2 * q2))
    return np.array([np.arctan2(p[1], p[0]) - psi, q2, q2])


def _numpy_control_step(mujoco, m, d, q_des, qd_filt, cfg: EnvConfig):
    """One control step of the baselines: n_substeps of PD + bias at 1 kHz in NumPy, plain MuJoCo.

    Returns the updated filtered joint velocity.
    """
    arm = cfg.arm
    kp, kd, tlim = np.asarray(arm.kp_Nmprad), np.asarray(arm.kd_Nmsprad), np.asarray(arm.torque_limit_Nm)
    k = arm.velocity_filter_new
    for _ in range(cfg.n_substeps):
        tau = kp * (q_des - d.qpos[:3]) - kd * qd_filt + d.qfrc_bias[:3]
        d.ctrl[:] = np.clip(tau, -tlim, tlim)
        mujoco.mj_step(m, d)
        qd_filt = k * d.qvel[:3] + (1.0 - k) * qd_filt
    return qd_filt


def bench_python_loop(lanes: int, n_steps: int, cfg: EnvConfig, time_cap_s: float = 20.0):
    """Plain MuJoCo + NumPy controller, one lane after another; time-capped and extrapolated."""
    import mujoco

    from airhockey_jax.physics.table import make_model

    m = make_model(cfg)
    arm = cfg.arm
    env = AirHockeyEnv(cfg)
    done_steps, t0 = 0, time.perf_counter()
    rng = np.random.default_rng(0)
    for _ in range(lanes):
        d = mujoco.MjData(m)
        d.qpos[:3] = env.home_q
        qdf = np.zeros(3)
        for _ in range(n_steps):
            target = np.array(cfg.primitives.forward_xy_m if rng.random() < 0.5 else cfg.primitives.home_xy_m)
            q_des = _ik_np(target, arm)  # quintic sampling and feed-forward omitted: a lower bound on cost
            qdf = _numpy_control_step(mujoco, m, d, q_des, qdf, cfg)
            done_steps += 1
            if time.perf_counter() - t0 > time_cap_s:
                return done_steps / (time.perf_counter() - t0), True
    return done_steps / (time.perf_counter() - t0), False


class NumpyAgent:
    """`Agent.observe` in NumPy (float64), the baseline's agent: the encoder's regular spike
    trains (`encoder.rates_hz`, `spike_trains`), the reservoir's `neuron_step` (noise off) over
    one control window, and the readout's filter s <- exp(-1 / F) s + counts. `params` is one
    reservoir (`reservoir.ReservoirParams`, host arrays); lo and hi the encoder's ranges (6,).
    tests/test_reservoir.py checks it against the JAX agent on the same observations."""

    def __init__(self, ecfg, rcfg, ocfg, params, lo, hi, control_dt_s: float):
        self.ecfg, self.rcfg = ecfg, rcfg
        self.p = jax.tree.map(lambda x: np.asarray(x, np.float64), params)
        self.lo, self.hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        n = ecfg.n_per_variable
        self.centres = self.lo[:, None] + (self.hi - self.lo)[:, None] * np.linspace(0, 1, n)[None]
        self.sigma = ecfg.width_factor * (self.hi - self.lo) / (n - 1)
        self.window = rcfg.window_steps(control_dt_s)
        self.decay = np.exp(-1.0 / ocfg.filter_frames)
        self.dsyn, self.dahp = np.exp(-rcfg.dt_ms / self.p.tau_syn_ms), np.exp(-rcfg.dt_ms / self.p.tau_ahp_ms)
        self.reset()

    def reset(self):
        n = self.p.w_in_pA.shape[0]
        self.i_mem = np.full(n, self.rcfg.reset_pA)
        self.i_syn, self.i_ahp, self.ref_left, self.filtered = (np.zeros(n) for _ in range(4))

    def observe(self, obs) -> np.ndarray:
        """One control window on obs (6,): the window's spike counts (N,); updates `filtered`."""
        e, r, p = self.ecfg, self.rcfg, self.p
        x = np.clip(np.asarray(obs, np.float64), self.lo, self.hi)
        rates = (e.peak_rate_hz * np.exp(-((x[:, None] - self.centres) ** 2) / (2 * self.sigma[:, None] ** 2))).ravel()
        cum = np.floor(rates[None] * (np.arange(self.window + 1)[:, None] * r.dt_ms * 1e-3) + e.phase)
        spikes_in = cum[1:] - cum[:-1]
        counts = np.zeros_like(self.i_mem)
        for k in range(self.window):
            self.i_syn = self.i_syn * self.dsyn + p.w_in_pA @ spikes_in[k]
            drive = p.gain_ratio * np.maximum(self.i_syn + r.dc_pA - self.i_ahp, 0)
            i_mem = self.i_mem
            fb = r.feedback_gain * i_mem / (1 + np.exp(-(i_mem - r.feedback_threshold_pA) / r.feedback_norm_pA))
            i_mem = np.maximum(i_mem + r.dt_ms / p.tau_mem_ms * (-i_mem + drive + fb), 0)
            active = self.ref_left <= 0
            i_mem = np.where(active, i_mem, r.reset_pA)
            spk = active & (i_mem >= p.threshold_pA)
            self.i_mem = np.where(spk, r.reset_pA, i_mem)
            self.ref_left = np.where(spk, p.refractory_ms, self.ref_left - r.dt_ms)
            self.i_ahp = self.i_ahp * self.dahp + r.ahp_jump_pA * spk
            counts += spk
        self.filtered = self.decay * self.filtered + counts
        return counts


def _numpy_agent_worker(args):
    """One process of the baseline: full agent in NumPy + plain MuJoCo, lanes in turn, time-capped."""
    n_neurons, time_cap_s, seed = args
    import mujoco

    from airhockey_jax.agent import reservoir as res
    from airhockey_jax.config import N_OBS, ROBOT_BASE_WORLD_X_M, EncoderConfig, ReadoutConfig, table_bounds_robot
    from airhockey_jax.physics.table import make_model

    cfg, ecfg, rcfg, ocfg = EnvConfig(), EncoderConfig(), ReservoirConfig(n_neurons=n_neurons), ReadoutConfig()
    arm = cfg.arm
    p = jax.device_get(res.init_params(jax.random.key(seed), rcfg, N_OBS * ecfg.n_per_variable))
    m = make_model(cfg)
    rng = np.random.default_rng(seed)
    w = rng.normal(0, ocfg.init_std, (n_neurons, 2))
    # the encoder's ranges (encoder.make_params) for the bench's launches
    x_lo, x_hi, y_lo, y_hi = table_bounds_robot(cfg.table)
    v = BENCH_SPEED_MAX_MPS
    agent = NumpyAgent(ecfg, rcfg, ocfg, p, [x_lo, y_lo, -v, -v, x_lo, y_lo], [x_hi, y_hi, v, v, x_hi, y_hi],
                       cfg.control_dt_s)
    base = np.array([ROBOT_BASE_WORLD_X_M, 0.0])  # robot frame = world - base
    q_home = _ik_np(np.array(cfg.primitives.home_xy_m), arm)
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < time_cap_s:
        d = mujoco.MjData(m)
        d.qpos[:3] = q_home
        d.qpos[3:5] = np.array([1.0, 0.45]) + base
        d.qvel[4] = -1.2
        agent.reset()
        trace, grad, qdf = np.zeros((n_neurons, 2)), np.zeros((n_neurons, 2)), np.zeros(3)
        for _ in range(cfg.max_steps):
            obs = np.concatenate([d.qpos[3:5] - base, d.qvel[3:5], cfg.primitives.home_xy_m])
            agent.observe(obs)
            s_f = agent.filtered
            z = s_f @ w
            pi = np.exp(z - z.max())
            pi /= pi.sum()
            a = int(rng.random() < pi[1])
            trace = ocfg.gamma * trace + s_f[:, None] * (pi - np.eye(2)[a])[None]
            q_des = _ik_np(np.array(cfg.primitives.forward_xy_m if a else cfg.primitives.home_xy_m), arm)
            qdf = _numpy_control_step(mujoco, m, d, q_des, qdf, cfg)
            grad += cfg.reward.step_penalty * trace
            steps += 1
    return steps / (time.perf_counter() - t0)


def bench_numpy_agent(n_neurons: int, time_cap_s: float = 20.0, processes: int | None = None):
    """Baseline control steps/s of the agent without JAX, one process per CPU core."""
    import multiprocessing as mp

    n = processes or os.cpu_count() or 1
    # the workers draw their reservoir with JAX on the CPU: on a GPU machine the parent already
    # holds the accelerator's memory, and the baseline must not use it anyway
    saved = os.environ.get("JAX_PLATFORMS")
    os.environ["JAX_PLATFORMS"] = "cpu"
    try:
        with mp.get_context("spawn").Pool(n) as pool:
            rates = pool.map(_numpy_agent_worker, [(n_neurons, time_cap_s, i) for i in range(n)])
    finally:
        if saved is None:
            os.environ.pop("JAX_PLATFORMS")
        else:
            os.environ["JAX_PLATFORMS"] = saved
    return float(sum(rates)), n


def apply_overrides(overrides, n_neurons: int | None = None) -> tuple:
    """`["env.table.solver_iterations=1", "auto_reset=false", ...]` on the default config, in the
    sweep's own override grammar and validation (`experiment.compose`, `build_run_config`) ->
    (EnvConfig, AgentConfig, auto_reset); `n_neurons` sets the reservoir's size first."""
    from airhockey_jax.experiment import build_run_config, compose

    for item in overrides:
        key = item.partition("=")[0].strip()
        if "=" not in item or not (key.startswith(("env.", "agent.")) or key == "auto_reset"):
            raise ConfigError(f"--set wants env.<key>=<value>, agent.<key>=<value> or auto_reset=<bool>, got {item!r}")
    sized = [] if n_neurons is None else [f"agent.reservoir.n_neurons={n_neurons}"]
    run = build_run_config(compose(sized + list(overrides))[0])
    return run.env, run.agent, run.auto_reset


# The whole paper as one program: 8 conditions x 10 seeds x 2 trials side by side, and
# 2000 episodes / 2 trials per update.
PAPER_LANES, PAPER_UPDATES = 160, 1000


def paper_estimate_s(row: dict) -> float:
    """Whole-paper wall time from a 160-lane row: every update at the measured pace, plus compile."""
    return row["s_per_update"] * PAPER_UPDATES + row["compile_s"]


TRIALS = 2  # trials per update: a seed is 2 trial lanes
BENCH_SPEED_MIN_MPS, BENCH_SPEED_MAX_MPS = 1.0, 1.5  # the benchmarks' lateral launches


def _bench_run(lanes: int, n_updates: int, n_neurons: int, overrides=(), **kw):
    """The benchmarks' run: seeds x 2 trial lanes of the untrained agent on the lateral
    [1.0, 1.5] m/s launch, one chunk of n_updates; `kw` sets further RunConfig fields."""
    from airhockey_jax.experiment import ConditionConfig, RunConfig

    env, agent, auto_reset = apply_overrides(overrides, n_neurons)
    return RunConfig(n_seeds=max(lanes // TRIALS, 1), n_episodes=TRIALS * n_updates,
                     chunk_episodes=TRIALS * n_updates, auto_reset=auto_reset, env=env, agent=agent,
                     conditions=(ConditionConfig(name="lat", x_m=1.0, y_m=0.45, speed_min_mps=BENCH_SPEED_MIN_MPS,
                                                 speed_max_mps=BENCH_SPEED_MAX_MPS),),
                     **kw)


def bench_agent(lanes: int, n_updates: int, n_neurons: int, overrides=()):
    """Trainer throughput: lanes = seeds x trials_per_update of one condition."""
    from airhockey_jax.experiment import conditions_pytree
    from airhockey_jax.train import make_train

    run = _bench_run(lanes, n_updates, n_neurons, overrides)
    fns = make_train(run.train_config())
    cond = jax.tree.map(lambda x: x[0], conditions_pytree(run))
    keys = jax.random.split(jax.random.key(0), run.n_seeds)
    state = jax.jit(jax.vmap(fns.init, (0, None)))(keys, cond)
    f = jax.jit(jax.vmap(lambda s: fns.run(s, cond, n_updates)), donate_argnums=0)
    t0 = time.perf_counter()
    lowered = f.lower(state)  # tracing and lowering (JAX 0.11.2 compiles Pallas Triton kernels in compile())
    lower_s = time.perf_counter() - t0
    f = lowered.compile()
    compile_s = time.perf_counter() - t0  # lowering and XLA's compile together
    t0 = time.perf_counter()
    state, _ = f(state)  # the first call also loads (Warp backend: compiles) the physics kernels
    jax.block_until_ready(state)
    first_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    state, m = f(state)
    jax.block_until_ready(m)
    dt = time.perf_counter() - t0
    steps = int(np.asarray(m["length"]).sum())  # control steps of the episodes (not padding)
    return steps / dt, compile_s, dt / n_updates, first_s, lower_s


def bench_scaling(lanes_per_device: int, n_updates: int, n_neurons: int, overrides=()):
    """The sweep's own sharded program (`runner.Runner`, lanes over a 1-D device mesh)
    on 1, 2, 4, ... of the visible devices with the same lanes per device; rows with agent
    steps/s per device and the scaling efficiency against one device."""
    from airhockey_jax.runner import Runner

    counts, n = [], 1
    while n <= jax.device_count():
        counts.append(n)
        n *= 2
    rows = []
    for d in counts:
        seeds_per_device = max(lanes_per_device // TRIALS, 1)  # whole seeds, so the lanes divide over d
        run = _bench_run(seeds_per_device * TRIALS * d, n_updates, n_neurons, overrides, n_devices=d)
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


# (name, config overrides, extra XLA flags): each lever on top of the previous ones unless noted,
# all on LEVER_BASE: MJX's JAX backend unless a variant names another (the default is "auto")
LEVER_BASE = ["env.mjx_impl=jax"]
CB_ALL = "--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,CONDITIONAL,WHILE"
CB_CONC = "--xla_gpu_command_buffer_scheduling_mode=CONCURRENT"
_L0 = ["auto_reset=false", "env.table.solver_iterations=2", "agent.reservoir.scan_unroll=1", "env.table.mjx_ls_iterations=4"]
_L3 = ["auto_reset=true", "env.table.solver_iterations=1", "agent.reservoir.scan_unroll=20", "env.table.mjx_ls_iterations=4"]
_L7 = _L3[:3] + ["env.table.mjx_ls_iterations=1"]
_FUSED = ["env.table.fuse_static_bodies=true"]
_PYR = _FUSED + ["env.table.cone=pyramidal", "env.table.rim_friction=1.0"]
_WARP = ["env.mjx_impl=warp"]
_PLANAR = _FUSED + ["env.mjx_impl=planar"]
LEVERS = (
    ("fixed schedule, solver 2 iterations, reservoir loop rolled (the first configuration)", _L0, ""),
    ("+ auto-reset", ["auto_reset=true"] + _L0[1:], ""),
    ("+ solver 1 iteration", _L3[:2] + ["agent.reservoir.scan_unroll=1", "env.table.mjx_ls_iterations=4"], ""),
    ("+ reservoir unrolled x20", _L3, ""),
    ("+ substeps unrolled x2", _L3 + ["env.substep_unroll=2"], ""),
    ("+ command buffers incl. WHILE/CONDITIONAL (no substep unroll)", _L3, CB_ALL),
    ("command buffers off (no substep unroll)", _L3, "--xla_gpu_enable_command_buffer="),
    ("+ MJX linesearch 1 iteration (no substep unroll)", _L7, ""),
    ("+ MJX linesearch 1 iteration and substeps unrolled x4", _L7 + ["env.substep_unroll=4"], ""),
    ("+ MJX linesearch 1 iteration, static bodies not fused (the defaults before fusing)", _L7 + ["env.table.fuse_static_bodies=false"], ""),
    ("+ static bodies fused (the default since)", _L7 + ["env.table.fuse_static_bodies=true"], ""),
    ("+ pyramidal cone, rim friction 1", _L7 + _PYR, ""),
    ("+ pyramidal cone, rim friction 1, no warm start", _L7 + _PYR + ["env.table.warmstart=false"], ""),
    ("+ pyramidal cone, rim friction 1, substeps unrolled x4", _L7 + _PYR + ["env.substep_unroll=4"], ""),
    ("static bodies fused, command buffers scheduled concurrently", _L7 + ["env.table.fuse_static_bodies=true"], CB_CONC),
    ("+ pyramidal cone, rim friction 1, concurrent command buffers", _L7 + _PYR, CB_CONC),
    ("+ pyramidal cone, concurrent command buffers incl. WHILE/CONDITIONAL, loops unrolled", _L7 + _PYR,
     CB_ALL + " " + CB_CONC + " --xla_gpu_command_buffer_unroll_loops=true"),
    ("MJX Warp backend (elliptic cone, the reference's rim), static bodies fused", _L7 + _FUSED + _WARP, ""),
    ("+ Warp backend, contact pool for 160 lanes (not 8192)", _L7 + _FUSED + _WARP + ["env.warp_max_lanes=160"], ""),
    ("+ Warp backend, substeps unrolled x4", _L7 + _FUSED + _WARP + ["env.substep_unroll=4"], ""),
    ("planar.py: MJX's step ported to this model, one Pallas kernel a substep (elliptic cone)", _L7 + _PLANAR + ["env.planar_kernel=substep"], ""),
    ("planar.py as elementwise XLA ops (no kernel)", _L7 + _PLANAR + ["env.planar_kernel=xla"], ""),
    ("planar.py, one Pallas kernel a control step (controller and 20 substeps)", _L7 + _PLANAR + ["env.planar_kernel=control_step"], ""),
    ("+ planar.py control-step kernel, pyramidal cone, rim friction 1", _L7 + _PLANAR + _PYR[1:] + ["env.planar_kernel=control_step"], ""),
    ("+ planar.py kernel a substep, substeps unrolled x20", _L7 + _PLANAR + ["env.planar_kernel=substep", "env.substep_unroll=20"], ""),
)


def bench_levers(lanes: int, n_updates: int, n_neurons: int, only=None):
    """Run each lever variant as `bench agent` in a fresh process; returns rows."""
    import sys
    import tempfile

    rows = []
    for i, (name, overrides, flags) in enumerate(LEVERS):
        if only and i not in only:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "r.json")
            cmd = [sys.executable, "-m", "airhockey_jax.bench", "agent", "--no-baselines", "--lanes", str(lanes),
                   "--updates", str(n_updates), "--neurons", str(n_neurons), "--json", out]
            for o in LEVER_BASE + list(overrides):
                cmd += ["--set", o]
            env = dict(os.environ, XLA_FLAGS=(os.environ.get("XLA_FLAGS", "") + " " + flags).strip())
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
            row = {"variant": name, "xla_flags": flags, "overrides": overrides, "process_s": time.perf_counter() - t0}
            if proc.returncode == 0:
                r = json.load(open(out))["rows"][0]
                row.update(s_per_update=r["s_per_update"], compile_s=r["compile_s"], lower_s=r["lower_s"],
                           first_call_s=r["first_call_s"], agent_steps_per_s=r["agent_steps_per_s"])
            else:
                row["error"] = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"rc {proc.returncode}"
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


_NOT_KERNELS = {"parameter", "constant", "get-tuple-element", "tuple", "bitcast"}


def substep_kernels(cfg: EnvConfig, lanes: int) -> dict:
    """Kernels of one compiled substep (controller + `mjx.step`) and of `mjx.step` alone at
    `lanes` lanes: the instructions of the compiled entry computation that launch work."""
    import re

    env = AirHockeyEnv(cfg)
    _, state = env.reset_to(jnp.array([1.0, 0.45]), jnp.array([0.0, -1.2]))
    batch = jax.tree.map(lambda x: jnp.broadcast_to(x, (lanes,) + x.shape), state)

    def count(fn):
        text = jax.jit(jax.vmap(fn)).lower(batch).compile().as_text()
        entry = text[text.index("ENTRY"):]
        entry = entry[:entry.index("\n}")]
        ops = (re.search(r"= \S+ ([\w-]+)\(", line) for line in entry.splitlines()[1:])
        return sum(1 for m in ops if m and m.group(1) not in _NOT_KERNELS)

    command = lambda s: (s.qd_filt, s.qd_filt, s.qd_filt)  # stand-ins: the commands are the loop's inputs
    physics = lambda s: env.physics.physics_step(s.physics, s.qd_filt).qpos
    return {"substep_kernels": count(lambda s: env.physics.substep((s.physics, s.qd_filt), command(s))[0]),
            "mjx_step_kernels": count(physics)}


def _main_kernels(args):
    lanes = (args.lanes or [PAPER_LANES])[0]
    rows = []
    for i, (name, overrides, _) in enumerate(LEVERS):
        env_overrides = [o for o in LEVER_BASE + list(overrides) if o.startswith("env.")]
        if (args.only and i not in args.only) or (not args.only and any(r["overrides"] == env_overrides for r in rows)):
            continue
        cfg = apply_overrides(env_overrides)[0]
        rows.append({"variant": name, "overrides": env_overrides, **substep_kernels(cfg, lanes)})
        print(json.dumps(rows[-1]), flush=True)
    meta = _meta(args)
    print(f"\n# kernels per physics substep at {lanes} lanes on {meta['device']}, commit {meta['commit']}, "
          f"{meta['date']}, jax {meta['jax']} (env settings of each lever; XLA flags not applied)")
    print("| variant | substep kernels | of which the physics step (mjx.step or planar.step) |")
    print("|---|---|---|")
    for r in rows:
        print(f"| {r['variant']} | {r['substep_kernels']} | {r['mjx_step_kernels']} |")
    _write_json(args.json, meta, rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["env", "agent", "levers", "kernels", "scaling"])
    ap.add_argument("--lanes", type=int, nargs="+", default=None)
    ap.add_argument("--steps", type=int, default=50, help="control steps per lane (env mode)")
    ap.add_argument("--updates", type=int, default=3, help="updates timed (agent mode)")
    ap.add_argument("--neurons", type=int, default=1020)
    ap.add_argument("--baselines", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--json", default=None)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="env/agent config override")
    ap.add_argument("--only", type=int, nargs="+", default=None, help="levers/kernels mode: variant indices to run")
    ap.add_argument("--lanes-per-device", type=int, default=160, help="scaling mode: trial lanes per device")
    args = ap.parse_args(argv)
    try:
        env_cfg = apply_overrides(args.set)[0]  # bad keys fail here, before any compile
    except ConfigError as e:
        ap.error(str(e))
    if args.mode == "levers":
        return _main_levers(args)
    if args.mode == "kernels":
        return _main_kernels(args)
    if args.mode == "scaling":
        return _main_scaling(args)
    gpu = jax.devices()[0].platform == "gpu"
    lanes = args.lanes or ([1, 160, 1024, 8192] if gpu else ([1, 16, 256] if args.mode == "env" else [2, 16, 160]))
    if any(n < 1 for n in lanes):
        ap.error("--lanes must be positive")
    if args.mode == "agent":  # an agent lane is one trial; a seed runs its update's 2 trials side by side
        lanes = [max(n // TRIALS, 1) * TRIALS for n in lanes]
    meta = _meta(args, mjx_impl=env_cfg.resolve(jax.default_backend()).mjx_impl)  # the physics these rows ran
    if args.mode == "agent" and args.baselines:
        # Lanes are independent and the baseline is CPU-bound, so its throughput does not
        # depend on the lane count once every core is busy: one measurement serves every row.
        # It runs first, so every row printed carries its ratio (a run cut short keeps them).
        base, nproc = bench_numpy_agent(args.neurons)
        meta["numpy_agent_steps_per_s"], meta["numpy_agent_processes"] = base, nproc
        print(json.dumps({"numpy_agent_steps_per_s": base, "numpy_agent_processes": nproc}), flush=True)
    rows = []
    for n in lanes:
        row = {"lanes": n}
        if args.mode == "env":
            row["mjx_steps_per_s"], row["compile_s"] = bench_mjx_env(n, args.steps, env_cfg)  # with the --set env keys
            if args.baselines:
                row["mujoco_rollout_steps_per_s"] = bench_mujoco_rollout(n, args.steps, env_cfg)
                row["python_loop_steps_per_s"], row["python_loop_capped"] = bench_python_loop(n, args.steps, env_cfg)
        else:
            row["agent_steps_per_s"], row["compile_s"], row["s_per_update"], row["first_call_s"], row["lower_s"] = bench_agent(
                n, args.updates, args.neurons, args.set)
            if args.baselines:  # fewer lanes than cores keep only that many cores busy
                row["numpy_agent_steps_per_s"] = base * min(n, nproc) / nproc
                row["ratio"] = row["agent_steps_per_s"] / row["numpy_agent_steps_per_s"]
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.mode == "agent":
        at160 = [r for r in rows if r["lanes"] == PAPER_LANES]
        if at160:
            meta["paper_estimate_s"] = paper_estimate_s(at160[0])
    print(f"\n# {args.mode} benchmark on {meta['device']}, physics {meta['mjx_impl']}, commit {meta['commit']}, {meta['date']}, "
          f"jax {meta['jax']}")
    cols = [k for k in rows[0] if k != "lanes"]
    print("| lanes | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for r in rows:
        print(f"| {r['lanes']} | " + " | ".join(f"{r[c]:.4g}" if isinstance(r[c], float) else str(r[c]) for c in cols) + " |")
    if args.mode == "env" and args.baselines:
        for r in rows:
            print(f"lanes {r['lanes']}: MJX / rollout = {r['mjx_steps_per_s'] / r['mujoco_rollout_steps_per_s']:.3g}, "
                  f"MJX / python loop = {r['mjx_steps_per_s'] / r['python_loop_steps_per_s']:.3g}")
    if "paper_estimate_s" in meta:
        print(f"whole paper (160 lanes x 1000 updates) estimated: {meta['paper_estimate_s']:.0f} s including compile")
    _write_json(args.json, meta, rows)


def _write_json(path, meta, rows) -> None:
    if path:
        from airhockey_jax.results import atomic_write

        atomic_write(path, json.dumps({"meta": meta, "rows": rows}, indent=1))


def _meta(args, **extra) -> dict:
    return {"mode": args.mode, "device": _device(), "commit": _commit(), "date": time.strftime("%Y-%m-%d"),
            "jax": jax.__version__, "python": platform.python_version(), "steps_per_lane": args.steps,
            "overrides": args.set, "xla_flags": os.environ.get("XLA_FLAGS", ""), **extra}


def _main_scaling(args):
    if args.lanes_per_device < 2:
        raise SystemExit("--lanes-per-device must be >= 2 (one seed runs 2 trial lanes)")
    rows = bench_scaling(args.lanes_per_device, args.updates, args.neurons, args.set)
    meta = _meta(args)
    meta["visible_devices"] = jax.device_count()
    print(f"\n# scaling over devices, {args.lanes_per_device} lanes per device, {args.neurons} neurons, on "
          f"{jax.device_count()} x {meta['device']}, commit {meta['commit']}, {meta['date']}, jax {meta['jax']}")
    print("| devices | lanes | agent steps/s | per device | efficiency vs 1 device | s per update | compile s |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['devices']} | {r['lanes']} | {r['agent_steps_per_s']:.4g} | {r['agent_steps_per_s_per_device']:.4g} | "
              f"{r['efficiency']:.3f} | {r['s_per_update']:.4g} | {r['compile_s']:.3g} |")
    _write_json(args.json, meta, rows)


def _main_levers(args):
    lanes = (args.lanes or [PAPER_LANES])[0]
    rows = bench_levers(lanes, args.updates, args.neurons, args.only)
    meta = _meta(args)
    base = next((r for r in rows if "s_per_update" in r), None)
    print(f"\n# speed levers at {lanes} lanes, {args.neurons} neurons, on {meta['device']}, commit {meta['commit']}, "
          f"{meta['date']}, jax {meta['jax']}")
    print("| variant | s per update | speed-up vs first | compile s | of which lowering s | whole paper est. s |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        if "s_per_update" not in r:
            print(f"| {r['variant']} | failed: {r['error']} | | | | |")
            continue
        print(f"| {r['variant']} | {r['s_per_update']:.4g} | {base['s_per_update'] / r['s_per_update']:.3g} | "
              f"{r['compile_s']:.3g} | {r['lower_s']:.3g} | {paper_estimate_s(r):.0f} |")
    _write_json(args.json, meta, rows)


if __name__ == "__main__":
    main()

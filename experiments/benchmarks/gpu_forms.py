"""Where a GPU lane-step's time goes, and what each program form costs in compile and run time.

    python experiments/benchmarks/gpu_forms.py physics FORM LANES [KEY=VALUE ...]   # the physics control step alone
    python experiments/benchmarks/gpu_forms.py agent WINDOW_FORM INPUT_PRODUCT LANES [KEY=VALUE ...]   # the decision alone
    python experiments/benchmarks/gpu_forms.py window-check LANES [INPUT_PRODUCT]   # scan vs fused window, max |diff|

`physics` and `agent` jit one piece of `+experiment=paper`'s step (`benchmarks.compile.piece_fns`'s
physics or agent decision) over LANES lanes of reset states and print one JSON line: compile
seconds, seconds a call (20 calls), lane-steps/s and a checksum of the outputs (forms that give the
same numbers give the same checksum). `window-check` chains 10 decisions of the agent with the window as a scan and
fused under each `fused_kernel`. Run on a GPU by `gpu_forms.sh`, which profiles a training chunk with
`profile_chunk.py`.
"""

from __future__ import annotations

import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np


def _paper(*overrides):
    from airhockey_jax.running.experiment import build_run_config, compose
    from airhockey_jax.running.runner import Runner
    from airhockey_jax.task.env import AirHockeyEnv

    run = build_run_config(compose(["+experiment=paper", "compilation_cache_dir=null", *overrides])[0])
    runner = Runner(run)
    return run, runner, AirHockeyEnv(run.env), jax.tree.map(lambda x: x[0], runner.conditions)


def _time(f, *args) -> dict:
    t0 = time.perf_counter()
    c = f.lower(*args).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(c(*args))
    t0 = time.perf_counter()
    for _ in range(20):
        out = c(*args)
    jax.block_until_ready(out)
    per = (time.perf_counter() - t0) / 20
    lanes = jax.tree.leaves(args)[0].shape[0]
    floats = [x for x in jax.tree.leaves(out) if jnp.issubdtype(x.dtype, jnp.floating)]
    return dict(lanes=lanes, compile_s=compile_s, s_per_call=per, lane_steps_per_s=lanes / per,
                checksum=float(sum(jnp.abs(x).sum() for x in floats)))


def _agent_lanes(run, runner, env, cond, lanes):
    from airhockey_jax.agent.agent import Agent
    from airhockey_jax.benchmarks.compile import piece_fns

    agent = Agent(run.agent, run.env.control_dt_s)
    keys = jax.random.split(jax.random.key(0), lanes)
    state = jax.jit(jax.vmap(runner.fns.init, in_axes=(0, None)))(keys, cond)
    obs, _ = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, cond.task)
    a = jax.jit(jax.vmap(lambda o, r: agent.reset(o, r, cond.encoder)))(obs, state.reservoir)
    act = jax.jit(jax.vmap(piece_fns(runner)["agent_act"][0]))
    return act, a, obs, state, keys


def physics_program(form: str, lanes: int, *overrides: str):
    """The paper's physics control step in `form` jitted over `lanes` lanes, and their reset states."""
    from airhockey_jax.benchmarks.compile import piece_fns

    run, runner, env, cond = _paper(f"env.planar_kernel={form}", *overrides)
    keys = jax.random.split(jax.random.key(0), lanes)
    _, s = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, cond.task)
    return jax.jit(jax.vmap(piece_fns(runner)["physics"][0])), s


def physics(form: str, lanes: int, *overrides: str):
    f, s = physics_program(form, lanes, *overrides)
    print(json.dumps(dict(piece="physics", form=form, overrides=list(overrides), **_time(f, s))), flush=True)


def agent(window_form: str, input_product: str, lanes: int, *overrides: str):
    run, runner, env, cond = _paper(f"agent.reservoir.window_form={window_form}",
                                    f"agent.reservoir.input_product={input_product}", *overrides)
    act, a, obs, state, keys = _agent_lanes(run, runner, env, cond, lanes)
    print(json.dumps(dict(piece="agent_act", window_form=window_form, input_product=input_product,
                          overrides=list(overrides), **_time(act, a, obs, state.weights, state.reservoir, keys))),
          flush=True)


def window_check(lanes: int, input_product: str = "auto"):
    """The fused window under each `fused_kernel` against the scan: max |diff| of 10 chained
    decisions, under `input_product`."""
    forms = {"scan": ("window_form=scan",), "one_kernel": ("window_form=fused", "fused_kernel=one_kernel"),
             "xla": ("window_form=fused", "fused_kernel=xla")}
    outs = {}
    for name, sets in forms.items():
        run, runner, env, cond = _paper(*(f"agent.reservoir.{s}" for s in (*sets, f"input_product={input_product}")))
        act, a, obs, state, _ = _agent_lanes(run, runner, env, cond, lanes)
        outs[name] = []
        for t in range(10):  # the observations scaled step by step, so each window differs
            o = jax.tree.map(lambda x: x * (1.0 + 0.05 * t), obs)
            a, pi, action = act(a, o, state.weights, state.reservoir, jax.random.split(jax.random.key(t + 1), lanes))
            outs[name].append(jax.device_get((a, pi, action)))
    for name in ("one_kernel", "xla"):
        diffs = [max(float(np.max(np.abs(np.asarray(x, np.float64) - np.asarray(y, np.float64))))
                     for x, y in zip(jax.tree.leaves(ra), jax.tree.leaves(rb))) for ra, rb in zip(outs["scan"], outs[name])]
        print(json.dumps(dict(check=f"window scan vs fused ({name})", lanes=lanes, max_abs_diff_per_decision=diffs)),
              flush=True)


if __name__ == "__main__":
    mode, *rest = sys.argv[1:]
    ints = lambda xs: [int(x) if x.isdigit() else x for x in xs]
    {"physics": physics, "agent": agent, "window-check": window_check}[mode](*ints(rest))

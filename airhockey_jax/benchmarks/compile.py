"""Where a run's start-up goes: each of the sweep's programs traced, lowered and compiled by XLA
in turn (one at a time, no persistent cache), with the size of what each stage hands on, and the
per-lane size of the pieces every program holds (the env's control step, its physics, the
agent's decision). `--programs` picks what is compiled: the sweep's programs (default `init_lane
train_chunk`) and any of the pieces jitted alone over the run's lanes (`env_step physics
agent_act`), which names the piece a program's XLA time comes from.

    python -m airhockey_jax.benchmarks compile [--experiment smoke] [--programs NAME ...] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import time

import jax

from airhockey_jax.running.runner import Runner


def count_eqns(jaxpr) -> int:
    """Equations of a jaxpr, those of every sub-jaxpr (loop bodies, conditionals, calls) included."""
    from jax.extend.core import ClosedJaxpr, Jaxpr

    def walk(j) -> int:
        n = 0
        for e in j.eqns:
            n += 1
            for p in e.params.values():
                for q in (p if isinstance(p, (tuple, list)) else (p,)):
                    if isinstance(q, ClosedJaxpr):
                        n += walk(q.jaxpr)
                    elif isinstance(q, Jaxpr):
                        n += walk(q)
        return n

    return walk(jaxpr.jaxpr if hasattr(jaxpr, "jaxpr") else jaxpr)


def _stages(name: str, jitted, *args) -> dict:
    t0 = time.perf_counter()
    traced = jitted.trace(*args)
    t1 = time.perf_counter()
    lowered = traced.lower()
    t2 = time.perf_counter()
    compiled = lowered.compile()
    t3 = time.perf_counter()
    hlo = compiled.as_text() or ""
    return {"program": name, "trace_s": t1 - t0, "lower_s": t2 - t1, "xla_s": t3 - t2, "total_s": t3 - t0,
            "jaxpr_eqns": count_eqns(traced.jaxpr),
            "hlo_instructions": sum(1 for line in hlo.splitlines() if " = " in line and not line.lstrip().startswith("//"))}


PROGRAMS = ("init_lane", "train_chunk")  # the sweep's programs
PIECES = ("env_step", "physics", "agent_act")  # `piece_fns`'s pieces


def bench_compile(run, programs=PROGRAMS) -> tuple[list, dict]:
    """(a row per program named in `programs`, each traced, lowered and compiled in turn: the
    sweep's (`PROGRAMS`) as the sweep builds them, a piece (`piece_fns`) jitted alone over the
    run's lanes; the per-lane equation counts of the pieces)."""
    unknown = [p for p in programs if p not in PROGRAMS + PIECES]
    if unknown:
        raise ValueError(f"unknown program(s) {unknown}: choose from {PROGRAMS + PIECES}")
    t0 = time.perf_counter()
    runner = Runner(run)
    build_s = time.perf_counter() - t0
    fns = piece_fns(runner)
    batched = lambda tree: jax.tree.map(lambda a: jax.ShapeDtypeStruct((runner.n_lanes, *a.shape), a.dtype), tree)
    sweep = sweep_programs(runner)
    rows = []
    for name in programs:
        jitted, *args = sweep[name] if name in sweep else (jax.jit(jax.vmap(fns[name][0])), *batched(fns[name][1]))
        rows.append(_stages(name, jitted, *args))
    sizes = {f"{name}_eqns": count_eqns(jax.make_jaxpr(f)(*args)) for name, (f, args) in fns.items()}
    return rows, {"build_s": build_s, **sizes}


def sweep_programs(runner: Runner) -> dict:
    """The sweep's programs (`PROGRAMS`) as (jitted function, its arguments as the sweep passes
    them; the chunk's state abstract, from `runner.init`'s shapes)."""
    shapes = jax.eval_shape(runner.init, runner.keys, runner.conditions)
    return {"init_lane": (runner.init, runner.keys, runner.conditions),
            "train_chunk": (runner.chunk, shapes, runner.conditions, runner.eval_key, runner.training)}


def piece_fns(runner: Runner) -> dict:
    """The pieces every program holds, per lane, as (function, abstract arguments): the env's
    control step, its physics (controller and substeps) and the agent's decision."""
    from airhockey_jax.agent.agent import Agent
    from airhockey_jax.task.env import AirHockeyEnv

    run = runner.run
    env = AirHockeyEnv(run.env)
    cond = jax.tree.map(lambda x: x[0], runner.conditions)
    state = jax.eval_shape(runner.fns.init, jax.random.key(0), cond)
    obs, s = jax.eval_shape(env.reset, jax.random.key(0), cond.task)
    agent = Agent(run.agent, run.env.control_dt_s)
    a_state = jax.eval_shape(lambda o, r: agent.reset(o, r, cond.encoder), obs, state.reservoir)
    key = jax.eval_shape(jax.random.key, 1)
    return {
        "env_step": (lambda s: env.step(s, 1, cond.task), (s,)),
        "physics": (lambda s: env.physics.control_step(s.physics, s.qd_filt, env.joint_commands(s.plan)[0]), (s,)),
        "agent_act": (lambda a, o, w, r, k: agent.act(a, o, w, r, cond.encoder, k, False),
                      (a_state, obs, state.weights, state.reservoir, key)),
    }

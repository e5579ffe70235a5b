"""The benchmarks' workload: one lateral launch, seeds x 2 trial lanes, the sweep's config grammar."""

from __future__ import annotations

import jax

from airhockey_jax.config import AgentConfig, ConditionConfig, ConfigError, EnvConfig, RunConfig
from airhockey_jax.running.experiment import build_run_config, compose

# The benchmarks' launch: from (1.0, 0.45) m (robot frame) toward -y at 1.0-1.5 m/s; the
# baselines without a reset distribution launch every lane at LAUNCH_SPEED_MPS inside that range.
LAUNCH = ConditionConfig(name="lat", x_m=1.0, y_m=0.45, speed_min_mps=1.0, speed_max_mps=1.5)
LAUNCH_SPEED_MPS = 1.2

TRIALS = 2  # trials per update: a seed is 2 trial lanes
# The whole paper as one program: 8 conditions x 10 seeds x 2 trials side by side, and
# 2000 episodes / 2 trials per update.
PAPER_LANES, PAPER_UPDATES = 160, 1000


RUN_KEYS = ("auto_reset", "xla_cpu_fusion_emitters", "xla_cpu_vector_width", "xla_cpu_optimization_level")  # run-level keys --set takes


def apply_overrides(overrides, n_neurons: int | None = None) -> tuple[EnvConfig, AgentConfig, dict]:
    """`["env.table.solver_iterations=1", "auto_reset=false", ...]` on the default config, in the
    sweep's own override grammar and validation (`experiment.compose`, `build_run_config`) ->
    (EnvConfig, AgentConfig, the `RUN_KEYS` fields); `n_neurons` sets the reservoir's size first."""
    for item in overrides:
        key = item.partition("=")[0].strip()
        if "=" not in item or not (key.startswith(("env.", "agent.")) or key in RUN_KEYS):
            raise ConfigError(f"--set wants env.<key>=<value>, agent.<key>=<value> or one of {', '.join(RUN_KEYS)}"
                              f"=<value>, got {item!r}")
    sized = [] if n_neurons is None else [f"agent.reservoir.n_neurons={n_neurons}"]
    run = build_run_config(compose(sized + list(overrides))[0])
    return run.env, run.agent, {k: getattr(run, k) for k in RUN_KEYS}


def paper_estimate_s(row: dict) -> float:
    """Whole-paper wall time from a 160-lane row: every update at the measured pace, plus compile."""
    return row["s_per_update"] * PAPER_UPDATES + row["compile_s"]


def bench_run(lanes: int, n_updates: int, n_neurons: int, overrides=(), **kw) -> RunConfig:
    """The benchmarks' run: seeds x 2 trial lanes of the untrained agent on LAUNCH, one chunk of
    n_updates; `kw` sets further RunConfig fields."""
    env, agent, fields = apply_overrides(overrides, n_neurons)
    return RunConfig(n_seeds=max(lanes // TRIALS, 1), n_episodes=TRIALS * n_updates,
                     chunk_episodes=TRIALS * n_updates, env=env, agent=agent, conditions=(LAUNCH,), **{**fields, **kw})


def bench_trainer(run: RunConfig):
    """The trainer of `run` on its one condition, one device, as the profiling and lever scripts of
    experiments/benchmarks/ time it: (trainer functions, the condition, every seed's initial
    state, the sweep's XLA options for this platform)."""
    from airhockey_jax.running.runner import compiler_options
    from airhockey_jax.train import conditions_pytree, make_train

    fns = make_train(run.train_config())
    cond = jax.tree.map(lambda x: x[0], conditions_pytree(run))
    keys = jax.random.split(jax.random.key(0), run.n_seeds)
    state = jax.jit(jax.vmap(fns.init, (0, None)))(keys, cond)
    return fns, cond, state, dict(compiler_options(run, jax.default_backend())) or None

"""The tiny run of the trainer's plumbing tests: 2 conditions x 2 seeds x 4 episodes, 24 neurons,
the physics-free stand-in of kinematic.py (imported here, which registers it)."""

import dataclasses

import jax
import kinematic  # noqa: F401  (registers env.mjx_impl=kinematic)

from airhockey_jax.config import AgentConfig, ConditionConfig, EnvConfig, ReadoutConfig, ReservoirConfig, RunConfig
from airhockey_jax.running.experiment import expand_variants

BACKEND_COMPILE = "/jax/core/compile/backend_compile_duration"  # JAX's monitoring event of an XLA compile
# compile options of a program whose two forms a test compares bit for bit: LLVM at optimisation
# level 1, where both forms' multiply-adds contract alike (the suite's level 0, tests/conftest.py,
# contracts them differently across forms)
BIT_FOR_BIT = {"xla_backend_optimization_level": 1}
# and of a learning test's training, whose run time outweighs its compile: level 1 runs faster
# than level 0 (the sweep's `xla_cpu_optimization_level`)
LEARNS = 1
LATERAL = ConditionConfig(name="lateral", x_m=1.0, y_m=0.3, speed_min_mps=1.0, speed_max_mps=1.5)


def tiny_run(**kw) -> RunConfig:
    base = dict(
        name="tiny", n_seeds=2, n_episodes=4, chunk_episodes=2, eval_episodes=1,
        conditions=(ConditionConfig(), LATERAL),
        # the trainer's plumbing holds for any deterministic physics: the physics-free stand-in of
        # kinematic.py and a rolled reservoir loop (a scan of one step an iteration; the fused
        # window gives the same numbers, test_reservoir) compile in a fraction of the real step's
        # time; the physics itself is checked in test_planar, test_table and test_env, and learns
        # in test_learning
        env=EnvConfig(time_limit_s=0.6, mjx_impl="kinematic"),
        agent=AgentConfig(reservoir=ReservoirConfig(n_neurons=24, window_form="scan", scan_unroll=1,
                                                    input_product="multiplicities"),
                          readout=ReadoutConfig(learning_rate=1e-3, init_std=0.1)),
    )
    base.update(kw)
    return expand_variants(RunConfig(**base))


def _with_baseline(run: RunConfig, rate: float = 0.5) -> RunConfig:
    readout = dataclasses.replace(run.agent.readout, baseline_rate=rate)
    return dataclasses.replace(run, agent=dataclasses.replace(run.agent, readout=readout))


def _cond(conds, c):
    return jax.tree.map(lambda x: x[c], conds)

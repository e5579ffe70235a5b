"""Learning that actually improves: the stationary puck, real (planar) physics, for the
reservoir and for the two reservoir baselines of the same readout and rule."""

import jax
import numpy as np
import pytest
from tiny import LEARNS, _cond

from airhockey_jax.config import (
    REFERENCE_PUCK_DAMPING_NSPM,
    AgentConfig,
    ConditionConfig,
    EnvConfig,
    PrimitiveConfig,
    ReadoutConfig,
    ReservoirConfig,
    RunConfig,
    TableConfig,
)
from airhockey_jax.running.runner import compiler_options
from airhockey_jax.train import conditions_pytree, make_train


def _learns(reservoir: ReservoirConfig, learning_rate: float, n_seeds: int, n_episodes: int) -> None:
    """From a uniform policy (zero readout) to a clearly better one on the paper's first task:
    the evaluation's success and episode length (16 episodes of the sampled policy) before and
    after training, and the online success at the start and the end of training."""
    run = RunConfig(
        # the reference's puck damping (the default), named, and 0.7 s strokes: on the
        # frictionless table or with the default 0.6 s strokes the untrained agent already
        # succeeds on most stationary episodes
        n_seeds=n_seeds, n_episodes=n_episodes, conditions=(ConditionConfig(),),
        env=EnvConfig(mjx_impl="planar", table=TableConfig(puck_damping_Nspm=REFERENCE_PUCK_DAMPING_NSPM),
                      primitives=PrimitiveConfig(home_duration_s=0.7, forward_duration_s=0.7)),
        agent=AgentConfig(reservoir=reservoir, readout=ReadoutConfig(learning_rate=learning_rate, init_std=0.0)),
        xla_cpu_optimization_level=LEARNS,
    )
    cfg = run.train_config()
    fns = make_train(cfg)
    cond = _cond(conditions_pytree(run), 0)
    keys = jax.random.split(jax.random.key(42), run.n_seeds)
    init = jax.jit(jax.vmap(fns.init, (0, None)))(keys, cond)
    # training and the evaluation (16 episodes, the same keys for every seed) are one program
    chunk = jax.jit(jax.vmap(lambda st, evaluating: fns.chunk(st, cond, cfg.n_updates, 16, jax.random.key(7), evaluating),
                             (0, None)), compiler_options=dict(compiler_options(run, jax.default_backend())))
    evaluate = lambda st: jax.device_get(chunk(st, True)[2].summary)
    before = evaluate(init)
    final, metrics, _ = chunk(init, False)
    after = evaluate(final)
    assert after["success"].mean() >= 0.9
    assert after["success"].mean() >= before["success"].mean() + 0.25
    assert after["length"].mean() <= 0.8 * before["length"].mean()
    online = np.asarray(metrics["success"]).reshape(run.n_seeds, -1)
    assert online[:, -20:].mean() > online[:, :20].mean()


def test_learning_improves_on_the_stationary_puck():
    _learns(ReservoirConfig(n_neurons=128, scan_unroll=1), 2e-6, n_seeds=3, n_episodes=60)  # rolled loop: a faster compile


@pytest.mark.parametrize("model, n_neurons, learning_rate", [("none", 60, 4e-6), ("rate", 128, 2e-6)])
def test_the_reservoir_baselines_learn_the_stationary_puck(model, n_neurons, learning_rate):
    """`reservoir.model=none` (the readout on the encoder's 60 spike trains) and `rate` (the
    same units without spikes) learn the same task with the same rule."""
    _learns(ReservoirConfig(n_neurons=n_neurons, scan_unroll=1, model=model), learning_rate, n_seeds=2, n_episodes=60)

"""Learning that actually improves: the stationary puck, real (planar) physics."""

import jax
import numpy as np

from airhockey_jax.config import (REFERENCE_PUCK_DAMPING_NSPM, AgentConfig, ConditionConfig, EnvConfig, ReadoutConfig,
                                  ReservoirConfig, RunConfig, TableConfig)
from airhockey_jax.train import conditions_pytree, make_train
from tiny import _cond


def test_learning_improves_on_the_stationary_puck():
    """From a uniform policy (zero readout) to a clearly better one on the paper's first task."""
    run = RunConfig(
        # the reference's puck damping (the default), named: on the frictionless table the
        # untrained agent already succeeds on most stationary episodes
        n_seeds=3, n_episodes=120, conditions=(ConditionConfig(),),
        env=EnvConfig(mjx_impl="planar", planar_kernel="xla", table=TableConfig(puck_damping_Nspm=REFERENCE_PUCK_DAMPING_NSPM)),
        agent=AgentConfig(reservoir=ReservoirConfig(n_neurons=128, scan_unroll=1),  # rolled loop: a faster compile
                          readout=ReadoutConfig(learning_rate=2e-6, init_std=0.0)),
    )
    fns = make_train(run.train_config())
    cond = _cond(conditions_pytree(run), 0)
    keys = jax.random.split(jax.random.key(42), run.n_seeds)
    init = jax.jit(jax.vmap(fns.init, (0, None)))(keys, cond)
    final, metrics = jax.jit(jax.vmap(fns.train, (0, None)))(keys, cond)
    eval_keys = jax.random.split(jax.random.key(7), 16)
    ep = lambda st: jax.vmap(fns.episode, (None, None, None, 0))(st.weights, st.reservoir, cond, eval_keys)[0]
    evaluate = jax.jit(jax.vmap(ep))  # one program for both states
    before, after = jax.device_get(evaluate(init)), jax.device_get(evaluate(final))
    assert after["success"].mean() >= 0.9
    assert after["success"].mean() >= before["success"].mean() + 0.25
    assert after["length"].mean() <= 0.8 * before["length"].mean()
    online = np.asarray(metrics["success"]).reshape(run.n_seeds, -1)
    assert online[:, -20:].mean() > online[:, :20].mean()

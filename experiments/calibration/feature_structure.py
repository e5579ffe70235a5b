"""How much of the readout input changes within an episode? Untrained agent, the default config
but for the reservoir fields named on the command line,
tuning seed 1000, one episode each of a slow and a lateral launch.

    python experiments/calibration/feature_structure.py [FIELD=VALUE ...]

FIELD=VALUE: a reservoir field to change (`agent.reservoir.FIELD`), e.g. `weight_pA=30`.

Prints the median relative residual of the filtered counts s(t) off their time-mean direction,
and the share of the second moment sum_t |s(t)|^2 that varies over time (the rest is the
episode-constant part a linear readout sees as a bias).
"""

import dataclasses
import sys

import jax
import numpy as np

from airhockey_jax.config import ConditionConfig, RunConfig
from airhockey_jax.train import conditions_pytree, make_train

run = RunConfig(n_seeds=1, n_episodes=2, chunk_episodes=2, conditions=(
    ConditionConfig(name="slow", x_m=1.0, y_m=0.45, speed_min_mps=0.7, speed_max_mps=0.9),
    ConditionConfig(name="lat", x_m=1.0, y_m=0.45, speed_min_mps=1.2, speed_max_mps=1.2)))
changes = {k: type(getattr(run.agent.reservoir, k))(v) for k, v in (a.split("=", 1) for a in sys.argv[1:])}
run = dataclasses.replace(run, agent=dataclasses.replace(run.agent, reservoir=dataclasses.replace(run.agent.reservoir, **changes)))
fns = make_train(run.train_config())
conds = conditions_pytree(run)
for c in range(2):
    cond = jax.tree.map(lambda x: x[c], conds)
    st = fns.init(jax.random.key(1000), cond)
    _, _, (tr, d) = jax.jit(fns.episode)(st.weights, st.reservoir, cond, jax.random.key(7))
    s = np.asarray(d.filtered)[np.asarray(tr.valid)]  # (T, N)
    sbar = s.mean(0)
    u = sbar / np.linalg.norm(sbar)
    proj = np.outer(s @ u, u)
    resid = np.linalg.norm(s - proj, axis=1) / np.linalg.norm(s, axis=1)
    cen = s - sbar
    print(" ".join(sys.argv[1:]) or "default", run.conditions[c].name, "T", len(s), "residual off the mean direction: median %.2f" % np.median(resid[2:]),
          "| variance over time / total second moment: %.3f" % ((cen**2).sum() / (s**2).sum()),
          "| active neurons per step %.0f" % (s > 0).sum(1).mean())

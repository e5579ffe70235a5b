"""Eq. 1's geometry (analysis/mechanism.py): its measures against a brute-force evaluation, the
sign of the logit update against the rule's own step, and the command on a finished run."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from airhockey_jax.agent import readout as ro
from airhockey_jax.analysis import mechanism
from airhockey_jax.config import ReadoutConfig


def test_measures_match_a_brute_force_evaluation():
    rng = np.random.default_rng(0)
    M, T, N, k = 6, 5, 4, 2
    s = rng.uniform(0, 3, (M, T, N)) + np.array([5.0, 4.0, 0.0, 1.0])  # a common mode
    valid = rng.uniform(size=(M, T)) < 0.8
    p = rng.uniform(0.1, 0.9, (M, T))
    g = rng.normal(size=(M, N))
    d = rng.normal(size=N)
    x = mechanism.measure(s, valid, p, g, d, k)
    rows = [(s[i, t], p[i, t]) for i in range(M) for t in range(T) if valid[i, t]]
    m = sum(r[0] for r in rows) / len(rows)
    u = m / np.sqrt(sum(c * c for c in m))
    F = sum(pt * (1 - pt) * np.outer(st, st) for st, pt in rows) / len(rows)
    S2 = sum(np.outer(st, st) for st, _ in rows) / len(rows)
    assert x.steps == len(rows)
    assert x.fisher_share_u == pytest.approx(u @ F @ u / np.trace(F))
    assert x.second_moment_share_u == pytest.approx(u @ S2 @ u / np.trace(S2))
    np.testing.assert_allclose(x.fisher_spectrum, np.sort(np.linalg.eigvalsh(F))[::-1] / np.trace(F))
    updates = [g[2 * j] + g[2 * j + 1] for j in range(M // k)]
    v = d - (d @ u) * u
    v = v / np.linalg.norm(v)
    pu, pv = np.array([gu @ u for gu in updates]), np.array([gu @ v for gu in updates])
    sigma_v = np.std([st @ v for st, _ in rows])
    assert x.snr_u == pytest.approx(pu.mean() / pu.std())
    assert x.snr_v == pytest.approx(pv.mean() / pv.std())
    bias = np.sqrt(np.mean((pu * np.linalg.norm(m)) ** 2))
    assert x.bias_step == pytest.approx(bias)
    assert x.rho == pytest.approx(pv.mean() * sigma_v / bias)
    assert np.isnan(mechanism.measure(s, valid, p, g, None, k).rho)  # no timing direction, no rho


def test_logit_update_is_the_step_eq1_takes_on_the_forward_logit():
    """Plain SGD at alpha moves d = w_forward - w_home by alpha (G_home - G_forward)."""
    key = jax.random.key(3)
    n, alpha = 5, 0.01
    w = jax.random.normal(key, (n, 2))
    acc = ro.RuleState.start(w).replace(grad=jax.random.normal(jax.random.fold_in(key, 1), (2, n, 2)))
    acc = jax.tree.map(lambda x: jnp.broadcast_to(x, (2,) + x.shape[-2:]) if x.ndim >= 2 else jnp.stack([x, x]), acc)
    cfg = ReadoutConfig(learning_rate=alpha)
    opt = ro.make_optimizer(cfg)
    new, _, _ = ro.apply(opt, ro.rule_params(cfg), acc, jnp.zeros(2), w, opt.init(w), jnp.zeros(()), jnp.zeros((), jnp.int32))
    step = np.asarray(new[:, 1] - new[:, 0]) - np.asarray(w[:, 1] - w[:, 0])
    np.testing.assert_allclose(step, alpha * mechanism.logit_update(np.asarray(acc.grad).sum(0)), rtol=1e-5, atol=1e-7)

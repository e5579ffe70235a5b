"""The learning rule: the e-prop gradient against a brute-force evaluation of Eq. 1, the update
as SGD on the two trials, the optional departures (baseline, damping, warm-up)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tiny import _cond, _with_baseline, tiny_run

from airhockey_jax.agent import readout as ro
from airhockey_jax.config import ReadoutConfig
from airhockey_jax.train import conditions_pytree, make_train


def test_eprop_gradient_matches_brute_force_eq1(tiny):
    run, fns, conds = tiny
    cond = _cond(conds, 1)
    state = fns.init(jax.random.key(5), cond)
    summ, rule, traj = jax.jit(fns.episode)(state.weights, state.reservoir, cond, jax.random.key(9))
    grad, e_sum, s_sum = rule.grad, rule.e_sum, rule.s_sum
    tr, d = jax.device_get(traj)
    valid = tr.valid
    s, pi, a, r = (np.asarray(v, np.float64) for v in (d.filtered, d.pi, tr.action, tr.reward))
    gamma = run.agent.readout.gamma
    T, N = s.shape
    brute, brute_e = np.zeros((N, 2)), np.zeros((N, 2))
    for t in range(T):  # Eq. 1: sum_t r^t sum_{t' <= t} gamma^(t-t') (pi_k^t' - 1[a^t' = k]) s_i^t'
        if not valid[t]:
            continue
        brute_e += np.outer(s[t], pi[t] - np.eye(2)[int(a[t])])
        for tp in range(t + 1):
            if valid[tp]:
                onehot = np.eye(2)[int(a[tp])]
                brute += r[t] * gamma ** (t - tp) * np.outer(s[tp], pi[tp] - onehot)
    assert np.abs(brute).max() > 0
    np.testing.assert_allclose(np.asarray(grad), brute, rtol=1e-4, atol=1e-4 * np.abs(brute).max())
    np.testing.assert_allclose(np.asarray(e_sum), brute_e, rtol=1e-4, atol=1e-4 * np.abs(brute_e).max())
    np.testing.assert_allclose(np.asarray(s_sum), s[valid].sum(0), rtol=1e-5)
    assert int(summ["length"]) == valid.sum()
    np.testing.assert_allclose(float(summ["ret"]), r[valid].sum(), rtol=1e-5)
    # with a baseline b: sum_t' e^t' (R^t' - b), R^t' the discounted reward to go from t'
    b = 0.7
    brute_b = np.zeros((N, 2))
    for tp in range(T):
        if valid[tp]:
            togo = sum(r[t] * gamma ** (t - tp) for t in range(tp, T) if valid[t])
            brute_b += (togo - b) * np.outer(s[tp], pi[tp] - np.eye(2)[int(a[tp])])
    got = np.asarray(ro.with_baseline(grad, e_sum, b))
    np.testing.assert_allclose(got, brute_b, rtol=1e-4, atol=1e-4 * np.abs(brute_b).max())


def test_mean_direction_damping_is_a_projection():
    rng = np.random.default_rng(0)
    G, s_sum = rng.normal(size=(7, 2)), rng.uniform(1, 2, size=7)
    u = s_sum / np.linalg.norm(s_sum)
    P = np.eye(7) - 0.9 * np.outer(u, u)
    np.testing.assert_allclose(np.asarray(ro.damp_mean_direction(jnp.asarray(G), jnp.asarray(s_sum), 0.9)), P @ G,
                               rtol=1e-5, atol=1e-6)
    assert np.all(np.linalg.eigvalsh(P) > 0)  # an ascent direction still
    out = np.asarray(ro.damp_mean_direction(jnp.asarray(np.outer(u, [1.0, -1.0])), jnp.asarray(s_sum), 0.9))
    np.testing.assert_allclose(out, 0.1 * np.outer(u, [1.0, -1.0]), rtol=1e-5)  # along u: scaled by 1 - c


@pytest.mark.parametrize("baseline_rate, damping, warmup", [(0.0, 0.0, 0), (0.5, 0.0, 0), (0.5, 0.9, 0), (0.0, 0.9, 4)])
def test_update_is_sgd_on_the_two_trials(baseline_rate, damping, warmup):
    run = _with_baseline(tiny_run(), baseline_rate)
    readout = dataclasses.replace(run.agent.readout, mean_direction_damping=damping, warmup_updates=warmup)
    run = dataclasses.replace(run, agent=dataclasses.replace(run.agent, readout=readout))
    fns = make_train(run.train_config())
    cond = _cond(conditions_pytree(run), 1)
    s0 = fns.init(jax.random.key(5), cond)
    s0 = s0.replace(baseline=jnp.float32(-1.5))  # a baseline from earlier updates
    s1, m = jax.jit(lambda s, c: fns.run(s, c, 1))(s0, cond)  # the rule's values are arguments: one program
    _, k_ep = jax.random.split(s0.key)
    keys = jax.random.split(k_ep, 2)  # the update's two trials share the same weights
    g, s_tot, rets = 0.0, 0.0, []
    for k in keys:
        summ, rule, _ = jax.jit(fns.episode)(s0.weights, s0.reservoir, cond, k)
        G, e_sum, s_sum = rule.grad, rule.e_sum, rule.s_sum
        g = g + np.asarray(G, np.float64) - (-1.5 if baseline_rate else 0.0) * np.asarray(e_sum, np.float64)
        s_tot = s_tot + np.asarray(s_sum, np.float64)
        rets.append(float(summ["ret"]))
    u = s_tot / np.linalg.norm(s_tot)
    g = g - damping * np.outer(u, u @ g)
    lr = run.agent.readout.learning_rate / (warmup if warmup else 1)  # the first update of a warm-up: 1 / warmup
    np.testing.assert_allclose(np.asarray(s1.weights), np.asarray(s0.weights) - lr * g, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(float(s1.baseline), -1.5 + baseline_rate * (np.mean(rets) + 1.5), rtol=1e-5)


def test_warmup_ramps_the_step_linearly():
    """readout.warmup_updates = 4: updates 0..5 step by lr x 1/4, 2/4, 3/4, 1, 1, 1; with
    readout.lr_half_life_updates = 2 as well, update k's step is also halved every 2 updates."""
    rule = ro.rule_params(dataclasses.replace(ReadoutConfig(), learning_rate=0.1, warmup_updates=4))
    steps = [float(ro.step_size(rule, jnp.int32(k))) for k in range(6)]
    np.testing.assert_allclose(steps, 0.1 * np.array([0.25, 0.5, 0.75, 1.0, 1.0, 1.0]), rtol=1e-6)
    plain = ro.rule_params(ReadoutConfig())  # warmup_updates = 0: Eq. 1's constant step from the first update
    assert [float(ro.step_size(plain, jnp.int32(k))) for k in (0, 7)] == [pytest.approx(ReadoutConfig().learning_rate)] * 2
    decayed = ro.rule_params(dataclasses.replace(ReadoutConfig(), learning_rate=0.1, warmup_updates=2,
                                                 lr_half_life_updates=2.0))
    steps = [float(ro.step_size(decayed, jnp.int32(k))) for k in range(5)]  # ramp x 2^(-k / 2)
    np.testing.assert_allclose(steps, 0.1 * np.array([0.5, 2 ** -0.5, 0.5, 2 ** -1.5, 0.25]), rtol=1e-6)
    opt = ro.make_optimizer(ReadoutConfig())  # the direction at unit step: optax descends, -grad
    assert float(opt.update(jnp.ones(3), opt.init(jnp.zeros(3)), jnp.zeros(3))[0][0]) == -1.0

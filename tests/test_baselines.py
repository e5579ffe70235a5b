"""The MLP policy-gradient baseline: its gradient is REINFORCE's, and it learns the stationary puck."""

import dataclasses

import jax
import numpy as np
import pytest
from tiny import LEARNS, _cond, tiny_run

from airhockey_jax.baselines import mlp as mlp_baseline
from airhockey_jax.config import ConditionConfig, EnvConfig, MlpBaselineConfig, RunConfig
from airhockey_jax.train import conditions_pytree


def test_mlp_gradient_is_reinforce_with_the_discounted_reward_to_go():
    """One episode's G and sum_t g^t equal autodiff, on the episode's own inputs, actions and
    rewards, of sum_k -log pi(a_k | x_k) R_k (R_k = sum_{t >= k} gamma^(t-k) r_t) and of
    sum_k -log pi(a_k | x_k); the features are the observation scaled to [-1, 1]."""
    run = tiny_run()  # the physics-free stand-in: the estimator holds for any dynamics
    fns = mlp_baseline.make_train(run.env, MlpBaselineConfig(hidden=(8,)), run.agent.readout, run.n_episodes)
    cond = _cond(conditions_pytree(run), 1)
    params = fns.init(jax.random.key(0)).params
    tally, (G, g_sum), (tr, d) = jax.jit(fns.episode)(params, cond, jax.random.key(1))
    x, a, r, valid = (np.asarray(v, np.float64) for v in (d.x, tr.action, tr.reward, tr.valid))
    assert valid.all() and (np.abs(x) <= 1).all() and 0 < a.mean() < 1  # both actions taken
    gamma = run.agent.readout.gamma
    to_go = np.array([sum(gamma ** (t - k) * r[t] for t in range(k, len(r))) for k in range(len(r))])
    a = a.astype(int)
    nll = lambda p, w: sum(-mlp_baseline.log_policy(p, x[k])[a[k]] * w[k] for k in range(len(r)))
    for got, want in zip(jax.tree.leaves(G), jax.tree.leaves(jax.grad(nll)(params, to_go))):
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)
    for got, want in zip(jax.tree.leaves(g_sum), jax.tree.leaves(jax.grad(nll)(params, np.ones(len(r))))):
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)
    assert float(tally.ret) == pytest.approx(r.sum(), rel=1e-5)


def test_mlp_baseline_learns_the_stationary_puck(tmp_path):
    """On the real (planar) physics, 2 seeds x 60 episodes: the strike gets faster and the
    final success is high."""
    run = RunConfig(name="mlp", n_seeds=2, n_episodes=60, chunk_episodes=60, conditions=(ConditionConfig(),),
                    env=EnvConfig(), compilation_cache_dir=None, xla_cpu_optimization_level=LEARNS)
    run = dataclasses.replace(run, mlp=MlpBaselineConfig(hidden=(32, 32), learning_rate=3e-3))
    summary = mlp_baseline.run(run, str(tmp_path), log=lambda s: None)
    rows = np.genfromtxt(tmp_path / "episodes.csv", delimiter=",", names=True, dtype=None, encoding=None)
    length = rows["length"].reshape(2, 60)
    assert summary["conditions"]["stationary"]["final_success_mean"] >= 0.9
    assert length[:, -20:].mean() <= 0.85 * length[:, :20].mean()


def test_mlp_baseline_command_rejects_bad_values_before_compiling(capsys):
    for bad, says in ((["mlp.hidden=[0]"], "hidden sizes must be >= 1"), (["mlp.width=3"], "unknown config key"),
                      (["mlp.learning_rate=-1"], "learning_rate must be positive"), (["n_seeds=-1"], "n_seeds must be >= 1")):
        with pytest.raises(SystemExit) as e:
            mlp_baseline.main(bad)
        assert e.value.code == 2 and says in capsys.readouterr().err


def test_mlp_baseline_command_reports_a_blow_up_in_one_line_and_writes_nothing(tmp_path, capsys):
    """A 1e-12 kg puck with the reference damping blows up (test_trainer's case): the command
    exits 2 with the lane and episode named, no traceback, and no result file."""
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as e:
        mlp_baseline.main(["env.mjx_impl=kinematic", "env.table.puck_mass_kg=1e-12", "env.table.puck_damping_Nspm=0.005",
                           "env.time_limit_s=0.2", "conditions=[lateral_constant]", "n_seeds=1", "n_episodes=2",
                           "chunk_episodes=2", "mlp.hidden=[4]", "compilation_cache_dir=null", f"hydra.run.dir={out}"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "physics blow-up (NaN): condition 'lateral_constant', seed 0, episode 0" in err
    assert "Traceback" not in err and not (out / "summary.json").exists() and not (out / "episodes.csv").exists()

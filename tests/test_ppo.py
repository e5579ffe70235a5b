"""The PPO baseline (rejax on the gymnax env): its episode log, its order, and that it learns."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tiny import LEARNS

from airhockey_jax.baselines import command, ppo
from airhockey_jax.config import ConditionConfig, EnvConfig, PpoBaselineConfig, RunConfig
from airhockey_jax.running.runner import PhysicsError
from airhockey_jax.task.gymnax_env import make


def test_episode_log_rows_are_the_episodes_of_the_steps():
    """Random actions through the logged env: every logged row (success, return, length, end,
    finite) equals the episode cut from the step-by-step rewards and dones by hand."""
    env, params = make("lateral_constant", time_limit_s=0.3)  # 15 steps: several episodes in 50
    logged = ppo.EpisodeLog(env, capacity=8)
    n, steps = 3, 50
    k_reset, k_act, k_step = jax.random.split(jax.random.key(0), 3)

    def drive():
        obs, st = jax.vmap(logged.reset, (0, None))(jax.random.split(k_reset, n), params)
        acts = jax.random.bernoulli(k_act, 0.5, (steps, n)).astype(jnp.int32)

        def body(st, x):
            keys, a = x
            _, st, r, done, info = jax.vmap(logged.step, (0, 0, 0, None))(keys, st, a, params)
            return st, (r, done, info["success"])

        return jax.lax.scan(body, st, (jax.random.split(k_step, (steps, n)), acts))

    st, (r, done, success) = jax.device_get(jax.jit(drive)())
    for e in range(n):
        want, ret, start = [], 0.0, 0
        for t in range(steps):
            ret += r[t, e]
            if done[t, e]:
                want.append((float(success[t, e]), ret, t + 1 - start, t + 1, 1.0))
                ret, start = 0.0, t + 1
        assert len(want) >= 3 and st.n_done[e] == len(want)
        np.testing.assert_allclose(st.log[e, :len(want)], np.array(want[:8]), rtol=1e-5, atol=1e-5)


def test_episode_table_orders_each_lanes_episodes_by_their_end():
    """The table merges a lane's environments by the step each episode ended (ties: environment
    order) and keeps the first n; a lane short of n is an error, not a padded table."""
    rng = np.random.default_rng(0)
    C, S, E, cap = 2, 1, 3, 6
    n_done = rng.integers(3, cap + 3, (C, S, E))
    log = np.zeros((C, S, E, cap, len(ppo.LOG_FIELDS)), np.float32)
    log[..., 3] = np.sort(rng.integers(1, 40, (C, S, E, cap)), axis=-1)  # each env's ends increase
    log[..., 1] = rng.normal(size=(C, S, E, cap))
    state = ppo.LoggedState(inner=None, ret=None, length=None, finite=None, step=None, n_done=n_done, log=log)
    table = ppo.episode_table(state, 8)
    for c in range(C):
        rows = sorted((log[c, 0, e, k, 3], e, log[c, 0, e, k, 1]) for e in range(E) for k in range(min(n_done[c, 0, e], cap)))
        np.testing.assert_array_equal(table["end_step"][c, 0], [r[0] for r in rows[:8]])
        np.testing.assert_array_equal(table["ret"][c, 0], [r[2] for r in rows[:8]])
    with pytest.raises(RuntimeError, match="completed"):
        ppo.episode_table(state, 3 * cap + 1)


def test_ppo_learns_the_stationary_puck(tmp_path):
    """rejax's PPO on the real (planar) physics, 1 seed x 120 episodes: the strike gets faster and
    the final success is high; the table holds exactly the counted episodes."""
    run = RunConfig(name="ppo", n_seeds=1, n_episodes=120, chunk_episodes=120, conditions=(ConditionConfig(),),
                    env=EnvConfig(), compilation_cache_dir=None, xla_cpu_optimization_level=LEARNS,
                    ppo=PpoBaselineConfig(num_envs=8, num_steps=32, num_minibatches=4))
    summary = ppo.run(run, str(tmp_path), log=lambda s: None)
    rows = np.genfromtxt(tmp_path / "episodes.csv", delimiter=",", names=True, dtype=None, encoding=None)
    assert len(rows) == 120 and list(rows["episode"]) == list(range(120))
    length = rows["length"]
    assert summary["conditions"]["stationary"]["final_success_mean"] >= 0.9
    assert length[-30:].mean() <= 0.85 * length[:30].mean()
    assert summary["budget"]["control_steps_max"] >= length.sum()


def test_ppo_command_rejects_bad_values_before_compiling(capsys):
    for bad, says in ((["ppo.num_minibatches=7"], "must divide num_envs x num_steps"), (["ppo.width=3"], "unknown config key"),
                      (["ppo.activation=sigmoid"], "ppo.activation must be one of")):
        with pytest.raises(SystemExit) as e:
            ppo.main(bad)
        assert e.value.code == 2 and says in capsys.readouterr().err


def test_a_non_finite_episode_is_named_and_stops_the_writer(tmp_path):
    """The baselines' blow-up check (the MLP's command test drives it end to end): the first
    non-finite (condition, seed, episode) is named, in one error."""
    run = RunConfig(conditions=(ConditionConfig(name="a"), ConditionConfig(name="b")), n_seeds=2)
    blown = np.zeros((2, 2, 5), bool)
    command.check_finite(blown, run)
    blown[1, 0, 3] = blown[1, 1, 1] = True
    with pytest.raises(PhysicsError, match=r"condition 'b', seed 0, episode 3; nothing was written"):
        command.check_finite(blown, run)

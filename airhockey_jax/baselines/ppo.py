"""The PPO baseline at equal episodes: rejax's PPO on the gymnax environment.

PPO observes the paper's six variables (`task/gymnax_env.py`: puck position and velocity, end
effector position, robot frame, m and m/s), not spikes; it acts on the same two primitives and
is rewarded by Eq. 2. rejax (a maintained library of JAX RL algorithms that takes gymnax
environments: PPO, DQN, SAC, ... as pure, `vmap`-able `train` functions) supplies the algorithm:
its `PPO` object, `init_state` and `train_iteration` (collect num_envs x num_steps control steps,
GAE, num_epochs of clipped-surrogate minibatch updates).

The sample budget counts episodes, as the paper's agent does: each (condition, seed) lane runs
rejax's iterations until its `num_envs` environments have together completed `n_episodes`
episodes, and its per-episode table is its first `n_episodes` completed episodes in the order
they ended (ties by environment). Episode e was played by a policy updated after every
num_envs x num_steps control steps before it ended, so PPO sees as many episodes as Eq. 1 and
learns from all their steps; `summary.json` names the control steps and updates the lane used.
The environment's episodes end at success, when the puck is unreachable, or at the time limit;
rejax 0.1 reads gymnax's 0.x step (one `done`), so a time limit is bootstrapped as an end.

    python -m airhockey_jax.baselines.ppo +experiment=paper n_seeds=10 n_episodes=2000 hydra.run.dir=DIR

takes the sweep's overrides (conditions, seeds, episodes, env) and `ppo.*` (`RunConfig.ppo`, a
`config.PpoBaselineConfig`; default directory outputs/<name>_ppo); it runs all lanes (conditions x
seeds) as one program and writes `summary.json`, `episodes.csv` and `fig2c_learning_curves.png`.
Needs `pip install -e ".[ppo]"`.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

try:  # the optional dependencies: pip install -e ".[ppo]"
    import rejax  # noqa: F401 (checked here, imported where the algorithm is built)
    from flax import struct
except ImportError as e:
    raise ImportError(f'the PPO baseline needs gymnax and rejax: pip install -e ".[ppo]" ({e})') from e

from airhockey_jax.baselines import command
from airhockey_jax.baselines.command import check_finite, write_results
from airhockey_jax.config import PpoBaselineConfig, RunConfig
from airhockey_jax.running.runner import compiler_options, seed_keys
from airhockey_jax.task.gymnax_env import AirHockeyGymnax, env_params

LOG_FIELDS = ("success", "ret", "length", "end_step", "finite")  # one row per completed episode


@struct.dataclass
class LoggedState:
    """One environment's gymnax state and its log of completed episodes (capacity rows)."""

    inner: Any
    ret: jnp.ndarray  # () return of the running episode
    length: jnp.ndarray  # () int32, its control steps so far
    finite: jnp.ndarray  # () bool, its physics finite so far
    step: jnp.ndarray  # () int32, control steps this environment has run (the lane's clock)
    n_done: jnp.ndarray  # () int32, episodes completed
    log: jnp.ndarray  # (capacity, len(LOG_FIELDS)) float32, row k: the k-th completed episode


class EpisodeLog:
    """The gymnax environment as rejax 0.1 steps it (gymnax 0.x's `(obs, state, reward, done,
    info)`, done = terminated or truncated), recording each completed episode's success, return,
    length, end (the environment's control step) and finiteness in its state. The log keeps the
    first `capacity` episodes of each environment."""

    def __init__(self, env: AirHockeyGymnax, capacity: int):
        self.env, self.capacity = env, capacity

    def __deepcopy__(self, memo):  # rejax deep-copies its config; the environment holds no state
        return self

    @property
    def default_params(self):
        return self.env.default_params

    def action_space(self, params=None):
        return self.env.action_space(params)

    def observation_space(self, params=None):
        return self.env.observation_space(params)

    def reset(self, key, params):
        obs, inner = self.env.reset(key, params)
        z = jnp.zeros((), jnp.int32)
        return obs, LoggedState(inner=inner, ret=jnp.zeros(()), length=z, finite=jnp.ones((), bool), step=z, n_done=z,
                                log=jnp.zeros((self.capacity, len(LOG_FIELDS)), jnp.float32))

    def step(self, key, state: LoggedState, action, params):
        obs, inner, reward, terminated, truncated, info = self.env.step(key, state.inner, action, params)
        done = terminated | truncated
        ret, length, finite = state.ret + reward, state.length + 1, state.finite & info["finite"]
        row = jnp.stack([info["success"].astype(jnp.float32), ret, length.astype(jnp.float32),
                         (state.step + 1).astype(jnp.float32), finite.astype(jnp.float32)])
        slot = jnp.minimum(state.n_done, self.capacity - 1)
        keep = done & (state.n_done < self.capacity)
        log = state.log.at[slot].set(jnp.where(keep, row, state.log[slot]))
        new = LoggedState(inner=inner, ret=jnp.where(done, 0.0, ret), length=jnp.where(done, 0, length),
                          finite=finite | done, step=state.step + 1, n_done=state.n_done + done.astype(jnp.int32),
                          log=log)
        return obs, new, reward, done, info


def make_ppo(run_cfg: RunConfig):
    """The lanes' training program, keys (C, S) -> every lane's `LoggedState`: rejax's PPO over
    the run's environment and `run_cfg.ppo`, each lane iterating until its environments completed
    `n_episodes` episodes."""
    from rejax import PPO

    cfg: PpoBaselineConfig = run_cfg.ppo
    cfg.validate()
    n_episodes = run_cfg.n_episodes
    gym = AirHockeyGymnax(run_cfg.env, run_cfg.conditions[0])  # run_cfg: validated by build_run_config
    slots = max(len(c.speeds_mps) for c in run_cfg.conditions)
    params = [env_params(gym.cfg, c, slots) for c in run_cfg.conditions]
    env = EpisodeLog(gym, capacity=n_episodes)
    # iterations enough for n_episodes even if every episode runs to the time limit
    max_iterations = -(-(n_episodes + cfg.num_envs) * run_cfg.env.max_steps // (cfg.num_envs * cfg.num_steps))
    algo = PPO.create(env=env, env_params=params[0], num_envs=cfg.num_envs, num_steps=cfg.num_steps,
                      num_epochs=cfg.num_epochs, num_minibatches=cfg.num_minibatches, learning_rate=cfg.learning_rate,
                      max_grad_norm=cfg.max_grad_norm, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_eps=cfg.clip_eps,
                      ent_coef=cfg.ent_coef, vf_coef=cfg.vf_coef, normalize_observations=cfg.normalize_observations,
                      total_timesteps=max_iterations * cfg.num_envs * cfg.num_steps, skip_initial_evaluation=True,
                      agent_kwargs={"hidden_layer_sizes": tuple(cfg.hidden), "activation": cfg.activation})

    def lane(key, params):
        a = algo.replace(env_params=params)
        ts = a.init_state(key)
        done = lambda c: (c[0].env_state.n_done.sum() < n_episodes) & (c[1] < max_iterations)
        ts, _ = jax.lax.while_loop(done, lambda c: (a.train_iteration(c[0]), c[1] + 1), (ts, jnp.int32(0)))
        return ts.env_state

    stacked = jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *params)
    options = dict(compiler_options(run_cfg, jax.default_backend())) or None  # the sweep's XLA options
    # (conditions, seeds) as nested vmaps, not one lane axis (`running.runner.lane_axis`, which
    # traces faster): with one batch axis rejax's batched matmuls round otherwise, and the
    # returns would move in their fifth digit
    train = jax.jit(jax.vmap(jax.vmap(lane, (0, None)), (0, 0)), compiler_options=options)
    return lambda keys: train(keys, stacked)


def episode_table(logged: LoggedState, n_episodes: int) -> dict:
    """Each lane's first `n_episodes` completed episodes in the order they ended (ties by
    environment): field of `LOG_FIELDS` -> (C, S, n_episodes)."""
    log, n_done = np.asarray(logged.log), np.asarray(logged.n_done)  # (C, S, E, cap, F), (C, S, E)
    C, S, E, cap, F = log.shape
    out = {f: np.zeros((C, S, n_episodes), np.float32) for f in LOG_FIELDS}
    for c in range(C):
        for s in range(S):
            rows = np.concatenate([log[c, s, e, :min(n_done[c, s, e], cap)] for e in range(E)])
            env_of = np.concatenate([np.full(min(n_done[c, s, e], cap), e) for e in range(E)])
            order = np.lexsort((env_of, rows[:, LOG_FIELDS.index("end_step")]))[:n_episodes]
            if len(order) < n_episodes:
                raise RuntimeError(f"lane ({c}, {s}) completed {len(order)} of {n_episodes} episodes")
            for i, f in enumerate(LOG_FIELDS):
                out[f][c, s] = rows[order, i]
    return out


def run(run_cfg: RunConfig, out_dir: str, log=print) -> dict:
    """Every condition x seed of `run_cfg` as one program, rejax's PPO with `run_cfg.ppo`; writes
    the run's tables and figure."""
    t0 = time.perf_counter()
    cfg = run_cfg.ppo
    train = make_ppo(run_cfg)
    keys = jnp.stack([seed_keys(run_cfg)] * len(run_cfg.conditions))  # the sweep's seed keys, one per seed
    logged = jax.device_get(train(keys))
    table = episode_table(logged, run_cfg.n_episodes)
    check_finite(table["finite"] < 1, run_cfg)
    grid = {"success": table["success"] > 0.5, "ret": table["ret"], "length": table["length"].astype(np.int32)}
    end = table["end_step"][..., -1]  # each environment's control steps until the lane's last counted episode ended
    summary = {"name": run_cfg.name, "baseline": "ppo_rejax", "observes": "the six observed variables (robot frame)",
               "n_seeds": run_cfg.n_seeds, "n_episodes": run_cfg.n_episodes, "physics": run_cfg.env.mjx_impl,
               "ppo": dataclasses.asdict(cfg),
               "budget": {"control_steps_mean": float((end * cfg.num_envs).mean()),
                          "control_steps_max": float((end * cfg.num_envs).max()),
                          "updates_mean": float((end // cfg.num_steps).mean()),
                          "counted": "each lane's first n_episodes completed episodes, in the order they ended"},
               "wall_s": time.perf_counter() - t0}
    return write_results(run_cfg, out_dir, grid, summary, log)


def main(argv=None) -> None:
    command.main(argv, "ppo", lambda r: f"ppo baseline (rejax): {len(r.conditions)} condition(s) x {r.n_seeds} seed(s) x "
                 f"{r.n_episodes} episodes, {r.ppo.num_envs} envs x {r.ppo.num_steps} steps an update, hidden "
                 f"{list(r.ppo.hidden)}", run)


if __name__ == "__main__":
    main()

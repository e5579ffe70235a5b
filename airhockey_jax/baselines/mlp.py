"""The policy-gradient baseline at equal episodes: a small MLP policy on the six raw observations.

    x = 2 (clip(obs, lo, hi) - lo) / (hi - lo) - 1        (the condition's encoder ranges)
    pi(a | x) = softmax(W_L tanh(... tanh(W_1 x + b_1) ...) + b_L)
    G = sum_t r^t e^t,  e^t = gamma e^(t-1) + grad_theta(-log pi(a^t | x^t))   (Eq. 1's estimator)
    G <- G - b sum_t grad_theta(-log pi(a^t | x^t))                              (REINFORCE baseline)

summed over the update's trials and applied by Adam; b is the running mean of the episodes'
returns. Eq. 1's estimator with the reservoir's features replaced by an MLP on the observation:
REINFORCE with the discounted reward to go and a baseline. The environment, conditions, seeds,
update schedule (two trials per update) and statistics are the sweep's.

    python -m airhockey_jax.baselines.mlp +experiment=fidelity_screen mlp.learning_rate=1e-3 hydra.run.dir=DIR

takes the sweep's overrides (the run's conditions, seeds, episodes, env) and `mlp.*`
(`RunConfig.mlp`, a `config.MlpBaselineConfig`; default directory outputs/<name>_mlp); it runs all lanes (conditions x seeds) as one program, without
chunks or checkpoints, and writes `summary.json`, `episodes.csv` and `fig2c_learning_curves.png`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable, NamedTuple

import chex
import jax
import jax.numpy as jnp
import numpy as np
import optax

from airhockey_jax.baselines import command
from airhockey_jax.baselines.command import check_finite, write_results
from airhockey_jax.config import EnvConfig, MlpBaselineConfig, ReadoutConfig, RunConfig
from airhockey_jax.running.runner import compiler_options, lane_axis
from airhockey_jax.task.env import AirHockeyEnv, Episode, Transition, rollout, start
from airhockey_jax.train import Condition, Tally, conditions_pytree
from airhockey_jax.tree import tree_where

N_ACTIONS = 2


@chex.dataclass
class MlpState:
    params: list  # [(W (n_in, n_out), b (n_out,)), ...] per layer
    opt_state: optax.OptState
    key: jnp.ndarray
    baseline: jnp.ndarray  # () running mean of the episode return


@chex.dataclass
class MlpTrial:
    """The learner's side of a trial's loop carry: REINFORCE's sums so far, per parameter."""

    trace: list  # e^t = gamma e^(t-1) + grad(-log pi(a^t | x^t)), like params
    G: list  # sum_t r^t e^t
    g_sum: list  # sum_t grad(-log pi(a^t | x^t)) (the baseline's term)
    tally: Tally


@chex.dataclass
class MlpDecision:
    """The learner's side of one control step."""

    x: jnp.ndarray  # (6,) the scaled observation
    logp: jnp.ndarray  # (2,) log pi(. | x)


class MlpFns(NamedTuple):
    init: Callable  # key -> MlpState
    train: Callable  # (key, condition) -> (state, metrics (n_updates, trials) by Tally field)
    episode: Callable  # (params, condition, key, greedy=False) -> (Tally, (G, sum_t g^t), (Transition, MlpDecision))


def init_params(key, sizes) -> list:
    """LeCun-normal weights, zero biases, for layer sizes (6, *hidden, 2)."""
    keys = jax.random.split(key, len(sizes) - 1)
    return [(jax.random.normal(k, (a, b)) / math.sqrt(a), jnp.zeros(b)) for k, a, b in zip(keys, sizes[:-1], sizes[1:])]


def log_policy(params, x):
    """log pi(. | x) (2,) of the MLP: tanh hidden layers, linear logits."""
    h = x
    for w, b in params[:-1]:
        h = jnp.tanh(h @ w + b)
    w, b = params[-1]
    return jax.nn.log_softmax(h @ w + b)


def features(obs, lo, hi):
    """The observation scaled to [-1, 1] by the encoder's ranges (values outside them clipped)."""
    return 2.0 * (jnp.clip(obs, lo, hi) - lo) / (hi - lo) - 1.0


def make_train(env_cfg: EnvConfig, cfg: MlpBaselineConfig, readout: ReadoutConfig, n_episodes: int) -> MlpFns:
    """The baseline's pure functions, its configs validated here, where its program is built."""
    env_cfg.validate()
    cfg.validate()
    readout.validate()
    env = AirHockeyEnv(env_cfg)
    n_steps, k = env_cfg.max_steps, readout.trials_per_update
    n_updates = n_episodes // k
    optimizer = optax.adam(cfg.learning_rate)
    sizes = (6, *cfg.hidden, N_ACTIONS)

    def init(key) -> MlpState:
        k_p, k_run = jax.random.split(key)
        params = init_params(k_p, sizes)
        return MlpState(params=params, opt_state=optimizer.init(params), key=k_run, baseline=jnp.zeros(()))

    def episode(params, condition: Condition, key, greedy: bool = False):
        """One trial with fixed parameters through the episode loop (`task.env.rollout`):
        (Tally, (G, sum_t g^t), (transitions, decisions) stacked over steps)."""
        k_reset, k_steps = jax.random.split(key)
        obs, env_state = env.reset(k_reset, condition.task)
        zeros = jax.tree.map(jnp.zeros_like, params)

        def act(lr: MlpTrial, ep: Episode, t):
            x = features(ep.obs, condition.encoder.lo, condition.encoder.hi)
            logp = log_policy(params, x)
            action = jnp.where(greedy, jnp.argmax(logp), jax.random.categorical(jax.random.fold_in(k_steps, t), logp))
            return lr, action, MlpDecision(x=x, logp=logp)

        def learn(lr: MlpTrial, tr: Transition, d: MlpDecision, t):
            g = jax.grad(lambda p: -log_policy(p, d.x)[tr.action])(params)
            g = jax.tree.map(lambda v: jnp.where(tr.valid, v, 0.0), g)
            trace = tree_where(tr.valid, jax.tree.map(lambda e, v: readout.gamma * e + v, lr.trace, g), lr.trace)
            return MlpTrial(trace=trace, G=jax.tree.map(lambda a, e: a + tr.reward * e, lr.G, trace),
                            g_sum=jax.tree.map(jnp.add, lr.g_sum, g),
                            tally=lr.tally.count(t, tr, jnp.exp(d.logp[1])))

        _, last, (tr, d) = rollout(env, start(env, env_state, obs), act, learn,
                                   MlpTrial(trace=zeros, G=zeros, g_sum=zeros, tally=Tally.start()), n_steps=n_steps)
        return last.tally, (last.G, last.g_sum), (tr, d)

    def update(state: MlpState, condition: Condition):
        key, k_ep = jax.random.split(state.key)
        summary, (G, g_sum), _ = jax.vmap(episode, (None, None, 0))(state.params, condition, jax.random.split(k_ep, k))
        G = jax.tree.map(lambda a, e: (a - state.baseline * e).sum(0), G, g_sum)
        updates, opt_state = optimizer.update(G, state.opt_state, state.params)
        baseline = state.baseline + cfg.baseline_rate * (summary.ret.mean() - state.baseline)
        return state.replace(params=optax.apply_updates(state.params, updates), opt_state=opt_state, key=key,
                             baseline=baseline), summary

    def train(key, condition: Condition):
        state, metrics = jax.lax.scan(lambda s, _: update(s, condition), init(key), None, length=n_updates)
        return state, dict(metrics.items())

    return MlpFns(init=init, train=train, episode=episode)


def decision_flops(cfg: MlpBaselineConfig) -> int:
    """Multiply-adds x 2 of one decision's forward pass (6 -> hidden -> 2)."""
    sizes = (6, *cfg.hidden, N_ACTIONS)
    return sum(2 * a * b for a, b in zip(sizes[:-1], sizes[1:]))


def run(run_cfg: RunConfig, out_dir: str, log=print) -> dict:
    """Every condition x seed of `run_cfg` as one program, the learner `run_cfg.mlp`; writes the
    run's tables and figure."""
    t0 = time.perf_counter()
    cfg = run_cfg.mlp
    fns = make_train(run_cfg.env, cfg, run_cfg.agent.readout, run_cfg.n_episodes)
    # the sweep's lanes (conditions x seeds, its reservoir-seed keys), one vmap
    keys, conds = lane_axis(run_cfg, conditions_pytree(run_cfg))
    options = dict(compiler_options(run_cfg, jax.default_backend())) or None  # the sweep's XLA options
    lanes = jax.jit(jax.vmap(lambda k, c: fns.train(jax.random.wrap_key_data(k), c)), compiler_options=options)
    _, metrics = jax.device_get(lanes(keys, conds))
    C, S = len(run_cfg.conditions), run_cfg.n_seeds
    grid = {k: np.asarray(v).reshape(C, S, -1) for k, v in metrics.items()}
    check_finite(grid["nan_step"] >= 0, run_cfg)
    summary = {"name": run_cfg.name, "baseline": "mlp_policy_gradient", "n_seeds": S, "n_episodes": run_cfg.n_episodes,
               "physics": run_cfg.env.mjx_impl, "mlp": dataclasses.asdict(cfg), "decision_flops": decision_flops(cfg),
               "wall_s": time.perf_counter() - t0}
    return write_results(run_cfg, out_dir, grid, summary, log)


def main(argv=None) -> None:
    command.main(argv, "mlp", lambda r: f"mlp baseline: {len(r.conditions)} condition(s) x {r.n_seeds} seed(s) x "
                 f"{r.n_episodes} episodes, hidden {list(r.mlp.hidden)}, {r.env.mjx_impl} physics", run)


if __name__ == "__main__":
    main()

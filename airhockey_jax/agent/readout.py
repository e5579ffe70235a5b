"""Readout and e-prop learning rule (paper Eq. 1).

Two linear units read the exponentially filtered spike counts s_i of the reservoir,
y_k = sum_i w_ik s_i, and a softmax gives the policy pi_k. For a readout-only learner e-prop is
a policy gradient with an eligibility trace (docs/facts.md §5): per control step t

    e_ik^t = (pi_k^t - 1[a^t = k]) s_i^t,      E^t = gamma E^{t-1} + e^t,      G += r^t E^t,

so that G_ik = sum_t r^t sum_{t' <= t} gamma^{t-t'} (pi_k^{t'} - 1[a^{t'} = k]) s_i^{t'} and
Eq. 1's update is Delta w = -alpha G: G is the "gradient" handed to optax (plain SGD is Eq. 1).
A trial's sums are a `RuleState` (`RuleState.start`, `accumulate` per control step); `apply`
turns an update's trials into the step on the weights.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import optax

from airhockey_jax.config import LANE_RULE_FIELDS, ReadoutConfig


def init_weights(key, n_neurons: int, cfg: ReadoutConfig) -> jnp.ndarray:
    """Readout weights (N, n_actions) ~ N(0, init_std)."""
    return cfg.init_std * jax.random.normal(key, (n_neurons, cfg.n_actions))


def filter_counts(filtered: jnp.ndarray, counts: jnp.ndarray, cfg: ReadoutConfig) -> jnp.ndarray:
    """s <- exp(-1 / filter_frames) s + counts (one control step)."""
    return jnp.exp(-1.0 / cfg.filter_frames) * filtered + counts


def policy(weights: jnp.ndarray, filtered: jnp.ndarray) -> jnp.ndarray:
    """Softmax action probabilities of the readout."""
    return jax.nn.softmax(filtered @ weights)


def eligibility(pi: jnp.ndarray, action, filtered: jnp.ndarray) -> jnp.ndarray:
    """e_ik = (pi_k - 1[a = k]) s_i, shape (N, n_actions)."""
    return filtered[:, None] * (pi - jax.nn.one_hot(action, pi.shape[-1]))[None, :]


def with_baseline(G: jnp.ndarray, e_sum: jnp.ndarray, baseline: jnp.ndarray) -> jnp.ndarray:
    """Eq. 1's G with a reward baseline b (a departure from the paper, off by default).

    G = sum_t' e^t' R^t' with R^t' = sum_{t >= t'} gamma^(t-t') r^t the discounted reward to go;
    REINFORCE with a baseline uses R^t' - b instead, i.e. G - b sum_t' e^t'. Without it every
    action of an episode with a positive return is reinforced; with it, only those of episodes
    better than usual, and those of worse episodes are weakened.
    """
    return G - baseline * e_sum


def damp_mean_direction(G: jnp.ndarray, s_sum: jnp.ndarray, damping: float) -> jnp.ndarray:
    """(I - c u u^T) G with u = s_sum / |s_sum|, the direction of the update's mean filtered
    counts, and c = damping (a departure from the paper, off by default).

    Most of the filtered counts is an episode-constant vector along u (experiments/calibration),
    so Eq. 1's steps mostly move the readout's bias along u, and the directions that carry the
    puck's position and time get small steps. For c < 1 the matrix is positive definite, so the
    step is still an ascent direction of the same objective: a preconditioner, which lets a
    learning rate 1 / (1 - c) times larger move the bias as before and the rest faster.
    """
    u = s_sum / jnp.maximum(jnp.linalg.norm(s_sum), 1e-12)
    return G - damping * u[:, None] * (u @ G)[None, :]


@chex.dataclass
class RuleParams:
    """The learning rule's per-lane settings (a pytree, so one program can vmap over learner
    variants): the ReadoutConfig fields named in `config.LANE_RULE_FIELDS`, each a () float32."""

    learning_rate: jnp.ndarray  # alpha of Eq. 1
    mean_direction_damping: jnp.ndarray  # c of `damp_mean_direction`; 0 = Eq. 1
    warmup_updates: jnp.ndarray  # N of `step_size`'s warm-up; 0 = Eq. 1's constant step
    baseline_rate: jnp.ndarray  # `with_baseline`'s running-mean rate; 0 = Eq. 1, no baseline
    lr_half_life_updates: jnp.ndarray  # H of `step_size`'s decay; 0 = Eq. 1's constant step


@chex.dataclass
class RuleState:
    """Eq. 1's sums over one trial so far."""

    trace: jnp.ndarray  # (N, 2) eligibility trace E^t = sum_t' gamma^(t - t') e^t'
    grad: jnp.ndarray  # (N, 2) Eq. 1's G so far, sum_t r^t E^t
    e_sum: jnp.ndarray  # (N, 2) sum_t e^t (the reward baseline's term, `with_baseline`)
    s_sum: jnp.ndarray  # (N,) sum_t s^t (the mean-direction damping's direction, `damp_mean_direction`)

    @staticmethod
    def start(weights: jnp.ndarray) -> "RuleState":
        """The sums before a trial's first control step (zeros shaped like the readout's weights)."""
        zeros = jnp.zeros_like(weights)
        return RuleState(trace=zeros, grad=zeros, e_sum=zeros, s_sum=jnp.zeros(weights.shape[0]))


def accumulate(acc: RuleState, pi, action, filtered, reward, live, gamma) -> RuleState:
    """The sums after one control step: e^t = `eligibility`, E^t = gamma E^(t-1) + e^t and
    G += r^t E^t while the trial is `live`; unchanged once it ended (its `reward` is then 0)."""
    e = jnp.where(live, eligibility(pi, action, filtered), 0.0)
    trace = jnp.where(live, gamma * acc.trace + e, acc.trace)
    return RuleState(trace=trace, grad=acc.grad + reward * trace, e_sum=acc.e_sum + e,
                     s_sum=acc.s_sum + jnp.where(live, filtered, 0.0))


def apply(optimizer: optax.GradientTransformation, rule: "RuleParams", acc: RuleState, returns, weights, opt_state,
          baseline, updates_done):
    """Eq. 1 summed over the update's trials (`acc` and `returns` stacked over them): (weights,
    opt_state, baseline) after the update. The optional departures (reward baseline, mean-direction
    damping, warm-up, decay) are off by default; off, they leave G unchanged exactly (b = 0,
    c = 0, step alpha)."""
    G = with_baseline(acc.grad, acc.e_sum, jnp.where(rule.baseline_rate > 0, baseline, 0.0)).sum(0)
    G = damp_mean_direction(G, acc.s_sum.sum(0), rule.mean_direction_damping)
    baseline = baseline + rule.baseline_rate * (returns.mean() - baseline)
    direction, opt_state = optimizer.update(G, opt_state, weights)
    updates = jax.tree.map(lambda d: d * step_size(rule, updates_done), direction)
    return optax.apply_updates(weights, updates), opt_state, baseline


def rule_params(cfg: ReadoutConfig) -> RuleParams:
    return RuleParams(**{name: jnp.asarray(getattr(cfg, name), jnp.float32) for name in LANE_RULE_FIELDS})


def step_size(rule: RuleParams, updates_done) -> jnp.ndarray:
    """The step size of update k = updates_done (from 0): Eq. 1's constant alpha, times a linear
    warm-up over N = warmup_updates updates, min(1, (k + 1) / N), where N > 0, and times an
    exponential decay with half-life H = lr_half_life_updates updates, 2^(-k / H), where H > 0."""
    n, h = rule.warmup_updates, rule.lr_half_life_updates
    ramp = jnp.minimum(1.0, (updates_done + 1) / jnp.maximum(n, 1.0))
    decay = jnp.exp2(-updates_done / jnp.maximum(h, 1e-6))
    return rule.learning_rate * jnp.where(n > 0, ramp, 1.0) * jnp.where(h > 0, decay, 1.0)


def make_optimizer(cfg: ReadoutConfig) -> optax.GradientTransformation:
    """The update direction at unit step size (plain SGD is Eq. 1; `step_size` scales it)."""
    if cfg.optimizer == "adam":
        return optax.adam(1.0)
    return optax.sgd(1.0)

"""Readout and e-prop learning rule (paper Eq. 1).

Two linear units read the exponentially filtered spike counts s_i of the reservoir,
y_k = sum_i w_ik s_i, and a softmax gives the policy pi_k. For a readout-only learner e-prop is
a policy gradient with an eligibility trace (FACTS §5): per control step t

    e_ik^t = (pi_k^t - 1[a^t = k]) s_i^t,      E^t = gamma E^{t-1} + e^t,      G += r^t E^t,

so that G_ik = sum_t r^t sum_{t' <= t} gamma^{t-t'} (pi_k^{t'} - 1[a^{t'} = k]) s_i^{t'} and
Eq. 1's update is Delta w = -alpha G: G is the "gradient" handed to optax (plain SGD is Eq. 1).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from airhockey_jax.config import ReadoutConfig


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


def learning_rate(cfg: ReadoutConfig):
    """The step size: Eq. 1's constant, or a linear warm-up over `warmup_updates` (update k from 0
    uses learning_rate x min(1, (k + 1) / warmup_updates))."""
    if cfg.warmup_updates == 0:
        return cfg.learning_rate
    return lambda count: cfg.learning_rate * jnp.minimum(1.0, (count + 1) / cfg.warmup_updates)


def make_optimizer(cfg: ReadoutConfig) -> optax.GradientTransformation:
    if cfg.optimizer == "adam":
        return optax.adam(learning_rate(cfg))
    return optax.sgd(learning_rate(cfg))

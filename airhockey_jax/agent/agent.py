"""The agent of the paper: encoder -> reservoir -> readout, one control step at a time.

    agent = Agent(agent_cfg, control_dt_s)
    reservoir, weights = agent.init_reservoir(key_reservoir), agent.init_weights(key_weights)
    state = agent.reset(obs, reservoir, encoder_params, window_keys)
    state, pi, action = agent.act(state, obs, weights, reservoir, encoder_params, key)

One `act` encodes the 6 observed variables as 60 regular spike trains (`encoder.encode`) for
one control step (20 ms at 1 ms), runs the reservoir through that window (`reservoir.run_window`),
filters its spike counts (s <- exp(-1 / tau) s + counts, `readout.filter_counts`) and samples the
softmax policy pi = softmax(W^T s) (or takes its argmax with `greedy=True`). The learning rule
(Eq. 1, `readout.eligibility`) reads `state.filtered`, pi and the action.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp

from airhockey_jax.agent import encoder as enc
from airhockey_jax.agent import readout as ro
from airhockey_jax.agent import reservoir as res
from airhockey_jax.config import N_OBS, AgentConfig


def encoder_counts(state: res.NeuronState, in_spikes, params: res.ReservoirParams, cfg, key=None, max_active=None):
    """`reservoir.model=none`: no reservoir; the window's counts are the encoder's own (n_inputs,)."""
    del params, cfg, key, max_active
    return state, in_spikes.sum(0)


# reservoir.model (config.RESERVOIR_MODELS) -> the window function
# (state, in_spikes (T, n_inputs), params, cfg, key, max_active) -> (state, counts)
WINDOWS = {"adex": res.run_window, "rate": res.rate_window, "none": encoder_counts}


@chex.dataclass
class AgentState:
    """What the agent carries from one control step to the next."""

    neurons: res.NeuronState
    filtered: jnp.ndarray  # (N,) filtered spike counts s, the readout's input


class Agent:
    """Static configuration of the agent; all methods are pure functions of their arguments."""

    def __init__(self, cfg: AgentConfig, control_dt_s: float):
        self.cfg = cfg
        self.n_window = cfg.reservoir.window_steps(control_dt_s)
        self.n_inputs = N_OBS * cfg.encoder.n_per_variable
        self.window = WINDOWS[cfg.reservoir.model]
        # at most this many of the encoder's inputs spike in one window (reservoir.synapse_terms)
        self.max_active = enc.max_active_inputs(cfg.encoder, self.n_window, cfg.reservoir.dt_ms * 1e-3)

    def init_reservoir(self, key, mismatch_cv=None) -> res.ReservoirParams:
        """A reservoir: its neurons' mismatched parameters and fixed random input synapses
        (`mismatch_cv`: the lane's device mismatch, default `reservoir.mismatch_cv`)."""
        return res.init_params(key, self.cfg.reservoir, self.n_inputs, mismatch_cv)

    def init_weights(self, key) -> jnp.ndarray:
        """Readout weights (N, 2)."""
        return ro.init_weights(key, self.cfg.reservoir.n_neurons, self.cfg.readout)

    def observe(self, state: AgentState, obs, reservoir: res.ReservoirParams, encoder: enc.EncoderParams, key=None):
        """One window of the reservoir on `obs`: (state with the new filtered counts, spike counts (N,));
        `key` draws the reservoir's noise."""
        spikes = enc.encode(obs, encoder, self.cfg.encoder, self.n_window, self.cfg.reservoir.dt_ms * 1e-3)
        neurons, counts = self.window(state.neurons, spikes, reservoir, self.cfg.reservoir, key, self.max_active)
        return AgentState(neurons=neurons, filtered=ro.filter_counts(state.filtered, counts, self.cfg.readout)), counts

    def reset(self, obs, reservoir: res.ReservoirParams, encoder: enc.EncoderParams, window_keys=()) -> AgentState:
        """The state at an episode start: neurons at rest, no counts, then one window on the first
        observation per key of `window_keys` (`reservoir.preroll_windows` of them; none by default)."""
        state = AgentState(neurons=res.init_state(self.cfg.reservoir), filtered=jnp.zeros(self.cfg.reservoir.n_neurons))
        for key in window_keys:
            state, _ = self.observe(state, obs, reservoir, encoder, key)
        return state

    def act(self, state: AgentState, obs, weights, reservoir: res.ReservoirParams, encoder: enc.EncoderParams, key,
            greedy: bool = False):
        """One control step's decision: (state, pi (2,), action). `key` splits into the action's
        and the reservoir noise's keys; `greedy` (a bool, static or traced) takes the most
        probable action."""
        k_act, k_noise = jax.random.split(key)
        state, _ = self.observe(state, obs, reservoir, encoder, k_noise)
        pi = ro.policy(weights, state.filtered)
        action = jax.random.categorical(k_act, jnp.log(pi + 1e-30))
        action = jnp.where(greedy, jnp.argmax(pi).astype(action.dtype), action)  # greedy may be traced
        return state, pi, action

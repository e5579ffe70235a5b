"""Reservoir of DYNAP-SE-like adaptive exponential integrate-and-fire neurons (paper Methods).

Each silicon neuron is a current-mode circuit (docs/facts.md §5; after Rockpool's DynapSim): a DPI
synapse current I_syn, a membrane current I_mem with exponential-like positive feedback, an
adaptation (AHP) current and a refractory period. `neuron_step` integrates, by forward Euler at
dt = 1 ms,

    tau_syn dI_syn/dt = -I_syn + tau_syn sum_j w_ij S_j(t)                 (DPI synapses)
    tau_mem dI_mem/dt = -I_mem + g [I_syn + I_dc - I_ahp]_+
                        + a I_mem sigmoid((I_mem - I_fb) / I_norm) + noise (membrane, AdEx feedback)
    tau_ahp dI_ahp/dt = -I_ahp + tau_ahp J_ahp sum_k delta(t - t_k)          (adaptation)

with g = I_gain / I_tau; when I_mem reaches the threshold the neuron spikes, I_mem is reset and
held for the refractory period. The input synapses are integer multiplicities m_ij of one
mismatched DPI jump per neuron, w_ij = m_ij w_i (`input_current`); an inhibitory synapse
(`ReservoirConfig.inhibitory_fraction`) has m_ij < 0, its current subtracting from the drive. Every parameter of every
neuron carries multiplicative device mismatch x (1 + cv N(0, 1)) drawn per reservoir seed, and
the fixed random feedforward input synapses (`ReservoirConfig.connectivity`: fan_in distinct
inputs per neuron of integer multiplicity 1..max, or fan_in connections in total split into
such multiplicities) come from the same seed.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp

from airhockey_jax.config import ReservoirConfig
from airhockey_jax.one_kernel import one_kernel


@chex.dataclass
class ReservoirParams:
    """Per-neuron parameters of one reservoir sample (mismatch included)."""

    in_multiplicity: jnp.ndarray  # (n_inputs, N) int8: synapses m_ij from input j onto neuron i
    in_weight_pA: jnp.ndarray  # (N,) DPI jump w_i of one synapse per input spike
    tau_mem_ms: jnp.ndarray  # (N,)
    tau_syn_ms: jnp.ndarray
    tau_ahp_ms: jnp.ndarray
    gain_ratio: jnp.ndarray
    threshold_pA: jnp.ndarray
    refractory_ms: jnp.ndarray

    @property
    def w_in_pA(self) -> jnp.ndarray:
        """(..., N, n_inputs) DPI jump per input spike, w_ij = m_ij w_i, in the weights' dtype."""
        return self.in_multiplicity.swapaxes(-1, -2).astype(self.in_weight_pA.dtype) * self.in_weight_pA[..., None]


@chex.dataclass
class FormedParams(ReservoirParams):
    """`ReservoirParams` with the per-synapse DPI jumps w_ij = m_ij w_i formed once (`formed`), for
    a program that runs many windows on one reservoir (a training chunk): the weights' product
    (`input_product="weights"`) reads this matrix instead of forming it anew every window. The
    same numbers: the matrix is the property's, computed once."""

    w_in_formed_pA: jnp.ndarray  # (N, n_inputs)

    @property
    def w_in_pA(self) -> jnp.ndarray:
        return self.w_in_formed_pA


def formed(params: ReservoirParams) -> FormedParams:
    """`params` with its input weights w_ij = m_ij w_i formed (`FormedParams`)."""
    fields = {f: getattr(params, f) for f in ReservoirParams.__dataclass_fields__}
    return FormedParams(**fields, w_in_formed_pA=ReservoirParams.w_in_pA.fget(params))


@chex.dataclass
class NeuronState:
    i_mem_pA: jnp.ndarray  # (N,)
    i_syn_pA: jnp.ndarray
    i_ahp_pA: jnp.ndarray
    refractory_left_ms: jnp.ndarray


def init_params(key, cfg: ReservoirConfig, n_inputs: int, mismatch_cv=None) -> ReservoirParams:
    """Draw the input synapses and the per-neuron mismatch of one reservoir seed; `mismatch_cv`
    (a lane value, may be traced) replaces `cfg.mismatch_cv`, the same draws scaled."""
    cv = cfg.mismatch_cv if mismatch_cv is None else mismatch_cv
    n = cfg.n_neurons
    k_conn, k_mult, k_mis = jax.random.split(key, 3)
    fan_in = min(cfg.fan_in, n_inputs)
    # up to fan_in distinct inputs per neuron: the first fan_in of a random permutation
    order = jnp.argsort(jax.random.uniform(k_conn, (n, n_inputs)), axis=1)[:, :fan_in]
    mult = jax.random.randint(k_mult, (n, fan_in), 1, cfg.max_multiplicity + 1).astype(jnp.float32)
    if cfg.connectivity == "partition":
        # draw multiplicities until fan_in connections are used: part k = min(m_k, fan_in - sum_{j<k} m_j)
        before = jnp.cumsum(mult, axis=1) - mult
        mult = jnp.clip(fan_in - before, 0.0, mult)
    if cfg.inhibitory_fraction > 0:
        # inhibitory connections (cfg.inhibitory_fraction of them) carry negative multiplicities;
        # their draws come from a key of their own, so the other draws do not depend on the option
        inhibitory = jax.random.uniform(jax.random.fold_in(key, 1), (n, fan_in)) < cfg.inhibitory_fraction
        mult = jnp.where(inhibitory, -mult, mult)
    conn = jnp.zeros((n, n_inputs)).at[jnp.arange(n)[:, None], order].set(mult)
    keys = jax.random.split(k_mis, 7)
    mis = lambda k, v: v * jnp.clip(1.0 + cv * jax.random.normal(k, (n,)), 0.1, None)
    return ReservoirParams(
        in_multiplicity=conn.T.astype(jnp.int8), in_weight_pA=mis(keys[0], cfg.weight_pA),
        tau_mem_ms=mis(keys[1], cfg.tau_mem_ms),
        tau_syn_ms=mis(keys[2], cfg.tau_syn_ms),
        tau_ahp_ms=mis(keys[3], cfg.tau_ahp_ms),
        gain_ratio=mis(keys[4], cfg.gain_ratio),
        threshold_pA=mis(keys[5], cfg.threshold_pA),
        refractory_ms=mis(keys[6], cfg.refractory_ms) if cfg.refractory_ms > 0 else jnp.zeros(n),
    )


def init_state(cfg: ReservoirConfig) -> NeuronState:
    z = jnp.zeros(cfg.n_neurons, jnp.float32)
    return NeuronState(i_mem_pA=z + cfg.reset_pA, i_syn_pA=z, i_ahp_pA=z, refractory_left_ms=z)


@chex.dataclass
class StepFactors:
    """The per-neuron factors of one dt step, constant over a window: exp(-dt / tau_syn),
    exp(-dt / tau_ahp) and dt / tau_mem (each (N,))."""

    syn_decay: jnp.ndarray
    ahp_decay: jnp.ndarray
    mem_rate: jnp.ndarray


def step_factors(params: ReservoirParams, cfg: ReservoirConfig) -> StepFactors:
    dt = cfg.dt_ms
    return StepFactors(syn_decay=jnp.exp(-dt / params.tau_syn_ms), ahp_decay=jnp.exp(-dt / params.tau_ahp_ms),
                       mem_rate=dt / params.tau_mem_ms)


def neuron_step(state: NeuronState, input_pA, params: ReservoirParams, cfg: ReservoirConfig, noise_pA=0.0,
                factors: StepFactors | None = None):
    """One dt step of the equations in the module docstring. Returns (state, spikes (N,)).

    `input_pA` (N,) is the DPI jump of this step, tau_syn sum_j w_ij S_j (`input_current`);
    `factors`: `step_factors(params, cfg)`, computed once per window by the caller of many steps.
    """
    dt = cfg.dt_ms
    f = step_factors(params, cfg) if factors is None else factors
    i_syn = state.i_syn_pA * f.syn_decay + input_pA
    drive = params.gain_ratio * jax.nn.relu(i_syn + cfg.dc_pA - state.i_ahp_pA)
    i_mem = state.i_mem_pA
    feedback = cfg.feedback_gain * i_mem * jax.nn.sigmoid((i_mem - cfg.feedback_threshold_pA) / cfg.feedback_norm_pA)
    i_mem = i_mem + f.mem_rate * (-i_mem + drive + feedback) + noise_pA
    i_mem = jnp.maximum(i_mem, 0.0)  # a current-mode membrane cannot go negative
    active = state.refractory_left_ms <= 0.0
    i_mem = jnp.where(active, i_mem, cfg.reset_pA)
    spikes = active & (i_mem >= params.threshold_pA)
    i_mem = jnp.where(spikes, cfg.reset_pA, i_mem)
    refractory = jnp.where(spikes, params.refractory_ms, state.refractory_left_ms - dt)
    i_ahp = state.i_ahp_pA * f.ahp_decay + cfg.ahp_jump_pA * spikes
    new = NeuronState(i_mem_pA=i_mem, i_syn_pA=i_syn, i_ahp_pA=i_ahp, refractory_left_ms=refractory)
    return new, spikes.astype(jnp.float32)


def active_inputs(in_spikes, in_multiplicity, k: int):
    """The window's spiking inputs, at most k of them (`encoder.max_active_inputs`), compacted:
    in_spikes (T, n_inputs), in_multiplicity (n_inputs, N) -> (their spike counts (T, k), their
    rows (k, N), whether more than k inputs spiked). The j-th active input in generator order is
    the one of rank j in the inputs' running count of active ones; unused slots read input 0
    with zero counts, so sum_j S_j m_ij over the k slots is the sum over all inputs."""
    active = (in_spikes != 0).any(0)
    rank = jnp.cumsum(active) - 1
    slot = active[None, :] & (rank[None, :] == jnp.arange(k)[:, None])  # (k, n_inputs), one-hot rows
    index = (slot * jnp.arange(in_spikes.shape[-1])[None, :]).sum(1)
    counts = jnp.where(slot.any(1)[None, :], in_spikes[:, index], 0)
    return counts, in_multiplicity[index], rank[-1] >= k


def synapse_terms(in_spikes, params: ReservoirParams, cfg: ReservoirConfig, max_active: int | None = None):
    """The multiplicities' product's terms, input_current's sum w_i sum_j S_j m_ij, over the
    window's active inputs where `max_active` bounds them and `cfg.compact_inputs` (else over
    all): (counts S (T, K) int8, multiplicities m (K, N) int8, weights w (N,), whether more than
    max_active inputs spiked: then the sum is partial, and the callers give NaN)."""
    spikes, multiplicity, overflow = in_spikes.astype(jnp.int8), params.in_multiplicity, jnp.bool_(False)
    if cfg.compact_inputs and max_active is not None and max_active < in_spikes.shape[-1]:
        spikes, multiplicity, overflow = active_inputs(spikes, multiplicity, max_active)
    return spikes, multiplicity, params.in_weight_pA, overflow


def window_terms(in_spikes, params: ReservoirParams, cfg: ReservoirConfig, max_active: int | None = None):
    """`synapse_terms` under `cfg.input_product` (resolved) "multiplicities", None under
    "weights", and whether more than max_active inputs spiked (never under "weights"): what a
    window computes once and its currents (`currents`) and NaN check read."""
    if cfg.input_product == "weights":
        return None, jnp.bool_(False)
    *terms, overflow = synapse_terms(in_spikes, params, cfg, max_active)
    return tuple(terms), overflow


def currents(in_spikes, params: ReservoirParams, terms) -> jnp.ndarray:
    """(T, N) pA: the float32 spikes x weights product where `terms` is None, else w_i sum_j S_j
    m_ij of the terms (counts, multiplicities, weights) as an int8 x int8 -> int32 product
    rounded once."""
    if terms is None:
        return in_spikes @ params.w_in_pA.T
    spikes, multiplicity, weight = terms
    return jnp.dot(spikes, multiplicity, preferred_element_type=jnp.int32).astype(weight.dtype) * weight


def input_current(in_spikes, params: ReservoirParams, cfg: ReservoirConfig, max_active: int | None = None):
    """The DPI jumps tau_syn sum_j w_ij S_j(t) of a window's steps: in_spikes (T, n_inputs) spike
    counts -> (T, N) pA. `cfg.input_product` (resolved): "weights" sums S_j w_ij in float32,
    rounded synapse by synapse; "multiplicities" computes w_i sum_j S_j m_ij, the integer sum
    exact (an int8 x int8 -> int32 product; the config bounds the counts) and over the active
    inputs only (`synapse_terms`; NaN where more than max_active spiked), rounded once."""
    terms, overflow = window_terms(in_spikes, params, cfg, max_active)
    return jnp.where(overflow, jnp.nan, currents(in_spikes, params, terms))


def run_window(state: NeuronState, in_spikes, params: ReservoirParams, cfg: ReservoirConfig, key=None,
               max_active: int | None = None):
    """Integrate one control window: in_spikes (T, n_inputs) -> (state, spike counts (N,));
    `max_active`: at most that many inputs spike in the window (`synapse_terms`; a window with more
    gives NaN counts, which the sweep reports).

    The input synapses are linear, so the window's input currents are one (T, n_inputs) x
    (n_inputs, N) product before the time loop (`currents`), which then holds only the
    element-wise neuron dynamics: a `lax.scan` of `neuron_step` unrolled `cfg.scan_unroll` steps
    at a time (`cfg.window_form="scan"`), or of `fused_steps` over blocks of `cfg.scan_unroll`
    steps (`"fused"`: one XLA kernel a block; the window of a control step is one block), which
    with the multiplicities' product sums its terms (`synapse_terms`) inside the kernel. The
    two forms give the same numbers bit for bit at the control step's 20 steps (on the CPU at
    other lengths LLVM may contract their multiply-adds differently: an ulp in a few currents).
    """
    cfg = cfg.resolve(jax.default_backend())
    n_steps = in_spikes.shape[0]
    noise = cfg.noise_pA * jax.random.normal(key, (n_steps, cfg.n_neurons)) if cfg.noise_pA > 0.0 else None
    factors = step_factors(params, cfg)
    # NaN counts where the window overflowed: a NaN current alone would read as a silent neuron
    # (comparisons with NaN are false)
    terms, overflow = window_terms(in_spikes, params, cfg, max_active)
    if cfg.window_form == "scan":
        def body(s, xs):
            i_in, nz = xs
            return neuron_step(s, i_in, params, cfg, nz, factors)

        xs = (currents(in_spikes, params, terms), jnp.zeros((n_steps, 1)) if noise is None else noise)
        state, spikes = jax.lax.scan(body, state, xs, unroll=cfg.scan_unroll)
        return state, jnp.where(overflow, jnp.nan, spikes.sum(0))

    # the kernel's input per step: the currents, or the multiplicities' terms summed in it
    if terms is None:
        per_step, shared = currents(in_spikes, params, None), None
    else:
        per_step, shared = terms[0].astype(jnp.float32), terms[1:]
    block = min(cfg.scan_unroll, n_steps)
    n_blocks, rest = divmod(n_steps, block)
    steps = lambda s, xs: fused_steps(s, xs[0], xs[1], params, cfg, factors, shared)
    blocks = lambda x, a, b: None if x is None else x[a:b].reshape((-1, block) + x.shape[1:])
    xs = (blocks(per_step, 0, n_blocks * block), blocks(noise, 0, n_blocks * block))
    if n_blocks == 1:
        state, counts = steps(state, jax.tree.map(lambda x: x[0], xs))
    else:
        state, counts = jax.lax.scan(steps, state, xs)
        counts = counts.sum(0)
    if rest:
        state, tail = steps(state, (per_step[-rest:], None if noise is None else noise[-rest:]))
        counts = counts + tail
    return state, jnp.where(overflow, jnp.nan, counts)


def _entry(x, t: int, k: int):
    """x[..., t, k, None] as lax's slice and reshape: the fused window takes T x K of them, and
    jnp's index (a slice, a squeeze and a broadcast) traces several times slower."""
    entry = jax.lax.slice(x, (0,) * (x.ndim - 2) + (t, k), x.shape[:-2] + (t + 1, k + 1))
    return jax.lax.reshape(entry, x.shape[:-2] + (1,))


def fused_steps(state: NeuronState, per_step, noise_pA, params: ReservoirParams, cfg: ReservoirConfig,
                factors: StepFactors, synapses=None):
    """`neuron_step` over T steps (noise_pA (T, N) or None), written out as one expression whose
    five outputs (four currents, the counts) one kernel computes: -> (state, spike counts (N,)).
    `cfg.fused_kernel` "one_kernel" groups them for XLA's CPU compiler (`one_kernel`; left to
    itself it gives each output its own kernel and stores every step's sigmoid); "xla" leaves
    them to XLA's multi-output fusion, one kernel on a GPU. per_step is the input currents (T, N)
    pA, or with `synapses` = (m (K, N) int8, w (N,)) the counts S (T, K) of the multiplicities' terms
    (`synapse_terms`): each step's input w_i sum_k S_k m_ki, summed in the kernel in float32,
    exact for these integers (below 2^24), then rounded once as `input_current` rounds it; the
    kernel reads m as int8 (a quarter of float32's bytes) and the gather of its rows with it."""

    def steps(s, x, noise, syn, p, f):
        counts = jnp.zeros_like(s.i_mem_pA)
        if syn is not None:
            m, w = syn
            rows = [m[..., k, :].astype(x.dtype) for k in range(m.shape[-2])]  # m_k (N,), taken once a window
        for t in range(x.shape[-2]):
            if syn is None:
                i_in = x[..., t, :]
            else:
                i_in = _entry(x, t, 0) * rows[0]
                for k in range(1, len(rows)):
                    i_in = i_in + _entry(x, t, k) * rows[k]
                i_in = jax.lax.reduce_precision(i_in * w, 8, 23)  # rounded here, as input_current: no FMA across
            s, spikes = neuron_step(s, i_in, p, cfg, 0.0 if noise is None else noise[..., t, :], f)
            counts = counts + spikes
        return s, counts

    group = one_kernel if cfg.resolve(jax.default_backend()).fused_kernel == "one_kernel" else (lambda fn: fn)
    return group(steps)(state, per_step, noise_pA, synapses, params, factors)


def lif_rate_per_ms(drive_pA, params: ReservoirParams, dt_ms: float = 1.0):
    """The firing rate (1/ms) of `neuron_step`'s membrane without feedback and adaptation under a
    constant drive x: forward Euler from the reset I = 0 reaches the threshold theta after
    K = ln(1 - theta / x) / ln(1 - dt / tau_mem) steps, so r(x) = 1 / (t_ref + K dt) for x > theta,
    else 0 (K taken as a real number: the spiking unit waits ceil(K) steps)."""
    above = drive_pA > params.threshold_pA
    k = jnp.log(1.0 - params.threshold_pA / jnp.where(above, drive_pA, 2.0 * params.threshold_pA))
    k = k / jnp.log(1.0 - dt_ms / params.tau_mem_ms)
    return jnp.where(above, 1.0 / (params.refractory_ms + k * dt_ms), 0.0)


def rate_window(state: NeuronState, in_spikes, params: ReservoirParams, cfg: ReservoirConfig, key=None,
                max_active: int | None = None):
    """`reservoir.model=rate`: the same units without spikes, a random-feature reservoir of the
    same size, input synapses and mismatch. The DPI synapse integrates the input as in
    `neuron_step`; each unit's window output is its expected spike count sum_t r(x_t) dt, with
    x = g [I_syn + I_dc]_+ and r the LIF rate `lif_rate_per_ms` (no adaptation, positive feedback
    or noise): in_spikes (T, n_inputs) -> (state, counts (N,), real-valued)."""
    del key
    cfg = cfg.resolve(jax.default_backend())
    terms, overflow = window_terms(in_spikes, params, cfg, max_active)
    input_pA = currents(in_spikes, params, terms)
    decay = jnp.exp(-cfg.dt_ms / params.tau_syn_ms)

    def body(i_syn, i_in):
        i_syn = i_syn * decay + i_in
        return i_syn, lif_rate_per_ms(params.gain_ratio * jax.nn.relu(i_syn + cfg.dc_pA), params, cfg.dt_ms) * cfg.dt_ms

    i_syn, counts = jax.lax.scan(body, state.i_syn_pA, input_pA, unroll=cfg.scan_unroll)
    return state.replace(i_syn_pA=i_syn), jnp.where(overflow, jnp.nan, counts.sum(0))

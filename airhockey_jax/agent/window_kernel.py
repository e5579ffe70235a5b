"""The reservoir's control window as one Pallas kernel (`reservoir.fused_kernel=pallas`).

`window_kernel` runs a window's T neuron steps with each neuron's state held in registers: a
program takes `BLOCK_NEURONS` neurons of one window, reads their state, parameters and int8
synapse multiplicities once, and for each step t forms the input current inside the kernel,

    i_in_t = w_i sum_k S_tk m_ki      (the multiplicities' product, `reservoir.currents`),

the integer sum exact in float32 (the config bounds the counts below 2^24), then runs the step
(`reservoir.neuron_step`, passed in). So the window's (T, N) input currents are never written to
memory, nor a float32 weight matrix read: the GPU profile of a training chunk at 8192 lanes gave
the weights' product and the window's XLA fusion half of its kernel time
(experiments/benchmarks/README.md, 2026-12-25 H200 record). Vmapped, the kernel is one launch
over every window of the batch (Pallas's batching adds a grid axis a vmap; an input a vmap does
not batch, a lane's parameters under the vmap over its trials, is read by each program).

The numbers equal the XLA window's to float rounding: Triton contracts multiply-adds into fused
ones where XLA may not (and Pallas's Triton lowering has no `reduce_precision`), so a run's
config records the form. Off a GPU (tests) Pallas's interpreter runs the same kernel.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

BLOCK_NEURONS = 128  # neurons a program (a power of two, Triton's block shapes); the last block masked
COLUMN_BYTES = 16  # int8 multiplicities a thread reads at once (a 128-bit load)


def _pow2(n: int) -> int:
    p = 1
    while p < n:
        p *= 2
    return p


def window_kernel(step, state: tuple, per_neuron: tuple, counts_in, multiplicity, weight, interpret: bool):
    """One window of `step` as one kernel: -> (state, spike counts (N,)).

    `step(state, i_in, per_neuron) -> (state, spikes)` is one dt step on a block of neurons;
    `state` and `per_neuron` are tuples of (N,) float32 arrays (the state carried across steps,
    the parameters read once); counts_in S (T, K) int8 are the window's input spike counts,
    multiplicity m (K, N) int8 and weight w (N,) pA the synapses. K is padded to a power of two
    with zero counts and rows, and m transposed, so a program reads each neuron's K terms as one
    contiguous row and sums them without a reduction across its threads."""
    from jax.experimental import pallas as pl
    from jax.experimental.pallas import triton as plt

    from airhockey_jax.physics.lanes import triton_params

    n_steps, k = counts_in.shape
    n = weight.shape[-1]
    kp = max(_pow2(k), 2)
    counts_in = jnp.pad(counts_in, ((0, 0), (0, kp - k)))
    multiplicity = jnp.pad(multiplicity, ((0, kp - k), (0, 0))).T  # (N, kp): a neuron's terms contiguous
    bn = min(BLOCK_NEURONS, _pow2(n))
    vectors = (weight, *state, *per_neuron)

    def kernel(s_ref, m_ref, *refs):
        ins, outs = refs[:len(vectors)], refs[len(vectors):]
        first = pl.program_id(0) * bn
        cols = pl.ds(first, bn)
        ok = first + jax.lax.broadcasted_iota(jnp.int32, (bn,), 0) < n
        w, *v = [plt.load(r.at[cols], mask=ok, other=0.0) for r in ins]
        s0, p = tuple(v[:len(state)]), tuple(v[len(state):])
        # each neuron's terms in columns of COLUMN_BYTES, so one thread holds a neuron's whole
        # column (a 16-byte load) and sums it without its neighbours
        parts = [(c, min(COLUMN_BYTES, kp - c)) for c in range(0, kp, COLUMN_BYTES)]
        m = [plt.load(m_ref.at[cols, pl.ds(c, width)], mask=ok[:, None], other=0).astype(jnp.float32)
             for c, width in parts]  # (bn, width) each

        def one(t, carry):
            s, total = carry
            i_in = sum(jnp.sum(mc * s_ref[t, pl.ds(c, width)].astype(jnp.float32)[None, :], axis=1)
                       for mc, (c, width) in zip(m, parts))
            s, spikes = step(s, i_in * w, p)
            return s, total + spikes

        s, total = jax.lax.fori_loop(0, n_steps, one, (s0, jnp.zeros((bn,), jnp.float32)))
        for ref, x in zip(outs, (*s, total)):
            plt.store(ref.at[cols], x, mask=ok)

    out = pl.pallas_call(kernel, out_shape=[jax.ShapeDtypeStruct((n,), jnp.float32)] * (len(state) + 1),
                         grid=(-(-n // bn),), interpret=interpret, compiler_params=None if interpret else triton_params(),
                         name="reservoir_window")(counts_in, multiplicity, *vectors)
    return tuple(out[:-1]), out[-1]

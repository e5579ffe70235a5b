"""A per-lane function run as one Pallas kernel over every lane of a batch.

`lanes_kernel(body, n_in, n_out)` turns `body`, which maps the n_in input rows of a block of
lanes to its n_out output rows (elementwise over lanes), into a one-lane function (n_in,) ->
(n_out,) whose `vmap` is one kernel launch: lanes on the minor axis, `BLOCK_LANES` lanes a
program, rows padded to a power of two of at least `ROWS` (Triton's block shapes). The
physics step of `physics/planar/` and the env's control step run through it on a GPU; elsewhere
Pallas's interpreter runs the same code (`interpret=True`).

Triton's coalescing pass (`TritonGPUCoalesce`) walks the whole kernel once for each load and
store, which made it nearly all of the kernel's compile (experiments/benchmarks/README.md,
2026-12-25). So the kernel writes its output block with one store (the rows placed by selects)
and `read_rows` can read a run of rows with one load in a loop (`EnvConfig.planar_kernel_reads`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

ROWS = 32  # kernel rows are padded to a multiple of this (Triton's block shapes are powers of two)
BLOCK_LANES = 128  # lanes per kernel program


def _pad_rows(n: int) -> int:
    rows = ROWS
    while rows < n:
        rows *= 2
    return rows


def _lanes_call(body, n_in: int, n_out: int, interpret: bool, x):
    """`body(x_ref) -> n_out rows` for all lanes of `x` (lanes, n_in) as one Pallas kernel:
    lanes on the minor axis, `BLOCK_LANES` a program; `body` reads rows `x_ref[i, :]`."""
    from jax.experimental import pallas as pl

    n = x.shape[0]
    padded = -(-n // BLOCK_LANES) * BLOCK_LANES
    rin, rout = _pad_rows(n_in), _pad_rows(n_out)
    xt = jnp.pad(jnp.pad(x, ((0, padded - n), (0, 0)), mode="edge"), ((0, 0), (0, rin - n_in))).T

    def kernel(x_ref, o_ref):
        """The block's n_out rows placed by selects and written with one store (rows past
        n_out zero): one memory access for Triton's coalescing pass instead of one a row."""
        row = jax.lax.broadcasted_iota(jnp.int32, (rout, BLOCK_LANES), 0)
        out = jnp.zeros((rout, BLOCK_LANES), x.dtype)
        for i, v in enumerate(body(x_ref)):
            out = jnp.where(row == i, jnp.asarray(v, x.dtype), out)
        o_ref[...] = out

    spec = lambda rows: pl.BlockSpec((rows, BLOCK_LANES), lambda i: (0, i))
    y = pl.pallas_call(kernel, out_shape=jax.ShapeDtypeStruct((rout, padded), x.dtype), grid=(padded // BLOCK_LANES,),
                       in_specs=[spec(rin)], out_specs=spec(rout), interpret=interpret,
                       compiler_params=None if interpret else _triton_params())(xt)
    return y.T[:n, :n_out]


def _triton_params():
    """Triton's compiler parameters (its defaults): they pin Pallas's Triton lowering, which JAX
    releases that default to Mosaic GPU (`jax_pallas_use_mosaic_gpu`) would not pick."""
    from jax.experimental.pallas import triton as pltriton

    params = getattr(pltriton, "CompilerParams", None) or pltriton.TritonCompilerParams
    return params()


LOOP_RUN = 8  # rows a loop of `read_rows(form="loop")` reads: short loops LLVM unrolls, so their loads issue together


def read_rows(x_ref, start, count: int, form: str = "rows") -> list:
    """Rows start .. start + count - 1 of a kernel block `x_ref` (`start` may be traced), each a
    vector over the block's lanes. `form` "rows": one load a row; "loop": each run of at most
    `LOOP_RUN` rows read by one load in a `fori_loop`, row k of the run kept where the loop's
    index is k (selects: the same values), so the compiled kernel holds one load a run where
    "rows" holds one a row."""
    if form == "rows":
        return [x_ref[start + i, :] for i in range(count)]
    zero = jnp.zeros(x_ref.shape[1:], x_ref.dtype)
    out = []
    for first in range(0, count, LOOP_RUN):
        n = min(LOOP_RUN, count - first)

        def one(i, rows, first=first):
            v = x_ref[start + first + i, :]
            return tuple(jnp.where(i == k, v, r) for k, r in enumerate(rows))

        out += jax.lax.fori_loop(0, n, one, (zero,) * n)
    return out


def lanes_kernel(body, n_in: int, n_out: int, interpret: bool = False):
    """A one-lane function (n_in,) -> (n_out,) whose `vmap` is one Pallas kernel over every lane
    of the batch: `body(x_ref)` returns the n_out output rows of a block of lanes. Nested vmaps
    are folded into one lane axis (`custom_vmap`), so the kernel is launched once whatever the
    batch's structure. `interpret` runs it in Pallas's interpreter (CPU tests)."""
    from jax.custom_batching import custom_vmap

    @custom_vmap
    def lanes(x):  # (n, n_in) -> (n, n_out)
        return _lanes_call(body, n_in, n_out, interpret, x)

    @lanes.def_vmap
    def _lanes_vmap(axis_size, in_batched, x):  # (b, n, n_in): fold b into the lanes
        b, n = x.shape[:2]
        return lanes(x.reshape(b * n, n_in)).reshape(b, n, n_out), True

    @custom_vmap
    def one(x):
        return lanes(x[None])[0]

    @one.def_vmap
    def _one_vmap(axis_size, in_batched, x):
        return lanes(x), True

    return one

"""A function of per-lane arrays whose outputs XLA's CPU compiler computes in one kernel.

XLA's CPU fusion gives each output of an expression its own kernel: the arithmetic the outputs
share is recomputed in every one of them, and a shared expensive operation (a division, an
exp, a square root, which it does not recompute) is stored by a kernel of its own. A reduction
is the one operation whose single kernel may return several arrays. `one_kernel(fn)` runs `fn`
on two copies of its arguments (a broadcast along a new leading axis, which the compiled loop
computes once, since both copies are equal) and returns the first copy of every output through
one variadic reduction over that axis (one a shape of output), so that all of `fn` is one
loop over the lanes: the same values, computed once. (Float rounding may still differ from the unfused program:
LLVM contracts a multiply and an add into one fused multiply-add only where the product has
no other use, and which products are shared changes with the kernels.)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def _keep_first(a, b):
    """The reducer: the operand tuple whose flag (last element) is larger. The first copy's flag is
    1, the second's 0 and the initial value's -1, so any order of reduction keeps the first."""
    take = b[-1] > a[-1]
    return tuple(jnp.where(take, y, x) for x, y in zip(a, b))


def one_kernel(fn):
    """`fn` (pytree of arrays -> pytree of arrays) with its outputs from one reduction a shape
    (module docstring)."""

    def run(*args):
        two = lambda x: jnp.broadcast_to(x, (2,) + jnp.shape(x))
        # the copies as a vmapped axis, so fn sees its arguments as they are
        leaves, tree = jax.tree.flatten(jax.vmap(fn)(*jax.tree.map(two, args)))
        out = [None] * len(leaves)
        shapes = [x.shape for x in leaves]
        for shape in dict.fromkeys(shapes):
            idx = [i for i, s in enumerate(shapes) if s == shape]
            first = jax.lax.broadcasted_iota(jnp.int32, shape, 0) == 0
            operands = tuple(jnp.where(first, leaves[i], jnp.zeros((), leaves[i].dtype)) for i in idx)
            init = tuple(jnp.zeros((), leaves[i].dtype) for i in idx) + (jnp.int32(-1),)
            for i, y in zip(idx, jax.lax.reduce(operands + (first.astype(jnp.int32),), init, _keep_first, (0,))):
                out[i] = y
        return jax.tree.unflatten(tree, out)

    return run

"""Pytree helpers shared by every room."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def tree_where(cond, new, old):
    """`new` where `cond`, else `old`, leaf by leaf (`jnp.where` over two pytrees of one
    structure; `cond` broadcasts against every leaf)."""
    return jax.tree.map(lambda a, b: jnp.where(cond, a, b), new, old)

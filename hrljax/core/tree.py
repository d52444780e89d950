"""Small pytree helpers used inside jitted loops."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def tree_where(cond, on_true, on_false):
    """Leafwise ``jnp.where(cond, a, b)`` for two pytrees of the same structure."""
    return jax.tree.map(lambda a, b: jnp.where(cond, a, b), on_true, on_false)

"""Action selection over a tabular Q row with an action mask (shared by tabular learners).

Ties between equally valued actions are broken uniformly at random: with Q initialised
to zero (CQ paper Fig. 3) this makes the first episode the "random shaking policy" the
knot paper describes (Sec. III-B).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def masked_max(q_row, mask):
    """``max_a Q(s, a)`` over the legal actions (0 if none is legal)."""
    return jnp.where(jnp.any(mask), jnp.max(jnp.where(mask, q_row, -jnp.inf)), 0.0)


def best_actions(q_row, mask):
    """Boolean set of the legal actions that attain the legal maximum."""
    return mask & (q_row == masked_max(q_row, mask))


def uniform_choice(key, allowed):
    """A uniformly random index among ``allowed`` (a boolean vector).

    One uniform draw picks the k-th allowed index (k = floor(u * count)), instead of a
    categorical draw's one Gumbel variate per action: the same distribution, a twentieth
    of the random bits in the hot loop.
    """
    return pick(jax.random.uniform(key), allowed)


def pick(u, allowed):
    """The index of the ``floor(u * count)``-th allowed entry, for ``u`` uniform in [0, 1)."""
    count = jnp.sum(allowed)
    k = jnp.minimum(jnp.floor(u * count), count - 1).astype(jnp.int32)
    return jnp.argmax(allowed & (jnp.cumsum(allowed) - 1 == k)).astype(jnp.int32)


def epsilon_greedy(key, q_row, mask, epsilon, *, explore_among: str = "non_best"):
    """epsilon-greedy action and whether it was greedy.

    ``explore_among="non_best"`` is the CQ paper's reading (footnote 5): with
    probability ``1 - epsilon`` a best action, otherwise one of the *non-best* legal
    actions uniformly (a best one if every legal action ties). ``"all"`` explores
    uniformly over every legal action (MINT-RL Alg. 4 line 18). An exploratory draw that
    lands on a best action counts as greedy, so Watkins' trace is cut only by actions
    that really are off-policy.
    """
    u_explore, u_pick = jax.random.uniform(key, (2,))
    best = best_actions(q_row, mask)
    others = mask & ~best if explore_among == "non_best" else mask
    explore = (u_explore < epsilon) & jnp.any(others)
    action = pick(u_pick, jnp.where(explore, others, best))
    return action, best[action]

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
    """A uniformly random index among ``allowed`` (a boolean vector)."""
    return jax.random.categorical(key, jnp.where(allowed, 0.0, -jnp.inf))


def epsilon_greedy(key, q_row, mask, epsilon, *, explore_among: str = "non_best"):
    """epsilon-greedy action and whether it was greedy.

    ``explore_among="non_best"`` is the CQ paper's reading (footnote 5): with
    probability ``1 - epsilon`` a best action, otherwise one of the *non-best* legal
    actions uniformly (a best one if every legal action ties). ``"all"`` explores
    uniformly over every legal action (MINT-RL Alg. 4 line 18). An exploratory draw that
    lands on a best action counts as greedy, so Watkins' trace is cut only by actions
    that really are off-policy.
    """
    k_explore, k_pick = jax.random.split(key)
    best = best_actions(q_row, mask)
    others = mask & ~best if explore_among == "non_best" else mask
    explore = (jax.random.uniform(k_explore) < epsilon) & jnp.any(others)
    action = uniform_choice(k_pick, jnp.where(explore, others, best))
    return action, best[action]

"""One-draw samplers for tabular choices (used by MINT-RL's learners and simulated human).

Every ``jax.random`` call is a Threefry evaluation that XLA compiles separately
(about 60 ms of CPU compile time each); a MINT step makes a dozen choices. So each
decision here takes ONE vector of iid uniforms and makes all its sub-choices from
slices of it:

* a uniform choice among an allowed set is the arg-max of iid U(0, 1) draws over that set
  (every allowed index is equally likely to hold the largest draw; exact ties need two
  equal float32 draws, probability below 2^-23, and go to the lower index);
* a Boltzmann choice is the arg-max of ``logits + Gumbel``, the Gumbel noise being
  ``-log(-log(u))``.

Distributions are those of :mod:`hrljax.learners.tabular` (which draws differently and
is left as it is: Q(lambda)'s numbers depend on its draws).
"""

from __future__ import annotations

import jax.numpy as jnp

from hrljax.learners.tabular import best_actions


def pick(u, allowed, fallback=0):
    """A uniform index among ``allowed`` given iid uniforms ``u`` (same shape); ``fallback``
    if nothing is allowed."""
    return jnp.where(jnp.any(allowed), jnp.argmax(jnp.where(allowed, u, -1.0)), fallback).astype(jnp.int32)


def boltzmann(u, logits):
    """A draw from ``softmax(logits)`` given iid uniforms ``u`` (same shape)."""
    gumbel = -jnp.log(-jnp.log(jnp.clip(u, 1e-30, 1.0)))
    return jnp.argmax(logits + gumbel).astype(jnp.int32)


def epsilon_greedy(u, q_row, allowed, epsilon):
    """epsilon-greedy over ``allowed`` from ``1 + A`` uniforms ``u``: with probability
    ``epsilon`` uniformly among all allowed actions, else uniformly among the allowed
    Q-best ones (Eq. 9's argmax; MINT-RL Alg. 4 lines 9-21). Returns the action and whether it is a
    Q-best allowed action."""
    best = best_actions(q_row, allowed)
    action = pick(u[1:1 + q_row.shape[0]], jnp.where(u[0] < epsilon, allowed, best))
    return action, best[action]

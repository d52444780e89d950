"""Fuzzy ART as the IT_bf paper uses it to build a learner's states (IT_bf paper Sec. V, Eqs. 9-15).

One network is a fixed-capacity array of prototypes ``w`` f32[K, 2M] of which the first
``n`` are in use (DESIGN.md property 3: dynamic structures are fixed-capacity arrays).
An input ``a`` in [0, 1]^M is complement coded, ``I = (a, 1 - a)`` (Eq. 15), so that
``|I| = M`` for every input (Eq. 14). Then, as the paper lists its variant of Carpenter,
Grossberg and Rosen's network (which differs from theirs in the points marked *):

1. activation of every state ``T_j(I) = |I ^ w_j| / |w_j|`` (Eq. 9; ``^`` the
   component-wise minimum, Eq. 10, ``|.|`` the L1 norm, Eq. 11); * no choice parameter
   alpha in the denominator;
2. the winner ``J = argmax_j T_j`` (step 2, unnumbered; the lowest index on a tie);
3. resonance iff ``|I ^ w_J| >= rho |I|`` (Eq. 12, the vigilance test); * only the winner
   is tested: without resonance a new state is created with prototype ``I`` (no search
   down the ranking);
4. on resonance ``w_J <- beta I + (1 - beta) w_J`` (Eq. 13; * the paper writes I where
   the original has ``I ^ w_J``, and we follow the paper).

The capacity ``K`` is a static setting of the learner that holds the networks. When a
network is full and the input does not resonate, the input is given to the winner
without learning, and the call reports ``overflow`` so that a run can say how often that
happened (a too small ``K`` shows up in the results, never silently).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class ArtNet(NamedTuple):
    w: jax.Array  # f32[K, 2M] prototypes; rows >= n unused
    norm: jax.Array  # f32[K] |w_j| (Eq. 11), kept with the prototypes instead of summed per input
    n: jax.Array  # int32 states in use


class ArtStep(NamedTuple):
    net: ArtNet
    state: jax.Array  # int32 index of the input's state
    created: jax.Array  # bool: a new state was made for it
    overflow: jax.Array  # bool: no resonance, but no room for a new state


def complement_code(a):
    """Eq. 15: ``I = (a, 1 - a)``."""
    return jnp.concatenate([a, 1.0 - a], axis=-1)


def empty(capacity: int, size: int) -> ArtNet:
    """A network with no states, for complement-coded inputs of ``size`` (= 2M)."""
    return ArtNet(jnp.ones((capacity, size), jnp.float32), jnp.full(capacity, float(size), jnp.float32),
                  jnp.int32(0))


def activation(net: ArtNet, I):
    """Eq. 9 for every state (``-inf`` for unused rows) and ``|I ^ w_j|`` (Eqs. 10-11)."""
    match = jnp.sum(jnp.minimum(I[None, :], net.w), axis=-1)
    T = match / jnp.maximum(net.norm, 1e-30)
    used = jnp.arange(net.w.shape[0]) < net.n
    return jnp.where(used, T, -jnp.inf), match


def learn(net: ArtNet, I, rho, beta) -> ArtStep:
    """Present ``I`` (complement coded) to the network: classify it, creating a state or
    moving the winner's prototype (steps 1-4 of the module docstring)."""
    T, match = activation(net, I)
    J = jnp.argmax(T).astype(jnp.int32)
    resonant = (net.n > 0) & (match[J] >= rho * jnp.sum(I))  # Eq. 12
    full = net.n >= net.w.shape[0]
    create = ~resonant & ~full
    state = jnp.where(create, net.n, J).astype(jnp.int32)
    updated = beta * I + (1.0 - beta) * net.w[J]  # Eq. 13
    row = jnp.where(create, I, jnp.where(resonant, updated, net.w[J]))
    w = net.w.at[state].set(row)
    norm = net.norm.at[state].set(jnp.sum(row))
    n = net.n + create.astype(jnp.int32)
    return ArtStep(ArtNet(w, norm, n), state, create, ~resonant & full)

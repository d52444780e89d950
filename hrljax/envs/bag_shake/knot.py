"""The force model of the bag knot (knot paper, Section V), shared by every backend.

The knot closes the bag's opening, which hangs downwards under the gripper. Its two
handles leave the knot at angles +-alpha from the vertical, in the vertical plane that
contains the *knot axis* ``u`` (a horizontal unit vector; the paper ties the knot along
Y, ``knot_axis_deg = 0``). ``v`` is the horizontal direction across the knot.

Static case (Eqs. 3-6). The objects' weight ``m g`` hangs in the two handles, each with
tension ``F = m g / (2 cos alpha)`` (Eq. 4); at the contact between the handles this
tension is the tangential force and the weight is the normal load, so the knot slides
open iff ``F > mu m g``, i.e. the bag stays closed iff ``mu >= 1 / (2 cos alpha)``
(Eq. 6). :func:`static_closed` is that condition.

Dynamic case (Eqs. 7-17). While the objects accelerate with ``a`` (z up), the handles
must supply ``F = m (a - g_vec)`` (Eqs. 13-14, ``F_L + F_R + m g = m a``). Write ``F_z``
for its vertical part, the load pressing the handles together, ``max[m (g + a_z), 0]``
(an object accelerated downwards at g or faster detaches and loads nothing). That is
Eq. 15's sign, ``m g + m a_z``; Eq. 8 prints ``max[m a_z - m g, 0]``, which would make a
hanging bag load nothing, so we read it as a sign slip (Sec. V's own "a_z increased to
-g" also follows Eq. 15). ``F_u`` for its
part along the knot and ``F_v`` across it. Solved for two taut handles at +-alpha in the
(u, z) plane, the more loaded handle carries

    T = F_z / (2 cos alpha) + F_u' / (2 sin alpha),     F_u' = |F_u| + sin(theta) |F_v|

An acceleration across the knot has to be carried by the spread of the handles'
triangular stripes (the sector of small angle theta, Eqs. 11-12 and Fig. 7) and so
reaches the sliding direction only as ``sin(theta) |F_v|``. The same split is kept for
any sideways load: the handles are wide stripes whose admissible forces span a sector
(Eqs. 11-12), so both stay loaded rather than one going slack as two strings would. (A
slack-handle variant, ``T = |F|`` beyond ``F_u' > F_z tan alpha``, was tried and
rejected: it makes a downward acceleration *close* a sideways-pulled knot, against
Section V, while this one agrees with both Eq. 6 and Section V for every load.)
Where this departs from the paper's text: Eq. 15's left-hand side is the *horizontal*
force of one handle, ``sqrt(F_x^2 + F_y^2)``, and a sideways load enters it with
weight 1/2; read literally, Eq. 15 in the static case opens the knot iff
``tan(alpha) / 2 > mu``, which contradicts Eq. 6. ``T`` above is the whole handle
tension instead, the quantity Eq. 6 compares (so the static case is Eq. 6 exactly), and a
sideways load enters with weight ``1 / (2 sin alpha)`` (1.46 at the default alpha of 20 deg), as
the handle geometry gives it. The holding force is friction against the normal
load, ``mu (F_z + N0)`` (Eq. 15's right-hand side), where ``N0`` is a preload of the tied
knot (an assumption: a tied knot clamps a little even with nothing hanging in it;
``N0 = 0`` recovers Eqs. 6 and 15 exactly). The knot slides when the excess

    E = T - mu (F_z + N0) > 0                                            (Eqs. 9, 15-17)

Consequences the tests check: with the bag hanging still a closed knot stays closed
(Eq. 6); pure vertical shaking scales T and W together and so never opens a knot that
is statically closed; shaking along the knot axis opens it far sooner than shaking
across it; and for a given lateral pull, a downward acceleration (``a_z -> -g``) lowers
the normal load and raises E (Section V: "accelerate ... downwards ... and oscillate it
over the Y axis").

Knot slip. The model is first order: the handles slide at a rate proportional to the
excess, ``ds/dt = c E+ - s / tau``, and slide back elastically (plastic film springs
back) with time constant ``tau`` while the pull stops. The knot is open, for good, once
the slip ``s`` reaches the knot half-length ``l`` (the paper's knot has length ``2 l``).
"""

from __future__ import annotations

import jax.numpy as jnp

from hrljax.core.numerics import dot3

G = 9.81  # m/s^2


def knot_frame(knot_axis_deg):
    """Unit vectors ``u`` (along the knot) and ``v`` (across it), both horizontal."""
    psi = jnp.deg2rad(knot_axis_deg)
    u = jnp.stack([jnp.sin(psi), jnp.cos(psi), jnp.zeros_like(psi)])
    v = jnp.stack([jnp.cos(psi), -jnp.sin(psi), jnp.zeros_like(psi)])
    return u, v


def load_force(mass_kg, acc):
    """``F = m (a - g_vec)`` in newtons: what the handles must supply to the objects
    (Newton's law, Eqs. 13-14)."""
    return mass_kg * (acc + jnp.asarray([0.0, 0.0, G], jnp.float32))


def pulling_tension(force, alpha_rad, theta_rad, u, v):
    """Tension of the more loaded handle in newtons: the module's two-handle model of the
    load ``F`` (module doc), which for a static load is Eqs. 3-4."""
    f_z = jnp.maximum(force[2], 0.0)
    # the sideways pull: along the knot, and across it through the handles' spread (Eqs. 11-12)
    f_side = jnp.abs(dot3(force, u)) + jnp.sin(theta_rad) * jnp.abs(dot3(force, v))
    f_side = jnp.where(force[2] > 0.0, f_side, 0.0)  # a detached load pulls on nothing
    return f_z / (2.0 * jnp.cos(alpha_rad)) + f_side / (2.0 * jnp.sin(alpha_rad))  # Eqs. 3-4 in its first term


def holding_force(force, mu, preload_n):
    """Friction that holds the knot, ``mu (F_z + N0)`` in newtons (Eq. 15)."""
    return mu * (jnp.maximum(force[2], 0.0) + preload_n)


def excess_force(force, mu, alpha_rad, theta_rad, preload_n, u, v):
    """``E = T - mu (F_z + N0)``: positive when the knot slides (Eqs. 9, 15-17)."""
    return pulling_tension(force, alpha_rad, theta_rad, u, v) - holding_force(force, mu, preload_n)


def static_closed(mu, alpha_rad):
    """Eq. 6: a hanging bag stays closed iff ``mu >= 1 / (2 cos alpha)``."""
    return mu >= 1.0 / (2.0 * jnp.cos(alpha_rad))


def slip_after(s0, s_inf, dt, tau):
    """Slip after ``dt`` seconds of constant drive: ``s_inf + (s0 - s_inf) e^(-dt/tau)``,
    the solution of ``ds/dt = (s_inf - s) / tau`` with ``s_inf = c E+ tau``."""
    return s_inf + (s0 - s_inf) * jnp.exp(-dt / tau)


def time_to_slip(s0, s_inf, level, tau):
    """Seconds until the slip first reaches ``level`` under constant drive (inf if never)."""
    reachable = (s_inf > level) & (s0 < level)
    ratio = jnp.where(reachable, (s_inf - s0) / jnp.where(reachable, s_inf - level, 1.0), 1.0)
    t = tau * jnp.log(ratio)
    return jnp.where(s0 >= level, 0.0, jnp.where(reachable, t, jnp.inf))

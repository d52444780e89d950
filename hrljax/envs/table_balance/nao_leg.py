"""The NAO's leg as the table-balancing paper drives it (Sec. 3, Eqs. 1-3).

The robot raises or lowers the table by raising or lowering its hip: the hands hold the
table, so the table's edge on the robot's side moves with the hip. The hip height above
the ankle follows from the knee by the law of cosines over the thigh ``a`` = 100 mm and
the calf ``b`` = 102.9 mm:

    H = sqrt(a^2 + b^2 - 2 a b cos(theta_knee))                           (Eq. 1)

and the knee for a new height ``H + h`` is its inverse:

    theta_knee = arccos((a^2 + b^2 - (H + h)^2) / (2 a b))                  (Eq. 2)

with the hip and ankle pitches sharing the knee's bend equally so that the torso and the
foot stay level (Eq. 3, ``theta_hip = theta_ankle = theta_knee / 2``). Eq. 3 changes no
height, which is all the task observes (the camera sees the table, not the legs), so it
is not computed here.

Reading. ``theta_knee`` in Eqs. 1-2 is the *interior* angle between thigh and calf
(H = a + b when it is pi, a straight leg). Eq. 3 is read as halving the knee's *bend*
(pi - theta_knee) between hip and ankle, the only reading under which a straight leg has
straight hip and ankle joints. The reachable heights come from the NAO's knee-pitch range
(-5.29 to 121.04 deg of bend, Aldebaran's NAO H25 documentation; the negative part is
hyperextension, so a straight leg is the upper limit): H in [99.9, 202.9] mm. A command
beyond that range is clipped there (the leg cannot go further), so a second large move in
the same direction does less than the first.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

THIGH_MM = 100.0  # a, Sec. 3
CALF_MM = 102.9  # b, Sec. 3
MAX_BEND_DEG = 121.04  # NAO knee pitch limit (bend)


def hip_height(knee):
    """Eq. 1: hip height above the ankle (mm) for the interior knee angle ``knee`` (rad)."""
    a, b = THIGH_MM, CALF_MM
    return jnp.sqrt(a * a + b * b - 2.0 * a * b * jnp.cos(knee))


def knee_for_height(height):
    """Eq. 2: the interior knee angle (rad) that puts the hip at ``height`` mm."""
    a, b = THIGH_MM, CALF_MM
    return jnp.arccos(jnp.clip((a * a + b * b - height * height) / (2.0 * a * b), -1.0, 1.0))


def height_range() -> tuple[float, float]:
    """(lowest, highest) reachable hip height in mm (module docstring)."""
    a, b = THIGH_MM, CALF_MM
    bent = math.pi - math.radians(MAX_BEND_DEG)
    return math.sqrt(a * a + b * b - 2 * a * b * math.cos(bent)), a + b


def move_hip(knee, h_mm):
    """The knee after commanding the hip ``h_mm`` higher (Eqs. 1-2), within the leg's reach;
    returns (new knee, the height change actually made in mm)."""
    lo, hi = height_range()
    height = hip_height(knee)
    target = jnp.clip(height + h_mm, lo, hi)
    return knee_for_height(target), target - height

"""The 19 gripper states of the bag-shaking task and the legal moves between them.

CQ paper Table 1 and Section 4.2 (knot paper Section III-A): a centre state and six
states on each of the X, Y and Z axes, 30 mm apart (levels -3..-1, +1..+3). From the
centre the robot may move to any of the 18 axis states; from an axis state only to its
mirror on the same axis or back to the centre ("from state X2- the robot can move to the
centre or to X2+").

An action is the index of the target state (19 actions), so ``legal[s, a]`` is the
action mask. State index: 0 is the centre; axis ``k`` (0 X, 1 Y, 2 Z) at level ``l``
is ``1 + 6 k + LEVELS.index(l)``.
"""

from __future__ import annotations

import numpy as np

AXES = ("X", "Y", "Z")
LEVELS = (-3, -2, -1, 1, 2, 3)
NUM_STATES = 1 + 6 * len(AXES)
NUM_ACTIONS = NUM_STATES
CENTRE = 0


def state_index(axis: int, level: int) -> int:
    return 1 + 6 * axis + LEVELS.index(level)


def _tables():
    axis = np.full(NUM_STATES, -1, np.int32)
    level = np.zeros(NUM_STATES, np.int32)
    for k in range(len(AXES)):
        for lv in LEVELS:
            s = state_index(k, lv)
            axis[s], level[s] = k, lv
    unit = np.zeros((NUM_STATES, 3), np.float32)  # position in units of the spacing
    for s in range(1, NUM_STATES):
        unit[s, axis[s]] = level[s]
    mirror = np.array([0] + [state_index(axis[s], -level[s]) for s in range(1, NUM_STATES)], np.int32)
    legal = np.zeros((NUM_STATES, NUM_ACTIONS), bool)
    legal[CENTRE, 1:] = True
    for s in range(1, NUM_STATES):
        legal[s, CENTRE] = True
        legal[s, mirror[s]] = True
    names = ["C"] + [f"{AXES[axis[s]]}{level[s]:+d}" for s in range(1, NUM_STATES)]
    return axis, level, unit, mirror, legal, names


AXIS, LEVEL, UNIT_POS, MIRROR, LEGAL, NAMES = _tables()
NUM_LEGAL_PAIRS = int(LEGAL.sum())  # 18 from the centre + 2 from each axis state = 54

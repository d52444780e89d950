"""The MINT-RL sorting task written plainly from the paper's text (Sec. 4.2), for tests.

Shares no code with :mod:`hrljax.envs.sorting`; only the public conventions (state index
``weight * 4 + position``, action order) are common, since the two are compared state by
state. The human's belief is re-derived here by enumerating the weight-blind plan
"go to the object, pick it up, go to a box, drop it".
"""

from __future__ import annotations

import itertools

EMPTY, LOW, HIGH = 0, 1, 2
HOME, OBJECT, BOX1, BOX2 = 0, 1, 2, 3
GO_OBJECT, GO_BOX1, GO_BOX2, PICK, DROP, GO_HOME = range(6)
MOVES = {GO_OBJECT: OBJECT, GO_BOX1: BOX1, GO_BOX2: BOX2, GO_HOME: HOME}


class SortingNumpy:
    def __init__(self, horizon=30):
        self.horizon = horizon

    @staticmethod
    def states():
        return [(w, p) for w in (EMPTY, LOW, HIGH) for p in (HOME, OBJECT, BOX1, BOX2)]

    @staticmethod
    def index(state):
        return state[0] * 4 + state[1]

    @staticmethod
    def available(state):
        held, pos = state
        out = [a for a, target in MOVES.items() if target != pos]
        if held == EMPTY and pos == OBJECT:
            out.append(PICK)
        if held != EMPTY:
            out.append(DROP)
        return sorted(out)

    @staticmethod
    def step(state, action, object_weight):
        """``(next_state, reward, done, success)`` for an object of ``object_weight``."""
        held, pos = state
        if action in MOVES:
            return (held, MOVES[action]), 0.0, False, False
        if action == PICK:
            return (object_weight, pos), 0.0, False, False
        # DROP
        if (pos == BOX1 and held == LOW) or (pos == BOX2 and held == HIGH):
            return (EMPTY, pos), 10.0, True, True
        return (EMPTY, pos), -10.0, True, False

    # -- the human, who does not know the weight ----------------------------------------
    def belief_steps(self, state):
        """Steps to drop the object into *some* box, by enumerating short plans."""
        held, pos = state
        best = None
        for plan in self._plans(4):
            h, p = held != EMPTY, pos
            for k, a in enumerate(plan):
                if a not in self.available((LOW if h else EMPTY, p)):
                    break
                if a == DROP:
                    if p in (BOX1, BOX2):
                        best = k + 1 if best is None else min(best, k + 1)
                    break
                if a == PICK:
                    h = True
                else:
                    p = MOVES[a]
        return best

    @staticmethod
    def _plans(length):
        return [plan for k in range(1, length + 1) for plan in itertools.product(range(6), repeat=k)]

    def advantages(self, state):
        held, pos = state
        out = [-float(self.horizon)] * 6
        d = self.belief_steps(state)
        for a in self.available(state):
            if a == DROP:
                after = 0 if pos in (BOX1, BOX2) else None
            elif a == PICK:
                after = self.belief_steps((LOW, pos))
            else:
                after = self.belief_steps((held, MOVES[a]))
            if after is not None:
                out[a] = max(-float(self.horizon), min(0.0, float(d - 1 - after)))
        return out

    @staticmethod
    def disasters(state):
        held, pos = state
        return [a == DROP and held != EMPTY and pos not in (BOX1, BOX2) for a in range(6)]

    @staticmethod
    def unsure(state):
        return state[0] != EMPTY

    @staticmethod
    def options(state):
        held, pos = state
        if held == EMPTY:
            return [False] * 6
        if pos in (BOX1, BOX2):
            other = GO_BOX2 if pos == BOX1 else GO_BOX1
            return [a in (DROP, other) for a in range(6)]
        return [a in (GO_BOX1, GO_BOX2) for a in range(6)]

    @staticmethod
    def hypothesis(state, colour):
        """Orange (0) goes to box 1, blue (1) to box 2, in the human's mind."""
        held, pos = state
        if held == EMPTY:
            return [False] * 6
        box = BOX1 if colour == 0 else BOX2
        if pos == box:
            return [a == DROP for a in range(6)]
        return [a == (GO_BOX1 if box == BOX1 else GO_BOX2) for a in range(6)]

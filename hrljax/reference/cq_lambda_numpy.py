"""CQ(lambda)'s switching logic and linguistic commands, written loop by loop in NumPy.

An independent reading of the CQ paper (Eqs. 4-6, footnote 4, Sec. 4.3, Fig. 10, Sec. 7)
with the readings stated in :mod:`hrljax.learners.cq_lambda`: it rebuilds the 19-state
grid from Table 1 itself, keeps the episode history as a Python list, and follows Fig. 10
as a small state machine with named phases. It shares no code with the JAX learner.
"""

from __future__ import annotations

import numpy as np

AXIS_LEVELS = (-3, -2, -1, 1, 2, 3)
OPTION_FRACTION_SIGNS = (-2, -1, 0, 1, 2)  # sig. decrease, slight decrease, keep, slight inc., sig. inc.


def state_of(axis: int, level: int) -> int:
    """Table 1: centre 0, then X-3..X+3, Y-3..Y+3, Z-3..Z+3."""
    return 1 + 6 * axis + AXIS_LEVELS.index(level)


def axis_states(axis: int) -> list[tuple[int, int]]:
    """(state, its mirror) for the six states of one axis."""
    return [(state_of(axis, lv), state_of(axis, -lv)) for lv in AXIS_LEVELS]


def option_fraction(option: int, significant: float, slight: float) -> float:
    sign = OPTION_FRACTION_SIGNS[option]
    if sign == 0:
        return 0.0
    size = significant if abs(sign) == 2 else slight
    return size if sign > 0 else -size


def command_pairs(control: str, axis: int, centre_control: str) -> list[tuple[int, int]]:
    """The (state, action) pairs one command changes; an action is its target state."""
    pairs = []
    for s, mirror in axis_states(axis):
        if control == "swing":
            pairs.append((s, mirror))
        elif centre_control == "outward":
            pairs.append((0, s))
        else:
            pairs.append((s, 0))
    return pairs


def apply_advice(Q, advice, *, significant=0.5, slight=0.1, floor=0.0, centre_control="outward"):
    """Q after the 2 x 3 grid of options ``advice`` (rows centre, swing; columns X, Y, Z).

    Returns ``(Q_new, delta)``; every named pair becomes ``Q + c * max(|Q|, floor)``.
    """
    Q = np.array(Q, dtype=np.float64)
    delta = np.zeros_like(Q)
    for row, control in enumerate(("centre", "swing")):
        for axis in range(3):
            c = option_fraction(int(advice[row][axis]), significant, slight)
            if c == 0.0:
                continue
            for s, a in command_pairs(control, axis, centre_control):
                delta[s, a] += c * max(abs(Q[s, a]), floor)
    return Q + delta, delta


class SwitchingNumpy:
    """The episode-level decisions of CQ(lambda), one episode at a time.

    Use: ``d = sw.decide(n)`` before episode ``n`` (0-based), then ``sw.finish(n, R, Q)``
    after it; ``finish`` returns the (possibly reverted) Q table.
    """

    def __init__(self, *, N=5, R_bar=20.0, Lambda=0.6, K=10, adaptive=False, epsilon=0.1,
                 backup=False, cooldown=1):
        self.N, self.R_bar, self.K = int(N), float(R_bar), int(K)
        self.adaptive, self.epsilon = bool(adaptive), float(epsilon)
        self.backup, self.cooldown_len = bool(backup), int(cooldown)
        self.rewards: list[float] = []  # R_1, R_2, ... in order
        self.l_values: list[float] = []  # L_ave after each episode
        self.cooldown = 0
        self.phase = "init"
        self.phase_len = 0
        self.Lambda = float(Lambda)
        if self.adaptive and self.K == 0:
            self.phase, self.Lambda = "semi", (1.0 + 0.0) / 2.0
        self.last = None

    def l_ave(self) -> float:
        """Eq. 4, with episodes before the first counted as failures (Fig. 3: L_ave = 0)."""
        window = self.rewards[-self.N:]
        return sum(1 for r in window if r > self.R_bar) / self.N

    def decide(self, n: int) -> dict:
        L = self.l_ave()
        if n < self.K or self.cooldown > 0:
            semi = False
        elif self.adaptive:
            semi = self.phase == "semi" and L < self.Lambda
        else:
            semi = L < self.Lambda
        if self.cooldown > 0:
            self.cooldown -= 1
        window = self.rewards[-self.N:]
        baseline = sum(window) / self.N
        self.last = {"advised": semi, "l_ave": L, "lambda": self.Lambda, "baseline": baseline,
                     "phase": self.phase}
        return dict(self.last)

    def converged(self) -> bool:
        if self.phase_len < self.N:
            return False
        recent = self.l_values[-self.N:]
        return max(recent) - min(recent) < self.epsilon

    def finish(self, n: int, reward: float, Q, delta=None):
        """Count episode ``n``'s reward; return ``(Q, backed_up)``."""
        backed_up = False
        if self.backup and self.last["advised"] and delta is not None and np.any(delta != 0.0):
            if reward < self.last["baseline"]:
                Q = np.asarray(Q, dtype=np.float64) - delta
                self.cooldown = self.cooldown_len
                backed_up = True
        self.rewards.append(float(reward))
        L = self.l_ave()
        self.l_values.append(L)
        if self.adaptive:
            self.phase_len += 1
            old = self.phase
            if self.phase == "init":
                if n + 1 >= self.K:  # step 1 done: step 2
                    self.Lambda, self.phase = (1.0 + L) / 2.0, "semi"
            elif self.phase == "semi":  # step 3
                if L >= self.Lambda:
                    self.phase = "auto"
                elif self.converged():
                    self.phase = "stop"
            elif self.phase == "auto":  # step 4
                if L <= self.Lambda or self.converged():
                    self.Lambda, self.phase = (1.0 + L) / 2.0, "semi"
            if self.phase != old:
                self.phase_len = 0
        return Q, backed_up

"""Independent NumPy reference of Fuzzy ART and IT_bf (for tests).

Written from the IT_bf paper's numbered algorithm (Secs. IV-V) with the readings of
:mod:`hrljax.learners.itbf`, in plain loops over policies, states and experience items,
sharing no code with the JAX version. The random draws (vigilances, intervals and initial
Q of new states) are taken as inputs, so a test can feed both versions the same numbers.
"""

from __future__ import annotations

import math

import numpy as np

TBF_SCALE = 50.0


class FuzzyArt:
    """One network as a growing list of prototypes (Eqs. 9-15, the paper's variant)."""

    def __init__(self, capacity: int, rho: float, beta: float):
        self.w: list[np.ndarray] = []
        self.capacity, self.rho, self.beta = capacity, rho, beta
        self.overflow = 0

    def present(self, a: np.ndarray) -> tuple[int, bool]:
        I = np.concatenate([a, 1.0 - a]).astype(np.float64)  # Eq. 15
        if not self.w:
            self.w.append(I.copy())
            return 0, True
        best, best_t = 0, -math.inf
        for j, w in enumerate(self.w):
            t = np.minimum(I, w).sum() / w.sum()  # Eq. 9
            if t > best_t:
                best, best_t = j, t
        if np.minimum(I, self.w[best]).sum() >= self.rho * I.sum():  # Eq. 12
            self.w[best] = self.beta * I + (1.0 - self.beta) * self.w[best]  # Eq. 13
            return best, False
        if len(self.w) < self.capacity:
            self.w.append(I.copy())
            return len(self.w) - 1, True
        self.overflow += 1
        return best, False


class ItbfReference:
    """IT_bf with decision and observation pools; ``draws`` supplies the random numbers."""

    def __init__(self, n_decision, n_observation, capacity, experience_size, rhos, hp, dt, num_actions):
        self.L = n_decision + n_observation
        self.nets = [FuzzyArt(capacity, float(r), float(hp["art_rate"])) for r in rhos]
        self.lo = [dict() for _ in range(self.L)]
        self.hi = [dict() for _ in range(self.L)]
        self.q = [dict() for _ in range(self.L)]
        self.decision = [lr < n_decision for lr in range(self.L)]
        self.age = [lr - n_decision for lr in range(self.L)]
        self.M, self.hp, self.dt, self.A = experience_size, hp, dt, num_actions
        self.items: list[tuple[list[int], int, float]] = []
        self.mistakes, self.transfers = 0, 0

    def tbf(self, q):  # Eq. 3
        return -TBF_SCALE * self.dt * math.log(-min(q, -1e-30))

    def act(self, obs, ends, q_new):
        """One control step; ``ends`` int[L, 2] and ``q_new`` float[L] are the draws for
        states created in this step."""
        states = []
        for lr, net in enumerate(self.nets):
            s, created = net.present(np.asarray(obs, np.float64))
            if created:
                self.q[lr][s] = float(q_new[lr])
                if self.decision[lr]:
                    self.lo[lr][s], self.hi[lr][s] = int(min(ends[lr])), int(max(ends[lr]))
            states.append((s, created))
        best, best_v = None, -math.inf
        for a in range(self.A):  # Eq. 8
            offered = [lr for lr in range(self.L) if self.decision[lr]
                       and self.lo[lr][states[lr][0]] <= a <= self.hi[lr][states[lr][0]]]
            if offered:
                v = sum(1.0 + self.q[lr][states[lr][0]] for lr in offered) / len(offered)
                if v > best_v:
                    best, best_v = a, v
        a = best
        chosen = [lr for lr in range(self.L) if self.decision[lr]
                  and self.lo[lr][states[lr][0]] <= a <= self.hi[lr][states[lr][0]]]
        u = self.tbf(sum(self.q[lr][states[lr][0]] for lr in chosen) / len(chosen))  # step 4
        for lr in range(self.L):
            if not self.decision[lr]:
                s, created = states[lr]
                if created:
                    self.lo[lr][s] = self.hi[lr][s] = a
                else:
                    self.lo[lr][s], self.hi[lr][s] = min(self.lo[lr][s], a), max(self.hi[lr][s], a)
        self.items.append(([s for s, _ in states], a, u))
        return a, u

    def targets(self, start, lam):
        m = len(self.items)
        x = [0.0] * m
        for k in range(m - 1, -1, -1):
            if k == m - 1:
                x[k] = start
            else:
                boot = self.items[k + 1][2] if self.hp["bootstrap"] == 0 else self.items[k][2]  # 0: "next"
                x[k] = lam * (x[k + 1] + self.dt) + (1.0 - lam) * boot
        return x

    def learn(self, j, target, rate):
        s_all, a, _ = self.items[j]
        for lr in range(self.L):
            if not (self.decision[lr] or self.hp["evaluate_observers"]):
                continue
            s = s_all[lr]
            if self.lo[lr][s] <= a <= self.hi[lr][s]:
                q = self.q[lr][s]
                self.q[lr][s] = q + rate * (-math.exp(-target / (TBF_SCALE * self.dt)) - q)

    def reinforce(self, punished, rho_new):
        """Steps 8-9 and the transfer; ``rho_new`` is the vigilance for a reset policy."""
        hp = self.hp
        if not punished:
            if len(self.items) >= self.M:
                x = self.targets(self.items[-1][2], hp["lambda1"])
                self.learn(0, x[0], hp["beta1"])
                self.items.pop(0)
            return
        x = self.targets(self.dt, hp["lambda2"])
        for j in range(len(self.items)):
            self.learn(j, x[j], hp["beta2"])
        self.items = []
        self.mistakes += 1
        if self.mistakes >= hp["transfer_every"] and not all(self.decision):
            joining = min((lr for lr in range(self.L) if not self.decision[lr]), key=lambda lr: self.age[lr])
            means = {lr: (sum(self.q[lr][s] for s in range(len(self.nets[lr].w))) / max(len(self.nets[lr].w), 1))
                     for lr in range(self.L) if self.decision[lr]}
            leaving = min(means, key=lambda lr: (means[lr], lr))
            self.decision[joining], self.decision[leaving] = True, False
            self.age[leaving] = max(self.age) + 1
            net = self.nets[leaving]
            self.nets[leaving] = FuzzyArt(net.capacity, float(rho_new), net.beta)
            self.nets[leaving].overflow = net.overflow
            self.lo[leaving], self.hi[leaving], self.q[leaving] = {}, {}, {}
            self.mistakes, self.transfers = 0, self.transfers + 1

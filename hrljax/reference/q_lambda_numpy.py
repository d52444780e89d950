"""Watkins' Q(lambda) as CQ paper Fig. 3, with a dense float64 trace table (traces reset per
episode: :mod:`hrljax.learners.q_lambda` says why)."""

from __future__ import annotations

import numpy as np


class QLambdaNumpy:
    """Dense reference: ``Q`` and ``e`` are |S| x |A| float64 arrays."""

    def __init__(self, num_states, num_actions, alpha, gamma, lam, q_init=0.0):
        self.alpha, self.gamma, self.lam = float(alpha), float(gamma), float(lam)
        self.Q = np.full((num_states, num_actions), float(q_init))
        self.e = np.zeros((num_states, num_actions))

    def begin_episode(self):
        self.e[:] = 0.0

    def greedy_set(self, s, mask):
        legal = [a for a in range(self.Q.shape[1]) if mask[a]]
        best = max(self.Q[s, a] for a in legal)
        return [a for a in legal if self.Q[s, a] == best]

    def is_greedy(self, s, a, mask):
        return a in self.greedy_set(s, mask)

    def update(self, s, a, r, s_next, terminal, a_next, next_mask, vectorised=False):
        """One step; returns whether ``a_next`` was greedy (no cut).

        ``vectorised=True`` does the "for all (s, a)" sweep with whole-array NumPy
        operations (what the benchmark baseline uses); the default loops pair by pair.
        """
        if terminal:
            target = r
        else:
            a_star = self.greedy_set(s_next, next_mask)
            q_star = self.Q[s_next, a_star[0]]
            target = r + self.gamma * q_star
        delta = target - self.Q[s, a]
        self.e[s, a] += 1.0
        greedy = self.is_greedy(s_next, a_next, next_mask)
        if vectorised:
            self.Q += self.alpha * delta * self.e
            self.e *= self.gamma * self.lam if greedy else 0.0
            return greedy
        for i in range(self.Q.shape[0]):
            for j in range(self.Q.shape[1]):
                self.Q[i, j] += self.alpha * delta * self.e[i, j]
                self.e[i, j] = self.gamma * self.lam * self.e[i, j] if greedy else 0.0
        return greedy

    def act(self, rng, s, mask, epsilon):
        """Footnote 5 epsilon-greedy: a non-best action with probability epsilon."""
        best = self.greedy_set(s, mask)
        others = [a for a in range(self.Q.shape[1]) if mask[a] and a not in best]
        if others and rng.random() < epsilon:
            return int(rng.choice(others))
        return int(rng.choice(best))

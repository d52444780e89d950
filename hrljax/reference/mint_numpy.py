"""MINT-RL's algorithms written plainly from the paper (Algs. 1-5, Eqs. 6-9), for tests.

Shares no code with :mod:`hrljax.learners.q_learning` or :mod:`hrljax.learners.mint`.
Tables are float64 NumPy arrays updated with Python loops; action selection is given as
the *exact probability* of every action, so the JAX samplers can be checked against it
by a goodness-of-fit test, and the deterministic updates are compared step by step.
"""

from __future__ import annotations

import math

import numpy as np

NO_ADVICE, REJECT = -2, -1


def legal_actions(mask):
    return [a for a in range(len(mask)) if mask[a]]


def argmax_set(row, actions):
    best = max(row[a] for a in actions)
    return [a for a in actions if row[a] == best]


class QLearningNumpy:
    """Alg. 2 with nu counted per state (Alg. 1 line 5)."""

    def __init__(self, num_states, num_actions, gamma):
        self.gamma = float(gamma)
        self.Q = np.zeros((num_states, num_actions))
        self.nu = np.zeros(num_states, dtype=np.int64)

    def epsilon(self, s):
        """1 / sqrt(nu(s)) after the visit the robot is making (Sec. 3.6.3)."""
        return 1.0 / math.sqrt(self.nu[s] + 1)

    def update(self, s, a, r, s2, terminal, next_mask):
        self.nu[s] += 1
        alpha = 1.0 / self.nu[s]
        future = 0.0 if terminal else max(self.Q[s2, b] for b in legal_actions(next_mask))
        self.Q[s, a] += alpha * (r + self.gamma * future - self.Q[s, a])

    def action_probs(self, s, mask):
        """epsilon-greedy of Alg. 4 lines 16-21: uniform over all legal actions w.p. epsilon."""
        eps = self.epsilon(s)
        legal = legal_actions(mask)
        best = argmax_set(self.Q[s], legal)
        p = np.zeros(len(mask))
        for a in legal:
            p[a] += eps / len(legal)
        for a in best:
            p[a] += (1.0 - eps) / len(best)
        return p


class MintNumpy:
    """Q-learning plus the human advice module A, shared control and self-confidence."""

    def __init__(self, num_states, num_actions, gamma, eta=10.0, beta=0.0, delta=0.2, i_min=7):
        self.rl = QLearningNumpy(num_states, num_actions, gamma)
        self.A = np.zeros((num_states, num_actions))
        self.eta, self.beta, self.delta, self.i_min = float(eta), float(beta), float(delta), int(i_min)

    # Alg. 4 ------------------------------------------------------------------------
    def proposal_probs(self, s, mask):
        legal = legal_actions(mask)
        eps = self.rl.epsilon(s)
        p_rl = self.rl.action_probs(s, mask)
        a_A = argmax_set(self.A[s], legal)
        if len(a_A) == len(legal):  # indifferent: Eq. 7 does not follow A
            return p_rl
        p_adv = np.zeros(len(mask))
        if len(a_A) == 1:
            p_adv[a_A[0]] = 1.0
        else:
            best = argmax_set(self.rl.Q[s], a_A)
            for a in a_A:
                p_adv[a] += eps / len(a_A)
            for a in best:
                p_adv[a] += (1.0 - eps) / len(best)
        return (1.0 - self.beta) * p_adv + self.beta * p_rl

    def greedy_probs(self, s, mask):
        legal = legal_actions(mask)
        q_best = argmax_set(self.rl.Q[s], legal)
        p_rl = np.zeros(len(mask))
        for a in q_best:
            p_rl[a] = 1.0 / len(q_best)
        a_A = argmax_set(self.A[s], legal)
        if len(a_A) == len(legal):
            return p_rl
        best = argmax_set(self.rl.Q[s], a_A)
        p_adv = np.zeros(len(mask))
        for a in best:
            p_adv[a] = 1.0 / len(best)
        return (1.0 - self.beta) * p_adv + self.beta * p_rl

    # Alg. 1 lines 9-23 -------------------------------------------------------------------
    def resolve_probs(self, s, mask, a_pi, a_h, p_accept, questioned_action="proposal"):
        """``{(action, executed, questioned): probability}``; an accepted questioning runs
        a_pi (``"proposal"``) or a uniform one of the Q-best legal actions (``"q_greedy"``)."""
        if a_h == NO_ADVICE:
            return {(a_pi, True, False): 1.0}
        if a_h == REJECT:
            return {(a_pi, False, False): 1.0}
        if a_h == a_pi or a_h in argmax_set(self.rl.Q[s], legal_actions(mask)):
            return {(a_h, True, False): 1.0}  # an endorsement, or a Q-optimal suggestion
        out = {(a_h, True, False): 1.0 - self.beta}
        alternatives = [a_pi] if questioned_action == "proposal" else argmax_set(self.rl.Q[s], legal_actions(mask))
        for a in alternatives:
            out[(a, True, True)] = out.get((a, True, True), 0.0) + self.beta * p_accept / len(alternatives)
        key = (a_h, True, True)
        out[key] = out.get(key, 0.0) + self.beta * (1.0 - p_accept)
        return {k: v for k, v in out.items() if v > 0}

    # learning ----------------------------------------------------------------------
    def learn(self, s, a_pi, a_h, a, executed, r_mdp, r_sg, s2, terminal, f_h, next_mask):
        """Alg. 1 lines 25-28 for one step."""
        if executed:
            self.rl.update(s, a, r_mdp + self.eta * r_sg, s2, terminal, next_mask)  # Eq. 6, Alg. 2
        # Alg. 3
        if a_h == REJECT:
            self.A[s, a_pi] -= 1.0
        elif a_h >= 0:
            self.A[s, a_h] += 1.0
        if executed:
            self.A[s, a] += f_h

    def end_episode(self, i):
        """Alg. 5."""
        if i > self.i_min:
            self.beta = min(self.beta + self.delta, 1.0)

"""The MINT-RL kitchen written plainly from the paper's text (Sec. 4.1), for tests.

Shares no code with :mod:`hrljax.envs.kitchen`: states are Python tuples, rules are
``if`` statements read off the paper, the shortest paths come from a breadth-first search
backwards from the goal. Only the public conventions are shared (the state index and the
action order stated in the env's docstring), since the two are compared state by state.
"""

from __future__ import annotations

import itertools
from collections import deque

HOME, SHELF, BOWL = 0, 1, 2  # arm
ON_SHELF, NEAR_BOWL, HELD = 0, 1, 2  # objects


class KitchenNumpy:
    def __init__(self, n=3, recipe=(0, 1), horizon=30):
        self.n, self.recipe, self.horizon = n, frozenset(recipe), horizon
        self.POUR, self.PUT = n + 2, n + 3
        self.num_actions = n + 4

    # -- states ---------------------------------------------------------------------
    def states(self):
        """Every (arm, places, bowl) with places a tuple per object and bowl a frozenset."""
        for arm in (HOME, SHELF, BOWL):
            for places in itertools.product((ON_SHELF, NEAR_BOWL, HELD), repeat=self.n):
                for bits in itertools.product((0, 1), repeat=self.n):
                    yield arm, tuple(places), frozenset(i for i in range(self.n) if bits[i])

    def index(self, state):
        arm, places, bowl = state
        objs = sum(p * 3**i for i, p in enumerate(places))
        bowl_bits = sum(2**i for i in bowl)
        return (arm * 3**self.n + objs) * 2**self.n + bowl_bits

    # -- rules (Sec. 4.1) -------------------------------------------------------------
    def available(self, state):
        arm, places, bowl = state
        held = [i for i in range(self.n) if places[i] == HELD]
        out = []
        if arm != BOWL:
            out.append(0)  # GO-TO-BOWL
        if arm != SHELF:
            out.append(1)  # GO-TO-SHELF
        if not held:
            for i in range(self.n):
                if (arm == SHELF and places[i] == ON_SHELF) or (arm == BOWL and places[i] == NEAR_BOWL):
                    out.append(2 + i)  # grasp where the arm is
        if held:
            out.append(self.POUR)  # pouring is possible anywhere, disastrous away from the bowl
            if arm in (SHELF, BOWL):
                out.append(self.PUT)
        return out

    def is_terminal(self, state):
        bowl = state[2]
        return bowl == self.recipe or not bowl <= self.recipe

    def step(self, state, action):
        """``(next_state, reward, done, success)``."""
        arm, places, bowl = state
        places = list(places)
        held = [i for i in range(self.n) if places[i] == HELD]
        if action == 0:
            arm = BOWL
        elif action == 1:
            arm = SHELF
        elif 2 <= action < 2 + self.n:
            places[action - 2] = HELD
        elif action == self.POUR:
            if arm != BOWL:
                return state, -100.0, True, False  # on the floor
            bowl = bowl | frozenset(held)
        elif action == self.PUT:
            for i in held:
                places[i] = ON_SHELF if arm == SHELF else NEAR_BOWL
        new = (arm, tuple(places), bowl)
        if not bowl <= self.recipe:
            return new, -100.0, True, False  # a wrong ingredient in the bowl
        if bowl == self.recipe:
            return new, 100.0, True, True
        return new, 0.0, False, False

    # -- the knowledgeable human ------------------------------------------------------
    def steps_to_success(self):
        """Fewest actions to success from every non-terminal state (BFS backwards)."""
        preds: dict = {}
        goal_preds = []
        for s in self.states():
            if self.is_terminal(s):
                continue
            for a in self.available(s):
                s2, _, done, success = self.step(s, a)
                if success:
                    goal_preds.append(s)
                elif not done:
                    preds.setdefault(s2, []).append(s)
        dist = {}
        queue = deque()
        for s in goal_preds:
            if s not in dist:
                dist[s] = 1
                queue.append(s)
        while queue:
            s = queue.popleft()
            for p in preds.get(s, []):
                if p not in dist:
                    dist[p] = dist[s] + 1
                    queue.append(p)
        return dist

    def advantages(self, state, dist):
        """Per action: steps lost against the best, -horizon for never/unavailable."""
        out = [-float(self.horizon)] * self.num_actions
        for a in self.available(state):
            s2, _, done, success = self.step(state, a)
            if success:
                after = 0
            elif done:
                continue
            else:
                after = dist.get(s2)
                if after is None:
                    continue
            out[a] = max(-float(self.horizon), min(0.0, float(dist[state] - 1 - after)))
        return out

    def disasters(self, state):
        out = [False] * self.num_actions
        for a in self.available(state):
            _, _, done, success = self.step(state, a)
            out[a] = done and not success
        return out

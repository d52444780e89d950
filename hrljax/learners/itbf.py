"""IT_bf with an ensemble of policies: learning the time before failure from a human's punishments.

IT_bf paper (Quintia, Iglesias, Rodriguez, Regueiro 2013), Secs. III-V. The robot does not
learn a discounted return but the time before the next punishment, ``Tbf``, as the
utility

    Q(s) = E[-exp(-Tbf(s) / 50T)]      in [-1, 0]                                (Eq. 2)
    Tbf(s) = -50 T ln(-Q(s))                                                    (Eq. 3)

with T the control period. Instead of one policy it runs an *ensemble*:

* ``n_decision`` decision policies ``pi^l`` (Eq. 7), each mapping the states of its own
  Fuzzy ART network (:mod:`hrljax.learners.fuzzy_art`, vigilance drawn uniformly in
  [``vigilance_lo``, ``vigilance_hi``]: "a near-random vigilance value") to an interval
  of actions ``[a, b]``, drawn at random when the state is created, with ``Q^l(s)``
  drawn uniformly in [-1, -0.95] (Sec. VI);
* the action is the vote of Eq. 8, ``a_t = argmax_a sum_l d_l(a) (1 + Q^l(s^l_t)) /
  sum_l d_l(a)``, ``d_l(a) = 1`` iff a is in ``pi^l(s^l_t)`` (an action no policy
  offers is not a candidate; the lowest index wins a tie);
* ``n_observation`` observation policies (Sec. IV.C) do not vote: each builds its own
  states and widens the interval of its current state to include the executed action
  (a new state gets ``[a_t, a_t]``). After every ``transfer_every`` punishments the oldest
  observation policy joins the decision pool.

Learning (Sec. IV.A, the numbered algorithm; it replaces the one-step update of Eqs. 5-6,
which is not implemented). Every control step pushes ``(s^l_t for all
l, a_t, u)`` onto the experience set, ``u`` being the ensemble's estimate for this step
(step 4: ``u = -50 T ln(-sum_l d_l(a_t) Q^l / sum_l d_l(a_t))`` over the decision
policies). Then, with the human's reinforcement ``r_t`` of the step:

* no punishment and ``m >= M`` (``experience_size``) items (step 8): the oldest item's
  target is made by the backward recursion ``X_{m-1} = u_{m-1}``, ``X_k = lambda1 (X_{k+1}
  + T) + (1 - lambda1) u_{k+1}`` down to ``k = 0``, and ``Q^l(s[0, l]) += beta1 d_l(a[0])
  (-exp(-X_0 / 50T) - Q^l(s[0, l]))`` (step 8b); the item is deleted;
* a punishment (step 9): ``X_{m-1} = T`` (the punished action's state failed one
  period later, Eq. 4), the same recursion with ``lambda2``, and every item j, oldest
  first, gets ``Q^l(s[j, l]) += beta2 d_l(a[j]) (-exp(-X_j / 50T) - Q^l(s[j, l]))``;
  the experience set is emptied.

Readings of the algorithm as printed (each chosen so that the two cases are the same
recursion, and stated here because they change numbers):

* Step 4 stores the ensemble's estimate as ``u[m - 1]`` when it stores ``s[m]``, so
  ``u[k]`` is the estimate at the state *after* ``s[k]``, and the recursion ``X_k = lambda
  (X_{k+1} + T) + (1 - lambda) u[k]`` mixes the observed chain with the next state's
  estimate (``bootstrap = "next"``, the default). This is the recursion as printed, not
  the textbook lambda-return of Eq. 4's one-step target ``T + Tbf(s_{k+1})``, which would
  be ``T + lambda X_{k+1} + (1 - lambda) u[k]``: the printed one leaves ``(1 - lambda) T``
  out of each item (0.26 s at lambda2 = 0.15), and we keep it as printed. The printed
  step 8 starts from ``u[m - 1]``, which does not exist yet when it runs, and stops at
  ``k = 1`` although it updates ``s[0]``: we start it from the newest item's estimate and
  run both recursions down to the item being updated, as step 9 does ("for k = m-1, ...,
  j"). ``bootstrap = "own"`` mixes in item k's own estimate instead, the other way of
  making the indices agree; in our runs the two learn alike over the nine laps taken
  together (every interval of the mean punishments per lap, the unseen lap's included,
  overlapping), while in the unseen lap alone one of the four pairs of cells has its
  intervals apart: at M = 10 with observers evaluated, 42.5 [39.2, 46.2] punishments with
  ``next`` against 62.5 [46.8, 73.5] with ``own``, at 4 robots a cell, a lead and no
  finding (paired t p = 0.11; ``experiments/itbf_readings.toml``, ``docs/modelling.md``).
* ``Delta Q^l ... for all l = 1..N``: the decision policies. Observation policies are
  updated the same way (``evaluate_observers``, on by default), so that a policy joining
  the decision pool arrives with an evaluation of its intervals instead of its initial
  random one; off is the literal reading.
* Which decision policy leaves when an observation policy joins: the paper does not
  say. The one with the lowest mean ``Q`` over its states leaves, and starts again in the
  observation pool with no states and a new vigilance (so the two pools keep their sizes).
* ``Q`` stays below ``-1e-30`` in the logarithm (``Tbf`` at most ``-50 T ln(1e-30)``,
  about 1,040 s at T = 0.3 s), so that a policy that has never failed has a large finite
  ``Tbf``.

Observation-to-decision transfers happen at punishments, after the updates, when the
experience set is empty, so no stored state refers to a network that is reset.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from hrljax.core.errors import SpecError
from hrljax.core.registry import register
from hrljax.core.settings import Bool, Choice, Float, Int, Prob, Schema
from hrljax.core.types import Learner, MetricSpec
from hrljax.learners import fuzzy_art

TBF_SCALE = 50.0  # the 50 of Eq. 2: Tbf is measured in units of 50 control periods
Q_CEILING = -1e-30  # keeps ln(-Q) finite (module docstring)


def itbf_schema() -> Schema:
    src = "IT_bf paper Sec. VI"
    return Schema((
        Int("n_decision", 10, lo=1, hi=1000, static=True, source="assumption (not given)",
            doc="decision policies that vote (N of Eqs. 7-8)"),
        Int("n_observation", 5, lo=0, hi=1000, static=True, source="assumption (not given)",
            doc="observation policies (Sec. IV.C)"),
        Int("max_states", 400, lo=1, hi=100_000, static=True, source="capacity (DESIGN.md property 3)",
            doc="Fuzzy ART states per policy; inputs beyond it are counted as overflow"),
        Int("experience_size", 10, lo=1, hi=10_000, static=True, source="assumption (M is not given)",
            doc="items of the experience set before the oldest is learned from (M, step 8); "
                "10 periods = 3 s"),
        Prob("lambda1", 0.99, source=src, doc="recursion weight without punishment (step 8)"),
        Prob("beta1", 0.05, source=src, doc="learning rate without punishment (step 8b)"),
        Prob("lambda2", 0.15, source=src, doc="recursion weight after a punishment (step 9)"),
        Prob("beta2", 0.95, source=src, doc="learning rate after a punishment (step 9a-ii)"),
        Prob("vigilance_lo", 0.85, source="assumption ('near-random vigilance', Sec. V)",
             doc="lowest Fuzzy ART vigilance rho drawn for a policy (Eq. 12)"),
        Prob("vigilance_hi", 0.95, source="assumption ('near-random vigilance', Sec. V)",
             doc="highest Fuzzy ART vigilance rho drawn for a policy"),
        Prob("art_rate", 0.1, source="assumption (beta of Eq. 13 is not given)",
             doc="Fuzzy ART prototype learning rate beta (Eq. 13)"),
        Float("q_init_lo", -1.0, lo=-1.0, hi=0.0, hi_open=True, source=src,
              doc="lowest initial Q of a new state"),
        Float("q_init_hi", -0.95, lo=-1.0, hi=0.0, hi_open=True, source=src,
              doc="highest initial Q of a new state"),
        Int("transfer_every", 10, lo=1, hi=1_000_000, source="assumption ('a certain amount of mistakes')",
            doc="punishments between transfers of an observation policy to the decision pool"),
        Choice("bootstrap", "next", ("next", "own"), source="reading (module docstring)",
               doc="whose estimate u_k the Tbf recursion mixes in for item k: the next item's "
                   "(the printed u[k] of step 4) or item k's own"),
        Bool("evaluate_observers", True, source="reading (module docstring)",
             doc="observation policies' Q is updated like the decision policies'"),
    ))


class ItbfState(NamedTuple):
    w: jax.Array  # f32[L, K, 2M] Fuzzy ART prototypes of every policy
    norm: jax.Array  # f32[L, K] their norms |w_j|
    n: jax.Array  # int32[L] states in use
    rho: jax.Array  # f32[L] vigilance
    lo: jax.Array  # int32[L, K] action interval [lo, hi] of each state
    hi: jax.Array  # int32[L, K]
    q: jax.Array  # f32[L, K] Q^l(s) (Eq. 2)
    decision: jax.Array  # bool[L] in the decision pool
    age: jax.Array  # int32[L] order of arrival in the observation pool (oldest = lowest)
    exp_s: jax.Array  # int32[M, L] experience set: states
    exp_a: jax.Array  # int32[M] actions
    exp_u: jax.Array  # f32[M] ensemble estimates u (s)
    m: jax.Array  # int32 items in the experience set
    mistakes: jax.Array  # int32 punishments since the last transfer
    transfers: jax.Array  # int32 transfers so far
    overflow: jax.Array  # int32 inputs that found no room for a new state


def tbf_of(q, dt):
    """Eq. 3: ``Tbf = -50 T ln(-Q)`` (with Q kept below ``Q_CEILING``)."""
    return -TBF_SCALE * dt * jnp.log(-jnp.minimum(q, Q_CEILING))


def tbf_targets(u, m, start, lam, dt, next_state):
    """f32[M]: ``X_k`` for k < m (Eq. 4's recursion), by ``X_{m-1} = start``, ``X_k = lam (X_{k+1} + T) + (1 -
    lam) u_j`` (steps 8a and 9a-i) with ``j = k + 1`` (``next_state``: the estimate of the
    state that followed) or ``j = k`` (its own); 0 for k >= m."""
    boot = jnp.where(next_state, jnp.roll(u, -1), u)

    def back(x_next, k):
        x = jnp.where(k == m - 1, start, lam * (x_next + dt) + (1.0 - lam) * boot[k])
        x = jnp.where(k < m, x, 0.0)
        return x, x

    _, xs = lax.scan(back, jnp.float32(0.0), jnp.arange(u.shape[0]), reverse=True)
    return xs


@register
class Itbf(Learner):
    """IT_bf with decision and observation pools over Fuzzy ART states (module docstring)."""

    name = "itbf"
    schema = itbf_schema()
    summary = "IT_bf: time before failure from punishments, ensemble of policies on Fuzzy ART states"
    metrics = (
        MetricSpec("states", "last", "mean Fuzzy ART states of the decision policies at the lap's end", "", 0),
        MetricSpec("transfers", "last", "observation policies moved to the decision pool so far", "", 0),
        MetricSpec("overflow", "last", "inputs that found a full network so far (raise max_states if > 0)", "", 0),
    )

    @property
    def pools(self) -> int:
        return int(self.static["n_decision"]) + int(self.static["n_observation"])

    @classmethod
    def resolve_static(cls, static, dynamic_values):
        """Checks the range relations the schema cannot state, cell by cell (the lists of
        ``dynamic_values`` are in the same cell order)."""
        for lo, hi in (("vigilance_lo", "vigilance_hi"), ("q_init_lo", "q_init_hi")):
            for a, b in zip(dynamic_values[lo], dynamic_values[hi]):
                if a > b:
                    raise SpecError(f"learner.{lo} = {a:g} is above learner.{hi} = {b:g}; it must be at most it")
        return static

    def init(self, key, spec, hp, obs_size):
        K, L, M = int(self.static["max_states"]), self.pools, int(self.static["experience_size"])
        n_dec = int(self.static["n_decision"])
        rho = jax.random.uniform(key, (L,), jnp.float32, hp["vigilance_lo"], hp["vigilance_hi"])
        net = fuzzy_art.empty(K, 2 * obs_size)
        return ItbfState(
            w=jnp.broadcast_to(net.w, (L, *net.w.shape)), norm=jnp.broadcast_to(net.norm, (L, K)), n=jnp.zeros(L, jnp.int32), rho=rho,
            lo=jnp.zeros((L, K), jnp.int32), hi=jnp.zeros((L, K), jnp.int32), q=jnp.full((L, K), -1.0, jnp.float32),
            decision=jnp.arange(L) < n_dec, age=jnp.arange(L, dtype=jnp.int32) - n_dec,
            exp_s=jnp.zeros((M, L), jnp.int32), exp_a=jnp.zeros(M, jnp.int32), exp_u=jnp.zeros(M, jnp.float32),
            m=jnp.int32(0), mistakes=jnp.int32(0), transfers=jnp.int32(0), overflow=jnp.int32(0),
        )

    def act(self, key, ls: ItbfState, obs, dt, hp, num_actions):
        """Classify ``obs`` in every policy's network, vote (Eq. 8), push onto the
        experience set. Returns ``(state, action, u)``."""
        L = self.pools
        I = fuzzy_art.complement_code(obs)
        step = jax.vmap(fuzzy_art.learn, in_axes=(0, None, 0, None))(
            fuzzy_art.ArtNet(ls.w, ls.norm, ls.n), I, ls.rho, hp["art_rate"])
        s, created = step.state, step.created
        k_int, k_q = jax.random.split(key)
        ends = jax.random.randint(k_int, (L, 2), 0, num_actions)
        q_new = jax.random.uniform(k_q, (L,), jnp.float32, hp["q_init_lo"], hp["q_init_hi"])
        rows = jnp.arange(L)
        new_dec = created & ls.decision  # a new decision state's random action interval (Eq. 7)
        lo = ls.lo.at[rows, s].set(jnp.where(new_dec, jnp.min(ends, axis=1), ls.lo[rows, s]))
        hi = ls.hi.at[rows, s].set(jnp.where(new_dec, jnp.max(ends, axis=1), ls.hi[rows, s]))
        q = ls.q.at[rows, s].set(jnp.where(created, q_new, ls.q[rows, s]))
        # Eq. 8: the decision policies vote with (1 + Q), averaged over those offering a
        a_lo, a_hi, q_s = lo[rows, s], hi[rows, s], q[rows, s]
        actions = jnp.arange(num_actions)
        d = ls.decision[:, None] & (actions[None] >= a_lo[:, None]) & (actions[None] <= a_hi[:, None])
        votes = jnp.sum(d * (1.0 + q_s[:, None]), axis=0)
        count = jnp.sum(d, axis=0)
        action = jnp.argmax(jnp.where(count > 0, votes / jnp.maximum(count, 1), -jnp.inf)).astype(jnp.int32)
        chosen = d[:, action]
        u = tbf_of(jnp.sum(chosen * q_s) / jnp.maximum(jnp.sum(chosen), 1), dt)  # step 4
        # Sec. IV.C: observation policies widen their current state's interval to a_t
        obs_pol = ~ls.decision
        lo = lo.at[rows, s].set(jnp.where(obs_pol, jnp.where(created, action, jnp.minimum(a_lo, action)), a_lo))
        hi = hi.at[rows, s].set(jnp.where(obs_pol, jnp.where(created, action, jnp.maximum(a_hi, action)), a_hi))
        ls = ls._replace(
            w=step.net.w, norm=step.net.norm, n=step.net.n, lo=lo, hi=hi, q=q,
            exp_s=ls.exp_s.at[ls.m].set(s), exp_a=ls.exp_a.at[ls.m].set(action), exp_u=ls.exp_u.at[ls.m].set(u),
            m=ls.m + 1, overflow=ls.overflow + jnp.sum(step.overflow).astype(jnp.int32),
        )
        return ls, action, u

    def _learn_item(self, ls: ItbfState, j, target, rate, hp):
        """``Q^l(s[j, l]) += rate d_l(a[j]) (-exp(-target / 50T) - Q^l)`` for the learning
        policies (steps 8b and 9a-ii; ``target`` already divided by 50T)."""
        rows = jnp.arange(self.pools)
        s, a = ls.exp_s[j], ls.exp_a[j]
        learns = ls.decision | hp["evaluate_observers"]
        d = learns & (a >= ls.lo[rows, s]) & (a <= ls.hi[rows, s])
        qs = ls.q[rows, s]
        return ls.q.at[rows, s].set(qs + rate * d * (-jnp.exp(-target) - qs))  # towards Eq. 2's Q of the target

    def reinforce(self, key, ls: ItbfState, punished, dt, hp):
        """Steps 6-9 with the human's reinforcement of the step just taken (``punished``:
        r_t < 0), then a transfer if one is due. Only the small fields are selected
        between the two cases; the prototypes are never copied here."""
        M = ls.exp_u.shape[0]
        scale = TBF_SCALE * dt
        # step 8: no punishment, a full experience set: learn from the oldest item, drop it
        nxt = hp["bootstrap"] == 0
        x_free = tbf_targets(ls.exp_u, ls.m, ls.exp_u[jnp.maximum(ls.m - 1, 0)], hp["lambda1"], dt, nxt)
        full = (ls.m >= M) & ~punished
        q8 = self._learn_item(ls, 0, x_free[0] / scale, hp["beta1"], hp)
        # step 9: a punishment: learn from every item, oldest first, empty the set
        x_fail = tbf_targets(ls.exp_u, ls.m, dt, hp["lambda2"], dt, nxt)

        def item(q, j):
            q_j = self._learn_item(ls._replace(q=q), j, x_fail[j] / scale, hp["beta2"], hp)
            return jnp.where(j < ls.m, q_j, q), None

        q9, _ = lax.scan(item, ls.q, jnp.arange(M))
        ls = ls._replace(
            q=jnp.where(punished, q9, jnp.where(full, q8, ls.q)),
            m=jnp.where(punished, 0, ls.m - full.astype(jnp.int32)),
            exp_s=jnp.where(full, jnp.roll(ls.exp_s, -1, axis=0), ls.exp_s),
            exp_a=jnp.where(full, jnp.roll(ls.exp_a, -1), ls.exp_a),
            exp_u=jnp.where(full, jnp.roll(ls.exp_u, -1), ls.exp_u),
            mistakes=ls.mistakes + punished.astype(jnp.int32),
        )
        return self._maybe_transfer(key, ls, punished, hp)

    def _maybe_transfer(self, key, ls: ItbfState, punished, hp):
        """Sec. IV.C: after ``transfer_every`` punishments the oldest observation policy
        joins the decision pool and the decision policy with the lowest mean Q leaves it,
        restarting as the newest observation policy (no states, a new vigilance; its old
        prototypes stay in memory unused, as rows >= n always are)."""
        if int(self.static["n_observation"]) == 0:
            return ls
        due = punished & (ls.mistakes >= hp["transfer_every"])
        big = jnp.iinfo(jnp.int32).max
        joining = jnp.argmin(jnp.where(ls.decision, big, ls.age))
        used = jnp.arange(ls.q.shape[1])[None, :] < ls.n[:, None]
        mean_q = jnp.sum(jnp.where(used, ls.q, 0.0), axis=1) / jnp.maximum(ls.n, 1)
        leaving = jnp.argmin(jnp.where(ls.decision, mean_q, jnp.inf))
        rho = jax.random.uniform(key, (), jnp.float32, hp["vigilance_lo"], hp["vigilance_hi"])
        moved = dict(
            decision=ls.decision.at[joining].set(True).at[leaving].set(False),
            age=ls.age.at[leaving].set(jnp.max(ls.age) + 1),
            n=ls.n.at[leaving].set(0), rho=ls.rho.at[leaving].set(rho),
            mistakes=jnp.int32(0), transfers=ls.transfers + 1,
        )
        return ls._replace(**{k: jnp.where(due, v, getattr(ls, k)) for k, v in moved.items()})

    def lap_summary(self, ls: ItbfState):
        """The learner's per-lap metrics (``last`` aggregation)."""
        states = jnp.sum(jnp.where(ls.decision, ls.n, 0)) / jnp.maximum(jnp.sum(ls.decision), 1)
        return {"states": states.astype(jnp.float32), "transfers": ls.transfers.astype(jnp.float32),
                "overflow": ls.overflow.astype(jnp.float32)}

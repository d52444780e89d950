"""The episodic trial: a learner meets an environment for a fixed number of episodes.

``trial(key, params) -> metrics`` is the whole run of one seed in one cell, written as a
``lax.scan`` over episodes around a ``lax.scan`` over steps (DESIGN.md property 3), so
``vmap`` of it is a whole experiment. Each episode is a fixed-length scan of the
environment's horizon; once the episode is over the remaining steps are masked (the
environment state is frozen and the learner receives ``valid = False`` transitions).

Per-episode metrics: ``reward`` (the sum of the step rewards; for bag shaking this is
R_n of Eq. 7), ``steps`` (actions taken), every metric the environment declares
(aggregated over the steps taken as the environment says: summed, or its last value)
and every metric the learner returns from ``end_episode``.

Tested policies. Where the environment has probes (``Env.probes``: test observations
with their best actions, the table-balancing paper's test images), the learner's greedy
policy is tested on fresh probes after every ``eval_every``-th episode and after the last:
``precision`` is the share of probes on which it takes the best action (the table-balancing
paper's Eq. 9), ``optimal`` is 1 when it takes it on every probe (that paper's
"converged to the optimal policy", whose rate over runs is its OPCR). Between two tests
both metrics keep the last test's value, so the last episode's value is the final policy's;
the untrained policy is tested before the first episode (probes of
``tagged(run_key, "policy test before learning")``), so an episode or block before the
first scheduled test reads that, not a placeholder (read at a block's end, it matters only
where ``block`` is not a multiple of ``eval_every``).
The episode index is the same in every run of a batch, so the test is a real branch
(``lax.cond``), not computed and discarded under ``vmap``.

Long runs (the table-balancing paper's 50 000 episodes) store ``block`` episodes as one row
(the mean of each metric; for ``precision`` and ``optimal``, the block's last value), as
that paper plots its losses per 100 episodes; a row's ``episode`` is then the block's index.

Checkpoints: :meth:`EpisodicTrial.segments` gives the same run as a chain of programs of
a fixed number of episodes with the run's state between them, which the runner saves
(``experiment.checkpoint_every``), so a long run survives an interruption.

Keys: episode ``e`` of a run uses ``fold_in(run_key, e)`` and from it the named streams
of :mod:`hrljax.core.keys` (environment, learner, advisor: ``begin_episode``, where CQ(lambda)
asks; ``end_episode`` its own), so episode ``e`` of two
learners run with the same run key sees the same environment noise.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax

from hrljax.core import keys
from hrljax.core.errors import SpecError
from hrljax.core.numerics import fsum, pairwise_sum
from hrljax.core.registry import register
from hrljax.core.settings import Int, Schema
from hrljax.core.tree import tree_where
from hrljax.core.types import EpisodeContext, MetricSpec, Trial, Transition

BASE_METRICS = (
    MetricSpec("reward", "sum", "return of the episode (sum of step rewards)", "", +1),
    MetricSpec("steps", "sum", "actions taken in the episode", "", 0),
)
PROBE_METRICS = (
    MetricSpec("precision", "episode", "share of test observations on which the greedy policy acts best (last test)",
               "", +1),
    MetricSpec("optimal", "episode", "1 if the greedy policy acted best on every test observation (last test)", "", +1, indicator=True),
)


@register
class EpisodicTrial(Trial):
    name = "episodic"
    length_settings = ("episodes",)
    schema = Schema((
        Int("episodes", 50, lo=1, hi=1_000_000, static=True, source="CQ paper Sec. 4.4 (the default)",
            doc="learning episodes per run (default: the bag-shaking papers' M = 50; the table-balancing "
                "experiments set the paper's 50 000)"),
        Int("block", 1, lo=1, hi=1_000_000, static=True, keyed=False,
            source="table-balancing paper Figs. 7-9 (losses averaged per 100 episodes)",
            doc="episodes stored as one row: their mean (a policy test: its last value); episodes must be a multiple"),
        Int("eval_every", 100, lo=1, hi=1_000_000, static=True, keyed=False,
            source="table-balancing paper Figs. 7-9 (per 100 episodes)",
            doc="episodes between tests of the greedy policy on the environment's probes (where it has any)"),
    ))
    summary = "fixed number of learning episodes, per-episode metrics"

    @property
    def episodes_per_row(self) -> int:
        return int(self.static["block"])

    @classmethod
    def resolve_static(cls, static, dynamic_values):
        episodes, block = static.get("episodes", 50), static.get("block", 1)
        if episodes % block:
            raise SpecError(f"trial.episodes = {episodes} is not a multiple of trial.block = {block}; "
                            f"it must be (e.g. {max(block, episodes - episodes % block)}), or trial.block a "
                            f"divisor of it (--set trial.block=N)")
        return static

    def metric_specs(self, env, learner):
        probes = PROBE_METRICS if env.probes is not None else ()
        return BASE_METRICS + tuple(env.metrics) + tuple(learner.metrics) + probes

    def make(self, env, learner, advisor=None, return_state=False):
        return self._build(env, learner, advisor, return_state)

    def segments(self, env, learner, advisor, every):
        """``(init, segment, length)``: the run cut into pieces of ``length`` episodes
        (:meth:`segment_length`), for checkpoints of runs in progress at least every
        ``every`` episodes. ``init(run_key, params) -> carry``; ``segment(run_key, params,
        carry, start) -> (carry, metrics)`` runs episodes ``start .. start + length - 1``.
        Chained over ``start = 0, length, 2 length, ...`` they give ``make``'s metrics bit for
        bit: the scan body and the keys of episode ``e`` are the same."""
        length = self.segment_length(every)
        return (*self._build(env, learner, advisor, segment_length=length), length)

    def segment_length(self, every: int) -> int:
        """The largest divisor of ``episodes`` up to ``every`` that is a whole number of blocks;
        refused where that is under half of ``every`` (far more checkpoints than asked for)."""
        episodes, block = int(self.static["episodes"]), int(self.static["block"])
        most = min(every, episodes)
        fits = [n for n in range(block, most + 1, block) if episodes % n == 0]
        if not fits or 2 * fits[-1] < most:
            lengths = [n for n in range(block, episodes + 1, block) if episodes % n == 0]
            nearest = sorted({max([n for n in lengths if n <= every], default=lengths[0]),
                              min([n for n in lengths if n >= every], default=lengths[-1])})
            whole = f"a whole number of trial.block = {block} episodes that " if block > 1 else "a length that "
            raise SpecError(
                f"experiment.checkpoint_every (--checkpoint-every) = {every} is not allowed: runs in progress are "
                f"saved after pieces of equal length, each {whole}divides trial.episodes = {episodes}, and at "
                f"least half the length asked for; the nearest allowed: {' or '.join(map(str, nearest))}")
        return fits[-1]

    def _build(self, env, learner, advisor=None, return_state=False, segment_length=None):
        n_episodes = int(self.static["episodes"])
        eval_every = int(self.static["eval_every"])
        horizon = env.max_steps
        learner = learner.bind(advisor) if learner.uses_advisor else learner
        env_metrics = tuple(env.metrics)

        def learner_params(params):
            lp = params["learner"]
            if learner.uses_advisor:
                lp = dict(lp, advisor=params["advisor"])
            return lp

        def run_episode(run_key, lstate, e, ep, lp):
            ekey = keys.episode_key(run_key, e)
            env_key, l_key = keys.stream(ekey, keys.ENV), keys.stream(ekey, keys.LEARNER)
            ctx = EpisodeContext(e, n_episodes)
            lstate = learner.begin_episode(keys.stream(ekey, keys.ADVISOR), lstate, ctx, lp)
            obs, es = env.reset(env_key, ep)
            mask = env.action_mask(es, ep)
            action, greedy = learner.act(keys.step_key(l_key, 0), lstate, obs, mask, lp)

            sums = {m.name: jnp.float32(0.0) for m in env_metrics if m.agg == "sum"}
            lasts = {m.name: jnp.float32(0.0) for m in env_metrics if m.agg == "last"}
            carry0 = (es, obs, action, lstate, jnp.bool_(True), jnp.float32(0.0), jnp.float32(0.0), sums, lasts)

            def step(carry, t):
                es, obs, action, lstate, active, ret, steps, sums, lasts = carry
                nobs, nes, reward, terminal, info = env.step(keys.env_step_key(env_key, t), es, action, ep)
                truncated = info["truncated"]
                nmask = env.action_mask(nes, ep)
                act_key = keys.step_key(l_key, t + 1)
                if learner.acts_after_update:  # the next action from the updated weights (Learner)
                    tr = Transition(obs, action, reward, nobs, terminal, truncated, action, jnp.bool_(True), nmask, active)
                    lstate = learner.update(lstate, tr, lp)
                    naction, _ = learner.act(act_key, lstate, nobs, nmask, lp)
                else:
                    naction, ngreedy = learner.act(act_key, lstate, nobs, nmask, lp)
                    tr = Transition(obs, action, reward, nobs, terminal, truncated, naction, ngreedy, nmask, active)
                    lstate = learner.update(lstate, tr, lp)
                gate = active.astype(jnp.float32)
                sums = {k: v + gate * info[k] for k, v in sums.items()}
                lasts = {k: jnp.where(active, info[k], v) for k, v in lasts.items()}
                es = tree_where(active, nes, es)
                carry = (
                    es, nobs, naction, lstate, active & ~(terminal | truncated),
                    ret + gate * reward, steps + gate, sums, lasts,
                )
                return carry, None

            carry, _ = lax.scan(step, carry0, jnp.arange(horizon))
            _, _, _, lstate, _, ret, steps, sums, lasts = carry
            metrics = {"reward": ret, "steps": steps, **sums, **lasts}
            lstate, extra = learner.end_episode(keys.stream(ekey, keys.EPISODE_END), lstate, ctx, metrics, lp)
            return lstate, {**metrics, **extra}

        block = int(self.static["block"])
        probe_names = {m.name for m in PROBE_METRICS}

        def blocks(name, series):
            """``block`` episodes per stored row: their mean, or a policy test's last value."""
            if block == 1:
                return series
            rows = series.reshape(series.shape[0] // block, block)
            return rows[:, -1] if name in probe_names else pairwise_sum(rows, axis=-1) / block  # any number of rows

        def test_policy(key, lstate, ep):
            """The greedy policy on fresh probes: (precision, optimal)."""
            obs, best = env.probes(key, ep)
            mask = jnp.ones(env.spec.num_actions, bool)  # probes test the policy over every action
            acts = jax.vmap(lambda o: learner.greedy(lstate, o, mask))(obs)
            correct = (acts == best).astype(jnp.float32)  # table-balancing paper's Eq. 9 (precision)
            return fsum(correct) / correct.shape[0], jnp.min(correct)

        def init(run_key, params):
            """A run before its first episode: (learner state, last policy test: the untrained policy's)."""
            lstate = learner.init(keys.stream(run_key, keys.INIT), env.spec, learner_params(params))
            if env.probes is None:
                return lstate, (jnp.float32(0.0), jnp.float32(0.0))  # no metric reads it
            return lstate, test_policy(keys.tagged(run_key, "policy test before learning"), lstate, params["env"])

        def segment(run_key, params, carry, start, length):
            """Episodes ``start .. start + length - 1`` of a run: (carry, metrics per stored row)."""
            ep, lp = params["env"], learner_params(params)

            def body(carry, e):
                lstate, tested = carry
                lstate, metrics = run_episode(run_key, lstate, e, ep, lp)
                if env.probes is not None:
                    due = ((e + 1) % eval_every == 0) | (e == n_episodes - 1)
                    tkey = keys.stream(keys.episode_key(run_key, e), keys.EVAL)
                    tested = lax.cond(due, lambda: test_policy(tkey, lstate, ep), lambda: tested)
                    metrics = {**metrics, "precision": tested[0], "optimal": tested[1]}
                return (lstate, tested), metrics

            carry, metrics = lax.scan(body, carry, start + jnp.arange(length))
            return carry, {k: blocks(k, v.astype(jnp.float32)) for k, v in metrics.items()}

        if segment_length is not None:
            return init, lambda run_key, params, carry, start: segment(run_key, params, carry, start, segment_length)

        def trial(run_key, params):
            (lstate, _), metrics = segment(run_key, params, init(run_key, params), 0, n_episodes)
            return (metrics, lstate) if return_state else metrics

        return trial


"""The MINT-RL protocol: interactive training episodes, each followed by an evaluation (Sec. 4).

``trial(run_key, params)`` is one seed of one cell: a ``lax.scan`` over training episodes,
each a ``lax.scan`` over the horizon of Alg. 1's loop body, then an evaluation of the
robot's policy "so far" over ``n_eval`` rollouts ("we averaged the policy learned up to
that point over 20 evaluation runs", Sec. 4.1.1; 50 for sorting, Sec. 4.2.2), vmapped
inside the same program.

One step (Alg. 1 lines 5-32), in this order:

1. the learner proposes a_pi (shared control, Alg. 4);
2. the advisor answers the proposal (:class:`~hrljax.core.teacher.BeforeAction`):
   a suggestion, a rejection or nothing, and whether it would accept being questioned;
3. the learner arbitrates (Alg. 1 lines 9-23): execute a_pi, a_h, or nothing (rejection);
4. the environment executes the action; the advisor's subgoals give r_sg (Eqs. 3-4);
5. the advisor answers the outcome (:class:`~hrljax.core.teacher.AfterAction`):
   feedback f_h and possibly a state it sets (Eq. 5);
6. the learner learns: Q from ``(s, a, r_mdp + eta r_sg, s')`` (Alg. 2), A from
   ``(s, a_pi, a_h, a, f_h)`` (Alg. 3);
7. the next state is the human's s_h if they set one, else s' (Alg. 1 lines 29-32); after
   a rejection it is s again.

After the episode the learner's ``end_episode`` runs Alg. 5 (beta), then the evaluation:
each rollout resets the environment and follows ``learner.greedy_act`` (the robot's own
policy without exploration, no new human input, no learning) for at most the horizon. The
evaluated policy is the one after Alg. 5, i.e. the robot as it starts the next episode.
Which policy that is, is the setting ``eval_policy``: ``"shared"`` (default) is Alg. 4 with
epsilon = 0, so advice the robot stored in its advice table A (Alg. 3) is followed with
probability 1 - beta, as it would be in the next episode (the paper evaluates "the policy
learned up to that point", Sec. 4.1.1, without saying whether A is part of it); ``"q"`` is
the greedy policy of Q alone, which asks how much the robot has learned by itself.

The horizon (``env.max_steps``) counts steps of Alg. 1's loop, so a step spent on a
rejection counts (the environment's own action counter does not see it; the episode
ends at the horizon either way).

Per-episode metrics: ``reward`` (the environment's return of the training episode,
without subgoal rewards, so curves with and without subgoals compare), ``eval_reward``
(mean return of the evaluation rollouts, the paper's curves), ``eval_success``,
``steps``, ``advice_given`` (steps with a suggestion or rejection), ``human_rejections``,
``feedback_given`` (non-zero f_h), ``robot_rejections`` (questionings, Alg. 1 line 15),
``rejections_accepted``, ``state_changes`` (Eq. 5), the environment's metrics and the
learner's (``beta``).

Keys: episode e uses ``keys.episode_key(run_key, e)`` and its ENV, LEARNER, ADVISOR,
EPISODE_END (the learner's ``end_episode``) and EVAL streams; step t uses
``keys.step_key(stream, t)``; evaluation rollout i uses ``keys.episode_key(eval_key, i)``
and its ENV and LEARNER streams. Nothing depends on a position in a batch.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax

from hrljax.core import keys
from hrljax.core.errors import SpecError
from hrljax.core.registry import register, require_advisor
from hrljax.core.settings import Choice, Int, Schema
from hrljax.core.teacher import NO_ADVICE, REJECT, AfterAction, BeforeAction, is_teachable
from hrljax.core.tree import tree_where
from hrljax.core.types import MINT_ANSWERS, EpisodeContext, MetricSpec, Transition, Trial

TRIAL_METRICS = (
    MetricSpec("reward", "sum", "environment return of the training episode (no subgoal reward)", "", +1),
    MetricSpec("eval_reward", "episode", "mean return of the robot's policy over the evaluation rollouts", "", +1),
    MetricSpec("eval_success", "episode", "fraction of evaluation rollouts that succeeded", "", +1),
    MetricSpec("steps", "sum", "steps of the training episode (including steps spent on rejections)", "", 0),
    MetricSpec("advice_given", "sum", "steps in which the human suggested or rejected an action", "", 0),
    MetricSpec("human_rejections", "sum", "proposals the human rejected", "", 0),
    MetricSpec("feedback_given", "sum", "steps with non-zero human feedback", "", 0),
    MetricSpec("robot_rejections", "sum", "suggestions the robot questioned (Alg. 1 line 15)", "", 0),
    MetricSpec("rejections_accepted", "sum", "questionings the human accepted", "", 0),
    MetricSpec("state_changes", "sum", "steps after which the human set the state (Eq. 5)", "", 0),
)
LEARNER_HOOKS = ("greedy_act", "resolve", "advise_update", "shaped_reward")


@register
class MintTrial(Trial):
    name = "mint"
    length_settings = ("episodes",)
    uses_advisor = True
    schema = Schema((
        Int("episodes", 200, lo=1, hi=1_000_000, static=True, source="assumption",
            doc="training episodes per run (the paper's curves run to a few hundred for the kitchen)"),
        Int("n_eval", 0, lo=0, hi=100_000, static=True, source="MINT-RL Sec. 4.1.1 / 4.2.2",
            doc="evaluation rollouts after each episode; 0: the environment's paper value "
                "(20 kitchen, 50 sorting)"),
        Choice("eval_policy", "shared", ("shared", "q"), static=True, keyed=False,
               source="reading of MINT-RL Sec. 4.1.1",
               doc="evaluated policy: Alg. 4 with the stored advice A (shared) or Q alone (q)"),
    ))
    summary = "MINT-RL protocol: interactive episodes, greedy evaluation after each (Alg. 1)"

    def metric_specs(self, env, learner):
        return TRIAL_METRICS + tuple(env.metrics) + tuple(learner.metrics)

    def eval_count(self, env) -> int:
        n = int(self.static["n_eval"])
        return n if n > 0 else int(getattr(env, "eval_rollouts", 20))

    def make(self, env, learner, advisor=None, return_state=False):
        missing = [h for h in LEARNER_HOOKS if not callable(getattr(learner, h, None))]
        if missing:
            raise SpecError(f"trial 'mint' needs a learner with MINT-RL's hooks ({', '.join(missing)} missing): "
                            f"learner {learner.name!r} lacks them; use learner.name = 'mint'")
        if not is_teachable(env):
            raise SpecError(f"trial 'mint' needs an environment a simulated human can see "
                            f"(teacher_view, subgoal_flags, set_state): env {env.name!r} is not one")
        if advisor is None:
            from hrljax.advisors.oracle import Oracle  # a silent human: every channel off

            advisor, default_ap = Oracle(), Oracle.schema.defaults()
            silent = {s.name: jnp.asarray(s.to_leaf(default_ap[s.name])) for s in Oracle.schema if not s.static}
        else:
            require_advisor(advisor, MINT_ANSWERS, "trial 'mint'")
            silent = None
        n_episodes, n_eval, horizon = int(self.static["episodes"]), self.eval_count(env), env.max_steps
        use_advice = self.static["eval_policy"] == "shared"
        env_metrics = tuple(env.metrics)

        def run_episode(run_key, ls, astate, e, ep, lp, ap):
            ekey = keys.episode_key(run_key, e)
            env_key = keys.stream(ekey, keys.ENV)
            l_key, a_key = keys.stream(ekey, keys.LEARNER), keys.stream(ekey, keys.ADVISOR)
            ctx = EpisodeContext(e, n_episodes)
            ls = learner.begin_episode(l_key, ls, ctx, lp)
            obs, es = env.reset(env_key, ep)
            zero = jnp.float32(0.0)
            sums = {m.name: zero for m in TRIAL_METRICS if m.agg == "sum"}
            sums.update({m.name: zero for m in env_metrics if m.agg == "sum"})
            lasts = {m.name: zero for m in env_metrics if m.agg == "last"}

            def step(carry, t):
                es, obs, ls, astate, active, sums, lasts = carry
                k_act, k_resolve = jax.random.split(keys.step_key(l_key, t))
                k_before, k_after = jax.random.split(keys.step_key(a_key, t))
                mask = env.action_mask(es, ep)
                view = env.teacher_view(es, ep)
                a_pi, _ = learner.act(k_act, ls, obs, mask, lp)  # Alg. 1 line 6
                advice, astate = advisor.advise(k_before, astate, BeforeAction(obs, a_pi, mask, view), ap)  # line 8
                res = learner.resolve(k_resolve, ls, obs, mask, a_pi, advice.action, advice.accepts, lp)
                a = res.action
                nobs, nes, r, terminal, info = env.step(keys.env_step_key(env_key, t), es, a, ep)  # line 24
                r_sg = advisor.subgoal_reward(env.subgoal_flags(es, ep), env.subgoal_flags(nes, ep), ap)
                response, astate = advisor.advise(
                    k_after, astate, AfterAction(obs, a, mask, view, r, r_sg, terminal), ap)  # line 26
                executed = active & res.executed
                feedback = jnp.where(res.executed, response.feedback, 0.0)
                nmask = env.action_mask(nes, ep)
                # next_action / next_greedy are for trace learners; MINT's Q-learning is one-step
                tr = Transition(obs, a, learner.shaped_reward(r, r_sg, lp), nobs, terminal, info["truncated"],
                                a, jnp.bool_(True), nmask, executed)
                ls = learner.update(ls, tr, lp)  # line 27
                ls = learner.advise_update(ls, obs, a_pi, advice.action, a, feedback, active)  # line 28
                modify = executed & ~terminal & (response.new_state >= 0)  # Eq. 5, lines 29-32
                nes = tree_where(modify, env.set_state(nes, response.new_state, ep), nes)
                nobs = jnp.where(modify, response.new_state, nobs)
                gate, egate = active.astype(jnp.float32), executed.astype(jnp.float32)
                counts = {
                    "reward": egate * r,
                    "steps": gate,
                    "advice_given": gate * (advice.action != NO_ADVICE),
                    "human_rejections": gate * (advice.action == REJECT),
                    "feedback_given": egate * (feedback != 0.0),
                    "robot_rejections": gate * res.questioned,
                    "rejections_accepted": gate * (res.questioned & advice.accepts),
                    "state_changes": modify.astype(jnp.float32),
                }
                sums = {k: v + (counts[k] if k in counts else egate * info[k]) for k, v in sums.items()}
                lasts = {k: jnp.where(executed, info[k], v) for k, v in lasts.items()}
                es = tree_where(executed, nes, es)
                obs = jnp.where(executed, nobs, obs)
                active = active & ~(executed & (terminal | info["truncated"]))
                return (es, obs, ls, astate, active, sums, lasts), None

            carry0 = (es, obs, ls, astate, jnp.bool_(True), sums, lasts)
            (_, _, ls, astate, _, sums, lasts), _ = lax.scan(step, carry0, jnp.arange(horizon))
            metrics = {**sums, **lasts}
            ls, extra = learner.end_episode(keys.stream(ekey, keys.EPISODE_END), ls, ctx, metrics, lp)  # Alg. 1 line 33
            ev_reward, ev_success = evaluate(keys.stream(ekey, keys.EVAL), ls, ep, lp)
            return ls, astate, {**metrics, **extra, "eval_reward": ev_reward, "eval_success": ev_success}

        def evaluate(eval_key, ls, ep, lp):
            def rollout(i):
                rkey = keys.episode_key(eval_key, i)
                env_key, pol_key = keys.stream(rkey, keys.ENV), keys.stream(rkey, keys.LEARNER)
                obs, es = env.reset(env_key, ep)

                def step(carry, t):
                    es, obs, active, ret, success = carry
                    mask = env.action_mask(es, ep)
                    a, _ = learner.greedy_act(keys.step_key(pol_key, t), ls, obs, mask, lp, use_advice=use_advice)
                    nobs, nes, r, terminal, info = env.step(keys.env_step_key(env_key, t), es, a, ep)
                    ret = ret + jnp.where(active, r, 0.0)
                    success = jnp.where(active, info["success"], success)
                    es = tree_where(active, nes, es)
                    obs = jnp.where(active, nobs, obs)
                    active = active & ~(terminal | info["truncated"])
                    return (es, obs, active, ret, success), None

                carry0 = (es, obs, jnp.bool_(True), jnp.float32(0.0), jnp.float32(0.0))
                (_, _, _, ret, success), _ = lax.scan(step, carry0, jnp.arange(horizon))
                return ret, success

            rets, successes = jax.vmap(rollout)(jnp.arange(n_eval))
            return jnp.mean(rets), jnp.mean(successes)

        def trial(run_key, params):
            ep, lp = params["env"], params["learner"]
            ap = silent if silent is not None else params["advisor"]
            ls = learner.init(keys.stream(run_key, keys.INIT), env.spec, lp)
            astate = advisor.init(keys.stream(run_key, keys.ADVISOR), ap)

            def body(carry, e):
                ls, astate = carry
                ls, astate, metrics = run_episode(run_key, ls, astate, e, ep, lp, ap)
                return (ls, astate), metrics

            (ls, _), metrics = lax.scan(body, (ls, astate), jnp.arange(n_episodes))
            metrics = {k: v.astype(jnp.float32) for k, v in metrics.items()}
            return (metrics, ls) if return_state else metrics

        return trial

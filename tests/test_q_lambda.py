"""Q(lambda) against the independent dense NumPy reference, step by step."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from hrljax.core.types import EnvSpec, EpisodeContext, Transition
from hrljax.learners.q_lambda import QLambda, auto_trace_capacity
from hrljax.learners.tabular import epsilon_greedy
from hrljax.reference.q_lambda_numpy import QLambdaNumpy

# A hand-made 4-state, 3-action MDP: state 3 allows only actions 0 and 2.
S, A = 4, 3
MASKS = np.array([[1, 1, 1], [1, 1, 1], [1, 1, 1], [1, 0, 1]], bool)


def scripted_episodes(rng, n_episodes=6, length=12):
    """Random (s, a, r, s', terminal, a') sequences that revisit pairs often."""
    episodes = []
    for _ in range(n_episodes):
        steps, s = [], 0
        a = int(rng.choice(np.flatnonzero(MASKS[s])))
        for t in range(length):
            s2 = int(rng.integers(S))
            terminal = bool(t == length - 1 and rng.random() < 0.5)
            r = float(rng.choice([0.0, 1.0, -0.5, 2.0]))
            a2 = int(rng.choice(np.flatnonzero(MASKS[s2])))
            steps.append((s, a, r, s2, terminal, a2))
            s, a = s2, a2
        episodes.append(steps)
    return episodes


def hp(alpha=0.3, gamma=0.9, lam=0.8):
    return {"alpha": jnp.float32(alpha), "gamma": jnp.float32(gamma), "lambda": jnp.float32(lam),
            "epsilon": jnp.float32(0.1), "greedy_last": jnp.int32(0), "q_init": jnp.float32(0.0)}


@pytest.mark.parametrize("capacity", [0, 12])
def test_update_matches_numpy_step_by_step(capacity):
    rng = np.random.default_rng(0)
    alpha, gamma, lam = 0.3, 0.9, 0.8
    static = QLambda.resolve_static({"trace_capacity": capacity}, {"gamma": [gamma], "lambda": [lam]})
    learner = QLambda(static)
    params = hp(alpha, gamma, lam)
    ls = learner.init(None, EnvSpec(S, A), params)
    ref = QLambdaNumpy(S, A, alpha, gamma, lam)
    update = jax.jit(learner.update)
    cuts = 0
    for e, steps in enumerate(scripted_episodes(rng)):
        ls = learner.begin_episode(None, ls, EpisodeContext(jnp.int32(e), 100), params)
        ref.begin_episode()
        for s, a, r, s2, terminal, a2 in steps:
            greedy = ref.is_greedy(s2, a2, MASKS[s2])
            cuts += not greedy
            tr = Transition(jnp.int32(s), jnp.int32(a), jnp.float32(r), jnp.int32(s2), jnp.bool_(terminal),
                            jnp.bool_(False), jnp.int32(a2), jnp.bool_(greedy), jnp.asarray(MASKS[s2]), jnp.bool_(True))
            ls = update(ls, tr, params)
            ref.update(s, a, r, s2, terminal, a2, MASKS[s2])
            np.testing.assert_allclose(np.asarray(ls.q), ref.Q, rtol=2e-5, atol=1e-6)
    assert cuts > 5, "the script must exercise Watkins' trace cut"


def test_invalid_transition_is_a_no_op():
    learner = QLambda({"trace_capacity": 8})
    params = hp()
    ls = learner.init(None, EnvSpec(S, A), params)
    ls = ls.replace(q=jnp.arange(S * A, dtype=jnp.float32).reshape(S, A))
    tr = Transition(jnp.int32(1), jnp.int32(2), jnp.float32(5.0), jnp.int32(0), jnp.bool_(False),
                    jnp.bool_(False), jnp.int32(0), jnp.bool_(True), jnp.ones(A, bool), jnp.bool_(False))
    out = learner.update(ls, tr, params)
    np.testing.assert_array_equal(np.asarray(out.q), np.asarray(ls.q))
    np.testing.assert_array_equal(np.asarray(out.trace_w), np.asarray(ls.trace_w))


def test_terminal_step_does_not_bootstrap():
    learner = QLambda({"trace_capacity": 8})
    params = hp(alpha=0.5, gamma=0.9, lam=0.0)
    ls = learner.init(None, EnvSpec(S, A), params)
    ls = ls.replace(q=ls.q.at[2].set(10.0))
    tr = Transition(jnp.int32(0), jnp.int32(1), jnp.float32(1.0), jnp.int32(2), jnp.bool_(True),
                    jnp.bool_(False), jnp.int32(0), jnp.bool_(True), jnp.ones(A, bool), jnp.bool_(True))
    out = learner.update(ls, tr, params)
    assert float(out.q[0, 1]) == pytest.approx(0.5)  # alpha * (r - 0), no gamma * 10


def test_auto_capacity_bounds_the_evicted_weight():
    for decay in (0.1, 0.45, 0.81, 0.95):
        k = auto_trace_capacity(decay)
        assert decay ** (k - 1) <= 1e-7 or k == 256
    assert auto_trace_capacity(1.0) == 256


def test_epsilon_greedy_follows_footnote_5():
    """With probability epsilon a *non-best* legal action, uniformly; else a best one."""
    q_row = jnp.array([1.0, 3.0, 3.0, 0.0, 2.0])
    mask = jnp.array([True, True, True, False, True])
    keys = jax.random.split(jax.random.key(7), 40_000)
    actions, greedy = jax.jit(jax.vmap(lambda k: epsilon_greedy(k, q_row, mask, 0.2)))(keys)
    counts = np.bincount(np.asarray(actions), minlength=5)
    assert counts[3] == 0  # never an illegal action
    n = len(keys)
    expected = np.array([0.2 / 2, 0.4, 0.4, 0.0, 0.2 / 2]) * n
    chi2 = stats.chisquare(counts[[0, 1, 2, 4]], expected[[0, 1, 2, 4]])
    assert chi2.pvalue > 1e-3
    np.testing.assert_array_equal(np.asarray(greedy), np.isin(np.asarray(actions), [1, 2]))

"""The linguistic advisor family: each kind and knob, as a vmapped axis, and bad inputs."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from hrljax.advisors import linguistic as ling
from hrljax.advisors.linguistic import AdviceContext, LinguisticAdvisor
from hrljax.core import keys, registry
from hrljax.core.errors import SpecError

ADVISOR = LinguisticAdvisor({})
CTX = AdviceContext(jnp.int32(11), jnp.float32(0.2), jnp.float32(0.6), jnp.float32(3.0))
OPTIONS = {"sig_dec": 0, "slight_dec": 1, "keep": 2, "slight_inc": 3, "sig_inc": 4}


def aparams(**overrides):
    values = ADVISOR.schema.defaults()
    for name, value in overrides.items():
        values[name] = ADVISOR.schema[name].check(value, f"advisor.{name}")
    return {s.name: jnp.asarray(s.to_leaf(values[s.name])) for s in ADVISOR.schema if not s.static}


N_DRAWS = 20_000
_first_requests = jax.jit(jax.vmap(ADVISOR.advise, in_axes=(0, None, None, None)))


def many(n, **overrides):
    """``n`` independent first requests (fresh state, one advisor key each)."""
    ks = jax.random.split(jax.random.key(3), N_DRAWS)  # one compiled program for every call
    ap = aparams(**overrides)
    advice, _ = _first_requests(ks, ADVISOR.init(jax.random.key(0), ap), CTX, ap)
    return np.asarray(advice)[:n]


def sequence(n, **overrides):
    """``n`` successive requests to one advisor (state carried)."""
    ap = aparams(**overrides)

    def body(state, i):
        k = keys.stream(keys.episode_key(jax.random.key(5), i), keys.ADVISOR)
        advice, state = ADVISOR.advise(k, state, CTX, ap)
        return state, (advice, state.requests)

    _, (advice, counts) = jax.lax.scan(body, ADVISOR.init(jax.random.key(0), ap), jnp.arange(n))
    return np.asarray(advice), np.asarray(counts)


def test_expert_is_the_strategy_of_section_5():
    o = OPTIONS
    # rows Centre, Swing; columns X, Y, Z (Sec. 5 items 2, 1, 3)
    want = [[o["slight_inc"], o["slight_dec"], o["sig_inc"]],
            [o["keep"], o["sig_inc"], o["sig_dec"]]]
    np.testing.assert_array_equal(many(50, kind="expert"), np.broadcast_to(want, (50, 2, 3)))


def test_adversarial_prefers_z():
    o = OPTIONS
    want = [[o["slight_inc"], o["sig_inc"], o["slight_dec"]],
            [o["keep"], o["sig_dec"], o["sig_inc"]]]  # Z swings pushed up, Y swings down
    np.testing.assert_array_equal(many(50, kind="adversarial"), np.broadcast_to(want, (50, 2, 3)))


def test_keep_answers_keep_everywhere():
    assert np.all(many(200, kind="keep") == ling.KEEP)


def test_random_is_uniform_and_independent():
    advice = many(20_000, kind="random").reshape(-1, 6)
    for j in range(6):
        counts = np.bincount(advice[:, j], minlength=5)
        assert stats.chisquare(counts).pvalue > 1e-4, (j, counts)
    same = np.mean(advice[:, 0] == advice[:, 4])
    assert abs(same - 0.2) < 0.02  # two commands agree by chance only


def test_noisy_expert_replaces_each_command_with_probability_p():
    p, n = 0.3, 20_000
    advice = many(n, kind="expert", noise=p)
    differs = advice != ling.EXPERT_GRID
    # replaced by a uniform option, which differs from the expert's with probability 4/5
    assert stats.binomtest(int(differs.sum()), differs.size, p * 4 / 5).pvalue > 1e-4
    # a replaced command is uniform over the four other options
    changed = advice[:, 1, 1][differs[:, 1, 1]]  # Swing Y, expert option 4
    counts = np.bincount(changed, minlength=5)[:4]
    assert stats.chisquare(counts).pvalue > 1e-4
    assert np.all(many(100, kind="expert", noise=0.0) == ling.EXPERT_GRID)


def test_lazy_advisor_answers_with_probability_q():
    q, n = 0.4, 10_000
    advice = many(n, kind="expert", answer_prob=q)
    answered = np.any(advice != ling.KEEP, axis=(1, 2))
    assert stats.binomtest(int(answered.sum()), n, q).pvalue > 1e-4
    np.testing.assert_array_equal(advice[answered], np.broadcast_to(ling.EXPERT_GRID, (answered.sum(), 2, 3)))
    assert np.all(advice[~answered] == ling.KEEP)


def test_explorative_first_requests_then_expert():
    advice, counts = sequence(12, kind="expert", explore_requests=3)
    np.testing.assert_array_equal(counts, np.arange(1, 13))
    first = advice[:3].reshape(3, 6)
    assert all(not np.array_equal(a, ling.EXPERT_GRID.reshape(6)) for a in first)  # 5^-6 to fail by chance
    np.testing.assert_array_equal(advice[3:], np.broadcast_to(ling.EXPERT_GRID, (9, 2, 3)))
    # explorative options are drawn uniformly across requests
    many_first = many(10_000, kind="expert", explore_requests=1).reshape(-1)
    assert stats.chisquare(np.bincount(many_first, minlength=5)).pvalue > 1e-4


def test_same_key_same_advice_and_different_keys_differ():
    ap = aparams(kind="random")
    st = ADVISOR.init(jax.random.key(0), ap)
    a1, _ = ADVISOR.advise(jax.random.key(9), st, CTX, ap)
    a2, _ = ADVISOR.advise(jax.random.key(9), st, CTX, ap)
    a3, _ = ADVISOR.advise(jax.random.key(10), st, CTX, ap)
    np.testing.assert_array_equal(np.asarray(a1), np.asarray(a2))
    assert not np.array_equal(np.asarray(a1), np.asarray(a3))


CELLS = [
    {"kind": "expert"}, {"kind": "adversarial"}, {"kind": "random"}, {"kind": "keep"},
    {"kind": "expert", "noise": 0.5}, {"kind": "expert", "answer_prob": 0.3},
    {"kind": "adversarial", "explore_requests": 2, "noise": 0.1},
]


def test_kind_as_a_vmapped_axis_equals_each_alone():
    cells = [aparams(**c) for c in CELLS]
    batch = jax.tree.map(lambda *xs: jnp.stack(xs), *cells)

    def run(ap):
        def body(state, i):
            k = keys.stream(keys.episode_key(jax.random.key(1), i), keys.ADVISOR)
            advice, state = ADVISOR.advise(k, state, CTX, ap)
            return state, advice

        return jax.lax.scan(body, ADVISOR.init(jax.random.key(0), ap), jnp.arange(6))[1]

    together = np.asarray(jax.jit(jax.vmap(run))(batch))
    alone = jax.jit(run)
    for i, ap in enumerate(cells):
        np.testing.assert_array_equal(np.asarray(alone(ap)), together[i], err_msg=str(CELLS[i]))
    assert len({t.tobytes() for t in together}) == len(CELLS)


def test_registered_and_bad_settings_are_spec_errors():
    assert registry.lookup("advisor", "linguistic") is LinguisticAdvisor
    assert registry.lookup("learner", "cq_lambda").name == "cq_lambda"
    with pytest.raises(SpecError, match="did you mean 'expert'"):
        ADVISOR.schema["kind"].check("expret", "advisor.kind")
    with pytest.raises(SpecError, match="advisor.noise"):
        ADVISOR.schema["noise"].check(1.5, "advisor.noise")
    with pytest.raises(SpecError, match="advisor.answer_prob"):
        ADVISOR.schema["answer_prob"].check(-0.1, "advisor.answer_prob")
    with pytest.raises(SpecError, match="explore_requests"):
        ADVISOR.schema["explore_requests"].check(2.5, "advisor.explore_requests")

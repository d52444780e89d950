"""IT_bf and Fuzzy ART against the independent NumPy reference, step by step; the lifelong
trial's batch invariance, determinism and bad-input errors; the punisher's channels."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrljax.advisors.punisher import Conduct, Punisher
from hrljax.core.errors import SpecError
from hrljax.envs.wall_follow import WallFollow
from hrljax.learners import fuzzy_art
from hrljax.learners.itbf import Itbf, tbf_of
from hrljax.reference.itbf_numpy import FuzzyArt, ItbfReference
from hrljax.trials.lifelong import LifelongTrial
from tests.helpers import assert_bad_settings_named, cli_run_small


def clustered_inputs(rng, n, dim, centres=4, spread=0.08):
    c = rng.uniform(0.1, 0.9, (centres, dim))
    return np.clip(c[rng.integers(0, centres, n)] + rng.normal(0, spread, (n, dim)), 0, 1).astype(np.float32)


def test_fuzzy_art_matches_the_reference_input_by_input():
    rng = np.random.default_rng(0)
    xs = clustered_inputs(rng, 300, 6, centres=20)
    ref = FuzzyArt(capacity=12, rho=0.95, beta=0.1)
    net = fuzzy_art.empty(12, 12)
    learn = jax.jit(fuzzy_art.learn)
    created_any = overflow_any = 0
    for x in xs:
        step = learn(net, fuzzy_art.complement_code(jnp.asarray(x)), 0.95, 0.1)
        before = ref.overflow
        s, created = ref.present(x)
        assert (int(step.state), bool(step.created)) == (s, created)
        assert bool(step.overflow) == (ref.overflow > before)
        net = step.net
        created_any += created
        overflow_any += bool(step.overflow)
    assert int(net.n) == len(ref.w) == 12 and created_any == 12 and overflow_any > 0  # the test reaches capacity
    np.testing.assert_allclose(np.asarray(net.w), np.stack(ref.w), atol=1e-5)
    np.testing.assert_allclose(np.asarray(net.norm), np.stack(ref.w).sum(1), rtol=1e-5)


def test_tbf_is_eq_3():
    assert float(tbf_of(jnp.float32(-0.8), 0.25)) == pytest.approx(-50 * 0.25 * np.log(0.8), rel=1e-6)  # 2.79 s


STATIC = {"n_decision": 3, "n_observation": 2, "max_states": 10, "experience_size": 4}


def run_both(steps, p_punish, hp_over, seed=0):
    """The JAX learner and the reference over the same inputs, punishments and draws."""
    learner = Itbf(STATIC)
    hp = learner.schema.leaves(**{"transfer_every": 2, "vigilance_lo": 0.8, "vigilance_hi": 0.9, **hp_over})
    dt, A = 0.3, 5
    rng = np.random.default_rng(seed)
    xs = clustered_inputs(rng, steps, 5, centres=6, spread=0.1)
    punished = rng.random(steps) < p_punish
    key = jax.random.key(seed)
    ls = learner.init(key, None, hp, 5)
    ref = ItbfReference(3, 2, 10, 4, np.asarray(ls.rho), {k: np.asarray(v).item() for k, v in hp.items()}, dt, A)
    act, reinforce = jax.jit(lambda k, s, x: learner.act(k, s, x, dt, hp, A)), \
        jax.jit(lambda k, s, r: learner.reinforce(k, s, r, dt, hp))
    for t in range(steps):
        k_act, k_rein = jax.random.fold_in(key, 2 * t + 1), jax.random.fold_in(key, 2 * t + 2)
        k_int, k_q = jax.random.split(k_act)  # the learner's own draws, handed to the reference
        ends = np.asarray(jax.random.randint(k_int, (5, 2), 0, A))
        q_new = np.asarray(jax.random.uniform(k_q, (5,), jnp.float32, hp["q_init_lo"], hp["q_init_hi"]))
        rho_new = float(jax.random.uniform(k_rein, (), jnp.float32, hp["vigilance_lo"], hp["vigilance_hi"]))
        ls, a, u = act(k_act, ls, jnp.asarray(xs[t]))
        a_ref, u_ref = ref.act(xs[t], ends, q_new)
        assert int(a) == a_ref, f"step {t}"
        assert float(u) == pytest.approx(u_ref, rel=1e-4), f"step {t}"
        ls = reinforce(k_rein, ls, jnp.bool_(punished[t]))
        ref.reinforce(bool(punished[t]), rho_new)
        assert int(ls.m) == len(ref.items)
        assert list(np.asarray(ls.decision)) == ref.decision
        for lr in range(5):
            n = len(ref.nets[lr].w)
            assert int(ls.n[lr]) == n
            np.testing.assert_allclose(np.asarray(ls.q[lr, :n]), [ref.q[lr][s] for s in range(n)], atol=2e-6,
                                       err_msg=f"step {t} policy {lr}")
            assert list(np.asarray(ls.lo[lr, :n])) == [ref.lo[lr][s] for s in range(n)]
            assert list(np.asarray(ls.hi[lr, :n])) == [ref.hi[lr][s] for s in range(n)]
    return ls, ref


def test_itbf_matches_the_reference_step_by_step():
    """Both cases of the algorithm (step 8 with a full experience set, step 9 after a
    punishment) and the pool transfers, 150 control steps."""
    ls, ref = run_both(150, 0.12, {})
    assert ref.transfers >= 2 and int(ls.transfers) == ref.transfers
    assert np.any(np.asarray(ls.q) > -0.95)  # step 8 raised some values above the initial range


@pytest.mark.parametrize("reading", [{"evaluate_observers": False}, {"bootstrap": "own"}])
def test_itbf_other_readings_match_too(reading):
    ls, ref = run_both(80, 0.1, reading, seed=1)
    assert int(ls.transfers) == ref.transfers


def test_vigilance_range_must_be_ordered():
    with pytest.raises(SpecError, match="learner.vigilance_lo = 0.9 is above learner.vigilance_hi = 0.8"):
        Itbf.resolve_static({}, {"vigilance_lo": [0.5, 0.9], "vigilance_hi": [0.6, 0.8],
                                 "q_init_lo": [-1.0, -1.0], "q_init_hi": [-0.9, -0.9]})


def test_the_punisher_channels():
    adv = Punisher()
    z = jnp.float32(0.0)
    wrong = Conduct(jnp.float32(0.5), z, jnp.bool_(False), jnp.float32(0.5), z)  # 0.5 m off the path
    right = Conduct(jnp.float32(0.1), jnp.float32(0.2), jnp.bool_(False), jnp.float32(-0.1), z)
    bump = Conduct(jnp.float32(0.1), jnp.float32(0.2), jnp.bool_(True), jnp.float32(-0.1), z)
    drifting = Conduct(jnp.float32(0.1), jnp.float32(0.5), jnp.bool_(False), jnp.float32(-0.1), jnp.float32(-0.07))
    keys = jax.random.split(jax.random.key(0), 4000)

    def rate(conduct, **ap):
        p = adv.schema.leaves(**ap)
        return float(jnp.mean(jax.vmap(lambda k: adv.advise(k, (), conduct, p)[0])(keys)))

    assert rate(wrong, p_punish=0.7) == pytest.approx(0.7, abs=0.03)
    assert rate(right, p_punish=1.0) == 0.0
    assert rate(right, p_false=0.2) == pytest.approx(0.2, abs=0.03)
    assert rate(bump, p_punish=1.0) == 1.0 and rate(bump, p_punish=1.0, punish_bumps=False) == 0.0
    assert rate(right, p_punish=1.0, adversarial=True) == 1.0 and rate(wrong, adversarial=True) == 0.0
    # drifting to the wall at 7 cm/s from 0.1 m inside: off the 0.4 m lane in 5 s, not in 3 s
    assert rate(drifting, p_punish=1.0) == 0.0
    assert rate(drifting, p_punish=1.0, anticipation_s=3.0) == 0.0
    assert rate(drifting, p_punish=1.0, anticipation_s=5.0) == 1.0
    # a fair observer's yardstick (the trial's errors) is the default human's, whatever this one's
    for conduct, fair in ((wrong, True), (right, False), (bump, True), (drifting, False)):
        assert bool(adv.error(conduct)) is fair
        for ap in ({"anticipation_s": 5.0}, {"tolerance_m": 0.05}, {"punish_bumps": False}, {"adversarial": True}):
            assert bool(adv.error(conduct)) is fair  # (error takes no settings: the same for every human)
            assert bool(adv.wrong(conduct, adv.schema.leaves(**ap))) is (
                (conduct is drifting and "anticipation_s" in ap) or (conduct is not bump and "tolerance_m" in ap)
                or (fair and not (conduct is bump and "punish_bumps" in ap)))


def small_trial():
    env = WallFollow({"laser_beams": 15})
    learner = Itbf({"n_decision": 4, "n_observation": 2, "max_states": 24})
    adv, trial = Punisher(), LifelongTrial({"laps": 2, "unseen_laps": 1})
    params = {"env": env.schema.leaves(), "learner": learner.schema.leaves(), "advisor": adv.schema.leaves(),
              "trial": trial.schema.leaves()}
    return trial.make(env, learner, adv), params


def test_lifelong_trial_is_batch_invariant_and_deterministic():
    """Run 1 of three equals itself in a batch of two and in a shuffled batch, bit for bit, and
    a rerun is identical. Outside ``vmap`` (or in a batch of one, where XLA drops the batch
    dimension) XLA compiles the robot's motion as other code and a run agrees to float
    rounding only: every count the same, the lap's mean deviation within 1e-5 (the runner
    always runs padded batches, so no result depends on this)."""
    fn, params = small_trial()
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(7), i))(jnp.arange(3))
    batched = jax.jit(jax.vmap(fn, in_axes=(0, None)))
    batch = batched(keys, params)
    again = batched(keys, params)
    for ks, i in ((keys[1:3], 0), (keys[jnp.array([2, 0, 1])], 2)):
        out = batched(ks, params)
        for name, v in batch.items():
            np.testing.assert_array_equal(np.asarray(out[name][i]), np.asarray(v[1]), err_msg=name)
    alone = jax.jit(fn)(keys[1], params)
    for name, v in batch.items():
        np.testing.assert_array_equal(np.asarray(v), np.asarray(again[name]), err_msg=name)
        np.testing.assert_allclose(np.asarray(alone[name]), np.asarray(v[1]), rtol=1e-5, err_msg=name)
    for name in ("punishments", "errors", "judged_wrong", "bumps", "steps", "completed"):  # counts: exactly
        np.testing.assert_array_equal(np.asarray(alone[name]), np.asarray(batch[name][1]), err_msg=name)
    m = jax.tree.map(np.asarray, batch)
    assert m["punishments"].shape == (3, 3) and np.all(m["completed"] == 1)
    np.testing.assert_array_equal(m["unseen"][0], [0, 0, 1])
    # the per-lap bookkeeping: clean laps among the training laps only, first-lap shares
    later = m["punishments"][:, 0] + m["punishments"][:, 1]
    np.testing.assert_array_equal(m["clean_from_here"][:, 0], later == 0)
    np.testing.assert_array_equal(m["clean_from_here"][:, 1], m["punishments"][:, 1] == 0)
    np.testing.assert_array_equal(m["clean_from_here"][:, 2], 0)
    np.testing.assert_array_equal(m["punishments_first"][:, 1:], 0)
    assert np.all(m["punishments"] <= m["errors"])  # p_false = 0: no punishment without an error


def test_a_lap_the_budget_cut_short_is_not_clean():
    # 8 training laps and 1 unseen; the step budget stops the robot during lap 3 (index 2)
    pun = np.array([20, 15, 9, 0, 0, 0, 0, 0, 0], np.float32)
    sums = {n: jnp.zeros(9) for n in ("errors", "judged_wrong", "bumps", "deviation", "predicted_tbf_s")}
    sums.update(punishments=jnp.asarray(pun), steps=jnp.asarray([90, 80, 40, 0, 0, 0, 0, 0, 0], jnp.float32))
    completed = jnp.asarray([1, 1, 0, 0, 0, 0, 0, 0, 0], bool)
    m = LifelongTrial.lap_metrics(sums, completed, 0.3, 8)
    np.testing.assert_array_equal(np.asarray(m["clean_from_here"]), 0)
    # the same sums with every lap completed: clean from lap 4 (index 3) on, training laps only
    m = LifelongTrial.lap_metrics(sums, jnp.ones(9, bool), 0.3, 8)
    np.testing.assert_array_equal(np.asarray(m["clean_from_here"]), [0, 0, 0, 1, 1, 1, 1, 1, 0])


def test_errors_are_a_fair_observers_whoever_teaches():
    """From a user walkthrough: 'errors' was counted by the condition's own human, so an
    anticipating one (who calls a drift wrong before it leaves the lane) made its robot look
    as bad as the attentive one's while bumping less. Now errors are the default human's
    judgement for every human, and judged_wrong this human's own."""
    fn, params = small_trial()
    key = jax.random.key(5)
    default = jax.tree.map(np.asarray, jax.jit(fn)(key, params))
    np.testing.assert_array_equal(default["errors"], default["judged_wrong"])  # the default human is the yardstick
    anticipating = jax.tree.map(np.asarray, jax.jit(fn)(key, dict(params, advisor=Punisher().schema.leaves(
        anticipation_s=3.0))))
    assert np.all(anticipating["judged_wrong"] >= anticipating["errors"])
    assert anticipating["judged_wrong"].sum() > anticipating["errors"].sum()
    assert np.all(anticipating["punishments"] <= anticipating["judged_wrong"])  # p_false = 0: it presses only on those


def test_a_silent_human_gives_no_punishments_and_errors_still_count():
    fn, params = small_trial()
    params = dict(params, advisor=Punisher().schema.leaves(p_punish=0.0))
    m = jax.tree.map(np.asarray, jax.jit(fn)(jax.random.key(3), params))
    assert np.all(m["punishments"] == 0) and m["errors"].sum() > 0


def test_lifelong_trial_refuses_other_components():
    from hrljax.learners.q_lambda import QLambda

    env, trial = WallFollow({"laser_beams": 15}), LifelongTrial({})
    with pytest.raises(SpecError, match="use learner.name = 'itbf'"):
        trial.make(env, QLambda({}), Punisher())
    with pytest.raises(SpecError, match="advisor.name = 'punisher'"):
        trial.make(env, Itbf({}), None)


def test_trace_is_the_same_run_and_draws(tmp_path, monkeypatch):
    """The trace (for the trajectory figure) replays the run's own periods: its punishments
    per lap are the run's; the environment draws it as a PNG with both maps, where the human
    put the robot back, and arrowheads in its direction of travel."""
    env = WallFollow({"laser_beams": 15})
    learner = Itbf({"n_decision": 4, "n_observation": 2, "max_states": 24})
    adv, trial = Punisher(), LifelongTrial({"laps": 1, "unseen_laps": 1})
    params = {"env": env.schema.leaves(), "learner": learner.schema.leaves(), "advisor": adv.schema.leaves(),
              "trial": trial.schema.leaves()}
    key = jax.random.key(5)
    m = jax.jit(trial.make(env, learner, adv))(key, params)
    rec = jax.tree.map(np.asarray, jax.jit(trial.make(env, learner, adv, trace_steps=4000))(key, params))
    live = rec["live"]
    assert live.sum() == m["steps"].sum() and not live[-1]  # the whole run, and then nothing
    # in segments (what the figure runs, so that Ctrl-C stops it between them): the same
    # records (the robot's position to float rounding: XLA compiles a scan of another length
    # as other code), and no segment after the one in which the run ended
    trace = trial.make(env, learner, adv, trace_steps=4000)
    parts = trace.segments(key, params, every=333)
    n = len(parts["live"])
    assert n < 4000 and n == 333 * (int(live.sum()) // 333 + 1) and not parts["live"][-1]
    for name, v in parts.items():
        if v.dtype.kind == "f":
            np.testing.assert_allclose(v, rec[name][:n], rtol=1e-5, atol=1e-6, err_msg=name)
        else:
            np.testing.assert_array_equal(v, rec[name][:n], err_msg=name)
    for lap in (0, 1):
        assert rec["punished"][live & (rec["lap"] == lap)].sum() == m["punishments"][lap]
    from hrljax.envs.wall_follow import put_back

    for on_map in (0, 1):  # each punishment the run goes on from has its put-back point: the next step on that map
        here, pun = (rec["unseen"] == on_map) & live, rec["punished"] & live
        frm, to = put_back(here, pun)
        last = np.flatnonzero(here)[-1]
        assert len(frm) == pun[here].sum() - pun[last] and np.all(here[to]) and np.all(to > frm)
        assert np.all([not here[f + 1:t].any() for f, t in zip(frm, to)])
    from matplotlib.figure import Figure

    drawn = {}
    save = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **kw: (drawn.update(
        labels=[t.get_text() for ax in fig.axes for t in ax.get_legend().get_texts()],
        arrows=sum(len(ax.texts) for ax in fig.axes)), save(fig, *a, **kw)))
    env.draw_run(tmp_path / "run.png", rec, params["env"], title="test")
    assert (tmp_path / "run.png").stat().st_size > 10_000
    assert "put back by the human (dotted: carried)" in drawn["labels"] and "punished" in drawn["labels"]
    assert drawn["arrows"] > 10  # arrowheads along the path: which way the robot drove


def test_the_experiment_runs_end_to_end_from_the_command_line(tmp_path, monkeypatch):
    """itbf_wall_following, shrunk (15 beams, a small ensemble, one lap of each map) and swept
    over a setting: the table with the paper's numbers, the per-lap figures and the
    trajectory figure, drawn for the first of the two cells its ``where = {}`` now selects
    (a grid made the experiment refuse to run: "it must select exactly one")."""
    from matplotlib.figure import Figure

    titles = {}
    save = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda fig, path, *a, **kw: (titles.update(
        {Path(path).name: " ".join([fig.texts[0].get_text()] if fig.texts else [])
         + " ".join(ax.get_title() for ax in fig.axes)}), save(fig, path, *a, **kw)))
    out = tmp_path / "itbf"
    small = ["env.laser_beams=15", "learner.n_decision=4", "learner.n_observation=2", "learner.max_states=24",
             "trial.laps=1", "trial.unseen_laps=1", "learner.beta1=[0.05, 0.1]"]
    text = cli_run_small("itbf_wall_following", out, small)
    assert "the first lap in the hall without errors" in text and "| 7.00 |" in text
    assert "| laps to clean_lap |" in text  # a lap is the row here, not an episode
    for name in ("trajectory.png", "punishments_per_lap.png", "punish_rate.png", "predicted_tbf.png"):
        assert (out / name).stat().st_size > 10_000, name
    assert "learner.beta1=0.05, replicate 0; cell 0, the first of the 2 cells it selects" in titles["trajectory.png"]
    assert "not among the runs saved" not in titles["trajectory.png"]
    # a folder still running whose saved runs lack the figure's run: drawn from its key, and said
    from hrljax.experiment.policy import render_run_figure
    from hrljax.experiment.reduce import Context, per_run_stats

    ctx = Context.load(out)
    prs = per_run_stats(ctx, ctx.runs())
    render_run_figure(ctx, next(f for f in ctx.figures if f.kind == "trajectory"), prs[prs["replicate"] != 0])
    assert "replicate 0; cell 0, the first of the 2 cells it selects; not among the runs saved yet" in \
        titles["trajectory.png"]


def test_bad_settings_are_named_before_anything_compiles(tmp_path, capsys):
    assert_bad_settings_named("itbf_wall_following", [
        ("learner.vigilance_lo=0.99", "learner.vigilance_lo = 0.99 is above"),
        ("advisor.p_punish=1.5", "advisor.p_punish must be a number in [0, 1]"),
        ("trial.laps=0", "trial.laps"),
        ("learner.name=dqn", "trial 'lifelong' needs a learner with IT_bf's hooks"),  # was raised after the header
        ("advisor.name=oracle", "trial 'lifelong' needs an advisor that answers IT_bf's punishments of wrong wall "
                                "following: advisor 'oracle' answers MINT-RL's channels"),
    ], tmp_path, capsys)

"""The table-balancing DQN against the independent NumPy reference, update by update; the
table and its camera; batch invariance and determinism of whole runs; bad input."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest
from scipy import stats

from hrljax.core.errors import SpecError
from hrljax.core.types import EnvSpec, EpisodeContext, Transition
from hrljax.envs.table_balance import TableBalance, camera, level_of, nao_leg
from hrljax.learners.dqn import DQN
from hrljax.reference.dqn_numpy import DQNNumpy
from hrljax.trials.episodic import EpisodicTrial
from tests.helpers import assert_bad_settings_named, cli_run_small

SMALL_NET = {"conv1": 4, "conv2": 6, "hidden": 12}
GREY = {"image_size": "84x84", "colour": "grey"}
CLIP = 0.4  # Eq. 7's threshold in the reference test: some of its steps' gradients above it, some below


def params_of(env, learner, trial=None, **learner_over):
    return {"env": env.schema.leaves(), "learner": learner.schema.leaves(**learner_over), "advisor": {},
            "trial": (trial or EpisodicTrial()).schema.leaves()}


def test_updates_match_the_numpy_reference_step_by_step():
    """Eqs. 5-8 on real transitions of the table: both gradient cases of Eq. 7 (clipped and
    not), terminal and bootstrapped targets, and target-network copies after episodes 2, 4."""
    env, learner = TableBalance({"image_size": "84x112", "colour": "rgb"}), DQN(SMALL_NET)
    ep = env.schema.leaves()
    hp = learner.schema.leaves(alpha=0.05, gamma=0.8, clip=CLIP, target_every=2)
    ls = learner.init(jax.random.key(1), env.spec, hp)
    ref = DQNNumpy(jax.tree.map(np.asarray, ls.params), 0.05, 0.8, CLIP, 2)
    update, step, reset = jax.jit(lambda s, t: learner.update(s, t, hp)), jax.jit(env.step), jax.jit(env.reset)
    rng = np.random.default_rng(0)
    key = jax.random.key(7)
    clipped = unclipped = terminal = bootstrapped = 0
    for episode in range(5):
        ls = learner.begin_episode(None, ls, None, hp)
        obs, state = reset(jax.random.fold_in(key, episode), ep)
        losses = []
        for t in range(env.max_steps):
            action = int(rng.integers(0, 5))
            nobs, state, reward, done, info = step(jax.random.fold_in(key, 100 * episode + t), state, action, ep)
            tr = Transition(obs, jnp.int32(action), reward, nobs, done, info["truncated"], jnp.int32(0),
                            jnp.bool_(True), jnp.ones(5, bool), jnp.bool_(True))
            grad_norm = float(unclipped_grad_norm(learner, ls, tr, hp))
            ls = update(ls, tr)
            losses.append(ref.update(np.asarray(obs), action, float(reward), np.asarray(nobs), bool(done)))
            clipped += grad_norm >= CLIP
            unclipped += grad_norm < CLIP
            terminal += bool(done)
            bootstrapped += not bool(done)
            for name, layer in ref.params.items():
                for k, v in layer.items():
                    np.testing.assert_allclose(np.asarray(ls.params[name][k]), v, rtol=2e-4, atol=2e-6,
                                               err_msg=f"episode {episode} step {t} {name}.{k}")
            obs = nobs
            if bool(done):
                break
        ls, m = learner.end_episode(None, ls, EpisodeContext(jnp.int32(episode), 5), {}, hp)
        ref.end_episode(episode)
        assert float(m["loss"]) == pytest.approx(np.mean(losses), rel=1e-4)
        for name, layer in ref.target.items():
            np.testing.assert_allclose(np.asarray(ls.target[name]["w"]), layer["w"], rtol=2e-4, atol=2e-6)
    assert min(clipped, unclipped, terminal, bootstrapped) > 0, (clipped, unclipped, terminal, bootstrapped)


def unclipped_grad_norm(learner, ls, tr, hp):
    """The unclipped gradient's global norm (to know which case of Eq. 7 a step is in)."""
    from hrljax.learners.dqn import loss, td_target

    g = jax.grad(loss)(ls.params, tr.obs, tr.action, td_target(ls.target, tr, hp["gamma"]))
    return jnp.sqrt(sum(jnp.sum(x * x) for x in jax.tree.leaves(g)))


def test_an_invalid_transition_changes_nothing():
    env, learner = TableBalance(GREY), DQN(SMALL_NET)
    hp = learner.schema.leaves()
    ls = learner.init(jax.random.key(0), env.spec, hp)
    obs, _ = env.reset(jax.random.key(1), env.schema.leaves())
    tr = Transition(obs, jnp.int32(2), jnp.float32(0.5), obs, jnp.bool_(False), jnp.bool_(False), jnp.int32(0),
                    jnp.bool_(True), jnp.ones(5, bool), jnp.bool_(False))
    after = learner.update(ls, tr, hp)
    for a, b in zip(jax.tree.leaves(ls), jax.tree.leaves(after)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_actions_are_epsilon_greedy_eq_4():
    env, learner = TableBalance(GREY), DQN(SMALL_NET)
    obs, _ = env.reset(jax.random.key(1), env.schema.leaves())
    mask = jnp.ones(5, bool)
    for epsilon in (0.0, 0.2):
        hp = learner.schema.leaves(epsilon=epsilon)
        ls = learner.init(jax.random.key(0), env.spec, hp)
        best = int(learner.greedy(ls, obs, mask))
        acts = np.asarray(jax.vmap(lambda k: learner.act(k, ls, obs, mask, hp)[0])(
            jax.random.split(jax.random.key(2), 4000)))
        # a random action is the best one with probability 1/5: P(not best) = 0.8 epsilon
        p_other = 0.8 * epsilon
        n_other = int(np.sum(acts != best))
        if epsilon == 0.0:
            assert n_other == 0
        else:
            assert stats.binomtest(n_other, 4000, p_other).pvalue > 1e-3, n_other
            assert set(np.unique(acts)) == set(range(5))


def test_the_leg_follows_eqs_1_and_2_within_its_reach():
    lo, hi = nao_leg.height_range()
    assert lo == pytest.approx(99.9, abs=0.1) and hi == pytest.approx(202.9)
    knee = jnp.radians(96.0)
    h0 = float(nao_leg.hip_height(knee))
    assert h0 == pytest.approx(np.sqrt(100**2 + 102.9**2 - 2 * 100 * 102.9 * np.cos(np.radians(96))), rel=1e-6)
    k2, moved = nao_leg.move_hip(knee, 20.0)
    assert float(moved) == pytest.approx(20.0, rel=1e-4) and float(nao_leg.hip_height(k2)) == pytest.approx(h0 + 20, rel=1e-5)
    k3, moved = nao_leg.move_hip(knee, 200.0)  # beyond a straight leg
    assert float(moved) == pytest.approx(hi - h0, rel=1e-4) and float(k3) == pytest.approx(np.pi, abs=1e-3)


def test_the_matching_action_balances_every_tilt_and_others_do_not():
    """The reading of the optimal policy: with the default jitter, a_k balances level k in
    one move (reward +0.5, terminal) and no other action does (-0.3)."""
    env = TableBalance(GREY)
    ep = env.schema.leaves()
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    seen = set()
    for i in range(60):
        _, state = reset(jax.random.key(i), ep)
        level = int(state.level)
        seen.add(level)
        start = float(jnp.degrees(env.tilt(state, ep)))
        assert int(level_of(start, ep)) == level
        for a in range(5):
            _, _, reward, done, info = step(jax.random.key(0), state, a, ep)
            assert bool(done) == (a == level), (level, a, start, float(info["tilt_deg"]))
            assert float(reward) == pytest.approx(0.5 if a == level else -0.3)
    assert seen == set(range(5))


def test_an_unbalanced_episode_ends_at_max_steps():
    env = TableBalance({**GREY, "max_steps": 2})
    ep = env.schema.leaves()
    _, state = env.reset(jax.random.key(3), ep)
    wrong = (int(state.level) + 2) % 5
    _, state, _, done, info = env.step(jax.random.key(0), state, wrong, ep)
    assert not bool(done) and not bool(info["truncated"])
    _, state, _, done, info = env.step(jax.random.key(0), state, 2, ep)
    assert bool(info["truncated"]) != bool(done)


def far_edge_row(img):
    col = np.asarray(img[:, img.shape[1] // 2])
    return next(i for i in range(len(col)) if col[i, 0] > col[i, 2] + 0.1)  # first wood-coloured row


@pytest.mark.parametrize("shape,k,s", [((84, 84, 1), 8, 4), ((128, 170, 3), 8, 4), ((31, 41, 16), 4, 2),
                                       ((85, 87, 2), 8, 4)])
def test_patches_cut_by_slicing_are_the_librarys(shape, k, s):
    """``image_patches`` (tiles, no arithmetic) equals ``lax.conv_general_dilated_patches``,
    feature order included, on the paper's image and layer sizes and on odd ones."""
    from jax import lax

    from hrljax.learners.dqn import image_patches

    x = jax.random.uniform(jax.random.key(shape[1]), shape)
    ref = lax.conv_general_dilated_patches(x[None], (k, k), (s, s), "VALID",
                                           dimension_numbers=("NHWC", "HWIO", "NHWC"),
                                           precision=lax.Precision.HIGHEST)[0]
    np.testing.assert_array_equal(np.asarray(image_patches(x, k, s)), np.asarray(ref))


def test_the_fixed_order_sum_is_the_halving_tree():
    """``pairwise_sum`` adds halves to halves: on whole numbers it is exact, and on
    random floats it equals the tree written one halving at a time (with zero padding)."""
    from hrljax.core.numerics import pairwise_sum

    def halving(x):
        x = np.concatenate([x, np.zeros((1 << max(0, (len(x) - 1).bit_length())) - len(x), np.float32)])
        while len(x) > 1:
            x = x[: len(x) // 2] + x[len(x) // 2:]
        return x[0]

    for n in (1, 2, 3, 17, 1000, 70_001):
        x = np.asarray(jax.random.normal(jax.random.key(n), (n,)), np.float32)
        assert np.float32(pairwise_sum(jnp.asarray(x))) == halving(x), n
    assert float(pairwise_sum(jnp.arange(4097, dtype=jnp.float32))) == 4096 * 4097 / 2  # every partial sum < 2^24


def test_the_camera_sees_the_far_edge_rise_with_the_tilt_and_grey_is_luma():
    render = jax.jit(lambda t: camera.render(jnp.radians(t), 0.23, jnp.radians(40.0), 1.0, jax.random.key(0), 0.0,
                                             128, 170, False))
    rows = [far_edge_row(render(t)) for t in (-8.0, -3.5, 0.0, 3.5, 8.0)]
    assert rows == sorted(rows, reverse=True) and len(set(rows)) == 5, rows  # higher table, higher edge
    rgb = render(2.0)
    grey = camera.render(jnp.radians(2.0), 0.23, jnp.radians(40.0), 1.0, jax.random.key(0), 0.0, 128, 170, True)
    np.testing.assert_allclose(np.asarray(grey[..., 0]), np.asarray(rgb) @ np.array([0.299, 0.587, 0.114]), atol=1e-6)
    env = TableBalance({"image_size": "84x112", "colour": "grey"})
    obs, _ = env.reset(jax.random.key(0), env.schema.leaves())
    assert obs.shape == (84, 112, 1) and env.spec.obs_shape == (84, 112, 1)
    assert float(obs.min()) >= 0.0 and float(obs.max()) <= 1.0


def test_probes_are_labelled_by_their_level():
    env = TableBalance({**GREY, "probes_per_state": 3})
    obs, best = env.probes(jax.random.key(0), env.schema.leaves())
    assert obs.shape == (15, 84, 84, 1) and list(np.asarray(best)) == [lv for lv in range(5) for _ in range(3)]


def test_settings_whose_tilts_cross_the_level_bounds_are_told():
    """With env.big_deg = 8 the human's 'upup' tilts (6-8 deg) read as 'up': the probes' best
    action is then a_up, which leaves the table 2.5-4.5 deg off; ``show`` and ``run`` say so
    for such a cell, and for no cell of the defaults."""
    env = TableBalance({**GREY, "probes_per_state": 20})
    defaults = {f"env.{s.name}": s.default for s in env.schema}
    assert TableBalance.cell_notes(defaults) == []
    notes = TableBalance.cell_notes({**defaults, "env.big_deg": 8.0})
    assert len(notes) == 1 and "'upup' tilts (6 to 8 deg" in notes[0]
    ep = {**env.schema.leaves(), "big_deg": np.float32(8.0)}
    _, best = env.probes(jax.random.key(0), ep)
    assert set(np.asarray(best)[80:].tolist()) == {3}  # every upup probe labelled a_up
    assert len(TableBalance.cell_notes({**defaults, "env.tilt_jitter_deg": 3.0})) == 3


def small_trial(episodes=6, eval_every=3, block=2):
    env, learner = TableBalance({**GREY, "max_steps": 2, "probes_per_state": 2}), DQN(SMALL_NET)
    trial = EpisodicTrial({"episodes": episodes, "eval_every": eval_every, "block": block})
    return env, learner, trial


def test_runs_are_batch_invariant_and_deterministic():
    """Run 3 of five equals itself in a batch of two and in a shuffled batch, bit for bit,
    and a rerun is identical. A run outside ``vmap`` (or in a batch of one, where XLA drops
    the batch dimension) agrees to float rounding only: XLA blocks the first convolution's
    weight gradient differently without a batch (the runner always runs padded batches, so
    no result depends on this)."""
    env, learner, trial = small_trial()
    params = params_of(env, learner, trial, epsilon=0.3, alpha=0.02)
    run = trial.make(env, learner, None)
    keys = jax.random.split(jax.random.key(5), 5)
    batched = jax.jit(jax.vmap(run, in_axes=(0, None)))
    ref = jax.tree.map(lambda x: np.asarray(x[3]), batched(keys, params))
    assert set(ref) >= {"reward", "steps", "balanced", "loss", "precision", "optimal"}
    for ks, i in ((keys[2:4], 1), (keys[np.array([4, 3, 0, 1, 2])], 1), (keys, 3)):
        out = batched(ks, params)
        for k in ref:
            np.testing.assert_array_equal(np.asarray(out[k][i]), ref[k], err_msg=k)
    alone = jax.jit(run)(keys[3], params)
    for k in ref:
        np.testing.assert_allclose(np.asarray(alone[k]), ref[k], rtol=1e-5, atol=1e-7, err_msg=k)
    assert np.ptp(np.asarray(batched(keys, params)["reward"])) > 0  # the runs differ: the keys reach them


def whole_and_segmented(env, learner, trial, keys, params, every):
    """A batch of runs as one program and as the chain of segments of at most ``every``
    episodes the runner checkpoints between; returns (whole rows, joined rows, length)."""
    whole = jax.jit(jax.vmap(trial.make(env, learner, None), in_axes=(0, None)))(keys, params)
    init, segment, length = trial.segments(env, learner, None, every)
    carry = jax.jit(jax.vmap(init, in_axes=(0, None)))(keys, params)
    piece = jax.jit(jax.vmap(segment, in_axes=(0, None, 0, None)))
    parts = []
    for start in range(0, int(trial.static["episodes"]), length):
        carry, rows = piece(keys, params, carry, jnp.int32(start))
        parts.append(rows)
    joined = {k: np.concatenate([np.asarray(p[k]) for p in parts], axis=1) for k in whole}
    return jax.tree.map(np.asarray, whole), joined, length


def test_a_run_cut_into_segments_is_the_whole_run():
    """The runner's checkpoints (``Trial.segments``): three segments of two episodes, chained
    through their carry, give the whole run's rows bit for bit, with policy tests (every
    third episode) and blocks of two episodes falling across the cuts; and so do segments
    of two blocks of 10 episodes against a whole run of four, whose block means were a
    product with ones that XLA rounded by the number of rows (tilt_deg differed)."""
    env, learner, trial = small_trial()
    params = params_of(env, learner, trial, epsilon=0.3, alpha=0.02)
    keys = jax.random.split(jax.random.key(5), 4)
    whole, joined, length = whole_and_segmented(env, learner, trial, keys, params, 3)
    assert length == 2  # the longest piece of at most 3 episodes in whole blocks of 2 that divides 6
    assert whole["precision"].shape == (4, 3) and whole["precision"][:, -1].max() > 0  # the tests ran
    env, learner, long_trial = small_trial(episodes=40, eval_every=10, block=10)
    whole_long, joined_long, length_long = whole_and_segmented(env, learner, long_trial, keys[:2], params, 20)
    assert length_long == 20 and whole_long["loss"].shape == (2, 4)
    for a, b in ((whole, joined), (whole_long, joined_long)):
        for k in a:
            np.testing.assert_array_equal(b[k], a[k], err_msg=k)
    for bad in (1, 0):  # less than a block
        with pytest.raises(SpecError, match=rf"checkpoint_every \(--checkpoint-every\) = {bad} is not allowed: .*"
                                            "the nearest allowed: 2$"):
            trial.segments(env, learner, None, bad)


def test_the_policy_test_is_the_final_policy_on_fresh_probes():
    """``precision``/``optimal`` after the last episode are the final greedy policy on the
    probes of that episode's evaluation key; between tests they hold the last value, and
    before the first test the untrained policy's (a walkthrough saw blocks before the first
    test read a placeholder 0)."""
    from hrljax.core import keys

    env, learner, trial = small_trial(episodes=5, eval_every=2, block=1)
    params = params_of(env, learner, trial)
    run_key = jax.random.key(9)
    metrics, ls = jax.jit(trial.make(env, learner, None, return_state=True))(run_key, params)
    obs, best = env.probes(keys.stream(keys.episode_key(run_key, 4), keys.EVAL), params["env"])
    acts = np.array([int(learner.greedy(ls, o, jnp.ones(5, bool))) for o in obs])
    correct = acts == np.asarray(best)
    assert float(metrics["precision"][-1]) == pytest.approx(correct.mean())
    assert float(metrics["optimal"][-1]) == float(correct.all())
    p = np.asarray(metrics["precision"])
    assert p[2] == p[1]  # held between tests
    obs, best = env.probes(keys.tagged(run_key, "policy test before learning"), params["env"])
    untrained = learner.init(keys.stream(run_key, keys.INIT), env.spec, params["learner"])
    acts = np.array([int(learner.greedy(untrained, o, jnp.ones(5, bool))) for o in obs])
    assert p[0] == pytest.approx((acts == np.asarray(best)).mean())  # before the first test: the untrained policy's


def hand_run(env, learner, run_key, params, episodes, act_after_update):
    """One run as a Python loop over the learner's and the table's functions, the next move
    chosen after the update (the paper's loop, Fig. 5) or before it: (rewards, final state)."""
    from hrljax.core import keys

    ep, lp = params["env"], params["learner"]
    ls = learner.init(keys.stream(run_key, keys.INIT), env.spec, lp)
    rewards = []
    for e in range(episodes):
        ekey = keys.episode_key(run_key, e)
        env_key, l_key = keys.stream(ekey, keys.ENV), keys.stream(ekey, keys.LEARNER)
        ctx = EpisodeContext(jnp.int32(e), episodes)
        ls = learner.begin_episode(None, ls, ctx, lp)
        obs, es = env.reset(env_key, ep)
        mask = env.action_mask(es, ep)
        action, _ = learner.act(keys.step_key(l_key, 0), ls, obs, mask, lp)
        total = 0.0
        for t in range(env.max_steps):
            nobs, es, reward, terminal, info = env.step(keys.env_step_key(env_key, t), es, action, ep)
            total += float(reward)
            chosen = learner.act(keys.step_key(l_key, t + 1), ls, nobs, mask, lp)
            ls = learner.update(ls, Transition(obs, action, reward, nobs, terminal, info["truncated"], *chosen,
                                               mask, jnp.bool_(True)), lp)
            action = learner.act(keys.step_key(l_key, t + 1), ls, nobs, mask, lp)[0] if act_after_update else chosen[0]
            obs = nobs
            if bool(terminal | info["truncated"]):
                break
        ls, _ = learner.end_episode(None, ls, ctx, {}, lp)
        rewards.append(total)
    return np.array(rewards), ls


def test_the_next_move_is_the_updated_networks():
    """The episodic trial runs the paper's loop (Fig. 5): the image after a move goes to the
    network that move's update made (``DQN.acts_after_update``), the same run as a Python
    loop in that order; the loop that chooses first (what SARSA-style learners need) is
    another run here, so the test can tell the two apart."""
    env = TableBalance({**GREY, "max_steps": 3, "probes_per_state": 1})
    learner, episodes = DQN(SMALL_NET), 8
    trial = EpisodicTrial({"episodes": episodes, "eval_every": episodes, "block": 1})
    params = params_of(env, learner, trial, epsilon=0.0, alpha=0.3)
    run_key = jax.random.key(11)
    metrics, ls = jax.jit(trial.make(env, learner, None, return_state=True))(run_key, params)
    rewards, hand = hand_run(env, learner, run_key, params, episodes, act_after_update=True)
    np.testing.assert_allclose(np.asarray(metrics["reward"]), rewards)
    for a, b in zip(jax.tree.leaves(ls.params), jax.tree.leaves(hand.params)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5)
    first_rewards, first = hand_run(env, learner, run_key, params, episodes, act_after_update=False)
    assert not all(np.allclose(np.asarray(a), np.asarray(b), rtol=1e-3, atol=1e-4)
                   for a, b in zip(jax.tree.leaves(ls.params), jax.tree.leaves(first.params)))


def test_no_image_of_an_episode_repeats_another():
    """The reset image and the image after each move draw their own head pitch, light and
    pixel noise: a move that leaves the table where it was gives another picture (with the
    trial's keys, move 3's image once drew the reset image's nuisances, bit for bit)."""
    from hrljax.core import keys

    env = TableBalance({**GREY, "max_steps": 3})
    ep = env.schema.leaves()
    env_key = keys.stream(keys.episode_key(jax.random.key(2), 0), keys.ENV)
    first, state = env.reset(env_key, ep)
    images = [np.asarray(first)]
    for t in range(3):
        img, state, _, _, _ = env.step(keys.env_step_key(env_key, t), state, 2, ep)  # a_0: the hip stays
        images.append(np.asarray(img))
    for i in range(4):
        for j in range(i):
            assert np.abs(images[i] - images[j]).max() > 0.01, (i, j)


def test_dqn_needs_images():
    from hrljax.envs.sorting import Sorting

    with pytest.raises(SpecError, match="needs an environment whose observations are images"):
        DQN().init(jax.random.key(0), Sorting().spec, DQN().schema.leaves())
    assert EnvSpec(5, 5).obs_shape == ()


def test_the_experiment_runs_end_to_end_from_the_command_line(tmp_path):
    """dqn_table_exploration, shrunk: the table with the paper's OPCRs beside ours and the
    per-block figures."""
    out = tmp_path / "dqn"
    small = ["env.image_size=84x84", "env.colour=grey", "trial.episodes=20", "trial.block=10",
             "trial.eval_every=10", "learner.hidden=16"]
    text = cli_run_small("dqn_table_exploration", out, small)
    assert "OPCR, 10-greedy policy" in text and "| 0.900 |" in text and "| 0.200 |" in text
    runs = pd.read_parquet(out / "runs.parquet")
    assert sorted(runs["episode"].unique()) == [1, 2] and len(runs) == 3 * 2 * 2  # blocks, cells, runs
    for name in ("precision.png", "loss.png"):
        assert (out / name).stat().st_size > 10_000, name


def test_a_run_computed_alone_is_the_run_computed_among_others(tmp_path):
    """A third seed added to a folder is one run left to compute, a chunk of one: the runner
    pads it to a batch of two (runner.MIN_BATCH), where XLA would compile a batch of one as the
    unbatched code and round the run otherwise (test above), so the folder equals one made at
    once, bit for bit."""
    small = ["env.image_size=84x84", "env.colour=grey", "trial.episodes=20", "trial.block=10",
             "trial.eval_every=10", "learner.hidden=16", "learner.epsilon=0.1"]
    grown, whole = tmp_path / "grown", tmp_path / "whole"
    for seeds in (2, 3):
        cli_run_small("dqn_table_exploration", grown, small, seeds=seeds)
    cli_run_small("dqn_table_exploration", whole, small, seeds=3)
    assert [g["chunk_size"] for g in json.loads((grown / "meta.json").read_text())["groups"]] == [1]
    a, b = (pd.read_parquet(d / "runs.parquet").sort_values(["replicate", "episode"]).reset_index(drop=True)
            for d in (grown, whole))
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_bad_settings_are_named_before_anything_compiles(tmp_path, capsys):
    assert_bad_settings_named("dqn_table_exploration", [
        ("trial.episodes=150", "trial.episodes = 150 is not a multiple of trial.block = 100"),
        ("env.image_size=32x32", "env.image_size must be one of '128x170', '84x112', '84x84'"),
        ("learner.epsilon=1.5", "learner.epsilon must be a number in [0, 1]"),
        ("learner.alpha=0", "learner.alpha must be a number in (0, 1]"),
    ], tmp_path, capsys)

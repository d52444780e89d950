"""The experiment engine: batch invariance, determinism, grids, resume-safe writing."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from hrljax.core.errors import SpecError
from hrljax.experiment.grid import resolve
from hrljax.experiment.reduce import Context
from hrljax.experiment.runner import RunOptions, run_experiment
from hrljax.experiment.spec import load_spec
from tests.helpers import read_runs, tiny

METRICS = ["reward", "duration_s", "steps", "objects_out", "moves_y"]


def run(tmp_path, name, raw, **opts):
    out = tmp_path / name
    run_experiment(load_spec(raw), RunOptions(out=out, progress=False, **opts))
    return read_runs(out)


def test_batch_invariance_over_replicates_and_chunks(tmp_path):
    """Replicates 0-7 give bit-identical runs with 8 or 512 replicates, whatever the chunking."""
    small = run(tmp_path, "r8", tiny(experiment__replicates=8), chunk_size=3)
    big = run(tmp_path, "r512", tiny(experiment__replicates=512))
    big8 = big[big["replicate"] < 8].reset_index(drop=True)
    assert len(small) == 8 * 6
    for m in METRICS:
        np.testing.assert_array_equal(small[m].to_numpy(), big8[m].to_numpy(), err_msg=m)
    # the runs differ from one another (the test is not comparing constants)
    per_run = small.groupby("replicate")["duration_s"].sum()
    assert per_run.nunique() > 1


def test_deterministic_rerun(tmp_path):
    a = run(tmp_path, "a", tiny())
    b = run(tmp_path, "b", tiny())
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_cell_identity_not_position(tmp_path):
    """A cell's runs do not depend on what else is in the grid (keys come from its settings)."""
    alone = run(tmp_path, "alone", tiny(learner__alpha=0.1))
    grid = run(tmp_path, "grid", tiny(learner__alpha=[0.3, 0.1]))
    cell = grid[grid["learner.alpha"] == 0.1].reset_index(drop=True)
    for m in METRICS:
        np.testing.assert_array_equal(alone[m].to_numpy(), cell[m].to_numpy(), err_msg=m)


def test_grid_axes_static_and_dynamic(tmp_path):
    spec = load_spec(tiny(learner__alpha=[0.05, 0.1], env__max_actions=[20, 25]))
    grid = resolve(spec)
    assert len(grid.cells) == 4
    assert len(grid.groups) == 2  # max_actions changes the scan length: two programs
    assert {len(g.cells) for g in grid.groups} == {2}  # alpha is vmapped inside each
    assert grid.columns == ["env.max_actions", "learner.alpha"]


def test_unkeyed_settings_share_run_keys():
    """The MINT trial's eval_policy never touches a run's random draws (keyed = False): its
    values are distinct cells with the same run keys, as if paired."""
    from pathlib import Path

    spec = load_spec(Path(__file__).parents[1] / "experiments" / "mint_kitchen_advice.toml")
    cells = resolve(spec).cells
    by_condition = {}
    for c in cells:
        by_condition.setdefault(c.label["condition"], []).append(c)
    for pair in by_condition.values():
        assert {c.settings["trial.eval_policy"] for c in pair} == {"shared", "q"}
        assert len({c.key_id for c in pair}) == 1 and len({c.cell_id for c in pair}) == 2
    assert len({c.key_id for c in cells}) == len(by_condition)  # conditions still differ


def test_a_value_for_one_component_wins_over_the_general_one():
    def values(*overrides, key):
        grid = resolve(load_spec("cq_lambda_vs_q_lambda", overrides=list(overrides)))
        return {c.settings["learner.name"]: c.settings[key] for c in grid.cells}

    # whichever order the two reach the grid in (epsilon is in the file, q_init is not)
    assert values("learner.cq_lambda.epsilon=0.3", "learner.epsilon=0.2", key="learner.epsilon") == {
        "q_lambda": 0.2, "cq_lambda": 0.3}
    assert values("learner.cq_lambda.q_init=1.0", "learner.q_init=2.0", key="learner.q_init") == {
        "q_lambda": 2.0, "cq_lambda": 1.0}
    with pytest.raises(SpecError, match="learner.epsilon is a grid axis and learner.cq_lambda.epsilon sets it "
                                        "for cq_lambda: set it in one place"):
        values("learner.cq_lambda.epsilon=0.3", "learner.epsilon=[0.05,0.1]", key="learner.epsilon")


def test_conditions_that_would_vanish_or_be_overridden_are_refused():
    from hrljax.core.errors import SpecError

    raw = tiny()
    raw["condition"] = [{"name": "a", "learner": {"alpha": 0.2}}, {"name": "b", "learner": {"alpha": 0.2}}]
    with pytest.raises(SpecError, match="conditions 'a' and 'b' run the very same settings"):
        resolve(load_spec(raw))
    raw = tiny(learner__name="cq_lambda")
    raw["learner"]["cq_lambda"] = {"window": [3, 7]}  # a component-scoped grid axis
    raw["advisor"] = {"name": "linguistic"}
    raw["condition"] = [{"name": "w9", "learner": {"window": 9}}]
    with pytest.raises(SpecError, match="learner.window is also a grid axis"):
        resolve(load_spec(raw))


def test_pair_over_gives_common_random_numbers(tmp_path):
    """Cells differing only in a paired setting share run keys; others do not."""
    paired = resolve(load_spec(tiny(learner__alpha=[0.05, 0.1], experiment__pair_over=["learner"])))
    assert len({c.key_id for c in paired.cells}) == 1
    unpaired = resolve(load_spec(tiny(learner__alpha=[0.05, 0.1])))
    assert len({c.key_id for c in unpaired.cells}) == 2
    out = run(tmp_path, "paired", tiny(learner__alpha=[0.05, 0.1], experiment__pair_over=["learner"],
                                       trial__episodes=1))
    first = out[out["episode"] == 1]
    # episode 1 starts from Q = 0 in both cells: same keys give the very same first episode
    a = first[first["learner.alpha"] == 0.05]["duration_s"].to_numpy()
    b = first[first["learner.alpha"] == 0.1]["duration_s"].to_numpy()
    np.testing.assert_array_equal(a, b)


def test_resume_refuses_a_folder_made_with_other_run_keys(tmp_path):
    """Same cells, other pair_over: the runs' keys differ, so the folder must not be reused."""
    from hrljax.core.errors import ResultsError

    raw = tiny(learner__alpha=[0.05, 0.1], trial__episodes=1)
    run(tmp_path, "keys", raw)
    with pytest.raises(ResultsError, match=r"cannot reuse: its cells drew other random numbers \(experiment.pair_over "
                                           r"\[\] there, \['learner'\] here\)"):
        run(tmp_path, "keys", tiny(learner__alpha=[0.05, 0.1], trial__episodes=1, experiment__pair_over=["learner"]))
    run(tmp_path, "keys", raw)  # the same experiment again resumes (nothing left to do)


def test_a_selection_that_matches_nothing_is_named_not_dropped(tmp_path):
    """A claim on a value the grid never runs is a typo, refused before running; a claim on
    a value that --set narrowed away is left out of the tables and named there."""
    raw = tiny(learner__alpha=[0.05, 0.1], trial__episodes=2)
    raw["paper"].append({"claim": "a mistyped cell", "metric": "reward", "window": "all", "value": 1.0,
                         "where": {"learner.alpha": 0.07}})
    with pytest.raises(SpecError, match=r"paper 'a mistyped cell': learner.alpha = 0.07 is none of the values"):
        run_experiment(load_spec(raw), RunOptions(out=tmp_path / "typo", progress=False))
    raw["paper"][-1]["where"] = {"learner.alpha": 0.1}
    raw["figure"] = [  # figures on the narrowed-away value: named with the rest, not drawn blank (or crashing)
        {"name": "hm", "kind": "heatmap", "metric": "reward", "x": "learner.alpha", "y": "learner.gamma",
         "facet": "learner.lambda", "where": {"learner.alpha": 0.1}},
        {"name": "ep", "metric": "reward", "where": {"learner.alpha": 0.1}}]
    out = tmp_path / "unmatched"
    run_experiment(load_spec(raw, overrides=["learner.alpha=[0.05]"]), RunOptions(out=out, progress=False))
    text = (out / "summary.md").read_text()
    assert "## Left out" in text and "paper 'a mistyped cell' (learner.alpha=0.1)" in text
    assert "figure 'hm' (learner.alpha=0.1)" in text and "figure 'ep' (learner.alpha=0.1)" in text
    assert not (out / "hm.png").exists() and not (out / "ep.png").exists() and (out / "curves.png").exists()
    assert "mean time" in pd.read_csv(out / "paper_vs_ours.csv")["claim"].tolist()  # the others stay


def test_results_folder_contents(tmp_path):
    out = tmp_path / "res"
    run_experiment(load_spec(tiny()), RunOptions(out=out, progress=False))
    for name in ("runs.parquet", "done.parquet", "spec.json", "meta.json", "summary.csv", "summary.md", "curves.png"):
        assert (out / name).exists(), name
    df = pd.read_parquet(out / "runs.parquet")
    assert {"cell", "replicate", "episode", "reward", "duration_s", "success", "objects_out"} <= set(df.columns)
    assert sorted(df["episode"].unique()) == list(range(1, 7))
    summary = pd.read_csv(out / "summary.csv")
    assert summary.loc[0, "runs"] == 8
    mean_all = df.groupby("replicate")["duration_s"].mean().mean()
    assert summary.loc[0, "duration_s:all:mean"] == pytest.approx(mean_all, rel=1e-6)
    lo, hi = summary.loc[0, "duration_s:all:lo"], summary.loc[0, "duration_s:all:hi"]
    assert lo < mean_all < hi
    text = (out / "summary.md").read_text()
    assert "10.4" in text  # the paper's number stands beside ours
    meta = json.loads((out / "meta.json").read_text())
    for key in ("jax", "hrljax", "devices", "git_commit", "source_sha256", "matmul_precision"):
        assert key in meta


def test_incompatible_results_folder_is_refused(tmp_path):
    from hrljax.core.errors import ResultsError

    out = tmp_path / "res"
    run_experiment(load_spec(tiny()), RunOptions(out=out, progress=False))
    with pytest.raises(ResultsError, match=r"cannot reuse: it has no cell in common with this run "
                                           r"\(learner.alpha 0.1 there, 0.3 here\)"):
        run_experiment(load_spec(tiny(learner__alpha=0.3)), RunOptions(out=out, progress=False))
    run_experiment(load_spec(tiny(learner__alpha=0.3)), RunOptions(out=out, progress=False, fresh=True))


def test_more_replicates_reuse_finished_runs(tmp_path):
    out = tmp_path / "res"
    r1 = run_experiment(load_spec(tiny(experiment__replicates=4)), RunOptions(out=out, progress=False))
    assert r1.skipped_runs == 0
    r2 = run_experiment(load_spec(tiny(experiment__replicates=8)), RunOptions(out=out, progress=False))
    assert r2.skipped_runs == 4
    full = run(tmp_path, "full", tiny(experiment__replicates=8))
    pd.testing.assert_frame_equal(read_runs(out)[METRICS], full[METRICS], check_exact=True)


def test_a_folder_read_for_fewer_replicates_shows_only_those(tmp_path):
    """A folder once run with 8 replicates and then with 4 keeps all 8 on disk; the summary,
    and ``Context.runs`` that the notebooks read, take the first 4: those of a 4-run folder."""
    out = tmp_path / "res"
    import io

    from rich.console import Console

    run_experiment(load_spec(tiny(experiment__replicates=8)), RunOptions(out=out, progress=False))
    said = io.StringIO()
    run_experiment(load_spec(tiny(experiment__replicates=4)), RunOptions(out=out), console=Console(file=said, width=400))
    assert "holds 4 more runs of these cells (replicates 4 and up" in said.getvalue()  # not silently fewer
    assert pd.read_parquet(out / "runs.parquet")["replicate"].nunique() == 8
    cut = Context.load(out).runs()
    assert sorted(cut["replicate"].unique()) == [0, 1, 2, 3]
    four = run(tmp_path, "four", tiny(experiment__replicates=4))
    cut = cut.sort_values(["cell_id", "replicate", "episode"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(cut[METRICS], four[METRICS], check_exact=True)
    assert pd.read_csv(out / "summary.csv")["runs"].tolist() == pd.read_csv(tmp_path / "four" / "summary.csv")["runs"].tolist()


def test_large_batches_are_bitwise_invariant():
    """A run inside a batch of 4096 equals the same run in a batch of 256, bit for bit.

    Regression: XLA vectorised small float reductions (the 5 objects' Eq. 7 terms)
    differently at >= 1024 runs, changing the last bit of ~19 % of rewards
    (hrljax/core/numerics.py).
    """
    import jax
    import jax.numpy as jnp

    from hrljax.core import keys
    from hrljax.envs.bag_shake import KinematicBagShake
    from hrljax.learners.q_lambda import QLambda
    from hrljax.trials.episodic import EpisodicTrial

    env, ql = KinematicBagShake({}), QLambda({"trace_capacity": 22})
    trial = EpisodicTrial({"episodes": 4})

    params = {"env": env.schema.leaves(), "learner": ql.schema.leaves(), "advisor": {}, "trial": {}}
    params["env"]["slip_mobility"] = jnp.float32(120.0)  # more openings: more Eq. 7 terms
    f = jax.jit(jax.vmap(trial.make(env, ql), in_axes=(0, None)))
    rk = keys.run_keys(11, np.zeros(256), np.arange(256))
    small = jax.tree.map(np.asarray, f(rk, params))
    big = jax.tree.map(lambda x: np.asarray(x)[:256], f(jnp.concatenate([rk] * 16), params))
    assert (small["reward"] > 0).mean() > 0.2
    for k in small:
        np.testing.assert_array_equal(small[k], big[k], err_msg=k)


def test_mixed_programs_keep_every_column(tmp_path):
    """A grid of two learners: the runs dataset read with plain pandas has both metric sets,
    the one a program lacks is NaN there, and no run is flagged for it."""
    raw = tiny(learner__name=["q_lambda", "cq_lambda"], experiment__pair_over=["learner", "advisor"])
    raw["learner"]["cq_lambda"] = {"forced_autonomous": 1}
    raw["table"]["threshold"].append({"name": "first_advice", "metric": "advised", "above": 0.5})
    raw["advisor"] = {"name": "linguistic"}
    out = tmp_path / "mixed"
    run_experiment(load_spec(raw), RunOptions(out=out, progress=False))
    df = pd.read_parquet(out / "runs.parquet")
    assert {"advised", "l_ave", "reward"} <= set(df.columns)
    assert df.loc[df["learner"] == "q_lambda", "advised"].isna().all()
    assert df.loc[df["learner"] == "cq_lambda", "advised"].notna().all()
    summary = pd.read_csv(out / "summary.csv")
    assert (summary["flagged"] == 0).all() and (summary["runs"] == 8).all()
    assert not (out / "problems.csv").exists()
    # a threshold on a metric one program lacks is "not measured" there, not "never reached"
    by_learner = summary.set_index("learner")
    assert np.isnan(by_learner.loc["q_lambda", "first_advice:median"])
    assert np.isnan(by_learner.loc["q_lambda", "first_advice:reached"])
    assert not np.isnan(by_learner.loc["cq_lambda", "first_advice:reached"])


def test_chunk_size_floor_depends_on_the_device():
    """A CPU cuts a group into about 8 chunks (64 runs at least); an accelerator, whose
    time per chunk does not grow with its runs, keeps groups of up to 4096 runs whole."""
    from hrljax.experiment.runner import wanted_chunk

    assert wanted_chunk(4000, 1, None, "cpu") == 500
    assert wanted_chunk(100, 1, None, "cpu") == 64
    assert wanted_chunk(4000, 1, None, "gpu") == 4000
    assert wanted_chunk(10**6, 1, None, "gpu") == 125_000
    assert wanted_chunk(10_000, 4, None, "gpu") == 10_000  # 4 devices x 4096 > the group
    assert wanted_chunk(1000, 1, 300, "gpu") == 300  # --chunk-size wins
    assert wanted_chunk(10, 4, None, "cpu") == 12  # whole group, rounded up to the devices
    assert wanted_chunk(12, 1, None, "cpu", min_chunk_cpu=2) == 2  # an experiment of few long runs
    assert wanted_chunk(12, 1, None, "gpu", min_chunk_cpu=2) == 12  # ... on the CPU only


def test_an_experiment_can_lower_the_cpu_floor(tmp_path):
    """``experiment.min_chunk_cpu`` reaches the runner: 8 runs in chunks of 3, not one of 8,
    with the same numbers."""
    r = run_experiment(load_spec(tiny(experiment__min_chunk_cpu=3)), RunOptions(out=tmp_path / "a", progress=False))
    assert [(t.chunk_size, t.chunks) for t in r.timings] == [(3, 3)]
    run_experiment(load_spec(tiny()), RunOptions(out=tmp_path / "b", progress=False))
    pd.testing.assert_frame_equal(read_runs(tmp_path / "a"), read_runs(tmp_path / "b"), check_exact=True)
    with pytest.raises(SpecError, match="experiment.min_chunk_cpu"):
        load_spec(tiny(experiment__min_chunk_cpu=0))


def test_blocks_of_episodes_are_means_and_count_their_steps(tmp_path):
    """``trial.block = 2``: each stored row is the mean of two episodes of the same runs, the
    runner still counts every agent step, and meta.json says when the run started and ended."""
    import json

    one = run_experiment(load_spec(tiny()), RunOptions(out=tmp_path / "one", progress=False))
    two = run_experiment(load_spec(tiny(trial__block=2)), RunOptions(out=tmp_path / "two", progress=False))
    a, b = read_runs(tmp_path / "one"), read_runs(tmp_path / "two")
    assert len(b) * 2 == len(a)
    pairs = a.assign(block=(a["episode"] + 1) // 2).groupby(["cell_id", "replicate", "block"])[METRICS].mean()
    np.testing.assert_allclose(b[METRICS].to_numpy(), pairs.to_numpy(), rtol=1e-6)
    assert two.timings[0].agent_steps == pytest.approx(one.timings[0].agent_steps, rel=1e-6)
    meta = json.loads((tmp_path / "two" / "meta.json").read_text())
    assert meta["time"] <= meta["finished"]
    from pathlib import Path

    assert meta["cpu_model"]  # CPU timings are read beside the CPU's name
    if Path("/proc/cpuinfo").exists():  # its name, family and model numbers, and vector instructions
        info = Path("/proc/cpuinfo").read_text()
        name, _, numbers = meta["cpu_model"].partition(" (family ")
        assert name in info and all(f" {f}" in info for f in meta["cpu_simd"].split())
        if "cpu family" in info:
            family, model = numbers.rstrip(")").split(", model ")
            assert re.search(rf"cpu family\s*: {family}\n", info) and re.search(rf"model\s*: {model}\n", info)
    with pytest.raises(SpecError, match="trial.episodes = 6 is not a multiple of trial.block = 4"):
        run_experiment(load_spec(tiny(trial__block=4)), RunOptions(out=tmp_path / "bad", progress=False))


def test_an_interrupted_chunk_continues_from_its_last_checkpoint(tmp_path, monkeypatch):
    """``experiment.checkpoint_every = 2`` on runs of 6 episodes, chunks of 4: interrupted
    just after the second chunk saved its state at episode 2, the rerun (with two more
    replicates) continues that chunk from episode 3 instead of starting it again, deletes
    its checkpoint once it is written, and the folder equals an uninterrupted run's."""
    import io

    from rich.console import Console

    from hrljax.experiment.results import ResultStore

    ref = run(tmp_path, "ref", tiny(experiment__replicates=10))
    raw = tiny(experiment__checkpoint_every=2, experiment__min_chunk_cpu=4)
    out = tmp_path / "cut"
    saved = []
    save = ResultStore.save_partial

    def save_then_stop(self, *args):
        save(self, *args)
        saved.append(args[4])  # the next episode to run
        if len(saved) == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(ResultStore, "save_partial", save_then_stop)
    with pytest.raises(KeyboardInterrupt) as stop:
        run_experiment(load_spec(raw), RunOptions(out=out, progress=False))
    assert saved == [2, 4, 2]  # chunk 1 at episodes 2 and 4 (then written), chunk 2 at 2
    assert (stop.value.done, stop.value.total, stop.value.partial) == (4, 8, True)  # what the CLI reports
    assert len(list((out / "partial").glob("g000-*.npz"))) == 1
    monkeypatch.undo()

    # pieces of 3 episodes cannot continue a chunk saved at episode 2: refused, the chunk kept
    with pytest.raises(SpecError, match="saved at episode 2, which pieces of 3 episodes cannot continue"):
        run_experiment(load_spec(raw, replicates=10), RunOptions(out=out, progress=False, checkpoint_every=3))
    assert len(list((out / "partial").glob("g000-*.npz"))) == 1

    log = io.StringIO()
    result = run_experiment(load_spec(raw, replicates=10), RunOptions(out=out, chunk_size=2),
                            console=Console(file=log, width=200))
    assert result.skipped_runs == 4
    assert "from episode 3" in log.getvalue()
    assert "chunks of 4 runs, the size of the saved chunk this run continues, not --chunk-size 2" in log.getvalue()
    assert [(t.chunk_size, t.chunks) for t in result.timings] == [(4, 2)]  # the saved chunk, then 2 new runs
    assert not (out / "partial").exists() and not (tmp_path / "ref" / "partial").exists()
    pd.testing.assert_frame_equal(ref, read_runs(out), check_exact=True)


def test_resuming_a_folder_made_by_other_code_says_so(tmp_path):
    import io
    import json

    from rich.console import Console

    run(tmp_path, "r", tiny(experiment__replicates=2))
    meta = tmp_path / "r" / "meta.json"
    meta.write_text(json.dumps(dict(json.loads(meta.read_text()), git_commit="0123abc")))
    log = io.StringIO()
    run_experiment(load_spec(tiny(experiment__replicates=3)), RunOptions(out=tmp_path / "r"),
                   console=Console(file=log, width=300))
    assert "runs in" in log.getvalue() and "were made by commit(s) 0123abc" in log.getvalue()


def test_a_window_longer_than_the_runs_is_named_as_what_it_averages(tmp_path):
    run(tmp_path, "r", tiny(table__last=10))  # runs of 6 episodes
    text = (tmp_path / "r" / "summary.md").read_text()
    assert "'last 6' is the mean over each run's last 6 episodes" in text and "last 10" not in text


def test_checkpoints_are_refused_where_they_cannot_be_made(tmp_path):
    """Bad ``checkpoint_every`` values are named before anything compiles; one that does not
    divide the episodes checkpoints at the nearest divisor below it."""
    from hrljax.trials.episodic import EpisodicTrial

    trial = EpisodicTrial({"episodes": 50_000, "block": 100})
    assert [trial.segment_length(n) for n in (5000, 3000, 10**6, 100)] == [5000, 2500, 50_000, 100]
    with pytest.raises(SpecError, match="experiment.checkpoint_every = -1 is out of range"):
        load_spec(tiny(experiment__checkpoint_every=-1))
    assert load_spec(tiny(experiment__checkpoint_every=0)).checkpoint_every == 0  # never, as --checkpoint-every 0
    with pytest.raises(SpecError, match=r"checkpoint_every \(--checkpoint-every\) = 4 is not allowed: .* each a "
                                        r"length that divides trial.episodes = 7, .*; the nearest allowed: 1 or 7$"):
        run_experiment(load_spec(tiny(experiment__checkpoint_every=4, trial__episodes=7)),
                       RunOptions(out=tmp_path / "a", progress=False))
    blocks = EpisodicTrial({"episodes": 700, "block": 100})
    with pytest.raises(SpecError, match="each a whole number of trial.block = 100 episodes that divides "
                                        "trial.episodes = 700, .*; the nearest allowed: 100 or 700$"):
        blocks.segment_length(600)
    assert [blocks.segment_length(n) for n in (100, 700)] == [100, 700]  # the two it names are allowed
    with pytest.raises(SpecError, match="experiment.checkpoint_every: the lifelong trial cannot"):
        run_experiment(load_spec("itbf_wall_following", replicates=1), RunOptions(
            out=tmp_path / "b", progress=False, checkpoint_every=2))
    assert not (tmp_path / "a" / "spec.json").exists()


def test_cells_that_share_run_keys_are_also_tested_paired(tmp_path):
    """With pair_over the significance table adds the paired tests on the per-replicate
    differences (scipy on the runs' own means); without it the cells are not paired."""
    from scipy import stats as sps

    compare = [{"label": "a vs b", "a": {"env.max_actions": 20}, "b": {"env.max_actions": 30},
                "metrics": ["duration_s"], "window": "all"}]
    for pair_over, paired in ((["env.max_actions"], True), ([], False)):
        raw = tiny(env__max_actions=[20, 30], experiment__pair_over=pair_over, trial__episodes=3)
        raw["compare"] = compare
        out = tmp_path / f"paired{paired}"
        run_experiment(load_spec(raw), RunOptions(out=out, progress=False))
        sig = pd.read_csv(out / "significance.csv").iloc[0]
        means = pd.read_parquet(out / "runs.parquet").groupby(["env.max_actions", "replicate"])["duration_s"].mean()
        a, b = means.loc[20].sort_index().to_numpy(), means.loc[30].sort_index().to_numpy()
        assert sig["welch_p"] == pytest.approx(sps.ttest_ind(a, b, equal_var=False).pvalue)
        if paired:
            assert sig["paired_n"] == 8 and np.ptp(a - b) > 0
            assert sig["paired_t_p"] == pytest.approx(sps.ttest_rel(a, b).pvalue)
            assert sig["wilcoxon_p"] == pytest.approx(sps.wilcoxon(a - b).pvalue)
            assert "paired t / Wilcoxon p" in (out / "summary.md").read_text()
        else:
            assert sig["paired_n"] == 0 and np.isnan(sig["paired_t_p"])
        # a table of one test: Holm leaves the sharper test's p as it is
        assert sig["test"] == ("paired t" if paired else "Welch")
        assert sig["holm_p"] == pytest.approx(sig["paired_t_p"] if paired else sig["welch_p"])
        assert "Holm p (of 1)" in (out / "summary.md").read_text()


def test_a_pooled_comparison_is_paired_over_its_matched_cells(tmp_path):
    """Pooled over alpha, max_actions 20 against 30: with pair_over the two alpha cells of
    each side match one to one and share run keys, so the paired tests run on the 2 x 8
    per-replicate differences together. alpha 0.1 against max_actions 30 matches every
    cell of a with every cell of b (both columns are chosen), not one to one: unpaired.
    Holm adjusts the table's three rows, each by its sharper test."""
    from scipy import stats as sps

    raw = tiny(env__max_actions=[20, 30], learner__alpha=[0.1, 0.3], experiment__pair_over=["env.max_actions"],
               trial__episodes=5)
    raw["compare"] = [{"label": "20 vs 30", "a": {"env.max_actions": 20}, "b": {"env.max_actions": 30},
                       "metrics": ["duration_s"], "window": window, "pool": True} for window in ("all", "last")]
    raw["compare"].append({"label": "many to many", "a": {"learner.alpha": 0.1}, "b": {"env.max_actions": 30},
                           "metrics": ["duration_s"], "window": "all", "pool": True})
    run_experiment(load_spec(raw), RunOptions(out=tmp_path, progress=False))
    sig = pd.read_csv(tmp_path / "significance.csv")
    runs = pd.read_parquet(tmp_path / "runs.parquet")
    assert list(sig["window"]) == ["all", "last", "all"]
    for (_, row), episodes in zip(sig.iloc[:2].iterrows(), (runs, runs[runs["episode"] >= runs["episode"].max() - 2])):
        means = episodes.groupby(["env.max_actions", "learner.alpha", "replicate"])["duration_s"].mean()
        a, b = (means.loc[m].sort_index().to_numpy() for m in (20, 30))
        assert row["paired_n"] == 16 and row["test"] == "paired t" and np.ptp(a - b) > 0
        assert row["paired_t_p"] == pytest.approx(sps.ttest_rel(a, b).pvalue)
        assert row["welch_p"] == pytest.approx(sps.ttest_ind(a, b, equal_var=False).pvalue)
    many = sig.iloc[2]
    assert many["paired_n"] == 0 and many["test"] == "Welch" and (many["n_a"], many["n_b"]) == (16, 16)
    # Holm with three tests, written out: 3 p_(1), then 2 p_(2), then p_(3), each no smaller
    # than the one before
    p = np.array([sig["paired_t_p"][0], sig["paired_t_p"][1], many["welch_p"]])
    p1, p2, p3 = np.sort(p)
    expect = np.maximum.accumulate([min(1, 3 * p1), min(1, 2 * p2), p3])
    assert sig["holm_p"].to_numpy()[np.argsort(p, kind="stable")] == pytest.approx(expect)


def test_notebook_reads_name_what_exists_and_add_fixed_settings(tmp_path):
    """``Context.runs(columns=...)`` and ``episode_bands`` with a mistyped metric say what there
    is (they raised pyarrow's schema dump and a bare KeyError); ``with_settings`` gives a
    setting that --set fixed (no table column) the value each cell ran."""
    from hrljax.core.errors import ResultsError
    from hrljax.experiment.plots import episode_bands
    from hrljax.experiment.reduce import per_run_stats

    out = tmp_path / "r"
    run_experiment(load_spec(tiny(learner__alpha=[0.05, 0.1]), overrides=["learner.gamma=0.8"]),
                   RunOptions(out=out, progress=False))
    ctx = Context.load(out)
    with pytest.raises(ResultsError, match=r"'rewrd' is not a column .*did you mean 'reward'"):
        ctx.runs(columns=["rewrd"])
    runs = ctx.runs(columns=["reward"])
    with pytest.raises(ResultsError, match=r"'share_y' is not a column .*per_run_stats"):
        episode_bands(runs, "share_y")
    summary = pd.read_csv(out / "summary.csv")
    assert "learner.gamma" not in summary.columns  # but the summary says what --set fixed
    assert "Settings changed from the experiment file (--set): `learner.gamma=0.8`." in (out / "summary.md").read_text()
    wide = ctx.with_settings(summary, ["learner.gamma", "learner.alpha"])
    assert wide["learner.gamma"].tolist() == [0.8, 0.8]
    assert wide["learner.alpha"].tolist() == summary["learner.alpha"].tolist() == [0.05, 0.1]
    with pytest.raises(ResultsError, match=r"'learner.gama' is not a setting .*did you mean 'learner.gamma'"):
        ctx.with_settings(summary, ["learner.gama"])
    # from a walkthrough of the API: 'cell' (in every frame) was refused as a column, a single
    # name was read letter by letter, a frame without cells gave a bare KeyError
    assert list(ctx.runs(columns=["cell", "reward"]).columns) == list(runs.columns)
    pd.testing.assert_frame_equal(ctx.runs(columns="reward"), runs, check_exact=True)
    assert ctx.with_settings(summary, "learner.gamma")["learner.gamma"].tolist() == [0.8, 0.8]
    with pytest.raises(ResultsError, match="with_settings: the frame has no 'cell' column"):
        ctx.with_settings(summary.drop(columns="cell"), ["learner.gamma"])
    with pytest.raises(ResultsError, match="per_run_stats: the runs have no 'cell' column"):
        per_run_stats(ctx, runs.drop(columns="cell"))
    with pytest.raises(ResultsError, match="is a file, not a results folder"):
        Context.load(out / "summary.csv")
    import shutil

    record = tmp_path / "record"  # a folder kept as docs/records keeps it: tables, no runs.parquet
    shutil.copytree(out, record, ignore=shutil.ignore_patterns("runs.parquet", "done.parquet"))
    with pytest.raises(ResultsError, match="keeps its tables but not its runs .*rerun its experiment"):
        Context.load(record).runs()
    # NumPy values as overrides (a notebook's np.linspace) are the Python values they hold
    as_numpy = load_spec(tiny(), overrides={"learner.alpha": np.array([0.05, 0.1]), "trial.episodes": np.int64(4)})
    assert as_numpy.overrides == ["learner.alpha=[0.05, 0.1]", "trial.episodes=4"]


def test_python_callers_get_named_errors_and_order_free_statistics(tmp_path):
    """What a notebook passes: overrides as a dict of Python values (the same grid as the
    strings), options and selections of the wrong type (named, before compiling, instead of
    a TypeError after it or an empty list), per-run statistics of a reordered or cut frame
    (right, or refused; they came out wrong or as a numpy reshape error), and a folder whose
    parts were deleted or damaged by hand (rerun recomputes; a damaged part is named)."""
    from hrljax.core.errors import ResultsError
    from hrljax.experiment.reduce import per_run_stats, write_summary
    from hrljax.experiment.results import grid_identity

    as_text = load_spec(tiny(), overrides=["learner.alpha=[0.05, 0.1]", "learner.gamma=0.8"])
    as_dict = load_spec(tiny(), overrides={"learner.alpha": [0.05, 0.1], "learner.gamma": 0.8})
    assert grid_identity(resolve(as_text)) == grid_identity(resolve(as_dict))
    assert as_dict.overrides == ["learner.alpha=[0.05, 0.1]", "learner.gamma=0.8"]  # recorded as --set gives them
    with pytest.raises(SpecError, match=r"overrides='learner.alpha=0.1' is one string; give a list"):
        load_spec(tiny(), overrides="learner.alpha=0.1")
    with pytest.raises(SpecError, match=r"learner.gamma = \(0.8, 0.9\) is a tuple; a grid axis is a list, e.g. \[0.8, 0.9\]"):
        resolve(load_spec(tiny(learner__gamma=(0.8, 0.9))))
    assert RunOptions(max_memory="8GB").max_memory == 8 * 10**9
    for bad, match in (({"chunk_size": "4"}, "chunk_size = '4': must be a whole number"),
                       ({"max_memory": "lots"}, "--max-memory 'lots': expected a size"),
                       ({"max_memory": -1}, "max_memory = -1: must be a positive number"),
                       ({"fresh": "yes"}, "fresh = 'yes': must be True or False")):
        with pytest.raises(SpecError, match=match):
            RunOptions(**bad)
    with pytest.raises(SpecError, match="no experiment named 'q_lamda' .*did you mean 'q_lambda_bag_shake'"):
        run_experiment("q_lamda", RunOptions(out=tmp_path / "x"))
    with pytest.raises(SpecError, match="run_experiment: int is not an experiment"):
        run_experiment(3, RunOptions(out=tmp_path / "x"))

    out = tmp_path / "r"
    result = run_experiment(as_dict, RunOptions(out=out, progress=False, chunk_size=4))
    assert repr(result).startswith(f"RunResult(out='{out}', cells=2, runs=16, computed=16") and len(repr(result)) < 200
    ctx = Context.load(out)
    runs = ctx.runs()
    ordered = per_run_stats(ctx, runs)
    pd.testing.assert_frame_equal(per_run_stats(ctx, runs.sample(frac=1.0, random_state=0)), ordered)
    some = per_run_stats(ctx, runs[runs["replicate"] % 2 == 0])
    pd.testing.assert_frame_equal(some.reset_index(drop=True),
                                  ordered[ordered["replicate"] % 2 == 0].reset_index(drop=True))
    with pytest.raises(ResultsError, match="runs of cell 0 do not all have rows 1 to 6 .*replicate 0 has 5"):
        per_run_stats(ctx, runs[runs["episode"] > 1])
    with pytest.raises(SpecError, match=r"learner.alpha = \[0.05, 0.1\] is a list; a selection names one value"):
        ctx.select({"learner.alpha": [0.05, 0.1]})
    with pytest.raises(SpecError, match=r'learner.alpha = "0.05" is a str, but the cells\' learner.alpha is one of 0.05, 0.1'):
        ctx.select({"learner.alpha": "0.05"})
    assert [c["index"] for c in ctx.select({"learner.alpha": 0.1})] == [1]
    with pytest.raises(SpecError, match=r"--last 2.5: must be a whole number"):
        write_summary(out, last=2.5, write=False)

    parts = sorted((out / "runs.parquet").glob("part-*.parquet"))
    assert len(parts) == 4
    parts[0].unlink()  # its done part stays: these 4 runs are no longer done
    assert "**Incomplete: 12 of 16 runs are saved**" in write_summary(out, write=False)
    again = run_experiment(as_dict, RunOptions(out=out, progress=False, chunk_size=4))
    assert (again.skipped_runs, sum(t.runs for t in again.timings)) == (12, 4)
    pd.testing.assert_frame_equal(Context.load(out).runs(), runs, check_exact=True)  # the same runs, computed again
    damaged = sorted((out / "runs.parquet").glob("part-*.parquet"))[1]
    damaged.write_bytes(damaged.read_bytes()[:100])
    with pytest.raises(ResultsError, match=rf"{damaged.name} cannot be read .*delete it and rerun"):
        Context.load(out).runs()


def test_paper_rows_say_what_our_number_is_taken_over(tmp_path):
    """A claim's words name the paper's window ("over 50 episodes"); the row says ours: all 6
    episodes of these runs, the last 3 (table.last), or the last 2 when re-read with --last 2.
    A comparison's label names the file's episodes too: its metric column says the runs'."""
    from hrljax.experiment.reduce import write_summary

    claims = [{"claim": "mean time", "metric": "duration_s", "window": "all", "value": 10.4},
              {"claim": "final time", "metric": "duration_s", "window": "last", "value": 5.9},
              {"claim": "first reward", "metric": "first_reward", "value": 5}]
    out = tmp_path / "r"
    raw = tiny(experiment__replicates=2, env__max_actions=[20, 30])
    raw["paper"] = claims
    raw["compare"] = [{"label": "20 vs 30, all 6 episodes", "a": {"env.max_actions": 20},
                       "b": {"env.max_actions": 30}, "metrics": ["duration_s"], "window": "last"}]
    run_experiment(load_spec(raw), RunOptions(out=out, progress=False))
    over = pd.read_csv(out / "paper_vs_ours.csv")["ours_over"].tolist()
    assert over == [w for w in ("all 6 episodes", "last 3 of 6 episodes", "within 6 episodes") for _ in "ab"]  # both cells
    text = (out / "summary.md").read_text()
    assert "| ours over |" in text and "not the experiment file's length" not in text and "is more than" not in text
    assert pd.read_csv(out / "significance.csv")["over"].tolist() == ["last 3 of 6 episodes"]
    assert "| 20 vs 30, all 6 episodes | duration_s (last 3 of 6 episodes) |" in text
    assert "| last 2 of 6 episodes |" in write_summary(out, last=2, write=False)
    short = tmp_path / "short"  # runs cut with --set: the verdicts beside the paper are said to say little,
    # the episodes' horizon too (env.max_actions): a paper's times were measured against its own
    run_experiment(load_spec(raw, overrides=["trial.episodes=2", "env.max_actions=[20,30]", "learner.alpha=0.2"]),
                   RunOptions(out=short, progress=False))
    text = (short / "summary.md").read_text()  # and the 'last 3' window, longer than the runs, is said to be all of them
    assert "**These runs are not the experiment file's length** (`trial.episodes=2`, `env.max_actions=[20,30]`)" in text
    assert "`table.last = 3` is more than the 2 episodes each run has: the 'last 2' columns are over all" in text
    assert pd.read_csv(short / "paper_vs_ours.csv")["ours_over"].tolist()[2] == "last 2 of 2 episodes"
    assert "| 20 vs 30, all 6 episodes | duration_s (last 2 of 2 episodes) |" in text
    assert "a comparison's label gives the file's episodes; the metric column gives the rows" in text


def test_a_sweep_given_more_values_reuses_the_folders_runs(tmp_path):
    """learner.alpha = [0.05, 0.1] then [0.05, 0.1, 0.2] into one folder: the two shared cells
    keep their runs (bit for bit, not run again), the new one runs, and the tables show the
    three; narrowed back to [0.1], the folder keeps the others on disk, out of the tables.
    Another seed shares no run key and is still refused."""
    from hrljax.core.errors import ResultsError

    out = tmp_path / "sweep"
    first = run(tmp_path, "sweep", tiny(learner__alpha=[0.05, 0.1], experiment__replicates=2))
    result = run_experiment(load_spec(tiny(learner__alpha=[0.05, 0.1, 0.2], experiment__replicates=2)),
                            RunOptions(out=out, progress=False))
    assert result.skipped_runs == 4 and len(result.timings) == 1 and result.timings[0].runs == 2
    wide = Context.load(out).runs()
    again = wide[wide["learner.alpha"] < 0.15].sort_values(["cell_id", "replicate", "episode"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(again[METRICS], first[METRICS], check_exact=True)
    alone = run(tmp_path, "alone", tiny(learner__alpha=0.2, experiment__replicates=2))
    new = wide[wide["learner.alpha"] == 0.2].reset_index(drop=True)
    pd.testing.assert_frame_equal(new[METRICS], alone[METRICS], check_exact=True)
    assert pd.read_csv(out / "summary.csv")["learner.alpha"].tolist() == [0.05, 0.1, 0.2]
    result = run_experiment(load_spec(tiny(learner__alpha=[0.1], experiment__replicates=2)),
                            RunOptions(out=out, progress=False))
    assert result.skipped_runs == 2 and not result.timings
    assert len(Context.load(out).runs()["cell"].unique()) == 1
    with pytest.raises(ResultsError, match=r"cannot reuse: it was made with seed 3, this run has seed 4 \(--seed\)"):
        run(tmp_path, "sweep", tiny(learner__alpha=[0.1], experiment__replicates=2, experiment__seed=4))

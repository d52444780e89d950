"""The statistics of the convergence tables against direct scipy/numpy computations."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from hrljax.experiment import stats
from hrljax.experiment.reduce import _censored, _first_episode


def test_median_iqr_interpolates_like_numpy_on_finite_values():
    rng = np.random.default_rng(0)
    for n in (2, 5, 16, 101):
        x = rng.integers(1, 60, n).astype(float)
        mi = stats.median_iqr(x)
        np.testing.assert_allclose([mi.q25, mi.median, mi.q75], np.quantile(x, [0.25, 0.5, 0.75]))
        assert mi.reached == 1.0 and mi.n == n
    assert stats.median_iqr([10.0, 20.0]).median == 15.0


def test_median_iqr_never_and_not_measured():
    mi = stats.median_iqr([3.0, 5.0, np.inf, np.inf, np.nan])
    assert mi.n == 4  # NaN: not measured, left out
    assert mi.reached == 0.5
    assert mi.q25 == pytest.approx(4.5) and np.isposinf(mi.median) and np.isposinf(mi.q75)
    assert stats.median_iqr([3.0, 5.0, 7.0, np.inf]).median == 6.0  # under half never: finite
    empty = stats.median_iqr([np.nan, np.nan])
    assert empty.n == 0 and np.isnan(empty.median) and np.isnan(empty.reached)


def test_first_episode_is_one_based_and_inf_when_never():
    mat = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(_first_episode(mat, "above", 0.5), [3.0, 1.0, np.inf])
    np.testing.assert_array_equal(_first_episode(mat, "at_most", 0.0), [1.0, 2.0, 1.0])


def test_censoring_uses_each_runs_own_cell_length():
    """Cell 0 ran 10 episodes and never got there; cell 1 ran 100 and got there at 50: the
    censored value of cell 0's runs is 11, whichever side of the comparison it is on."""
    prs = pd.DataFrame({"cell": [0, 0, 1, 1], "t": [np.inf, np.inf, 50.0, np.nan],
                        "nonfinite": [False] * 4, "n_episodes": [10, 10, 100, 100]})
    np.testing.assert_array_equal(_censored(prs, [0], "t"), [11.0, 11.0])
    np.testing.assert_array_equal(_censored(prs, [1], "t"), [50.0, np.nan])
    np.testing.assert_array_equal(_censored(prs, [0, 1], "t"), [11.0, 11.0, 50.0, np.nan])


def test_two_sample_matches_scipy():
    rng = np.random.default_rng(1)
    a, b = rng.normal(1.0, 1.0, 40), rng.normal(1.5, 2.0, 55)
    ts = stats.two_sample(np.append(a, np.nan), b)  # a non-finite value is left out
    t, tp = sps.ttest_ind(a, b, equal_var=False)
    u, up = sps.mannwhitneyu(a, b, alternative="two-sided")
    assert (ts.n_a, ts.n_b) == (40, 55)
    assert ts.welch_t == pytest.approx(t) and ts.welch_p == pytest.approx(tp)
    assert ts.mwu_u == pytest.approx(u) and ts.mwu_p == pytest.approx(up)
    pairs = a[:, None] - b[None, :]  # every pair, counted: P(a > b) with ties half
    assert ts.p_greater() == pytest.approx((pairs > 0).mean() + 0.5 * (pairs == 0).mean())
    tied = stats.two_sample([1.0, 2.0, 2.0], [2.0, 3.0])
    assert tied.p_greater() == pytest.approx((0 + 0 + 0.5 + 0.5) / 6)


def test_holm_matches_the_step_down_procedure():
    """Holm (1979) written as the procedure it is: test the smallest p at alpha / m, the
    next at alpha / (m - 1), ..., and stop at the first that fails. The adjusted p value of
    a hypothesis is the smallest alpha at which the procedure rejects it."""
    def rejected(p, alpha):
        order, out = np.argsort(p, kind="stable"), np.zeros(len(p), bool)
        for k, i in enumerate(order):
            if p[i] > alpha / (len(p) - k):
                break
            out[i] = True
        return out

    rng = np.random.default_rng(4)
    p = np.concatenate([rng.uniform(0, 0.05, 6), rng.uniform(0, 1, 6)])
    adj = stats.holm(np.insert(p, 3, np.nan))  # a row with no test stays NaN and is not counted
    assert np.isnan(adj[3])
    adj = np.delete(adj, 3)
    alphas = np.unique(np.concatenate([adj, adj * (1 - 1e-9), [0.01, 0.05, 0.2]]))
    for alpha in alphas[alphas < 1]:  # adjusted p values are capped at 1: at alpha = 1 the two differ
        np.testing.assert_array_equal(adj <= alpha, rejected(p, alpha), err_msg=f"alpha={alpha}")
    assert np.all(adj >= p) and np.all(adj <= 1.0)
    assert stats.holm([0.01, 0.04, 0.03]).tolist() == pytest.approx([0.03, 0.06, 0.06])


def test_mean_ci_covers_and_switches_to_normal_for_large_cells():
    rng = np.random.default_rng(2)
    x = rng.exponential(2.0, 300)
    ci = stats.mean_ci(x)
    assert ci.method == "bootstrap" and ci.lo < x.mean() < ci.hi
    half = 1.96 * x.std(ddof=1) / np.sqrt(len(x))
    assert ci.hi - ci.lo == pytest.approx(2 * half, rel=0.15)  # bootstrap ~ normal theory here
    big = rng.exponential(2.0, stats.BOOTSTRAP_MAX_N + 1)
    ci_big = stats.mean_ci(big)
    half_big = sps.norm.ppf(0.975) * big.std(ddof=1) / np.sqrt(len(big))
    assert ci_big.method == "normal"
    assert (ci_big.lo, ci_big.hi) == pytest.approx((big.mean() - half_big, big.mean() + half_big))


def test_median_run_is_the_run_nearest_the_cells_median():
    from hrljax.core.errors import ResultsError
    from hrljax.experiment.policy import median_run

    prs = pd.DataFrame({"cell": [0, 0, 0, 0, 0, 1, 1, 1],
                        "replicate": [0, 1, 2, 3, 4, 0, 1, 2],
                        "share_y:last": [0.875, 0.125, np.nan, 0.5, 0.625, 0.75, 0.25, 0.375]})
    # cell 0's finite values: median 0.5625, 0.5 and 0.625 equally near (binary-exact): the lower replicate
    assert median_run(prs, 0, "share_y:last") == (3, 0.5625, 0.5)
    assert median_run(prs, 1, "share_y:last") == (2, 0.375, 0.375)
    # a tie float rounding breaks (|0.7 - 0.4| > |0.1 - 0.4| by 6e-17): still the lower replicate
    two = pd.DataFrame({"cell": [0, 0], "replicate": [0, 1], "share_y:last": [0.7, 0.1]})
    assert median_run(two, 0, "share_y:last") == (0, pytest.approx(0.4), 0.7)
    prs.loc[prs["cell"] == 1, "share_y:last"] = np.nan
    with pytest.raises(ResultsError, match="no run of cell 1 has a finite 'share_y:last'"):
        median_run(prs, 1, "share_y:last")


def test_paired_matches_scipy_and_drops_incomplete_pairs():
    rng = np.random.default_rng(3)
    base = rng.normal(10.0, 3.0, 30)
    a, b = base + rng.normal(0.6, 0.5, 30), base.copy()
    a[4], b[7] = np.nan, np.inf  # a run left out on either side leaves its pair out
    keep = np.isfinite(a) & np.isfinite(b)
    pt = stats.paired(a, b)
    t, tp = sps.ttest_rel(a[keep], b[keep])
    assert pt.n == 28 and pt.mean_diff == pytest.approx(np.mean(a[keep] - b[keep]))
    assert pt.t == pytest.approx(t) and pt.t_p == pytest.approx(tp)
    assert pt.wilcoxon_p == pytest.approx(sps.wilcoxon(a[keep] - b[keep]).pvalue)
    # the pairing is what makes the shift visible: the unpaired tests do not see it
    assert pt.t_p < 1e-3 and stats.two_sample(a, b).welch_p > 0.1
    same = stats.paired([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert (same.t_p, same.wilcoxon_p, same.mean_diff) == (1.0, 1.0, 0.0)
    shifted = stats.paired([2.0, 3.0, 4.0, 5.0, 6.0, 7.0], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    assert shifted.t == np.inf and shifted.wilcoxon_p == pytest.approx(sps.wilcoxon([1.0] * 6).pvalue)
    assert shifted.t_p == shifted.wilcoxon_p == pytest.approx(2 / 2**6)  # not 0 from 6 pairs
    with pytest.raises(ValueError, match="matched one to one"):
        stats.paired([1.0, 2.0], [1.0])


def test_paired_values_are_matched_on_the_replicate():
    from types import SimpleNamespace

    from hrljax.experiment.reduce import _by_replicate, _per_draw

    ctx = SimpleNamespace(cells=[{"key_id": 5}, {"key_id": 5}, {"key_id": 7}, {"key_id": 7}])
    prs = pd.DataFrame({"cell": [0, 0, 0, 1, 1, 1], "replicate": [0, 1, 2, 2, 0, 1],
                        "x": [1.0, 2.0, 3.0, 30.0, 10.0, 20.0], "t": [np.inf, 4.0, 2.0, 5.0, np.inf, 1.0],
                        "nonfinite": [False, False, False, False, False, True], "n_episodes": 6})
    a, b = _by_replicate(ctx, prs, [(0, 1)], "x", censor=False)
    np.testing.assert_array_equal(a, [1.0, 3.0])  # cell 1's replicate 1 was left out: no pair
    np.testing.assert_array_equal(b, [10.0, 30.0])
    a, b = _by_replicate(ctx, prs, [(0, 1)], "t", censor=True)  # never: one episode past the end
    np.testing.assert_array_equal(a, [7.0, 2.0])
    np.testing.assert_array_equal(b, [7.0, 5.0])
    # several pairs (a pooled comparison) of other draws: concatenated pair by pair; a
    # replicate that cell 2 did not run leaves its pair out
    more = pd.DataFrame({"cell": [2, 2, 3, 3, 3], "replicate": [0, 1, 0, 1, 2], "x": [100.0, 200.0, 7.0, 8.0, 9.0],
                         "t": 1.0, "nonfinite": False, "n_episodes": 6})
    two = pd.concat([prs, more], ignore_index=True)
    a, b = _by_replicate(ctx, two, [(0, 1), (2, 3)], "x", censor=False)
    np.testing.assert_array_equal(a, [1.0, 3.0, 100.0, 200.0])
    np.testing.assert_array_equal(b, [10.0, 30.0, 7.0, 8.0])
    # pairs that drew the same random numbers (one key_id: cells pooled over a pair_over
    # setting) are one draw: averaged per replicate, over the pairs present
    ctx.cells[2]["key_id"] = ctx.cells[3]["key_id"] = 5
    a, b = _by_replicate(ctx, two, [(0, 1), (2, 3)], "x", censor=False)
    np.testing.assert_array_equal(a, [50.5, 3.0, 200.0])  # replicates 0, 2 (one pair), 1 (the other)
    np.testing.assert_array_equal(b, [8.5, 30.0, 8.0])
    # and so are the runs of one side for the unpaired tests: cells 0 and 2 share key 5
    rows = two[two["cell"].isin([0, 2]) & ~two["nonfinite"]]
    np.testing.assert_array_equal(_per_draw(ctx, two, [0, 2], rows["x"]), [50.5, 101.0, 3.0])
    ctx.cells[2]["key_id"] = 9
    np.testing.assert_array_equal(_per_draw(ctx, two, [0, 2], rows["x"]), [1.0, 2.0, 3.0, 100.0, 200.0])
    # a folder still running: cell 3 has no runs yet, its pairs are missing, not an error
    a, b = _by_replicate(ctx, prs, [(0, 1), (2, 3)], "x", censor=False)
    np.testing.assert_array_equal(b, [10.0, 30.0])


def test_paper_verdict_against_an_iqr_that_ends_at_never():
    from pathlib import Path

    from hrljax.experiment.reduce import Context, claim_table
    from hrljax.experiment.spec import Claim, TableSpec, Threshold

    record = {"cells": [{"index": 0, "label": {}, "settings": {}}], "columns": [], "metrics": []}
    table = TableSpec(None, 3, [Threshold("t", "reward", "above", 0.0)], [])
    claims = [Claim(f"paper {v}", v, "t", "all", {}) for v in (2.0, 30.0, 1.0)]
    ctx = Context(Path("."), record, table, claims, [], [])
    prs = pd.DataFrame({"cell": [0] * 4, "t": [4.0, 6.0, np.inf, np.inf], "nonfinite": [False] * 4})
    verdict = claim_table(ctx, prs).set_index("paper")["paper_inside_interval"]
    # IQR [5.5, never]: 30 episodes (or never) is inside, 2 and 1 are outside
    assert (verdict[30.0], verdict[2.0], verdict[1.0]) == (True, False, False)
    assert stats.median_iqr(prs["t"]).q25 == 5.5


def test_episode_bands_match_numpy_and_stay_within_the_runs():
    from hrljax.experiment.plots import episode_bands
    rng = np.random.default_rng(3)
    # a skewed, non-negative metric (a loss): 5 runs, mostly near 0, one large
    x = np.abs(rng.normal(size=(2, 5, 4))) ** 3
    runs = pd.DataFrame([{"cell": c, "replicate": r, "episode": e + 1, "loss": x[c, r, e]}
                         for c in range(2) for r in range(5) for e in range(4)])
    ci = episode_bands(runs, "loss").set_index(["cell", "episode"])
    sd = episode_bands(runs, "loss", band="sd").set_index(["cell", "episode"])
    clipped = 0
    for c in range(2):
        for e in range(4):
            v = x[c, :, e]
            half = 1.96 * v.std(ddof=1) / np.sqrt(5)
            clipped += v.mean() - half < v.min()
            row = ci.loc[(c, e + 1)]
            np.testing.assert_allclose(row["mean"], v.mean())
            np.testing.assert_allclose(row["lo"], max(v.mean() - half, v.min()))
            np.testing.assert_allclose(row["hi"], min(v.mean() + half, v.max()))
            np.testing.assert_allclose(sd.loc[(c, e + 1), "lo"], max(v.mean() - v.std(ddof=1), v.min()))
            np.testing.assert_allclose(sd.loc[(c, e + 1), "hi"], min(v.mean() + v.std(ddof=1), v.max()))
    # the bare normal band of this sample leaves the runs' range somewhere; the drawn one never
    assert clipped > 0 and (ci["lo"] >= 0).all()


def test_ratios_are_sums_over_each_runs_window_in_both_columns(tmp_path):
    """``[[table.ratio]]`` (share of Y moves): per run, the sum of the numerator over the
    window divided by the sum of the denominators, then the mean over runs; both windows
    in summary.csv and in summary.md's convergence table (a ratio over the last rows alone
    may be undefined, as IT_bf's first-lap share is in its unseen last lap)."""
    from helpers import read_runs, tiny

    from hrljax.experiment.runner import RunOptions, run_experiment
    from hrljax.experiment.spec import load_spec

    raw = tiny()
    raw["table"]["ratio"] = [{"name": "share_y", "num": "moves_y", "den": ["moves_x", "moves_y", "moves_z"]}]
    out = tmp_path / "r"
    run_experiment(load_spec(raw), RunOptions(out=out, progress=False))
    runs, last = read_runs(out), raw["table"]["last"]
    moves = ["moves_x", "moves_y", "moves_z"]
    for window, rows in (("all", runs), ("last", runs[runs["episode"] > runs["episode"].max() - last])):
        sums = rows.groupby("replicate")[moves].sum()
        expected = (sums["moves_y"] / sums[moves].sum(axis=1)).mean()
        got = pd.read_csv(out / "summary.csv").loc[0, f"share_y:{window}:mean"]
        assert got == pytest.approx(expected, rel=1e-6) and 0 < got < 1
    header = next(line for line in (out / "summary.md").read_text().splitlines() if line.startswith("| cell"))
    assert "share_y, all" in header and f"share_y, last {last}" in header


def test_a_share_of_runs_gets_the_exact_binomial_interval():
    """OPCR-like values (each run 0 or 1): Clopper-Pearson from the beta quantiles, not a
    bootstrap, whose interval for six failed runs was [0, 0] and called the paper's 20 %
    'outside'; one run gets its interval too ([0, 0.975] for a failure: it printed none);
    values that are not all 0 or 1 keep the bootstrap."""
    for k, n in ((0, 6), (14, 20), (20, 20), (1, 4), (0, 1), (1, 1)):
        x = np.r_[np.ones(k), np.zeros(n - k)]
        ci = stats.mean_ci(x, share=True)
        lo = 0.0 if k == 0 else sps.beta.ppf(0.025, k, n - k + 1)
        hi = 1.0 if k == n else sps.beta.ppf(0.975, k + 1, n - k)
        assert ci.method == "binomial" and ci.mean == k / n
        np.testing.assert_allclose([ci.lo, ci.hi], [lo, hi], rtol=1e-9)
    assert stats.mean_ci(np.zeros(6), share=True).hi > 0.2  # 0 of 6 cannot exclude a true 20 %
    assert stats.mean_ci([0.0, 0.5, 1.0, 1.0], share=True).method == "bootstrap"
    assert stats.mean_ci(np.zeros(6)).method == "exact"  # a count that was 0 in every run is not a share
    assert stats.mean_ci([0.0]).method == "-"  # nor is one run's count
    assert stats.mean_ci([0.0, 1.0, 0.0, 0.0]).method == "bootstrap"


def test_fractions_all_at_one_end_get_the_binomial_bound():
    """Each run's share of laps completed, every run at 1.0: [1, 1] said every lap of every
    run must complete; the mean of values in [0, 1] is bounded as n successes in n are
    (P(X = 1) <= E[X]): its lower end is 0.025 ** (1 / n), Clopper-Pearson's for n of n."""
    ci = stats.mean_ci(np.ones(8), fraction=True)
    assert ci.method == "binomial" and ci.hi == 1.0
    assert ci.lo == pytest.approx(0.025 ** (1 / 8), rel=1e-9)
    assert stats.mean_ci(np.zeros(8), fraction=True).hi == pytest.approx(1 - 0.025 ** (1 / 8), rel=1e-9)
    assert stats.mean_ci([1.0, 0.5, 1.0], fraction=True).method == "bootstrap"  # not all at one end
    assert stats.mean_ci([0.0, 1.0, 1.0], fraction=True).method == "bootstrap"  # nor is a mix of ends


def test_only_an_indicator_over_one_row_is_a_share_of_runs(tmp_path):
    """From a user walkthrough: MINT's beta (a schedule, 1.0 in every run's last episodes),
    a count that was 0 everywhere and a 10-episode mean of 0/1 values got the binomial
    interval because their values happened to be 0 or 1. Now only a metric declared an
    indicator (success here), over a window of one row, is a share of runs."""
    from hrljax.experiment.reduce import Context, cell_table, per_run_stats
    from hrljax.experiment.spec import TableSpec

    runs = pd.DataFrame({"cell": 0, "replicate": np.repeat(np.arange(4), 3), "episode": np.tile([1, 2, 3], 4),
                         "success": [0, 1, 1, 1, 0, 0, 0, 0, 0, 1, 1, 1], "beta": 1.0, "count": 0.0})
    record = {"columns": [], "replicates": 4, "seed": 0, "groups": [{"index": 0, "metrics": ["success", "beta", "count"]}],
              "cells": [{"index": 0, "label": {}, "settings": {}, "group": 0}],
              "metrics": [{"name": "success", "better": 1, "indicator": True},
                          {"name": "beta", "better": 0, "indicator": False},
                          {"name": "count", "better": 0, "indicator": False}]}

    def table(last):
        ctx = Context(tmp_path, record, TableSpec(["success", "beta", "count"], last, [], []), [], [], [])
        return cell_table(ctx, per_run_stats(ctx, runs)).iloc[0]

    one = table(1)  # success over the last episode: 2 of 4 runs, Clopper-Pearson
    np.testing.assert_allclose([one["success:last:lo"], one["success:last:hi"]],
                               [sps.beta.ppf(0.025, 2, 3), sps.beta.ppf(0.975, 3, 2)], rtol=1e-9)
    assert one["beta:last:lo"] == one["beta:last:hi"] == 1.0  # exact: one value everywhere
    assert one["count:all:lo"] == one["count:all:hi"] == 0.0
    two = table(2)  # the same 0/1 values as means of two episodes: a bootstrap, not a share of runs
    assert two["success:last:mean"] == 0.5 and two["success:last:lo"] == 0.0
    # every run succeeded in its last two episodes: a fraction at 1 in 4 of 4 runs, bounded as 4 of 4
    runs.loc[runs["episode"] > 1, "success"] = 1
    assert table(2)["success:last:lo"] == pytest.approx(0.025 ** (1 / 4), rel=1e-9)


def test_lifelong_rows_say_which_laps_are_unseen():
    """IT_bf's table rows said 'all 3 laps' where 2 were the hall's and 1 the unseen map's."""
    from pathlib import Path

    from hrljax.experiment.reduce import Context
    from hrljax.experiment.spec import TableSpec

    def ctx(trial, settings):
        record = {"cells": [{"index": 0, "label": {}, "settings": settings}], "columns": [], "metrics": [],
                  "components": {"trial": {"name": trial}}}
        return Context(Path("."), record, TableSpec(None, 1, [], []), [], [], [])

    lifelong = ctx("lifelong", {"trial.laps": 2, "trial.unseen_laps": 1})
    assert lifelong.row_label(3) == "3 laps (2 training, 1 unseen)"
    assert lifelong.row_label(1) == "1 lap" and lifelong.row_label() == "lap"
    assert ctx("lifelong", {"trial.laps": 2, "trial.unseen_laps": 0}).row_label(2) == "2 laps"
    assert ctx("episodic", {"trial.block": 100}).row_label(3) == "3 blocks of 100 episodes"
    # the figures shade the unseen laps and name them (IT_bf's curves read its last lap as learning)
    from matplotlib.figure import Figure

    from hrljax.experiment.plots import mark_row_spans

    ax = Figure().subplots()
    mark_row_spans(ax, ctx("lifelong", {"trial.laps": 8, "trial.unseen_laps": 1}))
    (span,) = ax.patches
    from matplotlib.patches import Rectangle

    xs = ([span.get_x(), span.get_x() + span.get_width()] if isinstance(span, Rectangle)  # matplotlib >= 3.9
          else list(np.asarray(span.get_xy())[:, 0]))
    assert (min(xs), max(xs)) == (8.5, 9.5) and [t.get_text() for t in ax.texts] == ["unseen map"]
    ax = Figure().subplots()
    mark_row_spans(ax, ctx("episodic", {"trial.block": 1}))
    assert not ax.patches and not ax.texts


def test_rows_of_one_value_stay_out_of_holm_and_an_empty_side_gives_no_row():
    """From a user walkthrough: '10.0 vs 10.0' (every run of both cells the same value), and
    paired cells equal run for run, were p values of 1 counted in Holm's family, raising the
    other rows' adjusted p; a pooled side that --set narrowed to no cell printed a row of '-'
    while 'Left out' named it."""
    from pathlib import Path

    from hrljax.experiment.reduce import Context, compare_table, markdown
    from hrljax.experiment.spec import Compare, TableSpec

    cells = [{"index": i, "label": {"c": name}, "settings": {}, "key_id": i % 3} for i, name in enumerate("xyzw")]
    record = {"name": "t", "cells": cells, "columns": ["c"], "replicates": 6, "seed": 0, "groups": [],
              "metrics": [{"name": "r", "better": 1, "indicator": False}, {"name": "s", "better": 1, "indicator": False}]}
    rng = np.random.default_rng(0)
    x = rng.normal(1, 1, 6)  # w shares x's run keys and, run for run, its values (an advisor never asked)
    prs = pd.DataFrame({"cell": np.repeat([0, 1, 2, 3], 6), "replicate": np.tile(np.arange(6), 4),
                        "r:all": np.r_[x, rng.normal(0, 1, 6), rng.normal(0, 1, 6), x],
                        "s:all": 10.0, "nonfinite": False, "n_episodes": 5, "c": np.repeat(list("xyzw"), 6)})
    compares = [Compare({"c": "x"}, {"c": "y"}, ["r", "s"], "all", label="x vs y"),
                Compare({"c": "x"}, {"c": "gone"}, ["r"], "all", label="x vs gone", pool=True),
                Compare({"c": "x"}, {"c": "w"}, ["r"], "all", label="x vs w")]
    ctx = Context(Path("."), record, TableSpec(None, 1, [], []), [], compares, [])
    table = compare_table(ctx, prs)
    assert table["label"].tolist() == ["x vs y", "x vs y", "x vs w"]  # no row for the side with no cell
    varying, constant, same_runs = table.iloc[0], table.iloc[1], table.iloc[2]
    assert constant["constant"] and np.isnan(constant["holm_p"])
    assert same_runs["paired_n"] == 6 and same_runs["constant"] and np.isnan(same_runs["holm_p"])
    assert varying["holm_p"] == varying["welch_p"]  # a family of one: Holm leaves it as it is
    assert "compare 'x vs gone', b (c=gone)" in ctx.unmatched  # named by its label
    text = markdown(ctx, pd.DataFrame(), pd.DataFrame(), table)
    assert "Holm p (of 1)" in text and "- (nothing to test)" in text
    row = next(line for line in text.splitlines() if line.startswith("| x vs y | s"))
    assert "| - | - | - | - | - (nothing to test) |" in row  # no test's p of 1 (nor a rank direction) beside it


def test_a_threshold_comparison_counts_the_runs_that_never_reached_it():
    """From a user walkthrough: 'eval80 301 vs 99.8' where every run of a never reached the
    threshold (301 is one past the end): the row now says so ('never 6 / 0')."""
    from pathlib import Path

    from hrljax.experiment.reduce import Context, compare_table, markdown
    from hrljax.experiment.spec import Compare, TableSpec, Threshold

    cells = [{"index": i, "label": {"c": n}, "settings": {}, "key_id": i} for i, n in enumerate("xy")]
    record = {"name": "t", "cells": cells, "columns": ["c"], "replicates": 6, "seed": 0, "groups": [],
              "metrics": [{"name": "r", "better": 1, "indicator": False}]}
    prs = pd.DataFrame({"cell": np.repeat([0, 1], 6), "replicate": np.tile(np.arange(6), 2),
                        "t": np.r_[np.full(6, np.inf), np.arange(1.0, 7.0)], "nonfinite": False,
                        "n_episodes": 300, "c": np.repeat(list("xy"), 6)})
    ctx = Context(Path("."), record, TableSpec(None, 1, [Threshold("t", "r", "above", 0.0)], []), [],
                  [Compare({"c": "x"}, {"c": "y"}, ["t"], "all", label="x vs y")], [])
    row = compare_table(ctx, prs).iloc[0]
    assert (row["never_a"], row["never_b"], row["mean_a"]) == (6, 0, 301.0)
    assert "6 / 6; never 6 / 0" in markdown(ctx, pd.DataFrame(), pd.DataFrame(), compare_table(ctx, prs))


def test_a_row_gives_the_direction_the_ranks_read_and_marks_it_against_the_means():
    """From a user walkthrough: Fig. 9B under Q alone showed 'eval100 17.7 vs 15.3, -15.4 %'
    beside Mann-Whitney p = 6e-5, which said the opposite (most runs faster; the 7 % that never
    get there, counted one past the end, moved the mean). The row now gives P(a better), the
    direction the rank test reads, counted here pair by pair."""
    from pathlib import Path

    from hrljax.experiment.reduce import Context, compare_table, markdown
    from hrljax.experiment.spec import Compare, TableSpec, Threshold

    cells = [{"index": i, "label": {"c": n}, "settings": {}, "key_id": i} for i, n in enumerate("xy")]
    record = {"name": "t", "cells": cells, "columns": ["c"], "replicates": 6, "seed": 0, "groups": [],
              "metrics": [{"name": "r", "better": 1, "indicator": False}, {"name": "u", "better": 0, "indicator": False}]}
    a_t, b_t = np.r_[2.0, 2, 3, 2, 4, np.inf], np.r_[5.0, 5, 3, 6, 5, 5]  # a faster but for one that never gets there
    a_r, b_r = np.r_[1.0, 2, 3, 4, 5, 6], np.r_[0.5, 1, 2, 2, 3, 9]
    prs = pd.DataFrame({"cell": np.repeat([0, 1], 6), "replicate": np.tile(np.arange(6), 2), "t": np.r_[a_t, b_t],
                        "r:all": np.r_[a_r, b_r], "u:all": np.r_[a_r, b_r], "nonfinite": False, "n_episodes": 300,
                        "c": np.repeat(list("xy"), 6)})
    ctx = Context(Path("."), record, TableSpec(None, 1, [Threshold("t", "r", "above", 0.0)], []), [],
                  [Compare({"c": "x"}, {"c": "y"}, ["t", "r", "u"], "all", label="x vs y")], [])
    table = compare_table(ctx, prs)
    t, r, u = (table[table["stat"] == s].iloc[0] for s in ("t", "r", "u"))

    def chance(x, y):  # P(x > y), ties half, over every pair
        d = x[:, None] - y[None, :]
        return (d > 0).mean() + 0.5 * (d == 0).mean()

    censored = np.where(np.isinf(a_t), 301.0, a_t)  # never: one episode past the end
    assert t["improvement_pct"] < 0 and t["p_a_better"] == pytest.approx(chance(b_t, censored))  # fewer is better
    assert t["p_a_better"] > 0.5
    assert r["improvement_pct"] > 0 and r["p_a_better"] == pytest.approx(chance(a_r, b_r))
    assert u["p_a_better"] == pytest.approx(chance(a_r, b_r))  # no better direction: that a is larger
    rows = {line.split(" | ")[1]: line for line in markdown(ctx, pd.DataFrame(), pd.DataFrame(), table).splitlines()
            if line.startswith("| x vs y |")}
    assert f"| {chance(b_t, censored):.3f} (against the means) |" in rows["t (within 300 episodes)"]
    assert f"| {chance(a_r, b_r):.3f} |" in rows["r (all 300 episodes)"]
    assert f"| {chance(a_r, b_r):.3f} (a > b) |" in rows["u (all 300 episodes)"]


def test_unseen_laps_are_shaded_for_every_cell_of_a_laps_grid():
    """A grid over trial.laps moves IT_bf's unseen lap: the figures shaded the first cell's
    only (lap 2 for laps=1, so the laps=2 cells' unseen lap 3 read as training)."""
    from pathlib import Path

    from hrljax.experiment.reduce import Context
    from hrljax.experiment.spec import TableSpec

    def record(laps):
        cells = [{"index": i, "label": {"trial.laps": n}, "settings": {"trial.laps": n, "trial.unseen_laps": 1}}
                 for i, n in enumerate(laps)]
        return {"components": {"trial": {"name": "lifelong"}}, "cells": cells, "columns": ["trial.laps"]}

    one = Context(Path("."), record([2, 2]), TableSpec(None, 1, [], []), [], [], [])
    assert one.row_spans() == [(2.5, 3.5, "unseen map")]
    grid = Context(Path("."), record([1, 2, 1]), TableSpec(None, 1, [], []), [], [], [])
    assert grid.row_spans() == [(1.5, 2.5, "unseen map (cells 0, 2)"), (2.5, 3.5, "unseen map (cell 1)")]
    # and a paper row of the laps=2 cell names its own laps ("3 laps" had no note: the first cell's)
    assert grid.row_label(3, grid.cells[1]["settings"]) == "3 laps (2 training, 1 unseen)"
    assert grid.row_label(2) == "2 laps (1 training, 1 unseen)"


def test_a_pooled_comparison_of_a_folder_still_running_pools_the_same_part_of_the_grid():
    """A 2 x 3 grid (a: adaptive or not, e: three values) with runs of only one adaptive cell
    and all fixed ones: 'pooled over 3 and 3 cells' compared that one cell's runs with three
    cells' (unlike parts of the grid, paired besides). Now the pairs whose both cells have
    runs are pooled, and the row says how many of the grid's cells that is."""
    from pathlib import Path

    from hrljax.experiment.reduce import Context, compare_table
    from hrljax.experiment.spec import Compare, TableSpec

    cells = [{"index": i, "label": {"a": a, "e": e}, "settings": {}, "key_id": e}
             for i, (a, e) in enumerate((a, e) for a in (True, False) for e in (1, 2, 3))]
    record = {"name": "t", "cells": cells, "columns": ["a", "e"], "replicates": 5, "seed": 0, "groups": [],
              "metrics": [{"name": "r", "better": 1, "indicator": False}]}
    rng = np.random.default_rng(1)
    have = [0, 3, 4, 5]  # adaptive only at e = 1; the fixed cells all run
    prs = pd.DataFrame({"cell": np.repeat(have, 5), "replicate": np.tile(np.arange(5), len(have)),
                        "r:all": rng.normal(0, 1, 5 * len(have)) + np.repeat([10.0 * c for c in have], 5),
                        "nonfinite": False, "n_episodes": 5})
    ctx = Context(Path("."), record, TableSpec(None, 1, [], []), [],
                  [Compare({"a": True}, {"a": False}, ["r"], "all", label="adaptive vs fixed", pool=True)], [])
    [row] = compare_table(ctx, prs).to_dict("records")
    assert row["within"] == "pooled over 1 and 1 cells (of 3 and 3: the others have no runs yet, nor the cells they match)"
    r = prs.set_index(["cell", "replicate"])["r:all"]
    assert (row["n_a"], row["n_b"], row["paired_n"]) == (5, 5, 5)
    assert row["mean_a"] == pytest.approx(r.loc[0].mean()) and row["mean_b"] == pytest.approx(r.loc[3].mean())
    assert row["paired_t_p"] == pytest.approx(sps.ttest_rel(r.loc[0], r.loc[3]).pvalue)
    full = pd.concat([prs, prs[prs["cell"] == 3].assign(cell=1), prs[prs["cell"] == 3].assign(cell=2)])
    [row] = compare_table(ctx, full).to_dict("records")
    assert row["within"] == "pooled over 3 and 3 cells" and row["n_a"] == 15
    # cell 1 partly run (replicates 0 and 1): its pair's cell 4 is pooled with those two runs only,
    # so that both sides weigh every pair alike, as the paired test beside them does
    part = full[(full["cell"] != 1) | (full["replicate"] < 2)]
    [row] = compare_table(ctx, part).to_dict("records")
    assert row["within"] == "pooled over 3 and 3 cells; of partly run cells, the replicates both cells of a pair have"
    assert (row["n_a"], row["n_b"], row["paired_n"]) == (12, 12, 12)
    keep = part[(part["cell"] != 4) | (part["replicate"] < 2)]
    x = keep.set_index("cell")["r:all"]
    assert row["mean_a"] == pytest.approx(x.loc[[0, 1, 2]].mean()) and row["mean_b"] == pytest.approx(x.loc[[3, 4, 5]].mean())
    assert row["welch_p"] == pytest.approx(sps.ttest_ind(x.loc[[0, 1, 2]], x.loc[[3, 4, 5]], equal_var=False).pvalue)


def test_a_boolean_setting_is_spelled_as_typed_everywhere():
    """Tables and legends printed learner.backup=True where show, --set and figure titles say
    true: one spelling (reduce.setting_text) for all of them."""
    from hrljax.experiment.plots import cell_label, selection_text
    from hrljax.experiment.reduce import _describe

    label = {"learner.backup": True, "advisor.noise": 0.3, "condition": "lazy", "learner.adaptive": np.bool_(False)}
    want = "learner.backup=true, advisor.noise=0.3, condition=lazy, learner.adaptive=false"
    assert _describe(label) == cell_label({"label": label}) == selection_text(label) == want

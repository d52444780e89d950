"""Reduction of runs into convergence tables (the one place where results are summarised).

From ``runs.parquet`` (one row per run and episode) and ``spec.json`` of a results
folder:

1. per run: the mean of every metric over all episodes and over the last ``table.last``
   episodes; for each ``[[table.threshold]]`` the first episode (1-based) at which the
   metric meets it; for each ``[[table.ratio]]`` the ratio of summed metrics over each
   window (e.g. the share of moves along Y). Runs with a NaN/inf anywhere are left out
   and listed in ``problems.csv`` with their cell and replicate;
2. per cell: mean and 95 % bootstrap CI over runs of each of those, median and IQR of
   each threshold with the share of runs that reached it (:mod:`hrljax.experiment.stats`);
3. the paper's numbers (``[[paper]]``) beside ours, and the significance tests of
   ``[[compare]]``: Welch t and Mann-Whitney U on per-run values, each cell of ``a``
   compared with the cells of ``b`` that agree with it on every other grid column; where
   the two cells share their run keys (they differ only in ``experiment.pair_over``
   settings), run r of one and run r of the other saw the same random numbers, and the
   paired t and Wilcoxon signed-rank tests on the per-replicate differences are given
   too. A pooled comparison (``pool = true``) is paired when its a and b cells match one
   to one on the other grid columns and every matched pair shares its run keys: the
   per-replicate differences of all the matched pairs are tested together. Every table
   ends with a Holm-adjusted p over all its rows.

Written to ``summary.csv`` (one row per cell) and ``summary.md`` (all three tables).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hrljax.core.errors import ResultsError, SpecError, did_you_mean
from hrljax.experiment import stats
from hrljax.experiment.results import SPEC, atomic_write_text, load_done, load_runs
from hrljax.experiment.spec import RUN_FIGURES, Claim, Compare, Figure, TableSpec, parse_reporting


@dataclass
class Context:
    """What the reduction needs, as stored in a results folder's spec.json."""

    out: Path
    record: dict[str, Any]
    table: TableSpec
    claims: list[Claim]
    compares: list[Compare]
    figures: list[Figure]
    unmatched: list[str] = field(default_factory=list)  # selections that matched no cell

    @classmethod
    def load(cls, out: Path) -> "Context":
        """The results folder ``out`` (a :class:`ResultsError` if it is none) as the tables read
        it; :meth:`runs` gives its runs, :attr:`cells` its grid cells."""
        path = Path(out) / SPEC
        if not Path(out).is_dir():
            raise ResultsError(f"{out} is a file, not a results folder" if Path(out).exists() else f"{out}: no such folder")
        if not path.exists():
            raise ResultsError(f"{out} is not an hrljax results folder (no {SPEC})")
        record = json.loads(path.read_text())
        table, claims, compares, figures = parse_reporting(record.get("reporting", {}))
        return cls(Path(out), record, table, claims, compares, figures)

    @property
    def cells(self) -> list[dict[str, Any]]:
        """The grid's cells in table order: dicts of ``index`` (the ``cell`` column of the
        runs and tables), ``cell_id``, ``label`` (its grid columns' values) and ``settings``
        (every setting, dotted: ``"learner.alpha"``)."""
        return self.record["cells"]

    def runs(self, columns: list[str] | str | None = None) -> pd.DataFrame:
        """The folder's runs as the summary reads them: the cells of spec.json (``cell``
        numbered as there) and their first ``replicates`` runs, one row per run and episode
        (or block), sorted by cell, replicate and episode; a folder once run with more
        replicates or other cells keeps those runs on disk, and this leaves them out.
        ``columns``: read only these (a name or a list; ``cell``, ``cell_id``,
        ``replicate`` and ``episode`` always come). For a notebook:
        ``Context.load(folder).runs()`` rather than ``pandas.read_parquet``."""
        cell_ids = {c["cell_id"]: c["index"] for c in self.cells}
        if columns is not None:
            columns = [columns] if isinstance(columns, str) else list(columns)  # "duration_s" is one name
            known = set(self.metric_info) | set(self.columns) | {"cell_id", "replicate", "episode", "steps"}
            for col in columns:
                if col not in known | {"cell"}:
                    raise ResultsError(f"runs(columns=...): {col!r} is not a column of {self.out}'s runs"
                                       f"{did_you_mean(col, known)}; its metrics: {', '.join(self.metric_info)}")
            columns = [c for c in columns if c != "cell"]  # made from cell_id, not read
        return load_runs(self.out, cell_ids, self.record["replicates"], columns)

    def with_settings(self, df: pd.DataFrame, settings: list[str] | str) -> pd.DataFrame:
        """``df`` (rows with a ``cell`` column: :meth:`runs`, summary.csv, per-run
        statistics) with a column per named setting of each row's cell (``"advisor.noise"``,
        or a list of them), whether or not it is a grid axis here: a setting that ``--set``
        fixed is no column of the tables, but every cell still has it."""
        by_cell = {c["index"]: c["settings"] for c in self.cells}
        known = {k for st in by_cell.values() for k in st}
        if "cell" not in df:
            raise ResultsError("with_settings: the frame has no 'cell' column (the cell's number in this "
                               "folder, as runs(), per_run_stats and summary.csv have it)")
        out = df.copy()
        for name in [settings] if isinstance(settings, str) else settings:
            if name not in known:
                raise ResultsError(f"with_settings: {name!r} is not a setting of {self.out}'s cells"
                                   f"{did_you_mean(name, known)}")
            out[name] = df["cell"].map({i: st.get(name) for i, st in by_cell.items()})  # a lookup, no Python per row
        return out

    @property
    def columns(self) -> list[str]:
        """The grid columns that tell cells apart (axes and ``condition``), as in the tables."""
        return self.record["columns"]

    @property
    def metric_info(self) -> dict[str, dict[str, Any]]:
        return {m["name"]: m for m in self.record["metrics"]}

    def row_label(self, n: int | None = None, settings: dict[str, Any] | None = None) -> str:
        """What a row of runs.parquet is: an episode, or a block of them (``trial.block``, read
        from the first cell: a grid that varies it mixes both); with ``n``, "n episodes" or
        "n blocks of B episodes", with the trial's note on those rows for the cell whose
        ``settings`` are given (IT_bf: "3 laps (2 training, 1 unseen)"; default the first)."""
        if settings is None:
            settings = self.cells[0]["settings"] if self.cells else {}
        block = int(settings.get("trial.block", 1) or 1)
        unit = self.row_unit()
        rest = "" if block == 1 else f" of {block} episodes"
        if n is None:
            return f"{unit}{rest}"
        trial = self._component_class("trial")
        note = trial.rows_note(settings, n) if trial is not None else ""
        return f"{n:,} {unit}{'s' if n != 1 else ''}{rest}{note}"

    def row_unit(self) -> str:
        """One row of runs.parquet in a word: "episode", "lap" or "block" (of episodes)."""
        settings = self.cells[0]["settings"] if self.cells else {}
        return self.trial_row() if int(settings.get("trial.block", 1) or 1) == 1 else "block"

    def trial_row(self) -> str:
        """What one row of the trial's metrics is (``Trial.row``: an episode, a lap)."""
        trial = self._component_class("trial")
        return trial.row if trial is not None else "episode"

    def length_settings(self) -> set[str]:
        """The settings that set how long a run or an episode is (``Trial.length_settings``:
        ``trial.episodes``; ``Env.length_settings``: ``env.max_actions``)."""
        return {f"{kind}.{s}" for kind in ("trial", "env") if (cls := self._component_class(kind)) is not None
                for s in cls.length_settings}

    def row_spans(self) -> list[tuple[float, float, str]]:
        """The stretches of rows figures shade (``Trial.row_spans``): every cell's, each named
        once; where cells differ (a grid over ``trial.laps`` moves the unseen laps), a span
        that only some cells have says which in its label."""
        trial = self._component_class("trial")
        if trial is None or not self.cells:
            return []
        per_cell = [tuple(trial.row_spans(c["settings"])) for c in self.cells]
        if len(set(per_cell)) == 1:
            return list(per_cell[0])
        out = []
        for span in dict.fromkeys(s for spans in per_cell for s in spans):
            having = [c["index"] for c, spans in zip(self.cells, per_cell) if span in spans]
            out.append((span[0], span[1], f"{span[2]} (cell{'s' if len(having) > 1 else ''} "
                                          f"{', '.join(map(str, having))})"))
        return out

    def _component_class(self, kind: str):
        from hrljax.core import registry

        name = self.record.get("components", {}).get(kind, {}).get("name")
        try:
            return registry.lookup(kind, name) if name else None
        except SpecError:  # a folder from a version with a component this one lacks
            return None

    def table_metrics(self) -> list[str]:
        """The metrics the tables show (``table.metrics``; all the trial's where not given)."""
        return self.table.metrics or list(self.metric_info)

    def stat_names(self) -> list[str]:
        """Every per-run statistic of the tables: metrics, episodes-to-threshold, ratios
        (the columns of :func:`per_run_stats`, with their windows)."""
        return self.table_metrics() + [t.name for t in self.table.thresholds] + [r.name for r in self.table.ratios]

    def better(self, stat: str) -> int:
        """+1 where more of ``stat`` is better, -1 where less is (time, episodes to a
        threshold), 0 where neither (a share of advised episodes)."""
        if stat in self.metric_info:
            return int(self.metric_info[stat]["better"])
        for t in self.table.thresholds:
            if t.name == stat:
                return -1  # fewer episodes to a threshold is better
        return 0

    def select(self, where: dict[str, Any], what: str = "select") -> list[dict[str, Any]]:
        """The cells (dicts of ``index``, ``label``, ``settings``) matching every
        ``column = value`` of ``where`` (a grid column, e.g. ``"condition"``, or any setting,
        e.g. ``"learner.alpha"``); ``what`` names the caller in errors. A selection that
        matches nothing is also kept in ``unmatched`` (the summary's "Left out")."""
        chosen = select_cells(self.cells, self.columns, where, what)
        if not chosen and f"{what} ({_describe(where)})" not in self.unmatched:
            self.unmatched.append(f"{what} ({_describe(where)})")
        return chosen


def select_cells(cells: list[dict[str, Any]], columns: list[str], where: dict[str, Any], what: str):
    """The cells (dicts with ``label`` and ``settings``) matching every ``column = value`` of
    ``where``; a column that is neither a grid column nor a setting is an error."""
    known = set(columns) | {k for c in cells for k in c["settings"]}
    known |= {k[: -len(".name")] for k in known if k.endswith(".name")}
    for col in where:
        if col not in known:
            raise SpecError(f"{what}: '{col}' is not a grid column or setting{did_you_mean(col, known)}")

    def value(c, col):
        if col in c["label"]:
            return c["label"][col]
        return c["settings"].get(col, c["settings"].get(f"{col}.name"))

    for col, want in where.items():
        if isinstance(want, (list, tuple, set)):
            raise SpecError(f"{what}: {col} = {json.dumps(list(want), default=str)} is a list; a selection names one "
                            "value per column (for several cells on one side of a [[compare]], select what they "
                            "share and set pool = true; in a notebook, select each value and join the lists)")
        present = {json.dumps(v, default=str): v for c in cells if (v := value(c, col)) is not None}
        if present and not any(_same_kind(want, v) for v in present.values()):
            raise SpecError(f"{what}: {col} = {json.dumps(want, default=str)} is {_a(type(want).__name__)}, but the "
                            f"cells' {col} is one of {', '.join(sorted(present))}")
    return [c for c in cells if all(value(c, col) == v for col, v in where.items())]


def _a(noun: str) -> str:
    return f"{'an' if noun[:1] in 'aeiou' else 'a'} {noun}"


def _same_kind(a: Any, b: Any) -> bool:
    """Whether a selection's value ``a`` can equal a cell's value ``b``: numbers with numbers
    (a bool is its own kind), strings with strings."""
    def kind(x):
        return "bool" if isinstance(x, (bool, np.bool_)) else "number" if isinstance(x, (int, float, np.number)) else type(x)
    return kind(a) == kind(b)


def validate_reporting(metric_names: list[str], table: TableSpec, claims: list[Claim], compares: list[Compare],
                       figures: list[Figure] = ()) -> None:
    """Every name used by [table], [[paper]], [[compare]] and [[figure]] must exist (checked before compiling)."""
    metrics = set(metric_names)

    def need(name, where, pool):
        if name not in pool:
            raise SpecError(f"{where}: unknown metric '{name}'{did_you_mean(name, pool)}; "
                            f"available: {', '.join(sorted(pool))}")

    for m in table.metrics or []:
        need(m, "table.metrics", metrics)
    for t in table.thresholds:
        need(t.metric, f"table.threshold '{t.name}'", metrics)
    for r in table.ratios:
        for m in r.num + r.den:
            need(m, f"table.ratio '{r.name}'", metrics)
    pool = metrics | {t.name for t in table.thresholds} | {r.name for r in table.ratios}
    for c in claims:
        need(c.stat, f"paper '{c.claim}'", pool)
    for c in compares:
        for m in c.stats:
            need(m, "compare.metrics", pool)
    for f in figures:
        if f.kind in RUN_FIGURES:
            if f.replicate == "median":
                need(f.metric, f"figure '{f.name}'", pool)
            continue
        need(f.metric, f"figure '{f.name}'", pool if f.kind == "heatmap" else metrics)
        if f.shade is not None:
            need(f.shade, f"figure '{f.name}'.shade", metrics)


# -- per-run statistics -------------------------------------------------------------------

def _first_episode(mat: np.ndarray, op: str, value: float) -> np.ndarray:
    hit = {"above": mat > value, "at_least": mat >= value, "below": mat < value, "at_most": mat <= value}[op]
    first = np.argmax(hit, axis=1).astype(np.float64) + 1
    return np.where(hit.any(axis=1), first, np.inf)  # inf: never; NaN stays "not measured"


def per_run_stats(ctx: Context, runs: pd.DataFrame) -> pd.DataFrame:
    """One row per run (sorted by cell and replicate): cell, replicate, the cell's label
    columns and every per-run statistic (:meth:`Context.stat_names`, ``"metric:all"`` and
    ``"metric:last"``). ``runs`` is :meth:`Context.runs` or any reordering or subset of its
    runs; every run in it must have all its rows (episodes 1 to n, the same n in a cell),
    since the statistics are over a run's whole course."""
    missing = [c for c in ("cell", "replicate", "episode") if c not in runs]
    if missing:
        raise ResultsError(f"per_run_stats: the runs have no {', '.join(map(repr, missing))} column "
                           "(pass Context.runs() or rows of it)")
    group_of = {c["index"]: c["group"] for c in ctx.cells}
    metrics_of = {g["index"]: set(g["metrics"]) for g in ctx.record["groups"]}
    rows = []
    for cell_index, block in runs.groupby("cell", sort=True):
        metric_cols = [m for m in ctx.metric_info if m in runs.columns and m in metrics_of[group_of[cell_index]]]
        reps, episodes = block["replicate"].to_numpy(), block["episode"].to_numpy()
        if not np.all((np.diff(reps) > 0) | ((np.diff(reps) == 0) & (np.diff(episodes) > 0))):  # Context.runs() is sorted
            block = block.sort_values(["replicate", "episode"], kind="stable")
            reps, episodes = block["replicate"].to_numpy(), block["episode"].to_numpy()
        n_ep = int(episodes.max())
        whole = len(block) % n_ep == 0 and (episodes.reshape(-1, n_ep) == np.arange(1, n_ep + 1)).all() and (
            reps.reshape(-1, n_ep) == reps.reshape(-1, n_ep)[:, :1]).all()
        if not whole:
            rows = block.groupby("replicate").size()
            short = rows[rows != n_ep]
            raise ResultsError(f"per_run_stats: the runs of cell {cell_index} do not all have rows 1 to {n_ep}"
                               f" ({ctx.row_label()}s; replicate {short.index[0] if len(short) else rows.index[0]}"
                               f" has {short.iloc[0] if len(short) else 'another set'}): pass whole runs, e.g. "
                               "Context.runs() filtered by cell or replicate, not by episode")
        run_reps = reps.reshape(-1, n_ep)[:, 0]
        n_runs = len(run_reps)
        last = min(ctx.table.last, n_ep)
        out: dict[str, Any] = {"cell": np.full(n_runs, cell_index), "replicate": run_reps}
        mats = {}
        for m in metric_cols:
            mat = block[m].to_numpy(np.float64).reshape(n_runs, n_ep)
            mats[m] = mat
            out[f"{m}:all"] = mat.mean(axis=1)
            out[f"{m}:last"] = mat[:, -last:].mean(axis=1)
        for t in ctx.table.thresholds:
            if t.metric in mats:
                out[t.name] = _first_episode(mats[t.metric], t.op, t.value)
        for r in ctx.table.ratios:
            if all(m in mats for m in r.num + r.den):
                for window, sl in (("all", slice(None)), ("last", slice(-last, None))):
                    num = sum(mats[m][:, sl].sum(axis=1) for m in r.num)
                    den = sum(mats[m][:, sl].sum(axis=1) for m in r.den)
                    with np.errstate(invalid="ignore", divide="ignore"):
                        out[f"{r.name}:{window}"] = np.where(den > 0, num / np.where(den > 0, den, 1), np.nan)
        nonfinite = np.zeros(n_runs, bool)
        for mat in mats.values():
            nonfinite |= ~np.isfinite(mat).all(axis=1)
        out["nonfinite"] = nonfinite
        out["n_episodes"] = np.full(n_runs, n_ep)  # where "never" is censored (_censored)
        rows.append(pd.DataFrame(out))
    df = pd.concat(rows, ignore_index=True)
    labels = pd.DataFrame([{"cell": c["index"], **c["label"]} for c in ctx.cells])
    return df.merge(labels, on="cell", how="left") if len(labels.columns) > 1 else df


def _ci_kind(ctx: Context, col: str, sub: pd.DataFrame) -> dict[str, bool]:
    """:func:`stats.mean_ci`'s ``share`` and ``fraction`` for per-run column ``col``: an
    indicator metric read over one row is a share of runs, over several a fraction per run."""
    share = _is_share(ctx, col, sub)
    indicator = bool(ctx.metric_info.get(col.rpartition(":")[0], {}).get("indicator"))
    return {"share": share, "fraction": indicator and not share}


def _is_share(ctx: Context, col: str, sub: pd.DataFrame) -> bool:
    """Whether per-run column ``col`` ("metric:window") is 0 or 1 by construction, so that its
    mean over runs is a share of runs (exact binomial interval): an indicator metric read over
    one row. A folder written before metrics declared ``indicator`` keeps the rule of then:
    a share wherever every value is 0 or 1."""
    name, _, window = col.rpartition(":")
    info = ctx.metric_info.get(name)
    if info is None:  # a ratio
        return False
    if "indicator" not in info:
        return True
    if not info["indicator"] or not len(sub):
        return False
    n = int(sub["n_episodes"].max())
    return (min(ctx.table.last, n) if window == "last" else n) == 1


def stat_column(ctx: Context, stat: str, window: str) -> str:
    if any(t.name == stat for t in ctx.table.thresholds):
        return stat
    return f"{stat}:{window}"


# -- tables -------------------------------------------------------------------------------

def cell_table(ctx: Context, prs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for cell in ctx.cells:
        sub = prs[(prs["cell"] == cell["index"]) & ~prs["nonfinite"]]
        flagged = int(((prs["cell"] == cell["index"]) & prs["nonfinite"]).sum())
        row: dict[str, Any] = {"cell": cell["index"], **cell["label"], "runs": len(sub), "flagged": flagged}
        for name in ctx.table_metrics() + [r.name for r in ctx.table.ratios]:
            for window in ("all", "last"):
                col = f"{name}:{window}"
                if col in sub:
                    ci = stats.mean_ci(sub[col], **_ci_kind(ctx, col, sub))
                    row[f"{col}:mean"], row[f"{col}:lo"], row[f"{col}:hi"] = ci.mean, ci.lo, ci.hi
        for t in ctx.table.thresholds:
            if t.name in sub:
                mi = stats.median_iqr(sub[t.name])
                row[f"{t.name}:median"], row[f"{t.name}:q25"], row[f"{t.name}:q75"] = mi.median, mi.q25, mi.q75
                row[f"{t.name}:reached"] = mi.reached
        rows.append(row)
    return pd.DataFrame(rows)


def claim_table(ctx: Context, prs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for claim in ctx.claims:
        for cell in ctx.select(claim.where, f"paper '{claim.claim}'"):
            sub = prs[(prs["cell"] == cell["index"]) & ~prs["nonfinite"]]
            col = stat_column(ctx, claim.stat, claim.window)
            is_threshold = col == claim.stat
            if col not in sub:
                continue
            if is_threshold:
                mi = stats.median_iqr(sub[col])
                ours, lo, hi, what = mi.median, mi.q25, mi.q75, "median [IQR]"
            else:
                ci = stats.mean_ci(sub[col], **_ci_kind(ctx, col, sub))
                ours, lo, hi, what = ci.mean, ci.lo, ci.hi, "mean [95% CI]"
            # an IQR may end at "never" (+inf): a paper value above its lower quartile is inside
            inside = None if np.isnan(lo) or np.isnan(hi) else bool(lo <= claim.value <= hi)
            rows.append({"claim": claim.claim, "cell": cell["index"], "where": _describe(cell["label"]),
                         "stat": claim.stat, "window": "" if is_threshold else claim.window, "paper": claim.value,
                         "ours": ours, "lo": lo, "hi": hi, "ours_is": what, "ours_over": _window_text(ctx, sub, claim.stat, claim.window),
                         "runs": len(sub), "paper_inside_interval": inside, "source": claim.source})
    return pd.DataFrame(rows)


def _window_text(ctx: Context, sub: pd.DataFrame, stat: str, window: str) -> str:
    """The rows our value of ``stat`` is taken over ("last 10 of 50 episodes"), which a
    claim's or comparison's own words may not match when a run is shorter (``--set
    trial.episodes``, ``table --last``)."""
    if not len(sub) or "n_episodes" not in sub:
        return "-"
    n = int(sub["n_episodes"].max())
    settings = {c["index"]: c["settings"] for c in ctx.cells}.get(int(sub["cell"].iloc[0]))
    rows = ctx.row_label(n, settings)
    if stat_column(ctx, stat, window) == stat:  # episodes to a threshold
        return f"within {rows}"
    if window == "last":
        return f"last {min(ctx.table.last, n)} of {rows}"
    return f"all {rows}"


def compare_table(ctx: Context, prs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for comp in ctx.compares:
        cells_a = ctx.select(comp.a, f"compare '{comp.label}', a" if comp.label else "compare.a")
        cells_b = ctx.select(comp.b, f"compare '{comp.label}', b" if comp.label else "compare.b")
        if not cells_a or not cells_b:  # a side --set narrowed away: under "Left out", not a row of '-'
            continue
        cmp_prs = prs  # the runs this comparison reads (a pooled one of a folder still running: fewer)
        chosen = set(comp.a) | set(comp.b)
        chosen |= {k[: -len(".name")] for k in chosen if k.endswith(".name")}  # "learner.name" is column "learner"
        # every a cell with the b cells that agree with it on the settings the comparison
        # leaves free (None: a setting a cell does not have)
        matches = []
        for ca in cells_a:
            key = {k: v for k, v in ca["label"].items() if k not in chosen and v is not None}
            matches += [(ca, cb, key) for cb in cells_b
                        if not any(cb["label"].get(k) not in (v, None) for k, v in key.items())]
        if comp.pool:  # marginal comparison over the rest of the grid
            # paired where the cells match one to one and each match shares its run keys
            one_to_one = len(matches) == len(cells_a) == len(cells_b) == len(
                {ca["index"] for ca, _, _ in matches}) == len({cb["index"] for _, cb, _ in matches})
            # a folder still running: only the cells with runs, and of matched cells only the
            # pairs whose both cells have runs, so the sides pool the same part of the grid
            have = set(prs["cell"])
            n_a, n_b = len(cells_a), len(cells_b)
            if one_to_one:
                matches = [m for m in matches if m[0]["index"] in have and m[1]["index"] in have]
                cells_a, cells_b = [ca for ca, _, _ in matches], [cb for _, cb, _ in matches]
            else:
                cells_a, cells_b = [c for c in cells_a if c["index"] in have], [c for c in cells_b if c["index"] in have]
            within = f"pooled over {len(cells_a)} and {len(cells_b)} cells"
            if (len(cells_a), len(cells_b)) != (n_a, n_b):
                within += (f" (of {n_a} and {n_b}: the others have no runs yet"
                           + (", nor the cells they match" if one_to_one else "") + ")")
            if one_to_one:  # and of a cell partly run, the replicates its matched cell has too
                cmp_prs = _common_runs(prs, [(ca["index"], cb["index"]) for ca, cb, _ in matches])
                if len(cmp_prs) < prs["cell"].isin([c["index"] for c in cells_a + cells_b]).sum():
                    within += "; of partly run cells, the replicates both cells of a pair have"
            pairs = [([c["index"] for c in cells_a], [c["index"] for c in cells_b], _describe(comp.a),
                      _describe(comp.b), within,
                      [(ca["index"], cb["index"]) for ca, cb, _ in matches] if one_to_one else [])]
        else:
            pairs = [([ca["index"]], [cb["index"]], _describe(ca["label"]), _describe(cb["label"]),
                      _describe(key) if key else "", [(ca["index"], cb["index"])]) for ca, cb, key in matches]
        for ia, ib, name_a, name_b, within, cell_pairs in pairs:
            # run r of cell a and run r of its matched cell b saw the same random numbers
            # (folders made before key_id was recorded: never)
            matched = bool(cell_pairs) and all(
                ctx.cells[x].get("key_id") is not None and ctx.cells[x].get("key_id") == ctx.cells[y].get("key_id")
                for x, y in cell_pairs)
            both = cmp_prs[cmp_prs["cell"].isin(list(ia) + list(ib))]  # the runs the rows' "over" is of
            for stat in comp.stats:
                col = stat_column(ctx, stat, comp.window)
                a = cmp_prs.loc[cmp_prs["cell"].isin(ia) & ~cmp_prs["nonfinite"], col] if col in cmp_prs else []
                b = cmp_prs.loc[cmp_prs["cell"].isin(ib) & ~cmp_prs["nonfinite"], col] if col in cmp_prs else []
                never = (int(np.isinf(np.asarray(a, float)).sum()), int(np.isinf(np.asarray(b, float)).sum()))
                if col == stat and len(a) and len(b):
                    # episodes to a threshold: a run that never reaches it is censored at
                    # one episode past the end of its own cell, so the tests count it as the
                    # slowest of that cell
                    a, b = (_censored(cmp_prs, ids, col) for ids in (ia, ib))
                # the tests see one value per independent draw: runs of pooled cells that share
                # their run keys (pair_over) are averaged, the means and counts stay per run
                fa, fb = (np.asarray(x, float)[np.isfinite(np.asarray(x, float))] for x in (a, b))
                tested = stats.two_sample(_per_draw(ctx, cmp_prs, ia, a), _per_draw(ctx, cmp_prs, ib, b))
                ts = dataclasses.replace(tested, mean_a=float(fa.mean()) if len(fa) else np.nan,
                                         mean_b=float(fb.mean()) if len(fb) else np.nan, n_a=len(fa), n_b=len(fb))
                by_rep = (_by_replicate(ctx, cmp_prs, cell_pairs, col, censor=col == stat)
                          if matched and col in cmp_prs else None)
                pt = stats.paired(*by_rep) if by_rep else stats.Paired(0, np.nan, np.nan, np.nan, np.nan)
                better = ctx.better(stat)
                improvement = (better or 1) * (ts.mean_a - ts.mean_b) / abs(ts.mean_b) * 100 + 0.0 if ts.mean_b else np.nan  # + 0: no -0.0
                # the direction Mann-Whitney reads: a random run of a better than one of b
                # (larger, for a metric with no better direction)
                p_a_better = 1.0 - tested.p_greater() if better == -1 else tested.p_greater()
                pp = comp.paper.get(stat, {})
                paper_imp = np.nan
                if "a" in pp and "b" in pp and pp["b"]:
                    paper_imp = (better or 1) * (pp["a"] - pp["b"]) / abs(pp["b"]) * 100 + 0.0
                rows.append({
                    "label": comp.label, "a": name_a, "b": name_b, "within": within,
                    "stat": stat, "window": comp.window if col != stat else "",
                    "over": _window_text(ctx, both, stat, comp.window),
                    "mean_a": ts.mean_a, "mean_b": ts.mean_b, "n_a": ts.n_a, "n_b": ts.n_b,
                    "improvement_pct": improvement, "welch_t": ts.welch_t, "welch_p": ts.welch_p,
                    "mwu_u": ts.mwu_u, "mwu_p": ts.mwu_p, "p_a_better": p_a_better,
                    "paired_n": pt.n, "paired_t_p": pt.t_p, "wilcoxon_p": pt.wilcoxon_p,
                    "paper_a": pp.get("a", np.nan), "paper_b": pp.get("b", np.nan),
                    "paper_improvement_pct": paper_imp, "paper_p": pp.get("p", np.nan),
                    "never_a": never[0], "never_b": never[1],  # runs that never reached a threshold
                    # every run of both sides one value (both always succeed), or run r of a equal to run r
                    # of b for every r (the advisor was never asked): no difference to test
                    "constant": bool(len(fa) and len(fb) and np.ptp(np.concatenate([fa, fb])) == 0)
                    or bool(by_rep and len(by_rep[0]) and np.array_equal(*by_rep)),
                })
    table = pd.DataFrame(rows)
    if len(table):
        # the family-wise correction over every test of the table, each comparison by its
        # sharper test: paired t where the runs are paired, Welch where they are not
        paired_rows = table["paired_n"] > 0
        table["test"] = np.where(paired_rows, "paired t", "Welch")
        sharper = np.where(paired_rows, table["paired_t_p"], table["welch_p"])
        table["holm_p"] = stats.holm(np.where(table["constant"], np.nan, sharper))  # constant rows: not in the family
    return table


def _draw_of(ctx: Context, cells) -> np.ndarray:
    """The random draws the runs of ``cells`` share: their key_id (a cell without a recorded
    one, from a folder made before it was, stands alone under a label no key_id takes)."""
    return np.array([c.get("key_id") if c.get("key_id") is not None else -1 - c["index"]
                     for c in (ctx.cells[int(i)] for i in cells)], np.int64)


def _mean_per_draw(draw, rep, **values) -> list[np.ndarray]:
    """``values`` averaged over the runs of one draw (``draw``, ``rep``): runs of pooled cells
    that differ only in ``pair_over`` settings drew the same random numbers, so they are one
    independent sample, not several."""
    frame = pd.DataFrame({"draw": draw, "rep": rep, **values})
    means = frame.groupby(["draw", "rep"], sort=False)[list(values)].mean()
    return [means[k].to_numpy() for k in values]


def _per_draw(ctx: Context, prs: pd.DataFrame, cells, x):
    """``x``, the values of the finite runs of ``cells`` in ``prs``'s order, one per draw."""
    if not len(x):
        return x
    rows = prs[prs["cell"].isin(cells) & ~prs["nonfinite"]]
    cell = rows["cell"].to_numpy()
    order = np.unique(cell)
    draw = _draw_of(ctx, order)[np.searchsorted(order, cell)]
    return _mean_per_draw(draw, rows["replicate"].to_numpy(), x=np.asarray(x, float))[0]


def _by_replicate(ctx: Context, prs: pd.DataFrame, cell_pairs: list[tuple[int, int]], col: str, censor: bool):
    """The values of ``col`` in the two cells of each pair, matched on the replicate (the
    runs with the same run key), one pair of values per draw (pairs whose cells share a
    key_id are averaged); a run that was left out (non-finite) or not run leaves its pair
    out. One cell x replicate table for all the pairs: a pooled comparison of a sweep
    matches hundreds."""
    cell, rep = prs["cell"].to_numpy(), prs["replicate"].to_numpy()
    x = _censored(prs, np.unique(cell), col, finite_only=False) if censor else prs[col].to_numpy(float)
    xs, ys = np.asarray(cell_pairs).T
    # sized for the pairs' cells too: a folder still running may have none of a cell's runs
    table = np.full((max(cell.max(), xs.max(), ys.max()) + 1, rep.max() + 1), np.nan)
    table[cell, rep] = np.where(prs["nonfinite"].to_numpy(), np.nan, x)
    a, b = table[xs].ravel(), table[ys].ravel()
    both = np.isfinite(a) & np.isfinite(b)
    draw = np.repeat(_draw_of(ctx, xs), table.shape[1])  # the pair's cells share their key_id
    rep = np.tile(np.arange(table.shape[1]), len(xs))
    return _mean_per_draw(draw[both], rep[both], a=a[both], b=b[both])


def _common_runs(prs: pd.DataFrame, cell_pairs: list[tuple[int, int]]) -> pd.DataFrame:
    """The rows of ``prs`` of the pairs' cells whose replicate both cells of their pair ran: in
    a folder still running, a cell partly run is pooled with as many runs as its matched cell
    (else the sides weigh their cells differently). ``prs`` itself where no pair differs."""
    reps = prs.groupby("cell")["replicate"].agg(frozenset)
    none = frozenset()
    pairs = [(x, y, reps.get(x, none), reps.get(y, none)) for x, y in cell_pairs]
    if all(rx == ry for _, _, rx, ry in pairs):
        return prs
    keep = [(c, r) for x, y, rx, ry in pairs for r in rx & ry for c in (x, y)]
    return prs[pd.MultiIndex.from_arrays([prs["cell"], prs["replicate"]]).isin(keep)]


def _censored(prs: pd.DataFrame, cells: list[int], col: str, finite_only: bool = True) -> np.ndarray:
    """Episodes to a threshold of the finite runs of ``cells``, never (inf) replaced by one
    episode past the end of the run's own cell; runs that did not measure it (NaN) stay NaN."""
    rows = prs[prs["cell"].isin(cells) & ~prs["nonfinite"]] if finite_only else prs[prs["cell"].isin(cells)]
    past_end = rows["n_episodes"].to_numpy(float) + 1
    x = rows[col].to_numpy(float)
    return np.where(np.isposinf(x), past_end, x)


def _missing(x) -> bool:
    """None or NaN: a cell of a table with nothing to show."""
    return x is None or (isinstance(x, float) and math.isnan(x))


def _rank_direction(c, better) -> str:
    """A significance row's 'a better (ranks)' cell: P(a better), marked where the means'
    improvement points the other way."""
    p = c.get("p_a_better", np.nan)
    if _missing(p):
        return "-"
    text = fmt(p) + ("" if better else " (a > b)")
    imp = c["improvement_pct"]
    if not _missing(imp) and (imp > 0 > p - 0.5 or imp < 0 < p - 0.5):
        text += " (against the means)"
    return text


def _pct(x) -> str:
    return "-" if _missing(x) else f"{fmt(x)} %"


def _label(v) -> str:
    if _missing(v):
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    return v if isinstance(v, str) else f"{v:g}"


def setting_text(k: str, v: Any) -> str:
    """``k=v`` as one would type it after ``--set`` (a boolean as ``true``, not ``True``): the
    one spelling of a setting's value in tables, figure titles and legends."""
    return f"{k}={str(v).lower() if isinstance(v, (bool, np.bool_)) else v}"


def _describe(label: dict[str, Any]) -> str:
    return ", ".join(setting_text(k, v) for k, v in label.items() if v is not None) or "all"


# -- formatting ---------------------------------------------------------------------------

def fmt(x, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if math.isinf(x):
        return "never" if x > 0 else "-inf"
    if x == 0:
        return "0"
    if abs(x) < 1e-3:
        return f"{x:.2e}"
    mag = int(math.floor(math.log10(abs(x))))
    decimals = max(0, digits - 1 - mag)
    return f"{x:.{decimals}f}"


def fmt_ci(mean, lo, hi) -> str:
    if lo is None or (isinstance(lo, float) and math.isnan(lo)):
        return fmt(mean)
    return f"{fmt(mean)} [{fmt(lo)}, {fmt(hi)}]"


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def markdown(ctx: Context, cells: pd.DataFrame, claims: pd.DataFrame, compares: pd.DataFrame,
             asked_last: int | None = None) -> str:
    """The summary's text. ``asked_last``: the experiment's ``table.last`` where it was more
    than the runs' rows and ``ctx.table.last`` was lowered to them (said under the header)."""
    rec = ctx.record
    last = ctx.table.last
    parts = [f"# {rec['name']}: {rec.get('title', '')}".rstrip(": "), ""]
    if rec.get("paper"):
        parts.append(f"Paper: {rec['paper']}. ")
    cells_line = f"{len(ctx.cells)} cell{'s' if len(ctx.cells) != 1 else ''} x {rec['replicates']} replicates"
    parts.append(f"{cells_line}, experiment seed {rec['seed']}. "
                 f"Means over runs with 95 % CIs (percentile bootstrap; exact binomial for a share of runs, a 0-or-1 "
                 f"metric such as success or OPCR over one row, and its n-in-n bound where such a metric over several rows is 1 in every run, or 0 in every run; normal-theory for cells of more than {stats.BOOTSTRAP_MAX_N:,} runs); 'last {last}' is the mean over each run's "
                 f"last {ctx.row_label(last)}; episodes-to-threshold columns are median [IQR] (share of runs reaching it).")
    if asked_last is not None and asked_last > last:
        parts += ["", f"The experiment's `table.last = {asked_last}` is more than the {ctx.row_label(last)} each run "
                  f"has: the 'last {last}' columns are over all of them (the same as 'all'); "
                  f"`hrljax table DIR --last N` reads a shorter window."]
    if len(cells) and "runs" in cells:
        flagged = int(cells["flagged"].sum()) if "flagged" in cells else 0  # non-finite runs are done too
        done, wanted = int(cells["runs"].sum()) + flagged, len(ctx.cells) * int(rec["replicates"])
        if done < wanted:  # a folder still running or stopped: its tables are of what is saved
            empty = int((cells["runs"] == 0).sum())
            parts += ["", f"**Incomplete: {done} of {wanted} runs are saved**"
                      + (f" ({empty} cell{'s' if empty != 1 else ''} with none yet)" if empty else "")
                      + "; rerun the experiment's command to compute the rest."]
    if rec.get("overrides"):  # what no column shows: a backend, an episode count set for the whole grid
        parts += ["", "Settings changed from the experiment file (--set): "
                  + ", ".join(f"`{o}`" for o in rec["overrides"]) + "."]
    if rec.get("interpretation"):
        parts += ["", "Readings chosen where the paper is ambiguous: " + rec["interpretation"].strip()]
    parts += ["", "## Convergence table", ""]
    header = ["cell", *ctx.columns, "runs"]
    metrics = [m for m in ctx.table_metrics() if f"{m}:all:mean" in cells]
    for m in metrics:
        unit = ctx.metric_info.get(m, {}).get("unit")
        u = f" ({unit})" if unit else ""
        header += [f"{m}{u}, all", f"{m}{u}, last {last}"]
    ratios = [r.name for r in ctx.table.ratios if f"{r.name}:last:mean" in cells]
    for r in ratios:  # both windows, as for metrics: a ratio over the last rows alone may be undefined
        header += [f"{r}, all", f"{r}, last {last}"]
    thresholds = [t for t in ctx.table.thresholds if f"{t.name}:median" in cells]
    header += [f"{ctx.row_unit()}s to {t.name}" for t in thresholds]  # episodes, laps (IT_bf) or blocks
    rows = []
    for _, r in cells.iterrows():
        row = [str(int(r["cell"])), *[_label(r.get(c)) for c in ctx.columns],
               f"{int(r['runs'])}" + (f" ({int(r['flagged'])} flagged)" if r["flagged"] else "")]
        for m in metrics:
            row += [fmt_ci(r[f"{m}:all:mean"], r[f"{m}:all:lo"], r[f"{m}:all:hi"]),
                    fmt_ci(r[f"{m}:last:mean"], r[f"{m}:last:lo"], r[f"{m}:last:hi"])]
        for name in ratios:
            row += [fmt_ci(r[f"{name}:{w}:mean"], r[f"{name}:{w}:lo"], r[f"{name}:{w}:hi"]) for w in ("all", "last")]
        for t in thresholds:
            if math.isnan(r[f"{t.name}:median"]):  # this cell's program does not measure it
                row.append("-")
                continue
            row.append(f"{fmt(r[f'{t.name}:median'])} [{fmt(r[f'{t.name}:q25'])}, {fmt(r[f'{t.name}:q75'])}] "
                       f"({r[f'{t.name}:reached'] * 100:.0f} %)")
        rows.append(row)
    parts.append(_md_table(header, rows))
    resized = [o for o in rec.get("overrides", []) if o.split("=", 1)[0].strip() in ctx.length_settings()]
    if len(claims):
        parts += ["", "## The paper's numbers beside ours", ""]
        rows = []
        for _, c in claims.iterrows():
            inside = c["paper_inside_interval"]
            verdict = "-" if _missing(inside) else (
                "inside" if inside else "outside")
            rows.append([c["claim"], c["where"], fmt(c["paper"]), f"{fmt_ci(c['ours'], c['lo'], c['hi'])} {c['ours_is']}",
                         c["ours_over"], str(c["runs"]), verdict, c["source"]])
        parts.append(_md_table(["claim", "cell", "paper", "ours", "ours over", "runs", "paper vs our interval",
                                "source"], rows))
        parts += ["", "'inside': the paper's number lies within our 95 % CI of the mean (for episodes to a "
                  "threshold, within our IQR). A CI narrows with the number of runs, so beside hundreds of "
                  "runs a paper's number from one robot run is mostly 'outside' even where its claim (the "
                  "direction, the ordering, the rough size) holds; the CIs are percentile-bootstrap ones, "
                  "which cover a little less than 95 % in cells of few runs (about 90 % at 10; with fewer than "
                  "5 runs they are little more than the runs' range), except for a share of runs (a 0-or-1 "
                  "metric over one row), whose exact binomial interval covers at least 95 %."]
        if resized:
            parts += ["", f"**These runs are not the experiment file's length** ({', '.join(f'`{o}`' for o in resized)}): "
                      "the paper's numbers are of its own runs, so beside ours they compare runs of other "
                      "lengths, and a verdict above says little."]
    if len(compares):
        parts += ["", "## Significance", ""]
        rows = []
        for _, c in compares.iterrows():
            # the rows the means are over, from the runs: a label's "all 50 episodes" is the
            # experiment file's length, which --set trial.episodes changes
            over = c.get("over")
            stat = f"{c['stat']}" + (f" ({over})" if not _missing(over) and over != "-"
                                     else f" ({c['window']})" if c["window"] else "")
            paper_ab = "-" if np.isnan(c["paper_a"]) and np.isnan(c["paper_b"]) else \
                f"{fmt(c['paper_a'])} vs {fmt(c['paper_b'])}"
            name = c["label"] or f"{c['a']} vs {c['b']}"
            if c["label"] and c.get("within"):
                name += f" [{c['within']}]"
            rows.append([name, stat,
                         f"{fmt(c['mean_a'])} vs {fmt(c['mean_b'])}", paper_ab,
                         _pct(c["improvement_pct"]), _pct(c["paper_improvement_pct"]),
                         *(["-", "-", "-", "-"] if c.get("constant") else [  # no test's p of 1 where nothing varies
                             fmt(c["welch_p"]), fmt(c["mwu_p"]), _rank_direction(c, ctx.better(c["stat"])),
                             "-" if not c["paired_n"] else f"{fmt(c['paired_t_p'])} / {fmt(c['wilcoxon_p'])}"]),
                         "- (nothing to test)" if c.get("constant") else "-" if _missing(c["holm_p"])
                         else f"{fmt(c['holm_p'])} ({c['test']})", fmt(c["paper_p"]), f"{c['n_a']} / {c['n_b']}" + (
                             f" ({int(c['paired_n'])} draws)" if c["paired_n"] and c["paired_n"] < c["n_a"] else "")
                         + (f"; never {c['never_a']} / {c['never_b']}" if c.get("never_a") or c.get("never_b") else "")])
        n_holm = int(compares["holm_p"].notna().sum())
        holm = f"Holm p (of {n_holm})" if n_holm else "Holm p"
        parts.append(_md_table(["comparison", "metric", "ours a vs b (means)", "paper a vs b", "ours improvement",
                                "paper improvement", "Welch p", "Mann-Whitney p", "a better (ranks)",
                                "paired t / Wilcoxon p",
                                holm, "paper p", "runs"], rows))
        parts += ["", "Ours are means over runs, also for episodes to a threshold, where a run that never "
                  "reaches it counts as one episode past the end (the convergence table gives medians "
                  "there; 'never a / b' in the runs column counts them: where they are many, the mean, the "
                  "improvement and the tests say more about that placeholder than about speed). Improvement is signed so that positive means a is better than b (e.g. lower time, "
                  "higher reward, fewer episodes to a threshold); for a metric with no better direction "
                  "(e.g. the share of advised episodes) it is the plain change of a against b. Tests are two-sided, on per-run values "
                  "over many simulated runs (the never-reaching runs counted as above); the papers test far fewer samples (episodes of one robot run, or a few "
                  "subjects), so our p values are far smaller for the same effect size. 'a better (ranks)' is the "
                  "chance that a random run of a is better than a random run of b (Mann-Whitney's U over the "
                  "product of the two counts, ties counting half; 'a > b': that a is larger, for a metric with no "
                  "better direction), the direction the Mann-Whitney test reads; 'against the means' marks a row "
                  "where it and the improvement point opposite ways: a few runs far out (for episodes to a "
                  "threshold, mostly the runs that never reach it) move the means, while most runs say the "
                  "other, so read the convergence table's medians there. Welch and Mann-Whitney "
                  "treat the runs of a and b as independent, except that the runs of pooled cells that "
                  "drew the same random numbers (the same key and replicate: cells differing only in "
                  "pair_over settings) are first averaged into one value per draw, as are their paired "
                  "differences ('runs' then gives the number of draws in brackets); where a and b share their run keys "
                  "(experiment.pair_over), run r of each saw the same random numbers and the paired t and "
                  "Wilcoxon signed-rank tests on the per-replicate differences are the sharper ones; a pooled "
                  "row is paired when its cells match one to one, each pair sharing run keys ('-': not "
                  "paired). The p values of those columns are each test's own; "
                  "'Holm p' adjusts the sharper test of each row (named beside it) for all the rows of this "
                  "table together (Holm's step-down method), so that rejecting every row with Holm p below "
                  "0.05 keeps the chance of any false rejection in the table under 5 %; a row whose runs all "
                  "have one value on both sides (both always succeed, say), or whose paired runs are equal one "
                  "for one, tests nothing ('nothing to test') and is "
                  "left out of that family."]
        if resized:
            parts += ["", f"**These runs are not the experiment file's length** ({', '.join(f'`{o}`' for o in resized)}): "
                      "a comparison's label gives the file's episodes; the metric column gives the rows these "
                      "means are over."]
    if ctx.unmatched:
        parts += ["", "## Left out", "",
                  "These select no cell of this grid (a value mistyped in the experiment file, or the grid "
                  "narrowed with --set), so they are not shown: " + "; ".join(ctx.unmatched) + "."]
    return "\n".join(parts) + "\n"


def write_summary(out: Path, last: int | None = None, write: bool = True) -> str:
    """Recompute every table of a results folder from disk; returns the markdown.

    ``last`` replaces the experiment's ``table.last`` (the window of the 'last' columns and
    of the paper numbers read over it) for this reading; spec.json keeps the experiment's.
    ``write=False`` only reads: the folder's tables and figures are left as they are."""
    if last is not None and (isinstance(last, bool) or not isinstance(last, (int, np.integer))):
        raise SpecError(f"--last {last!r}: must be a whole number of the rows each run has (episodes, laps)")
    ctx = Context.load(out)
    cell_ids = {c["cell_id"]: c["index"] for c in ctx.cells}
    runs = ctx.runs()
    if last is not None:
        rows = int(runs["episode"].max()) if len(runs) else 0
        if not 1 <= last <= rows:
            raise SpecError(f"--last {last}: must be between 1 and {rows}, the {ctx.row_label(rows)} "
                            f"each run of {out} has")
        ctx.table.last = last
    asked_last = ctx.table.last
    if last is None and len(runs):  # runs shorter than the window (a tiny --set trial.episodes): said in the text
        ctx.table.last = min(ctx.table.last, int(runs["episode"].max()))
    prs = per_run_stats(ctx, runs)
    cells = cell_table(ctx, prs)
    claims = claim_table(ctx, prs)
    compares = compare_table(ctx, prs)
    empty = {fig.name for fig in ctx.figures  # a figure selecting nothing is named in the summary, not drawn
             if fig.where and not ctx.select(fig.where, f"figure '{fig.name}'")}
    text = markdown(ctx, cells, claims, compares, asked_last)
    if not write:
        return text
    cells.to_csv(ctx.out / "summary.csv", index=False)
    atomic_write_text(ctx.out / "summary.md", text)
    if len(claims):
        claims.to_csv(ctx.out / "paper_vs_ours.csv", index=False)
    if len(compares):
        compares.to_csv(ctx.out / "significance.csv", index=False)
    problems = prs[prs["nonfinite"]]
    done = load_done(ctx.out)
    if len(problems):
        bad = done[done["nonfinite"]]
        bad = bad.assign(cell=bad["cell_id"].map(cell_ids)).dropna(subset=["cell"])
        bad.to_csv(ctx.out / "problems.csv", index=False)
    else:
        (ctx.out / "problems.csv").unlink(missing_ok=True)
    from hrljax.experiment import plots

    plots.learning_curves(ctx, runs)
    for fig in ctx.figures:
        if fig.name in empty:  # nothing to draw (an axis narrowed with --set): no blank picture either
            (ctx.out / fig.file).unlink(missing_ok=True)
        elif fig.kind == "heatmap":
            plots.heatmap(ctx, prs, fig, stat_column(ctx, fig.metric, fig.window))
        elif fig.kind in RUN_FIGURES:
            from hrljax.experiment.policy import render_run_figure

            render_run_figure(ctx, fig, prs)
        else:
            plots.episode_figure(ctx, runs, fig)
    return text

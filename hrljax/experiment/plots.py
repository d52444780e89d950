"""Figures of a results folder: per-episode curves with the paper's numbers marked.

``curves.png``: for every metric of the table, the mean over runs per episode with a
95 % confidence band (mean +- 1.96 standard errors, clipped to the runs' range), one line
per cell (over a grid of two or more axes, coloured by the first and marked by the others:
:func:`cell_styles`). A paper number that is a mean over a window of episodes (``[[paper]]`` with
``window = "all"`` or ``"last"``) is drawn as a dashed segment over that window at the
paper's value, in the colour of the cell it refers to (of each cell in turn, for a number
about several), so our curve and the paper's claim stand side by side.
Experiment-specific figures (e.g. the CQ paper's Figs. 2, 8, 9) live with their
experiments and reuse :func:`episode_bands`.
"""

from __future__ import annotations

import textwrap

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import MaxNLocator

from hrljax.experiment.reduce import setting_text
from hrljax.experiment.results import CURVES

# Figures are built with matplotlib's object API (no pyplot), so writing them needs no GUI
# backend and importing this module never changes the backend of a notebook.

MAX_CELLS_IN_LEGEND = 30  # beyond, the colours cannot be told apart: the title says so instead
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")  # one per value of a grid's other axes (cell_styles)


def episode_bands(runs: pd.DataFrame, metric: str, smoothing: float | None = None, band: str = "ci") -> pd.DataFrame:
    """Per cell and episode: mean of ``metric`` over runs with a band: ``"ci"``, the 95 %
    normal confidence band of the mean, clipped to the smallest and largest run (a mean
    cannot lie outside them: with few, skewed runs the bare normal band of a loss or a
    share went below 0); ``"sd"``, +-1 standard deviation over runs, clipped the same way
    (a reward of at most 10 drew a band up to 13).

    With ``smoothing`` (e.g. 0.8, the CQ paper's damping factor), each run's series is
    exponentially smoothed first: ``s_t = smoothing * s_{t-1} + (1 - smoothing) * x_t``.

    Returns one row per cell and episode: ``cell``, ``episode``, ``mean``, ``std``,
    ``count`` (runs) and the band's ``lo`` and ``hi``, for :func:`draw_bands`.
    """
    if metric not in runs.columns:
        from hrljax.core.errors import ResultsError, did_you_mean

        raise ResultsError(f"episode_bands: {metric!r} is not a column of these runs"
                           f"{did_you_mean(metric, runs.columns)}"
                           "; a ratio or threshold of the tables is one value per run, not per episode: "
                           "reduce.per_run_stats(ctx, runs) has those")
    df = runs[["cell", "replicate", "episode", metric]].copy()
    if smoothing is not None:
        df[metric] = df.groupby(["cell", "replicate"], sort=False)[metric].transform(
            lambda x: x.ewm(alpha=1 - smoothing, adjust=False).mean())
    g = df.groupby(["cell", "episode"])[metric]
    out = g.agg(["mean", "std", "count", "min", "max"]).reset_index()
    sd = out["std"].fillna(0)
    half = sd if band == "sd" else 1.96 * sd / np.sqrt(out["count"].clip(lower=1))
    out["lo"] = np.maximum(out["mean"] - half, out["min"])
    out["hi"] = np.minimum(out["mean"] + half, out["max"])
    return out.drop(columns=["min", "max"])


def cell_colours(cells) -> dict[int, str]:
    """A distinct colour per cell: the default cycle for up to 10, tab20 for up to 20, else
    evenly spaced along turbo (a cycle would give cells 10 and 0 one colour)."""
    n = len(cells)
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    if n > len(colours):
        cmap = matplotlib.colormaps["tab20" if n <= 20 else "turbo"]
        colours = [to_hex(cmap(i / (n - 1) if n > 20 else i)) for i in range(n)]
    return {c["index"]: colours[i] for i, c in enumerate(cells)}


def cell_styles(cells) -> tuple[dict[int, str], dict[int, str], str]:
    """``(colour, marker, key)`` per cell index. Cells that differ in two or more columns (a
    grid of axes) take their colour from the first such column's value and a marker from the
    others', so each axis can be read off the curves (``key``, for the legend's title: "colour:
    learner.alpha; marker: env.reward_timing"); otherwise, or where the values are too many
    for that, a colour per cell (:func:`cell_colours`) and no markers."""
    labels = [c.get("label", {}) for c in cells]
    names = list(dict.fromkeys(k for lab in labels for k in lab))
    varying = [k for k in names if len({repr(lab.get(k)) for lab in labels}) > 1]
    if len(varying) >= 2:
        first = list(dict.fromkeys(repr(lab.get(varying[0])) for lab in labels))
        rest = list(dict.fromkeys(repr([lab.get(k) for k in varying[1:]]) for lab in labels))
        palette = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
        if len(first) <= len(palette) and len(rest) <= len(MARKERS):
            colour = {c["index"]: palette[first.index(repr(lab.get(varying[0])))] for c, lab in zip(cells, labels)}
            marker = {c["index"]: MARKERS[rest.index(repr([lab.get(k) for k in varying[1:]]))]
                      for c, lab in zip(cells, labels)}
            return colour, marker, f"colour: {varying[0]}; marker: {', '.join(varying[1:])}"
    return cell_colours(cells), {}, ""


def legend_columns(fig, labels, fontsize: float = 8, most: int = 4) -> int:
    """Columns for a figure-wide legend of ``labels`` that fit across ``fig``."""
    per_column = max(len(label) for label in labels) + 6  # the handle and the gap
    return max(1, min(most, len(labels), line_width(fig, fontsize) // per_column))


def legend_below(fig, handles, labels, key: str = "", size: float = 8) -> float:
    """A figure-wide legend under the axes, in as many columns as fit across ``fig``, which
    grows by the legend's height so that the axes keep theirs (a fixed height let twelve
    cells' rows squeeze the curves to a strip). Returns the share of the new height it takes,
    the bottom of ``tight_layout``'s rect."""
    ncol = legend_columns(fig, labels, size)
    rows = int(np.ceil(len(handles) / ncol)) + bool(key)
    height = 0.1 + 0.17 * size / 8 * rows  # inches: a row of handles and text, and the margin under it
    fig.set_figheight(fig.get_figheight() + height)
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=size, frameon=False,
               title=key or None, title_fontsize=size)
    return height / fig.get_figheight()


def cells_with_runs(cells, runs: pd.DataFrame):
    """Those of ``cells`` that ``runs`` has rows of (a folder still running has some without),
    so that colours, markers and paper lines are of the cells drawn; all of them if none has."""
    have = set(runs["cell"].unique())
    return [c for c in cells if c["index"] in have] or cells


def runs_per_cell(ctx, runs: pd.DataFrame | None = None, cells=None) -> str:
    """"8 runs per cell" ("1 run per cell") for the figures' titles; with the ``runs`` drawn
    (of ``cells``) of a folder still running, "2 to 8 of 8 runs per cell" where fewer are saved."""
    n = ctx.record["replicates"]
    if runs is not None and len(runs):
        ids = [c["index"] for c in cells] if cells is not None else None
        have = runs[runs["cell"].isin(ids)] if ids is not None else runs
        counts = have.groupby("cell")["replicate"].nunique()
        lo, hi = (int(counts.min()), int(counts.max())) if len(counts) else (0, 0)
        if lo < n:
            return f"{lo if lo == hi else f'{lo} to {hi}'} of {n} runs per cell"
    return f"{n} run{'s' if n != 1 else ''} per cell"


def cell_label(cell, omit=()) -> str:
    return ", ".join(setting_text(k, v) for k, v in cell["label"].items() if v is not None and k not in omit) or "ours"


def selection_text(where: dict) -> str:
    """A figure's ``where`` for its title ("advisor.noise=0.0, learner.backup=false"): the grid
    line under it names every value run, so the values drawn must be said."""
    return ", ".join(setting_text(k, v) for k, v in where.items())


def mark_row_spans(ax, ctx) -> None:
    """Shade and name the trial's stretches of rows (IT_bf's unseen laps), so that what
    changes there is not read as learning."""
    xlim = ax.get_xlim()  # drawn after the curves: the span does not widen their axis
    for lo, hi, label in ctx.row_spans():
        ax.axvspan(lo, hi, color="0.85", alpha=0.6, lw=0, zorder=0)
        # a span at the axis's end (IT_bf's one unseen lap, narrower than its name): its name ends
        # there, inside the axes, rather than centred on it and out over the edge
        at_end = hi >= xlim[1]
        ax.annotate(label, (xlim[1] if at_end else (lo + hi) / 2, 0.98), xycoords=ax.get_xaxis_transform(),
                    xytext=(-2 if at_end else 0, 0), textcoords="offset points", ha="right" if at_end else "center",
                    va="top", fontsize=7, color="0.3")
    ax.set_xlim(xlim)


def draw_bands(ax, bands: pd.DataFrame, cells, colour: dict[int, str], omit=(), marker=None) -> None:
    """One line per cell with its band (from :func:`episode_bands`), ``cells`` as
    ``ctx.cells`` or ``ctx.select(...)`` gives them and ``colour`` a colour per cell index
    (:func:`cell_styles`' first), on whole-numbered x ticks (episodes, laps and blocks
    have no halves); the labels leave out the columns in
    ``omit`` (those every drawn cell shares, which the title gives). ``marker``: a marker
    per cell index (:func:`cell_styles`), about eight along each line, staggered, hollow and
    drawn above every line so that noisy curves of hundreds of points do not hide them."""
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    marker = marker or {}
    on_top = []
    for i, c in enumerate(cells):
        b = bands[bands["cell"] == c["index"]]
        if b["mean"].notna().any():
            every = max(1, len(b) // 8)
            style = ({"marker": marker[c["index"]], "ms": 6, "mfc": "white", "mew": 1.3,
                      "markevery": (i * every // len(cells) % every, every)} if c["index"] in marker else {})
            ax.plot(b["episode"], b["mean"], color=colour[c["index"]], lw=1.5, label=cell_label(c, omit), **style)
            ax.fill_between(b["episode"], b["lo"], b["hi"], color=colour[c["index"]], alpha=0.2, lw=0)
            if style:
                on_top.append((b, colour[c["index"]], style))
    for b, col, style in on_top:  # again, markers only, over the lines drawn after their own
        ax.plot(b["episode"], b["mean"], color=col, ls="none", zorder=3, **style)


def draw_claims(ax, ctx, metric: str, colour: dict[int, str], n_ep: int, cells=None) -> tuple[bool, bool]:
    """The paper's window means of ``metric`` as dashed segments over their windows (a
    window of one episode, e.g. ``table.last = 1``, as a marker on it), in the colour of
    the cell a number refers to. A number about several of the shown cells takes their
    colours in turn along one dashed line (concentric markers), so that every cell it is
    about shows in it; drawn over each other, only the last cell's colour would show. A
    number about one cell whose colour others drawn share (a grid coloured by one axis and
    marked by another) names in its label what tells that cell from them. Returns whether
    it drew a window mean, and whether an episode to a threshold."""
    drawn = cells if cells is not None else ctx.cells
    shown = None if cells is None else {c["index"] for c in cells}
    dash = 5.0
    labels = []
    rings: dict[float, int] = {}  # markers already at a value: another claim's ring goes outside them
    widest = 0.0  # the largest marker's size (points): the labels keep clear of it
    for claim in ctx.claims:
        if claim.stat != metric:
            continue
        x0 = 1 if claim.window == "all" else max(1, n_ep - ctx.table.last + 1)
        targets = [c for c in ctx.select(claim.where, "paper") if shown is None or c["index"] in shown]
        cols = claim_colours(targets, colour)
        k, inside = len(cols), rings.get(claim.value, 0) if x0 >= n_ep else 0
        for i, col in enumerate(cols):
            if x0 < n_ep:
                ax.hlines(claim.value, x0, n_ep, colors=col, lw=1.2, linestyles=[(i * dash, (dash, dash * max(1, k - 1)))])
            else:
                ms = 6 + 3 * (inside + k - 1 - i)
                ax.plot([n_ep], [claim.value], marker="D", ms=ms, mfc="none", mec=col, mew=1.5)
                widest = max(widest, ms)
        if x0 >= n_ep:
            rings[claim.value] = inside + k
        if targets:
            labels.append((claim.value, f"paper {claim.value:g} ({claim.window}{_same_colour_tag(targets, drawn, colour)})",
                           cols[0] if len(cols) == 1 else "black"))  # in its cell's colour: which mark it is
    stack_labels(ax, labels, n_ep, dx=-(widest / 2 + 1.5) if widest else 0.0)
    return bool(labels), draw_threshold_claims(ax, ctx, metric, colour, n_ep, shown)


def _same_colour_tag(targets, drawn, colour: dict[int, str]) -> str:
    """"; env.colour=grey" for a paper label about one cell that shares its colour with other
    drawn cells: the settings on which it differs from them (its marker's), else ''."""
    if len(targets) != 1:
        return ""
    one = targets[0]
    same = [c for c in drawn if c["index"] != one["index"] and colour.get(c["index"]) == colour.get(one["index"])]
    differ = [k for k, v in one["label"].items() if v is not None and any(c["label"].get(k) != v for c in same)]
    return "".join(f"; {setting_text(k, one['label'][k])}" for k in differ)


def claim_colours(targets, colour: dict[int, str]) -> list[str]:
    """The colours of the cells a paper's number is about, each once: cells that share a colour
    (a grid coloured by its first axis, marked by the others) take one turn along the line, so
    that one colour alternating with itself does not turn a dotted line into a dashed one."""
    return list(dict.fromkeys(colour[c["index"]] for c in targets))


PAPER_LABEL = "paper-label"  # the gid of the labels stack_labels writes
LABEL_GROUND = {"boxstyle": "square,pad=0.05", "facecolor": "white", "alpha": 0.75, "linewidth": 0}  # text over curves


def draw_threshold_claims(ax, ctx, metric: str, colour: dict[int, str], n_ep: int, shown, level: bool = True) -> bool:
    """The paper's episodes to a threshold of ``metric`` (a ``table.thresholds`` entry) as a
    dotted vertical line at that episode in the colour of each cell it is about, its level as
    a faint horizontal line (``level=False`` where the axes show another metric), and
    "paper: N to NAME" beside it; several cells' colours alternate along the line, as in
    :func:`draw_claims`. A paper's episode past the axis's end (runs shortened with --set)
    is named at the right edge instead of left out. Returns whether it drew any line."""
    drawn = False
    thresholds = {t.name: t for t in ctx.table.thresholds if t.metric == metric}
    past = []
    for claim in ctx.claims:
        t = thresholds.get(claim.stat)
        if t is None or claim.value < 1:
            continue
        targets = [c for c in ctx.select(claim.where, "paper") if shown is None or c["index"] in shown]
        if not targets:
            continue
        if claim.value > n_ep:
            past.append(f"{claim.value:g} to {t.name}")
            continue
        cols, dot = claim_colours(targets, colour), 1.5
        for i, col in enumerate(cols):
            ax.axvline(claim.value, color=col, lw=1.4, ls=(i * 2 * dot, (dot, dot * (2 * len(cols) - 1))))
        drawn = True
        if level:
            ax.axhline(t.value, color="grey", ls=":", lw=0.8)
        ax.annotate(f"paper: {claim.value:g} to {t.name}", (claim.value, 1.0), xycoords=("data", "axes fraction"),
                    xytext=(3, -3), textcoords="offset points", fontsize=7, ha="left", va="top", rotation=90,
                    bbox=LABEL_GROUND)  # it runs down over the curves
    if past:
        # at the axes' right end on the x axis's label's line, or under it where the two would
        # overprint (a narrow panel of curves.png): over no data and no title, whatever the layout
        text = f"paper, past these {n_ep} {ctx.row_unit()}s: " + "; ".join(dict.fromkeys(past)) + " \u2192"
        width = ax.get_position().width * ax.figure.get_figwidth() * 72 * 0.9  # points, less what a layout takes
        beside = width / 2 - 0.3 * ax.xaxis.label.get_size() * len(ax.get_xlabel()) > 0.42 * 7 * len(text) + 6
        ax.annotate(text, (1.0, 0.5 if beside else 0.0), xycoords=("axes fraction", ax.xaxis.label),
                    xytext=(0, 0 if beside else -1), textcoords="offset points", fontsize=7, ha="right",
                    va="center" if beside else "top")
    return drawn


def stack_labels(ax, labels: list[tuple], x: float, size: float = 7.0, dx: float = 0.0) -> None:
    """Each ``(value, text)`` or ``(value, text, colour)`` written just above its line at ``x``
    (ending ``dx`` points right of it: left of a marker there), highest first, pushed down
    under the one above wherever the two would overprint (:func:`place_labels`; call
    :func:`fit_labels` again once the figure's layout is final)."""
    for value, text, *col in labels:
        ax.annotate(text, (x, value), xytext=(dx, 0), textcoords="offset points", fontsize=size, ha="right",
                    color=col[0] if col else "black",
                    va="bottom", gid=PAPER_LABEL, bbox=LABEL_GROUND)  # it often sits over the curves
    place_labels(ax)


def place_labels(ax) -> None:
    """Offsets for the axes' paper labels from its height and y range as they are now: the
    spacing is in points, so a layout that shrinks the axes afterwards would squeeze labels
    placed before it into each other."""
    marks = sorted((t for t in ax.texts if t.get_gid() == PAPER_LABEL), key=lambda t: t.xy[1], reverse=True)
    if not marks:
        return
    lo, hi = ax.get_ylim()
    points_per_unit = ax.bbox.height * 72.0 / ax.figure.dpi / max(hi - lo, 1e-12)
    top = np.inf
    for t in marks:
        value = t.xy[1]
        y = min(value * points_per_unit + 1.0, top - 1.3 * t.get_fontsize())
        top = y
        t.xyann = (t.xyann[0], y - value * points_per_unit)


def fit_labels(fig) -> None:
    """:func:`place_labels` on every axes of ``fig``, after ``tight_layout``."""
    for ax in fig.axes:
        place_labels(ax)


def line_width(fig, fontsize: float) -> int:
    """About how many characters of a ``fontsize`` pt title line fit across ``fig``."""
    return int(fig.get_figwidth() * 72 / (0.62 * fontsize))


def settings_line(ctx, fig=None, fontsize: float = 10, lines: int = 1) -> str:
    """The settings a run changed from its experiment file (``--set``), as text to add to a
    figure's title, or '' for none: a figure passed around without its ``spec.json`` still
    says it was made with, e.g., ``env.mjx_impl=warp``. At most ``lines`` lines as wide as
    ``fig`` (120 characters where the figure is not at hand), broken between settings where
    it can; what does not fit ends in '...'."""
    overrides = ctx.record.get("overrides") or []
    if not overrides:
        return ""
    width = line_width(fig, fontsize) if fig is not None else 120
    wrapped = textwrap.wrap("with " + ", ".join(overrides), width, break_on_hyphens=False)
    if len(wrapped) > lines:
        wrapped = wrapped[:lines]
        wrapped[-1] = wrapped[-1][:width - 3] + "..."
    return "".join("\n" + line for line in wrapped)


def episode_figure(ctx, runs: pd.DataFrame, fig_spec) -> None:
    """One ``[[figure]]`` of an experiment (see :class:`hrljax.experiment.spec.Figure`)."""
    cells = ctx.select(fig_spec.where, f"figure '{fig_spec.name}'") if fig_spec.where else ctx.cells
    cells = cells_with_runs(cells, runs)
    colour, marker, key = cell_styles(cells)  # within the figure, whatever the rest of the grid
    fig = Figure(figsize=(7.5, 4.2))
    ax = fig.subplots()
    bands = episode_bands(runs, fig_spec.metric, fig_spec.smoothing, fig_spec.band)
    n_ep = int(runs["episode"].max())
    if fig_spec.shade and fig_spec.shade in runs.columns:
        ax2 = ax.twinx()
        shade = runs.assign(_on=(runs[fig_spec.shade] > 0).astype(float)).groupby(["cell", "episode"])["_on"].mean()
        for c in cells:
            if c["index"] in shade.index.get_level_values(0):
                share = shade.loc[c["index"]]
                ax2.bar(share.index, share.values, width=1.0, color=colour[c["index"]], alpha=0.15, lw=0)
        ax2.set_ylim(0, 1)
        # the paper's share beside the bars (Fig. 2's 0.12), read on their axis, which says so
        on_bars = draw_claims(ax2, ctx, fig_spec.shade, colour, n_ep, cells)[0]
        ax2.set_ylabel(f"share of runs with {fig_spec.shade} (bars{'; dashed: the paper' if on_bars else ''})",
                       fontsize=8)
    fixed = dict(fig_spec.where or {})  # the selection: in the title, not in every label
    draw_bands(ax, bands, cells, colour, omit=fixed, marker=marker)
    ax.set_xlabel(fig_spec.xlabel or ctx.row_label())  # before the paper's marks, as in learning_curves
    draw_claims(ax, ctx, fig_spec.metric, colour, n_ep, cells)
    band = "+-1 s.d. over runs" if fig_spec.band == "sd" else "95 % band of the mean"
    smooth = f", exponentially smoothed ({fig_spec.smoothing:g})" if fig_spec.smoothing is not None else ""
    chosen = "; " + selection_text(fixed) if fixed else ""
    ax.set_title((fig_spec.title or fig_spec.metric) + f"\nmean and {band} (within the runs' range){smooth}, "
                 f"{runs_per_cell(ctx, runs, cells)}{chosen}" + settings_line(ctx, fig, 9, lines=2), fontsize=9)
    mark_row_spans(ax, ctx)
    ax.set_ylabel(fig_spec.ylabel or fig_spec.metric)
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    bottom = legend_below(fig, handles, labels, key) if handles else 0.0  # below the axes: "best" covered curves
    ax.set_zorder(1)
    ax.patch.set_visible(False)
    fig.tight_layout(rect=(0, bottom, 1, 1))
    fit_labels(fig)
    fig.savefig(ctx.out / fig_spec.file, dpi=120, bbox_inches="tight")


def check_heatmap_axes(cell_settings: list[dict], fig_spec) -> None:
    """A heatmap's ``x``, ``y`` and ``facet`` must be settings of every cell (a grid axis, a
    setting that conditions vary, or one all cells share: an axis of one value); checked
    before anything runs."""
    from hrljax.core.errors import SpecError, did_you_mean

    if fig_spec.kind != "heatmap":
        return
    known = set.intersection(*(set(s) for s in cell_settings)) if cell_settings else set()
    for axis in (fig_spec.x, fig_spec.y, fig_spec.facet):
        if axis and axis not in known:
            raise SpecError(f"figure '{fig_spec.name}': '{axis}' is not a setting of every cell"
                            f"{did_you_mean(axis, sorted(known))}")


def mark_claims(ax, ctx, fig_spec, table: pd.DataFrame, facet, keep: set[int]) -> None:
    """The paper's numbers for the heatmap's metric and window (a threshold's episodes have
    no window), each framed in red with "paper v" under ours in the squares of the cells its
    ``where`` selects."""
    def position(values, v):
        hits = [i for i, u in enumerate(values) if u == v or str(u) == str(v)]
        return hits[0] if hits else None

    thresholds = {t.name for t in ctx.table.thresholds}
    for claim in ctx.claims:
        if claim.stat != fig_spec.metric or (claim.window != fig_spec.window and claim.stat not in thresholds):
            continue
        for c in ctx.select(claim.where, "paper"):
            st = c["settings"]
            if c["index"] not in keep or (facet is not None and st.get(fig_spec.facet) != facet):
                continue
            i, j = position(table.index, st.get(fig_spec.y)), position(table.columns, st.get(fig_spec.x))
            if i is None or j is None:
                continue
            ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="red", lw=1.5))
            ax.text(j, i - 0.3, f"paper {claim.value:g}", ha="center", va="center", fontsize=7, color="red")


def heatmap(ctx, prs: pd.DataFrame, fig_spec, column: str) -> None:
    """A ``kind = "heatmap"`` figure: the mean of a per-run statistic over two grid columns."""
    cells = ctx.select(fig_spec.where, f"figure '{fig_spec.name}'") if fig_spec.where else ctx.cells
    check_heatmap_axes([c["settings"] for c in ctx.cells], fig_spec)
    keep = {c["index"] for c in cells}
    sub = prs[prs["cell"].isin(keep) & ~prs["nonfinite"]]
    if sub.empty:  # its cells have no finished runs yet (a folder in progress): nothing to draw
        (ctx.out / fig_spec.file).unlink(missing_ok=True)
        return
    for axis in (fig_spec.x, fig_spec.y, fig_spec.facet):
        if axis and axis not in sub.columns:  # a setting, not a grid column: each cell's own value
            sub = sub.assign(**{axis: sub["cell"].map({c["index"]: c["settings"][axis] for c in ctx.cells})})
    facets = [None] if not fig_spec.facet else list(dict.fromkeys(sub.sort_values("cell")[fig_spec.facet].dropna()))
    fig = Figure(figsize=(3.6 * len(facets) + 1.2, 3.6), layout="constrained")
    axes = fig.subplots(1, len(facets), squeeze=False, sharey=True)
    values = sub.groupby([c for c in (fig_spec.facet, fig_spec.y, fig_spec.x) if c])[column].mean()
    values = values.where(np.isfinite(values))  # a mean over runs that never reached a threshold: blank
    vmin, vmax = float(values.min()), float(values.max())
    if ctx.metric_info.get(column.rpartition(":")[0], {}).get("indicator"):  # a share of runs or rows: its own
        vmin, vmax = 0.0, 1.0  # range, so that an OPCR of 0 everywhere is no colour scale from -0.05 to 0.05
    elif vmin == vmax:  # one value everywhere: one colour, not a degenerate scale
        pad = 0.05 * max(abs(vmin), 1.0)
        vmin, vmax = vmin - pad, vmax + pad
    for ax, facet in zip(axes.flat, facets):
        part = values.loc[facet] if facet is not None else values
        table = part.unstack(fig_spec.x)
        im = ax.imshow(table.to_numpy(float), origin="lower", aspect="auto", vmin=vmin, vmax=vmax, cmap="viridis")
        ax.set_xticks(range(table.shape[1]), [f"{v:g}" if isinstance(v, float) else str(v) for v in table.columns])
        ax.set_yticks(range(table.shape[0]), [f"{v:g}" if isinstance(v, float) else str(v) for v in table.index])
        for i in range(table.shape[0]):
            for j in range(table.shape[1]):
                v = table.iat[i, j]
                if np.isfinite(v):
                    ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7,
                            color="white" if v < (vmin + vmax) / 2 else "black")
        mark_claims(ax, ctx, fig_spec, table, facet, keep)
        ax.set_xlabel(fig_spec.x)
        if ax is axes.flat[0]:
            ax.set_ylabel(fig_spec.y)
        if facet is not None:
            ax.set_title(f"{fig_spec.facet} = {facet}", fontsize=9)
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.85, label=f"{fig_spec.metric} ({fig_spec.window})")
    # cells a square averages, counted from the runs drawn (a folder still running has fewer)
    others = int(sub.groupby([c for c in (fig_spec.facet, fig_spec.y, fig_spec.x) if c])["cell"].nunique().max())
    note = f", averaged over {others} cells of the other axes" if others > 1 else ""
    chosen = "; " + selection_text(fig_spec.where) if fig_spec.where else ""  # the cells drawn, not the grid's
    head = (fig_spec.title or fig_spec.metric) + f": mean over runs ({ctx.record['replicates']} per cell{note})" + chosen
    head = "\n".join(textwrap.wrap(head, line_width(fig, 10), break_on_hyphens=False))  # not cut at the edges
    fig.suptitle(head + settings_line(ctx, fig, 10, lines=3), fontsize=10)
    fig.savefig(ctx.out / fig_spec.file, dpi=120)


def learning_curves(ctx, runs: pd.DataFrame, path=None) -> None:
    metrics = [m for m in ctx.table_metrics() if m in runs.columns]
    if not metrics:
        return
    ncol = min(3, len(metrics))
    nrow = int(np.ceil(len(metrics) / ncol))
    fig = Figure(figsize=(5.2 * ncol, 3.6 * nrow))
    axes = fig.subplots(nrow, ncol, squeeze=False)
    cells = cells_with_runs(ctx.cells, runs)
    colour, marker, key = cell_styles(cells)
    any_means = any_thresholds = False  # which paper marks the title's key needs
    for ax, m in zip(axes.flat, metrics):
        draw_bands(ax, episode_bands(runs, m), cells, colour, marker=marker)
        ax.set_xlabel(ctx.row_label())  # before the paper's marks: a note past the axis's end goes beside it
        means, thresholds = draw_claims(ax, ctx, m, colour, int(runs["episode"].max()), cells)
        any_means, any_thresholds = any_means or means, any_thresholds or thresholds
        unit = ctx.metric_info.get(m, {}).get("unit")
        ax.set_title(m + (f" ({unit})" if unit and not m.endswith(f"_{unit}") else ""), fontsize=10)  # not "duration_s (s)"
        mark_row_spans(ax, ctx)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(metrics):]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    bottom = 0.0
    if handles and len(handles) <= MAX_CELLS_IN_LEGEND:
        bottom = legend_below(fig, handles, labels, key, 8 if len(handles) <= 12 else 6.5)
    rec, changed = ctx.record, settings_line(ctx, fig, 10, lines=2)
    row_name = ctx.trial_row() + "s"
    keys = ([f"dashed, or a diamond where the window is one {ctx.row_label()}: the paper's number over the "
             f"{row_name} it refers to"] if any_means else [])
    keys += [f"dotted: its {row_name} to a threshold"] if any_thresholds else []
    if len(handles) > MAX_CELLS_IN_LEGEND:
        keys += [f"no legend for {len(handles)} cells: a [[figure]] with a where, or --set, draws fewer"]
    head = f"{rec['name']}: mean and 95 % band over {runs_per_cell(ctx, runs, cells)}" + (f" ({'; '.join(keys)})" if keys else "")
    head = "\n".join(textwrap.wrap(head, line_width(fig, 10), break_on_hyphens=False))  # not cut at the edges
    fig.suptitle(head + changed, fontsize=10)
    fig.tight_layout(rect=(0, bottom, 1, 1))  # tight_layout makes room for the suptitle, all its lines
    fit_labels(fig)
    fig.savefig(path or ctx.out / CURVES, dpi=110)

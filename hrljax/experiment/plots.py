"""Figures of a results folder: per-episode curves with the paper's numbers marked.

``curves.png``: for every metric of the table, the mean over runs per episode with a
95 % confidence band (mean +- 1.96 standard errors), one line per cell. A paper number
that is a mean over a window of episodes (``[[paper]]`` with ``window = "all"`` or
``"last"``) is drawn as a dashed segment over that window at the paper's value, in the
colour of the cell it refers to, so our curve and the paper's claim stand side by side.
Experiment-specific figures (e.g. the CQ paper's Figs. 2, 8, 9) live with their
experiments and reuse :func:`episode_bands`.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

MAX_CELLS_IN_LEGEND = 12


def episode_bands(runs: pd.DataFrame, metric: str, smoothing: float | None = None) -> pd.DataFrame:
    """Per cell and episode: mean and 95 % normal band of ``metric`` over runs.

    With ``smoothing`` (e.g. 0.8, the CQ paper's damping factor), each run's series is
    exponentially smoothed first: ``s_t = smoothing * s_{t-1} + (1 - smoothing) * x_t``.
    """
    df = runs[["cell", "replicate", "episode", metric]].copy()
    if smoothing is not None:
        df[metric] = df.groupby(["cell", "replicate"], sort=False)[metric].transform(
            lambda x: x.ewm(alpha=1 - smoothing, adjust=False).mean())
    g = df.groupby(["cell", "episode"])[metric]
    out = g.agg(["mean", "std", "count"]).reset_index()
    half = 1.96 * out["std"].fillna(0) / np.sqrt(out["count"].clip(lower=1))
    out["lo"], out["hi"] = out["mean"] - half, out["mean"] + half
    return out


def learning_curves(ctx, runs: pd.DataFrame, path=None) -> None:
    metrics = [m for m in ctx.table_metrics() if m in runs.columns]
    if not metrics:
        return
    ncol = min(3, len(metrics))
    nrow = int(np.ceil(len(metrics) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 3.6 * nrow), squeeze=False)
    cells = ctx.cells
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    colour = {c["index"]: colours[i % len(colours)] for i, c in enumerate(cells)}
    last = ctx.table.last
    for ax, m in zip(axes.flat, metrics):
        bands = episode_bands(runs, m)
        for c in cells:
            b = bands[bands["cell"] == c["index"]]
            if b.empty:
                continue
            label = ", ".join(f"{k}={v}" for k, v in c["label"].items() if v is not None) or "ours"
            ax.plot(b["episode"], b["mean"], color=colour[c["index"]], lw=1.5, label=label)
            ax.fill_between(b["episode"], b["lo"], b["hi"], color=colour[c["index"]], alpha=0.2, lw=0)
        n_ep = int(runs["episode"].max())
        for claim in ctx.claims:
            if claim.stat != m:
                continue
            x0 = 1 if claim.window == "all" else max(1, n_ep - last + 1)
            for c in ctx.select(claim.where, "paper"):
                ax.hlines(claim.value, x0, n_ep, colors=colour[c["index"]], linestyles="--", lw=1.2)
            ax.annotate(f"paper {claim.value:g}", (n_ep, claim.value), fontsize=7, ha="right", va="bottom")
        unit = ctx.metric_info.get(m, {}).get("unit")
        ax.set_title(m + (f" ({unit})" if unit else ""), fontsize=10)
        ax.set_xlabel("episode")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(metrics):]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles and len(handles) <= MAX_CELLS_IN_LEGEND:
        fig.legend(handles, labels, loc="lower center", ncol=min(4, len(handles)), fontsize=8, frameon=False)
    rec = ctx.record
    fig.suptitle(f"{rec['name']}: mean and 95 % band over {rec['replicates']} runs per cell "
                 "(dashed: the paper's number over the episodes it refers to)", fontsize=10)
    fig.tight_layout(rect=(0, 0.06 if handles else 0, 1, 0.95))
    fig.savefig(path or ctx.out / "curves.png", dpi=110)
    plt.close(fig)

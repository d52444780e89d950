"""Pictures of one run: rerun it from a results folder and show it acting.

A ``[[figure]]`` with ``kind = "policy"`` names one cell (``where``) and a replicate (a
number, or ``"median"``: the run whose per-run ``metric`` is nearest the cell's median). The
run is recomputed from its key and settings (runs are deterministic functions of both,
so this is the very run in ``runs.parquet``), the final learner state is kept, and the
environment rolls its greedy policy out for ``steps`` actions from a fresh episode and
draws those steps (``env.render_trajectory``; the MJX bag uses MuJoCo's renderer where a
GL context exists, else a matplotlib side view, and says which in the picture). A
``kind = "trajectory"`` figure instead traces the run itself while it learns (the trial's
``make(..., trace_steps=steps)``) and lets the environment draw it (``env.draw_run``:
the IT_bf robot's path with the punishments, as in the paper's Figs. 3-5).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hrljax.core import keys
from hrljax.core.errors import ResultsError, SpecError
from hrljax.experiment.grid import Cell, make_groups


def stored_cells(ctx) -> list[Cell]:
    return [Cell(c["index"], c["settings"], c["label"], c["cell_id"], c["key_id"]) for c in ctx.cells]


def run_of(ctx, cell_index: int, replicate: int):
    """The components, params (one run's) and key of run (cell, replicate) of a results folder."""
    cells = stored_cells(ctx)
    group = next(g for g in make_groups(cells) if any(c.index == cell_index for c in g.cells))
    row = next(i for i, c in enumerate(group.cells) if c.index == cell_index)
    params = jax.tree.map(lambda x: jnp.asarray(x[0]), group.stacked_params(np.array([row])))
    return group.build(), params, keys.run_key(ctx.record["seed"], group.cells[row].key_id, replicate)


def greedy_policy(ctx, cell_index: int, replicate: int):
    """The components, params and greedy policy ``choose(obs, state) -> action`` after
    learning of run (cell, replicate), and the run's key."""
    comps, params, run_key = run_of(ctx, cell_index, replicate)
    env, learner, advisor = comps["env"], comps["learner"], comps.get("advisor")
    trial = comps["trial"].make(env, learner, advisor, return_state=True)
    _, lstate = jax.jit(trial)(run_key, params)
    ep = params["env"]

    def choose(obs, state):
        return learner.greedy(lstate, obs, env.action_mask(state, ep))

    return env, ep, choose, run_key


def check_run_figure(grid, fig_spec) -> None:
    """Before anything compiles: the first cell the figure selects (the one it draws: a grid
    added with ``--set`` makes ``where`` select several) has components that can draw it (a
    policy figure: an env that draws a trajectory and a learner with a greedy policy; a
    trajectory figure: a trial that traces a run and an env that draws the trace). One that
    selects none (its value narrowed away with ``--set``) is left out, as the tables say."""
    from hrljax.core.types import Learner

    what = f"figure '{fig_spec.name}'"
    if isinstance(fig_spec.replicate, int) and fig_spec.replicate >= grid.replicates:
        raise SpecError(f"{what}: replicate = {fig_spec.replicate} is out of range: the experiment runs "
                        f"{grid.replicates} replicate(s) a cell, numbered from 0")
    chosen = grid.select(fig_spec.where, what)
    if not chosen:
        return
    group, _ = grid.group_of(chosen[0])
    env = group.classes["env"].build(group.static["env"])  # a backend may be its own class
    if fig_spec.kind == "trajectory":
        if not hasattr(env, "draw_run"):
            raise SpecError(f"{what}: env {env.name} cannot draw the course of a run")
        if not group.classes["trial"].traces:
            raise SpecError(f"{what}: trial {group.classes['trial'].name} cannot trace a run")
        return
    learner_cls = group.classes["learner"]
    if not hasattr(env, "render_trajectory"):
        raise SpecError(f"{what}: env {env.name} ({type(env).__name__}) cannot draw a trajectory")
    if learner_cls.greedy is Learner.greedy:
        raise SpecError(f"{what}: learner {learner_cls.name} cannot report a greedy policy")


def median_run(prs, cell_index: int, column: str) -> tuple[int, float, float]:
    """The replicate of cell ``cell_index`` whose per-run ``column`` is nearest the cell's
    median over its finite runs (the lowest such replicate on a tie, also a tie that float
    rounding breaks: two runs either side of their median), that median and the run's value."""
    block = prs[(prs["cell"] == cell_index) & np.isfinite(prs[column].to_numpy(np.float64))]
    if not len(block):
        raise ResultsError(f"no run of cell {cell_index} has a finite '{column}' to take the median of")
    values = block[column].to_numpy(np.float64)
    median = float(np.median(values))
    dist = np.abs(values - median)
    near = dist <= dist.min() + 1e-9 * max(1.0, abs(median))
    pick = np.flatnonzero(near)[np.argmin(block["replicate"].to_numpy()[near])]
    return int(block["replicate"].to_numpy()[pick]), median, float(values[pick])


def render_run_figure(ctx, fig_spec, prs) -> None:
    """Rerun the figure's run and draw it: its greedy policy after learning (``policy``)
    or its course while learning, the first ``steps`` steps (``trajectory``). ``prs``
    (the per-run statistics of :func:`~hrljax.experiment.reduce.per_run_stats`) picks the
    run for ``replicate = "median"``."""
    from hrljax.experiment.plots import settings_line
    from hrljax.experiment.reduce import stat_column

    cells = ctx.select(fig_spec.where, f"figure '{fig_spec.name}'")
    if not cells:  # named under "Left out" by the summary
        return
    cell = cells[0]  # where a grid makes `where` select several, the first (the title says so)
    replicate, which = fig_spec.replicate, f"replicate {fig_spec.replicate}"
    if replicate == "median":
        column = stat_column(ctx, fig_spec.metric, fig_spec.window)
        replicate, median, value = median_run(prs, cell["index"], column)
        which = f"replicate {replicate}, the median run by {column} (its {value:.3g}; the cell's median {median:.3g})"
    if len(cells) > 1:
        which += f"; cell {cell['index']}, the first of the {len(cells)} cells it selects"
    if not ((prs["cell"] == cell["index"]) & (prs["replicate"] == replicate)).any():
        which += "; not among the runs saved yet: rerun from its key"  # a folder still running
    label = ", ".join([f"{k}={v}" for k, v in cell["label"].items() if v is not None] + [which])
    if fig_spec.kind == "trajectory":
        comps, params, run_key = run_of(ctx, cell["index"], replicate)
        trace = comps["trial"].make(comps["env"], comps["learner"], comps.get("advisor"), trace_steps=fig_spec.steps)
        # in segments: a Ctrl-C stops it within one (one program of 12 000 periods took a minute
        # to notice), and it ends where the run ends
        records = trace.segments(run_key, params)
        title = (fig_spec.title or "the run while it learns") + f" ({label})" + settings_line(ctx)
        comps["env"].draw_run(ctx.out / fig_spec.file, records, params["env"], title=title)
        return
    env, params, choose, run_key = greedy_policy(ctx, cell["index"], replicate)
    title = (fig_spec.title or "greedy policy after learning") + f" ({label})" + settings_line(ctx)
    # the env rolls the policy out from a fresh episode (the run's evaluation stream), for
    # fig_spec.steps actions or until the episode ends, and draws those very steps
    env.render_trajectory(ctx.out / fig_spec.file, params, choose, steps=fig_spec.steps,
                          key=keys.stream(run_key, keys.EVAL), title=title)

"""Pictures of a learned policy: rerun one run of a results folder and show it acting.

A ``[[figure]]`` with ``kind = "policy"`` names one cell (``where``) and a replicate. The
run is recomputed from its key and settings (runs are deterministic functions of both,
so this is the very run in ``runs.parquet``), the final learner state is kept, and the
greedy policy is rolled out for ``steps`` actions from a fresh episode; the environment
draws the result (``env.render_trajectory``; the MJX bag uses MuJoCo's renderer where a
GL context exists, else a matplotlib side view, and says which in the picture).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hrljax.core import keys
from hrljax.core.errors import SpecError
from hrljax.experiment.grid import Cell, make_groups


def stored_cells(ctx) -> list[Cell]:
    return [Cell(c["index"], c["settings"], c["label"], c["cell_id"], c["key_id"]) for c in ctx.cells]


def greedy_actions(ctx, cell_index: int, replicate: int, steps: int):
    """The components, params and ``steps`` greedy actions of run (cell, replicate)."""
    cells = stored_cells(ctx)
    group = next(g for g in make_groups(cells) if any(c.index == cell_index for c in g.cells))
    row = next(i for i, c in enumerate(group.cells) if c.index == cell_index)
    comps = group.build()
    env, learner, advisor = comps["env"], comps["learner"], comps.get("advisor")
    params = jax.tree.map(lambda x: jnp.asarray(x[0]), group.stacked_params(np.array([row])))
    run_key = keys.run_key(ctx.record["seed"], group.cells[row].key_id, replicate)
    trial = comps["trial"].make(env, learner, advisor, return_state=True)
    _, lstate = jax.jit(trial)(run_key, params)
    ep = params["env"]
    obs, state = env.reset(keys.stream(run_key, keys.EVAL), ep)
    step = jax.jit(env.step)
    actions = []
    for t in range(steps):
        action = int(learner.greedy(lstate, obs, env.action_mask(state, ep)))
        actions.append(action)
        obs, state, _, done, _ = step(keys.step_key(run_key, t), state, jnp.int32(action), ep)
        if bool(done):
            break
    return env, ep, actions, run_key


def check_policy_figure(grid, fig_spec) -> None:
    """Before anything compiles: the figure selects one cell whose env can draw a trajectory
    and whose learner can report its greedy policy."""
    from hrljax.core.types import Learner

    what = f"figure '{fig_spec.name}'"
    chosen = grid.select(fig_spec.where, what)
    if len(chosen) != 1:
        raise SpecError(f"{what}: where = {fig_spec.where} selects {len(chosen)} cells; it must select exactly one")
    group, _ = grid.group_of(chosen[0])
    env = group.classes["env"].build(group.static["env"])  # a backend may be its own class
    learner_cls = group.classes["learner"]
    if not hasattr(env, "render_trajectory"):
        raise SpecError(f"{what}: env {env.name} ({type(env).__name__}) cannot draw a trajectory")
    if learner_cls.greedy is Learner.greedy:
        raise SpecError(f"{what}: learner {learner_cls.name} cannot report a greedy policy")


def render_policy(ctx, fig_spec) -> None:
    cells = ctx.select(fig_spec.where, f"figure '{fig_spec.name}'")
    if len(cells) != 1:
        raise SpecError(f"figure '{fig_spec.name}': where = {fig_spec.where} selects {len(cells)} cells; it must "
                        "select exactly one")
    cell = cells[0]
    env, params, actions, run_key = greedy_actions(ctx, cell["index"], fig_spec.replicate, fig_spec.steps)
    label = ", ".join(f"{k}={v}" for k, v in cell["label"].items() if v is not None)
    title = (fig_spec.title or "greedy policy after learning") + f" ({label}, replicate {fig_spec.replicate})"
    env.render_trajectory(ctx.out / f"{fig_spec.name}.png", params, actions,
                          key=keys.stream(run_key, keys.EVAL), title=title)

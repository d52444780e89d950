"""Pictures of the MJX bag-shaking scene: the model, and a short trajectory of given actions.

:func:`simulate_actions` runs one bag through a sequence of actions (or a policy's) on the
MJX backend and keeps every physics step (:class:`~hrljax.envs.bag_shake.mjx.MjxTrace`);
:func:`render_png` draws the model at the start and at snapshots along that trajectory,
above a panel of the gripper's and the objects' heights and the knot's slip against time.

Two ways to draw the scene, picked by ``how`` (default ``"auto"``: the first that works):

* ``"mujoco"``: MuJoCo's own renderer on the CPU through an off-screen GL context. It
  needs a GL backend chosen *before* ``mujoco`` is imported, ``MUJOCO_GL=egl`` (or
  ``osmesa``); the command line below sets ``egl`` when nothing is set.
* ``"matplotlib"``: a side view (Y-Z plane, the shaking plane of the knot paper) drawn
  from the simulated body positions; works everywhere (CI has no GL).

The PNG's title says which one drew it. Command line::

    MUJOCO_GL=egl python -m hrljax.envs.bag_shake.render --out bag.png --actions Y3,Y-3,Y3,Y-3
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from hrljax.envs.bag_shake import grid


def action_index(name: str) -> int:
    """``"C"``, ``"Y3"``, ``"X-2"``... to the state (= action) index."""
    name = name.strip()
    if name.upper() == "C":
        return grid.CENTRE
    axis = grid.AXES.index(name[0].upper())
    return grid.state_index(axis, int(name[1:]))


def simulate_actions(env, params, actions, noise=None, key=None, steps=None):
    """Run ``actions`` from the reset state; per physics step trace, concatenated.

    ``actions`` is a sequence of actions, or a policy ``choose(obs, state) -> action``
    followed for at most ``steps`` actions, stopping when the bag is empty (the policy
    figure: its actions and its picture come from these very steps, the env's own
    ``step``). Returns ``(trace, states, actions)``: a dict of numpy arrays (``time_s``,
    ``qpos``, ``grip_pos``, ``knot_pos``, ``obj_pos``, ``slip_mm``, ``excess``...) over all
    physics steps, the list of states after each action, and the actions taken.
    """
    import functools

    import jax
    import jax.numpy as jnp

    from hrljax.core import keys

    choose = actions if callable(actions) else None
    planned = [] if choose is not None else list(actions)
    n = steps if choose is not None else len(planned)
    if n is None or n < 1:
        raise ValueError("simulate_actions: no action to take (give actions, or a policy and steps >= 1)")
    key = jax.random.key(0) if key is None else key
    if noise is None:
        obs, state = env.reset(key, params)
    else:
        obs, state = env.reset_with(noise)
    step = jax.jit(functools.partial(env.step, trace=True))  # params an argument, not a constant

    taken, traces, states = [], [], []
    for t in range(n):
        action = int(choose(obs, state)) if choose is not None else planned[t]
        # the trial's per-step keys (the MJX step draws nothing: its randomness is drawn at reset)
        obs, state, _, done, info = step(keys.step_key(key, t), state, jnp.int32(action), params)
        taken.append(action)
        traces.append(jax.tree.map(np.asarray, info["trace"]))
        states.append(state)
        if choose is not None and bool(done):
            break
    trace = {k: np.concatenate([getattr(t, k) for t in traces]) for k in traces[0].__dataclass_fields__}
    return trace, states, taken


# the view across the gripper's main horizontal motion: camera, world axis drawn left to right
VIEWS = {1: ("side", "looking along X"), 0: ("front", "looking along Y")}


def view_axis(trace) -> int:
    """The horizontal axis the gripper travels most along (0: X, 1: Y; Y on a tie), so that
    the frames look across it: from the side a policy that shakes along X shows no motion."""
    travel = np.abs(np.diff(trace["grip_pos"][:, :2], axis=0)).sum(axis=0)
    return 0 if travel[0] > travel[1] else 1


def _frames_mujoco(env, params, qpos_frames, width, height, camera="side"):
    import copy

    from hrljax.core.gl import choose_mujoco_gl

    choose_mujoco_gl()  # a no-op once the MJX backend has chosen
    import mujoco

    m = copy.deepcopy(env.mj_model)  # the env's own model stays as built
    fields = {k: np.asarray(v) for k, v in env.model_fields(params).items()}
    for k, v in fields.items():
        getattr(m, k)[...] = v
    d = mujoco.MjData(m)
    renderer = mujoco.Renderer(m, height, width)
    images = []
    for qpos in qpos_frames:
        d.qpos[:] = qpos
        mujoco.mj_forward(m, d)
        renderer.update_scene(d, camera=camera)
        images.append(renderer.render().copy())
    renderer.close()
    return images


def _draw_side(ax, trace, i, params, n_obj, axis=1):
    """Side view (world ``axis``, Y or X, horizontal; Z up) of physics step ``i``."""
    height = float(params["drop_height_m"])
    grip = trace["grip_pos"][i] + np.array([0.0, 0.0, height])
    knot_pos = trace["knot_pos"][i]
    obj = trace["obj_pos"][i]
    ax.axhline(0.0, color="saddlebrown", lw=3)
    ax.plot([grip[axis] - 0.03, grip[axis] + 0.03], [grip[2] + 0.01, grip[2] + 0.01], color="k", lw=6)
    ax.plot([grip[axis], knot_pos[axis]], [grip[2], knot_pos[2]], color="lightsteelblue", lw=10, alpha=0.7)
    ax.plot(knot_pos[axis], knot_pos[2], "s", color="royalblue", ms=7)
    ax.plot(obj[:, axis], obj[:, 2], "o", color="dimgray", ms=4)
    ax.set_xlim(-0.35, 0.35)
    ax.set_ylim(-0.02, height + 0.15)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(f"t = {trace['time_s'][i]:.2f} s", fontsize=8)


def render_png(path, env, params, actions, noise=None, key=None, frames=6, how="auto", width=320, height=240,
               traced=None, title="", steps=None):
    """Write a PNG of the model and of the trajectory of ``actions`` (a sequence, or a policy
    followed for ``steps`` actions: :func:`simulate_actions`); returns how it was drawn.

    ``traced`` is :func:`simulate_actions`' result for these actions, if already at hand.
    """
    from matplotlib.figure import Figure

    trace, states, actions = traced if traced is not None else simulate_actions(
        env, params, actions, noise=noise, key=key, steps=steps)
    n_physics = len(trace["time_s"])
    picks = np.linspace(0, n_physics - 1, frames).astype(int)
    images, used = None, "matplotlib"
    axis = view_axis(trace)
    camera, looking = VIEWS[axis]
    if how in ("auto", "mujoco"):
        try:
            images = _frames_mujoco(env, params, trace["qpos"][picks], width, height, camera)
            used = f"mujoco ({os.environ.get('MUJOCO_GL', 'default GL')})"
        except Exception as err:  # no GL context here: fall back, or fail if asked for mujoco
            if how == "mujoco":
                raise RuntimeError(f"MuJoCo's renderer is not available here: {err}") from err
    n_obj = trace["obj_pos"].shape[1]
    fig = Figure(figsize=(2.2 * frames, 5.9))
    grid_spec = fig.add_gridspec(2, frames, height_ratios=[1.2, 1.0])
    for j, i in enumerate(picks):
        ax = fig.add_subplot(grid_spec[0, j])
        if images is not None:
            ax.imshow(images[j])
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"t = {trace['time_s'][i]:.2f} s", fontsize=8)
        else:
            _draw_side(ax, trace, i, params, n_obj, axis)
    ax = fig.add_subplot(grid_spec[1, :])
    t = trace["time_s"]
    ax.plot(t, trace["grip_pos"][:, 0] * 1e3, label="gripper X (mm)")  # the knot turned in the plane: X moves
    ax.plot(t, trace["grip_pos"][:, 1] * 1e3, label="gripper Y (mm)")
    ax.plot(t, trace["grip_pos"][:, 2] * 1e3, label="gripper Z (mm)")
    ax.plot(t, (trace["knot_pos"][:, axis]) * 1e3, label=f"knot {'XY'[axis]} (mm)", ls="--")
    ax.plot(t, trace["slip_mm"] * 10, label="knot slip (x10 mm)")
    ax.plot(t, trace["obj_pos"][:, :, 2].mean(axis=1) * 1e3, label="objects' mean height (mm)")
    opened = [s for s in states if bool(s.opened)]
    if opened:
        ax.axvline(float(opened[0].open_s), color="r", lw=0.8, label="knot opens")
    ax.set_xlabel("time (s)")
    ax.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.22))  # below: clear of the curves
    names = ",".join(grid.NAMES[a] for a in actions)
    key = (f"frames {looking}, across the gripper's main motion: grey gripper, white bag, blue knot, "
           "steel objects, tan table (the scale)" if images is not None else f"side view {looking}")
    fig.suptitle(f"{title + chr(10) if title else ''}bag_shake, MJX backend; drawn by {used}; actions {names}"
                 + (f"\n{key}" if key else ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return used


def main(argv=None):
    ap = argparse.ArgumentParser(description="PNG of the MJX bag-shaking model and a short trajectory")
    ap.add_argument("--out", required=True)
    ap.add_argument("--actions", default="Y3,Y-3,Y3,Y-3,Y3,Y-3,Y3,Y-3")
    ap.add_argument("--how", choices=("auto", "mujoco", "matplotlib"), default="auto")
    ap.add_argument("--knot-length-mm", type=float, default=None, help="override the knot length")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    import jax
    import jax.numpy as jnp

    from hrljax.envs.bag_shake.kinematic import KinematicBagShake

    env = KinematicBagShake.build({"backend": "mjx"})
    params = env.schema.leaves()
    if args.knot_length_mm is not None:
        params["knot_length_mm"] = jnp.float32(args.knot_length_mm)
    actions = [action_index(a) for a in args.actions.split(",")]
    used = render_png(args.out, env, params, actions, key=jax.random.key(args.seed), how=args.how)
    print(f"wrote {args.out} (drawn by {used})")


if __name__ == "__main__":
    sys.exit(main())

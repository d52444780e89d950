"""Bag shaking on MuJoCo MJX physics, the knot opened by simulated forces (``backend = "mjx"``).

Same task, contract, spec (19 states, 19 actions), metrics and ``info`` keys as the
kinematic backend (:mod:`hrljax.envs.bag_shake.kinematic`, whose module docstring
describes the task and the reading of CQ Eq. 7); what changes is that the gripper, the
bag's swing, the objects' fall and the table's scale are simulated by MuJoCo MJX
(model: ``bag_shake.xml``), and the knot model of :mod:`hrljax.envs.bag_shake.knot`
is driven by the accelerations and constraint forces of that simulation.

The scene (``bag_shake.xml``):

* The gripper: a 1 kg body on three slide joints, driven by a PD position servo with
  velocity and acceleration feed-forward (``force = kp (q_ref - q) + kv (v_ref - v) +
  M (a_ref + g z)``; bandwidth ``servo_hz``, critically damped, ``kp`` and ``kv`` written
  on the model from ``servo_hz``). Its reference is the kinematic backend's own move
  (:func:`~hrljax.envs.bag_shake.kinematic.move_phases`: trapezoidal velocity profile at
  ``accel_m_s2`` up to 1000 mm/s, then ``dwell_s``), so both backends command the same
  robot. Its centre state is ``drop_height_m`` (50 cm) above the table (the papers' "a
  central point centred 50 cm above a table surface", and the issue's "gripper 50 cm
  above the table"; the bag is held there by its bottom), so the objects fall
  ``drop_height_m - bag_length_m`` (25 cm) where the kinematic backend lets them fall
  the whole 50 cm.
* The bag: a pendulum of length ``bag_length_m`` hanging from the gripper on two hinges
  (swing about X and about Y; twist carries no load). Its film has mass ``bag_mass_g``
  spread along its length (a thin rod); the hinges are damped so that the loaded bag's
  small swing has damping ratio ``swing_damping``, the kinematic backend's zeta.
* The objects: ``n_objects`` point masses of ``object_mass_g`` (spheres of 6 mm radius,
  three slide joints each: they need no rotation), held at the bottom of the bag, on
  the knot, by one ``connect`` equality each while the knot is closed; released objects
  fall under gravity and land on the table. The bag is visual only: a released object
  does not collide with it (it leaves through the opening, downwards).
* The table: a plane, the scale's platform. Only the object/table pairs collide.

The knot, from the simulation (knot paper Sec. V, Eqs. 13-17). At every physics step
the handles' force on the objects still held is ``F = sum_k m_k (a_k - g_vec)``
(:func:`knot.load_force` of each object's simulated acceleration ``a_k``, MuJoCo's
``qacc`` of its slide joints; the same force is the ``connect`` constraints' force,
``qfrc_constraint``, which the tests check). :func:`knot.excess_force` turns it into the
excess ``E`` of knot Eqs. 9 and 15-17 (knot axis ``knot_axis_deg`` from Y, friction ``mu``
and length ``l`` drawn per episode exactly as in the kinematic backend), and the slip
follows ``ds/dt = c E+ - s / tau``, solved exactly over each physics step for that
step's ``E`` (:func:`knot.slip_after`). The knot opens, for good, when the slip
reaches ``l``.

Leaving the open bag. An open bag does not drop everything at once (the objects have to
find the opening); as in the kinematic backend each object leaves with hazard
``eject_rate_hz (1 + eject_gain |a| / g)`` per second, ``a`` being the gripper's
acceleration, here the simulated one, against the episode's sorted Exp(1) thresholds
(the same :class:`~hrljax.envs.bag_shake.kinematic.EpisodeNoise` as the kinematic
backend, so a run key gives the same knot on both). An object leaving has its
``connect`` switched off (``eq_active``) and falls under MJX physics, starting with the
velocity the bag gave it.

The scale (CQ Eq. 7). The table's vertical force on each released object is its contact
force, ``qfrc_constraint`` of its vertical slide joint (nothing else constrains a
released object); the scale is read every ``scale_period_s`` (at the first physics step
ending at or after ``t_j = j * period``) and reports the mean force since the previous
reading, as a digital scale averages. An object is registered at the first reading
whose mean force on it is at least half its weight (a landed object presses with its
full weight; the impact only adds), and stays registered (the weight of objects resting
on the table only grows). ``W_j - W_{j-1}`` of CQ Eq. 7 is then ``w`` times the number of
objects registered at reading ``j``, so the reward is CQ Eq. 7 exactly as the kinematic
backend reads it (``t_j`` in ``reward_time_unit_s``, minutes), and the episode ends
when the scale has registered every object (``duration_s`` = that reading's time) or
after ``max_actions`` actions.

Numerics. Each action is ``mjx_substeps`` physics steps of equal length (``lax.scan``; the
kinematic backend's ``substeps`` is not used here),
``h = move duration / mjx_substeps`` (3.3 to 6.9 ms at the defaults: a 30 mm move lasts
0.16 s, a 180 mm one 0.33 s), written on the model's ``opt.timestep`` inside the traced
step. The default is not converged for sustained shaking (``benchmarks/bag_shake_mjx_runs.py
substeps``, 256 paired episodes a level, in ``docs/benchmarks.md``): random shaking gives
the same outcomes at 48, 96 and 192 steps (in 255 of 256 episodes), but sustained Y shaking opens 92 / 89 / 86 / 85 %
of knots at 48 / 96 / 192 / 384 steps, and empties a bag 0.42 s sooner at 48 than at 384
in paired episodes, a bias that shrinks roughly in proportion to ``h``; 24 steps is
unstable (random moves open 94 %): the gripper's servo, integrated explicitly, needs
``2 pi servo_hz h < 2 (sqrt 2 - 1)`` on the longest move, and an experiment asking for
fewer steps is refused (:func:`check_step_stability`). Set ``mjx_substeps`` to 192 for
outcomes within 1.2 % of 384's. Integration: semi-implicit Euler (joint damping is
explicit: ``eulerdamp`` is off; the swing damping, set for the loaded bag, is inside its
stability bound once the bag is empty, 0.81 of 2 at the defaults, and a cell that would cross
it is refused, :func:`check_swing_stability`; a run whose physics turns non-finite anyway
has a NaN time to empty, so the runner counts it among the non-finite runs);
Newton solver with ``mjx_iterations`` and
``mjx_ls_iterations`` (the model has 20 DOFs and at most 20 constraint rows, 35 with
table friction; the solver is warm-started from the previous step's acceleration, which
is part of the state, ``mjx_warmstart``). One Newton iteration with one line-search step
(the defaults) is exact while the objects are held: the holds are equality constraints,
whose soft-constraint cost is quadratic in the accelerations, so Newton's first step
with its exact line search is the minimum. Under ``vmap`` MJX computes every
line-search step (its early exit becomes a select), so MuJoCo's default of four would
pay three idle ones in every physics step; against four (the default before
2026-12-16) one gives identical knot openings, successes and times to empty in 128
paired episodes and identical per-episode metrics in all 800 episodes of
``cq_lambda_vs_q_lambda_mjx`` on the CPU; in ``q_lambda_bag_shake_mjx`` (1,200 MJX
episodes) one episode emptied one scale reading (0.25 s) later, an object landing at a
reading's edge, and that run's learning took another path in its last five episodes:
a rounding-level change, of the kind a change of batch size also makes. Without the warm start (``mjx_warmstart``
off, two cost evaluations fewer per step) the outcomes were identical too, but Newton's
one step from the unconstrained acceleration leaves a float32 residual (the holds'
force differs from ``m (a - g)`` by up to 4e-6 N), so it stays on. Once
objects land, the table contacts are frictionless by default (``mjx_table_contact``: the
scale reads only the vertical force, and how a landed object slides is not observed).
Against two iterations with friction (the defaults before 2026-12-14) this gives the very
same knot openings and times to empty in 128 paired calibration episodes
(``tests/test_bag_shake_mjx_numerics.py`` checks eight), at 1.6x the CPU rate of
``mjx.step`` (2x that of the whole env step at 64 bags) and with no solver loop on a GPU.
Matrix products at full float32 precision (``jax.default_matmul_precision("highest")``
around the physics: GPUs would otherwise use TF32). The env params are dynamic leaves written on the ``mjx.Model`` inside the
traced function (:meth:`MjxBagShake.physics_model`: object and bag masses, bag length,
gripper height, swing damping, servo gains, knot orientation), so any of them can be a
vmapped grid axis. The constraint regularisation MuJoCo derives at compile time
(``*_invweight0``) stays that of the default masses: it only scales the softness of the
constraints, whose time constants are set by ``solref``.

Modelling choices beyond the kinematic backend's (each an env setting where it can
matter): gripper mass 1 kg (any mass much larger than the 55 g load gives the same
motion: the servo tracks within about a millimetre), 6 mm spheres for the
objects (10 g of steel), objects do not collide with each other (their landing on one
another would not change the scale's reading; ten pairs saved), table contact with
MuJoCo's default soft contact (an impact from 25 cm is absorbed without a bounce),
``bag_mass_g`` 5 g (a plastic bag), ``servo_hz`` 10 Hz (an industrial arm's position
loop; its tracking error at 10 m/s^2 with feed-forward is about 1 mm).

Readings of the papers, and what the simulation says about them:

* The knot's frame. ``F`` is split along the knot axis, across it and vertically in the
  world (robot) frame, as knot Eqs. 7-17 write it and as the kinematic backend does, not in
  the frame of the swinging bag: a bag that can only pull would, in its own frame, carry
  no sideways force at all, and the paper's analysis would not apply.
* The bag is a rigid pendulum (two hinges), i.e. a taut bag. It cannot go slack, which
  only matters for downward accelerations beyond g (at the default 10 m/s^2 the holds
  push with 2 % of the objects' weight, and the knot model ignores a negative load,
  knot Eq. 8's ``max[., 0]``).
* Knot Eq. 6 is reproduced by the simulated forces: the hanging bag's load is the objects'
  weight to 0.2 %, and with pure Coulomb sliding (no preload, no spring-back) the bag
  opens iff ``mu < 1 / (2 cos alpha)`` over a mu x alpha sweep (tests). With the
  default slip model a hanging knot also needs ``c E tau > l`` to open.
* Shaking along the knot opens it, across it far less, vertically never (pure vertical
  motion scales pull and normal load together); turning the knot by 90 deg turns the
  best axis with it (tests).
* Section V's "accelerate downwards at g - eps and oscillate over Y" does *not* help the
  simulated bag: a drop at ``a_d`` does remove the normal load (knot Eq. 8, to 2 % at
  ``a_d = g``), but the sideways pull of a hanging, swinging bag is made by the same
  effective gravity ``g - a_d`` (a pendulum's restoring force), so the knot slips less,
  the closer ``a_d`` is to g (2.4 mm per Y move at rest, 1.0 mm at ``a_d = g``). With
  the sideways pull held fixed, the shared knot model does gain from a lower normal
  load, at the rate ``-dE/dF_z = mu - 1/(2 cos alpha)`` (:mod:`.knot` keeps both handles
  loaded for every load, so the rate holds down to ``F_z = 0``); in the pendulum the
  sideways pull falls with the normal load and the loss wins. The paper's argument holds
  the objects' sideways acceleration fixed, as if they were rigidly attached to the
  gripper.
* The time-scale constants ``slip_mobility``, ``relax_time_s`` and ``swing_damping`` are
  the kinematic backend's, calibrated on its closed-form swing; they are not retuned
  here. Under MJX physics the same knot is harder to open by random moves (the
  nonlinear swing's vertical load varies with its sideways pull): over 256 episodes each
  (2026-12-17, the current defaults), random shaking opens 2.7 % of knots (kinematic
  17 %) and sustained Y3/Y-3 shaking 92.2 % (kinematic 100 %), which meets the kinematic
  criteria (at most 15 %, at least 90 %) at the default step; in the fine-step limit
  (below) sustained shaking opens about 84 %, and then they are not met.
  ``slip_mobility`` 100 instead of 60 gives 50 % and 100 %
  (``benchmarks/bag_shake_mjx_runs.py calibration``). (The first MJX model, with
  two Newton iterations and table friction, gave 8 % and 61 % over 64 episodes.)

Pictures of the scene and of a trajectory: :mod:`hrljax.envs.bag_shake.render`.

Two implementations of MJX (``mjx_impl``). ``"jax"``, the default, is MuJoCo re-written in
JAX and compiled by XLA with the rest of the program, on any device. ``"warp"`` is MuJoCo
Warp (NVIDIA Warp kernels, a port of the C engine, called through XLA's FFI; ``pip install
'hrljax[warp]'``), built for GPUs and for the latency regime, where the JAX implementation
pays a launch for each of its ~250 kernels per physics step (``docs/benchmarks.md``). The
env is the same code on both: the env params are written on the ``mjx.Model`` and the knot
reads ``qacc`` and ``qfrc_constraint``. Warp matches MuJoCo's C engine (below) to float32
rounding, where the JAX implementation differs by up to 2 % in slip, and on every discrete
event (``tests/test_bag_shake_mjx_warp.py``). Warp runs in its deterministic mode (contact
order, constraint rows, reductions), so a run is bit for bit the same in another place of
a batch. It keeps one contact pool for all the bags a program steps (``vmap`` does not batch
it), sized ``n_objects x mjx_warp_bags``: the engine cuts its chunks to
``mjx_warp_bags``, and a program that overflows the pool (a script vmapping more bags)
returns NaN time for every bag, not bags whose objects fall through the table. One device
per process. On a CPU its kernels run about 18x slower than the JAX implementation (16
bags, 2026-12-18); its GPU timing is owed.

Cross-checks and their limits. :mod:`hrljax.reference.bag_shake_mujoco` re-does this step
with MuJoCo's C engine in float64 and NumPy bookkeeping; the two agree on every discrete
event and to a few per cent in slip. They cannot agree to float precision: MuJoCo 4's C
engine adds the anchors' velocity-product (centripetal) acceleration to the ``connect``
constraint's reference acceleration and MJX does not, a 1e-3 relative difference in the
holds' force while the bag swings. Batch invariance holds bit for bit between batches of
the same size (a run in another place, another chunk); between batch sizes XLA:CPU
compiles MJX's constraint solver differently and the physics state differs at the 1e-7
level, so a runner that wants bitwise equality across chunks must pad its last chunk to
the chunk size.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
from pathlib import Path

import jax
import jax.numpy as jnp

from hrljax.core.gl import choose_mujoco_gl

choose_mujoco_gl()  # before mujoco's first import
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from flax import struct
from jax import lax

# mujoco.mjx prints "Failed to import warp" on every import where its optional Warp backend
# is not installed; only mjx_impl = "warp" needs it (warp_physics says so), so that line is noise
with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx

from hrljax.core.errors import SpecError
from hrljax.core.numerics import fsum, norm3
from hrljax.envs.bag_shake import grid, knot
from hrljax.envs.bag_shake.kinematic import (MJX_SUBSTEPS_HI, EpisodeNoise, KinematicBagShake, deliver_reward,
                                             move_phases)

G = knot.G
XML_PATH = Path(__file__).with_name("bag_shake.xml")
OBJECT_RING_M = 0.012  # objects sit on the knot: one at its centre, the others on this ring
OBJECT_RADIUS_M = 0.006
GRIPPER_MASS_KG = 1.0


# Semi-implicit Euler on the critically damped servo x'' = -w^2 x - 2 w x' (kp = M w^2,
# kv = 2 M w, both explicit: MuJoCo's Euler integrator without eulerdamp) multiplies
# (v, x) by a matrix of trace 2 - 2 w h - (w h)^2 and determinant 1 - 2 w h per step; by
# Jury's criterion it is stable iff (w h)^2 + 4 w h - 4 < 0, i.e. w h < 2 (sqrt 2 - 1).
SERVO_STABLE_WH = 2.0 * (np.sqrt(2.0) - 1.0)


def longest_move(c: dict) -> tuple[float, float]:
    """``(reach_mm, seconds)`` of the longest legal move of a cell with these ``spacing_mm``,
    ``speed_mm_s``, ``accel_m_s2`` and ``dwell_s``: the move whose physics step is longest."""
    unit = grid.UNIT_POS
    reach = max(float(np.linalg.norm(unit[b] - unit[a])) for a, b in zip(*np.nonzero(grid.LEGAL)))
    delta = np.array([reach * c["spacing_mm"] * 1e-3, 0.0, 0.0], np.float32)
    durations, _ = move_phases(delta, c["speed_mm_s"] * 1e-3, c["accel_m_s2"], c["dwell_s"])
    return reach * c["spacing_mm"], float(np.sum(durations))


def check_step_stability(substeps: int, cells: list[dict]) -> None:
    """Refuse ``mjx_substeps`` too few for the gripper servo to be integrated stably in any
    cell (``cells``: each cell's ``spacing_mm``, ``speed_mm_s``, ``accel_m_s2``,
    ``dwell_s`` and ``servo_hz``): the longest legal move's physics step ``h`` must keep
    ``2 pi servo_hz h`` below :data:`SERVO_STABLE_WH`. (At 24 steps and the defaults it is
    0.86: random moves then open 94 % of knots, against 2.7 % at 48;
    ``benchmarks/bag_shake_mjx_runs.py substeps``.)"""
    for c in cells:
        with np.errstate(over="ignore", invalid="ignore"):  # a move of 1e30 mm: inf, refused below
            reach_mm, longest = longest_move(c)
        w = 2.0 * np.pi * c["servo_hz"]
        if w * longest / substeps >= SERVO_STABLE_WH:
            need = _fewest_substeps(w * longest / SERVO_STABLE_WH)
            raise SpecError(
                f"env.mjx_substeps = {substeps} is too few for this cell (servo_hz = {c['servo_hz']:g}): the "
                f"longest move ({reach_mm:.0f} mm) lasts {longest:.3f} s, a physics step "
                f"{1e3 * longest / substeps:.1f} ms, and the gripper's servo is integrated stably only "
                f"below {1e3 * SERVO_STABLE_WH / w:.1f} ms (2 pi servo_hz h < 2 (sqrt 2 - 1)); allowed: "
                f"{need} (the default is 48)")


def _fewest_substeps(x: float) -> str:
    """"mjx_substeps >= N" for the fewest whole steps above ``x``, or what to change where no
    number of them is allowed (``x`` beyond the setting's range, or infinite: a move or a bag
    of 1e30 m)."""
    if np.isfinite(x) and x < MJX_SUBSTEPS_HI:
        return f"mjx_substeps >= {int(np.floor(x)) + 1}"
    return f"no mjx_substeps up to its bound of {MJX_SUBSTEPS_HI}: shorten the move or change the bag"


def swing_damping_coefficient(zeta, m_bag, m_load, length):
    """The swing hinge's damping (N m s): damping ratio ``zeta`` of the loaded compound
    pendulum's small swing, ``2 zeta I omega`` with ``I = m_bag L^2 / 3 + m_load L^2`` about
    the gripper and ``omega = sqrt(g (m_bag L / 2 + m_load L) / I)`` (masses in kg)."""
    i_pivot = m_bag * length * length / 3.0 + m_load * length * length
    omega = jnp.sqrt(G * (0.5 * m_bag * length + m_load * length) / i_pivot)
    return 2.0 * zeta * i_pivot * omega


# Explicit (semi-implicit Euler) damping c on a DOF of inertia I is stable iff c h / I < 2;
# refused from 95 % of that.
SWING_STABLE_CH_I = 0.95 * 2.0


def empty_swing_ratio(substeps: int, n_objects: int, c: dict) -> float:
    """``c h / I`` of the swing hinge once the bag is empty, at the cell's longest physics
    step (see :func:`check_swing_stability`)."""
    _, longest = longest_move(c)
    m_bag, m_load, length = c["bag_mass_g"] * 1e-3, n_objects * c["object_mass_g"] * 1e-3, c["bag_length_m"]
    damping = float(swing_damping_coefficient(c["swing_damping"], m_bag, m_load, length))
    # the empty bag about the gripper, less its coupling to the gripper's slide: 1 / (M^-1)_hh
    i_empty = m_bag * length * length / 3.0 - (0.5 * m_bag * length) ** 2 / (GRIPPER_MASS_KG + m_bag)
    return damping * longest / substeps / i_empty


def check_swing_stability(substeps: int, n_objects: int, cells: list[dict]) -> None:
    """Refuse cells whose swing damping, integrated explicitly (``eulerdamp`` off), diverges
    once the bag is empty: the damping is set for the loaded pendulum
    (:func:`swing_damping_coefficient`), and when the last object has left, only the bag's
    own inertia about the gripper, ``m_bag L^2 / 3`` less its coupling to the gripper,
    carries it, so ``c h / I`` grows by the load's share; past 2 the physics turns NaN a few
    steps later (0.81 at the defaults: 10 g objects, a 5 g bag, zeta 0.3, 48 steps; 2.4 at
    30 g objects or zeta 0.9). ``cells``: each cell's ``spacing_mm``, ``speed_mm_s``,
    ``accel_m_s2``, ``dwell_s``, ``swing_damping``, ``bag_mass_g``, ``object_mass_g`` and
    ``bag_length_m``."""
    for c in cells:
        with np.errstate(over="ignore", invalid="ignore"):  # a bag of 1e30 m: inf, refused below
            ratio = empty_swing_ratio(substeps, n_objects, c)
        if ratio >= SWING_STABLE_CH_I:
            need = _fewest_substeps(ratio * substeps / SWING_STABLE_CH_I)
            raise SpecError(
                f"env.mjx_substeps = {substeps} is too few for this cell's swing (swing_damping = "
                f"{c['swing_damping']:g}, {n_objects} objects of {c['object_mass_g']:g} g, bag_mass_g = "
                f"{c['bag_mass_g']:g}, bag_length_m = {c['bag_length_m']:g}): the damping set for the loaded bag, "
                f"integrated explicitly, gives c h / I = {ratio:.2f} once the bag is empty, and it diverges "
                f"(NaN physics) from 2; allowed: {need}, or a lighter load, a heavier bag or a "
                f"smaller swing_damping")


def object_offsets(n: int) -> np.ndarray:
    """Horizontal offsets (m) of the objects on the knot: the centre, then a ring."""
    off = np.zeros((n, 2))
    if n > 1:
        ang = 2.0 * np.pi * np.arange(n - 1) / (n - 1)
        off[1:, 0] = OBJECT_RING_M * np.cos(ang)
        off[1:, 1] = OBJECT_RING_M * np.sin(ang)
    return np.round(off, 9)


def load_mj_model(n_objects: int = 5, iterations: int = 1, ls_iterations: int = 1,
                  table_friction: bool = False, warmstart: bool = True,
                  physics_only: bool = False) -> mujoco.MjModel:
    """The CPU MuJoCo model of ``bag_shake.xml`` with ``n_objects`` objects.

    The shipped file holds the paper's five objects; for another count ``mujoco.MjSpec``
    replaces them by ``n_objects`` built the same way (three slide joints, a 6 mm sphere,
    a pair with the table, a hold on the knot) at :func:`object_offsets`. Solver
    iterations and the table contacts' dimension (1, frictionless; 3 with
    ``table_friction``) and the solver's warm start are written on the model (they are
    static in MJX) and Euler's implicit joint damping is switched off (see the module
    docstring). ``physics_only`` leaves out the camera and the light, which only the
    renderer needs: MJX would otherwise place them at every physics step.
    """
    spec = mujoco.MjSpec.from_file(str(XML_PATH))
    if n_objects != 5:
        for eq in list(spec.equalities):
            spec.delete(eq)
        for pair in list(spec.pairs):
            spec.delete(pair)
        for k in range(5):
            spec.delete(spec.body(f"obj{k}"))
        height = 0.5 - 0.25  # the default knot height; the env rewrites it from its params
        for k, (ox, oy) in enumerate(object_offsets(n_objects)):
            body = spec.worldbody.add_body(name=f"obj{k}", pos=[ox, oy, height])
            for ax, name in zip(np.eye(3), "xyz"):
                body.add_joint(name=f"obj{k}_{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=ax)
            body.add_geom(name=f"obj{k}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[OBJECT_RADIUS_M, 0, 0],
                          mass=0.01, material="steel", contype=0, conaffinity=0)
            spec.add_pair(geomname1=f"obj{k}", geomname2="table")
            eq = spec.add_equality(name=f"hold{k}", type=mujoco.mjtEq.mjEQ_CONNECT,
                                   objtype=mujoco.mjtObj.mjOBJ_BODY, name1=f"obj{k}", name2="bag")
            eq.data = np.zeros_like(eq.data)  # anchor at the object's centre, as in the file
    if physics_only:
        for item in list(spec.cameras) + list(spec.lights):
            spec.delete(item)
    for pair in spec.pairs:
        pair.condim = 3 if table_friction else 1
    spec.option.iterations = int(iterations)
    spec.option.ls_iterations = int(ls_iterations)
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    if not warmstart:
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_WARMSTART
    return spec.compile()


def warp_physics(physics: mujoco.MjModel, n_objects: int, bags: int):
    """``(mjx.Model, mjx.Data)`` of MuJoCo Warp (``mjx_impl = "warp"``) for ``physics``.

    Warp keeps one contact pool for every bag a program steps (``vmap`` does not batch
    it): ``naconmax`` = ``n_objects`` x ``bags``, one contact per object/table pair. A
    bag has at most ``n_objects`` x 3 ``connect`` rows and ``n_objects`` x 4 contact
    rows (pyramidal friction, condim 3), which bounds ``njmax``.
    """
    if importlib.util.find_spec("warp") is None:
        raise SpecError("env.mjx_impl = 'warp' needs NVIDIA Warp, which is not installed: "
                        "pip install 'hrljax[warp]' (or warp-lang), or leave env.mjx_impl at 'jax'")
    if jax.device_count() > 1:
        one = ("CUDA_VISIBLE_DEVICES=0" if jax.default_backend() == "gpu" else
               "leave XLA_FLAGS' --xla_force_host_platform_device_count out")  # CPU devices are XLA's
        raise SpecError(f"env.mjx_impl = 'warp' runs on one device, and this process has {jax.device_count()}: "
                        f"make one visible ({one}) or leave env.mjx_impl at 'jax'")
    from hrljax.experiment.cache import configure_warp  # here: the engine imports the envs
    from hrljax.experiment.results import installed_version

    core, mjx_version = installed_version("mujoco"), installed_version("mujoco-mjx")
    if core and mjx_version and core.split(".")[:2] != mjx_version.split(".")[:2]:
        raise SpecError(f"env.mjx_impl = 'warp' needs mujoco and mujoco-mjx of one release (MuJoCo Warp reads "
                        f"the model of its own), and this has mujoco {core} with mujoco-mjx {mjx_version}: "
                        f"pip install 'mujoco=={mjx_version}' (or pip install -e '.[warp]'), or leave "
                        "env.mjx_impl at 'jax'")
    configure_warp()
    try:
        from mujoco.mjx.third_party import mujoco_warp as mjw
    except ImportError as err:
        raise SpecError(f"env.mjx_impl = 'warp' needs mujoco-mjx >= 4.1 (pip install 'hrljax[warp]'): {err}") from None

    mx = mjx.put_model(physics, impl="warp")
    # bitwise repeatable (contact order, constraint rows, reductions); no warning that the
    # one Newton iteration and line-search step are all there are (they are the defaults
    # on purpose, see the module docstring); pool overflows are still reported
    quiet = ~(mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS)
    opt = mx.opt._impl.replace(deterministic=int(mjw.DeterminismType.ALL),
                               warn_overflow=int(mx.opt._impl.warn_overflow) & int(quiet))
    mx = mx.replace(opt=mx.opt.replace(_impl=opt))
    # one slot more than the bags can fill: a full pool means a contact was dropped
    data0 = mjx.make_data(physics, impl="warp", naconmax=n_objects * bags + 1, njmax=7 * n_objects)
    return mx, data0


@struct.dataclass
class MjxBagState:
    pos: jax.Array  # int32 gripper state index (the observation)
    time_s: jax.Array  # elapsed shaking time
    qpos: jax.Array  # f32[nq] physics state ...
    qvel: jax.Array  # f32[nv]
    qacc_warmstart: jax.Array  # f32[nv] ... and the solver's warm start
    slip_mm: jax.Array
    opened: jax.Array  # bool, latched
    open_s: jax.Array  # time the knot opened (inf: still closed)
    hazard: jax.Array  # cumulative leaving hazard since the knot opened
    leave_s: jax.Array  # f32[n] time each object left the bag (inf: still held)
    impulse: jax.Array  # f32[n] table's vertical impulse on each object since the last reading (N s)
    reads: jax.Array  # int32 scale readings taken (reading j is due at t_j = j * period)
    last_read_s: jax.Array  # time of the physics step at which the last reading was taken
    reg_s: jax.Array  # f32[n] reading at which each object was registered (inf: not yet)
    scale_g: jax.Array  # last scale reading in grams (mean force / g)
    read_reward: jax.Array  # CQ Eq. 7 read by the scale so far this episode
    step: jax.Array  # int32 actions taken
    noise: EpisodeNoise


class MjxTrace(struct.PyTreeNode):
    """Per physics step values of one action (only when asked for: tests, renders)."""

    time_s: jax.Array
    qpos: jax.Array  # f32[nq] at the start of the step (for renders)
    ref_pos: jax.Array  # gripper reference (m, displacement from the centre)
    grip_pos: jax.Array  # simulated gripper displacement
    grip_acc: jax.Array
    knot_pos: jax.Array  # world position of the knot (bottom of the bag)
    obj_pos: jax.Array  # f32[n, 3] world positions of the objects
    obj_acc: jax.Array  # f32[n, 3] simulated accelerations
    hold_force: jax.Array  # f32[n, 3] connect constraint force on each object
    load: jax.Array  # f32[3] handles' force on the held objects, knot.load_force
    excess: jax.Array  # knot.excess_force (N)
    slip_mm: jax.Array
    table_force: jax.Array  # f32[n] table's vertical force on each object


def reference(durations, accels, tau):
    """Displacement and velocity of the move at times ``tau`` (f32[T]) into it.

    ``durations[4]``, ``accels[4, 3]`` are :func:`move_phases`' constant-acceleration
    phases; the motion is integrated in closed form phase by phase.
    """
    starts, xs, vs = [], [], []
    t0 = jnp.float32(0.0)
    x = jnp.zeros(3, jnp.float32)
    v = jnp.zeros(3, jnp.float32)
    for i in range(4):
        starts.append(t0)
        xs.append(x)
        vs.append(v)
        dt = durations[i]
        x = x + v * dt + 0.5 * accels[i] * dt * dt
        v = v + accels[i] * dt
        t0 = t0 + dt
    starts, xs, vs = jnp.stack(starts), jnp.stack(xs), jnp.stack(vs)
    total = t0
    tau = jnp.minimum(tau, total)
    phase = jnp.clip(jnp.sum(tau[:, None] >= starts[None, :], axis=1) - 1, 0, 3)
    dt = (tau - starts[phase])[:, None]
    a = accels[phase]
    return xs[phase] + vs[phase] * dt + 0.5 * a * dt * dt, vs[phase] + a * dt


class MjxBagShake(KinematicBagShake):
    """The ``bag_shake`` environment on MJX physics (see the module docstring).

    Built by :meth:`KinematicBagShake.build` when ``backend == "mjx"``; not registered
    on its own (it *is* ``bag_shake``, another backend of it).
    """

    summary = "knotted bag shaken by a fixed-arm robot, MuJoCo MJX physics"

    def __init__(self, static=None):
        super().__init__(static)
        n = int(self.static["n_objects"])
        self.n_sub = int(self.static["mjx_substeps"])
        self.unroll = int(self.static["mjx_unroll"])
        solver = (n, self.static["mjx_iterations"], self.static["mjx_ls_iterations"],
                  self.static["mjx_table_contact"] == "friction", self.static["mjx_warmstart"])
        self.mj_model = load_mj_model(*solver)  # the CPU model: renders, references, the benchmark's baseline
        mm = self.mj_model
        jid = lambda name: mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        bid = lambda name: mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
        gid = lambda name: mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
        self.grip_dof = np.array([mm.jnt_dofadr[jid(f"grip_{a}")] for a in "xyz"])
        self.swing_dof = np.array([mm.jnt_dofadr[jid(f"swing_{a}")] for a in "xy"])
        self.obj_dof = np.array([[mm.jnt_dofadr[jid(f"obj{k}_{a}")] for a in "xyz"] for k in range(n)])
        self.obj_qpos = np.array([[mm.jnt_qposadr[jid(f"obj{k}_{a}")] for a in "xyz"] for k in range(n)])
        self.grip_qpos = np.array([mm.jnt_qposadr[jid(f"grip_{a}")] for a in "xyz"])
        self.grip_body, self.bag_body = bid("gripper"), bid("bag")
        self.obj_body = np.array([bid(f"obj{k}") for k in range(n)])
        self.bag_geom, self.knot_geom = gid("bag_film"), gid("knot")
        self.hold_eq = np.array([mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_EQUALITY, f"hold{k}") for k in range(n)])
        self.offsets = object_offsets(n).astype(np.float32)
        self.impl = self.static["mjx_impl"]
        physics = load_mj_model(*solver, physics_only=True)
        if self.impl == "warp":
            self.mx, self.data0 = warp_physics(physics, n, int(self.static["mjx_warp_bags"]))
            self.max_runs_per_program = int(self.static["mjx_warp_bags"])
        else:
            self.mx = mjx.put_model(physics, impl="jax")
            self.data0 = mjx.make_data(self.mx, impl="jax")

    # -- the model for one set of env params ------------------------------------------
    def model_fields(self, p):
        """The ``mjx.Model`` fields set by the env params (jnp arrays, traceable).

        Shared by :meth:`physics_model` and the CPU renderer, so both draw the same bag.
        """
        mm = self.mj_model
        n = self.obj_body.shape[0]
        length = jnp.asarray(p["bag_length_m"], jnp.float32)
        height = jnp.asarray(p["drop_height_m"], jnp.float32)
        m_obj = jnp.asarray(p["object_mass_g"], jnp.float32) * 1e-3
        m_bag = jnp.asarray(p["bag_mass_g"], jnp.float32) * 1e-3
        off = jnp.asarray(self.offsets)

        body_mass = jnp.asarray(mm.body_mass, jnp.float32)
        body_mass = body_mass.at[self.obj_body].set(m_obj).at[self.bag_body].set(m_bag)
        subtree = [body_mass[b] for b in range(mm.nbody)]
        for b in range(mm.nbody - 1, 0, -1):  # children come after their parents
            subtree[mm.body_parentid[b]] = subtree[mm.body_parentid[b]] + subtree[b]
        subtree_mass = jnp.stack(subtree)
        inertia = jnp.asarray(mm.body_inertia, jnp.float32)
        sphere_i = 0.4 * m_obj * OBJECT_RADIUS_M**2
        inertia = inertia.at[self.obj_body].set(jnp.full(3, 1.0) * sphere_i)
        rod_i = m_bag * length * length / 12.0
        inertia = inertia.at[self.bag_body].set(jnp.stack([rod_i, rod_i, 1e-3 * rod_i + 1e-9]))
        body_ipos = jnp.asarray(mm.body_ipos, jnp.float32).at[self.bag_body].set(
            jnp.stack([0.0, 0.0, -0.5 * length]))
        body_pos = jnp.asarray(mm.body_pos, jnp.float32)
        body_pos = body_pos.at[self.grip_body].set(jnp.stack([0.0, 0.0, height]))
        obj_home = jnp.concatenate([off, jnp.broadcast_to(height - length, (n, 1))], axis=1)
        body_pos = body_pos.at[self.obj_body].set(obj_home)

        # the holds: anchor at each object's centre and at its place on the knot
        eq_data = jnp.asarray(mm.eq_data, jnp.float32)
        anchor2 = jnp.concatenate([off, jnp.broadcast_to(-length, (n, 1))], axis=1)
        eq_data = eq_data.at[self.hold_eq, 0:3].set(0.0).at[self.hold_eq, 3:6].set(anchor2)

        # swing damping: damping ratio zeta of the loaded compound pendulum's small swing
        m_load = n * m_obj
        damping = jnp.asarray(mm.dof_damping, jnp.float32).at[self.swing_dof].set(
            swing_damping_coefficient(p["swing_damping"], m_bag, m_load, length))

        # the servo: kp = M w^2, kv = 2 M w (critically damped) for the whole moving mass
        w = 2.0 * jnp.pi * jnp.asarray(p["servo_hz"], jnp.float32)
        m_servo = GRIPPER_MASS_KG + m_bag + m_load
        kp, kv = m_servo * w * w, 2.0 * m_servo * w
        gain = jnp.asarray(mm.actuator_gainprm, jnp.float32).at[:, 0].set(kp)
        bias = jnp.asarray(mm.actuator_biasprm, jnp.float32).at[:, 1].set(-kp).at[:, 2].set(-kv)

        # visual: the film's length and the knot's direction (rotated from Y towards X)
        phi = -jnp.deg2rad(jnp.asarray(p["knot_axis_deg"], jnp.float32))
        geom_quat = jnp.asarray(mm.geom_quat, jnp.float32).at[self.knot_geom].set(
            jnp.stack([jnp.cos(0.5 * phi), 0.0, 0.0, jnp.sin(0.5 * phi)]))
        geom_pos = jnp.asarray(mm.geom_pos, jnp.float32)
        geom_pos = geom_pos.at[self.knot_geom].set(jnp.stack([0.0, 0.0, -length]))
        geom_pos = geom_pos.at[self.bag_geom].set(jnp.stack([0.0, 0.0, -0.5 * length]))
        geom_size = jnp.asarray(mm.geom_size, jnp.float32).at[self.bag_geom, 2].set(0.5 * length)
        return {
            "body_mass": body_mass, "body_subtreemass": subtree_mass, "body_inertia": inertia, "body_ipos": body_ipos, "body_pos": body_pos,
            "eq_data": eq_data, "dof_damping": damping, "actuator_gainprm": gain, "actuator_biasprm": bias,
            "geom_quat": geom_quat, "geom_pos": geom_pos, "geom_size": geom_size,
        }

    def physics_model(self, p, timestep):
        """The ``mjx.Model`` of these env params with physics step ``timestep`` (traced)."""
        mx = self.mx.replace(**self.model_fields(p))
        return mx.replace(opt=mx.opt.replace(timestep=jnp.asarray(timestep, jnp.float32)))

    # -- contract -----------------------------------------------------------------------
    def reset_with(self, noise: EpisodeNoise):
        n = self.obj_body.shape[0]
        nv = self.mj_model.nv
        state = MjxBagState(
            pos=jnp.int32(grid.CENTRE),
            time_s=jnp.float32(0.0),
            qpos=jnp.zeros(self.mj_model.nq, jnp.float32),
            qvel=jnp.zeros(nv, jnp.float32),
            qacc_warmstart=jnp.zeros(nv, jnp.float32),
            slip_mm=jnp.float32(0.0),
            opened=jnp.bool_(False),
            open_s=jnp.float32(jnp.inf),
            hazard=jnp.float32(0.0),
            leave_s=jnp.full((n,), jnp.inf, jnp.float32),
            impulse=jnp.zeros(n, jnp.float32),
            reads=jnp.int32(0),
            last_read_s=jnp.float32(0.0),
            reg_s=jnp.full((n,), jnp.inf, jnp.float32),
            scale_g=jnp.float32(0.0),
            read_reward=jnp.float32(0.0),
            step=jnp.int32(0),
            noise=noise,
        )
        return state.pos, state

    def move_reference(self, state, action, p):
        """The gripper's reference over the action's physics steps.

        Returns ``(pos[N, 3], vel[N, 3], acc[N, 3], h)``: reference displacement from the
        centre and velocity at the start of each step, the mean reference acceleration
        over it, and the step length ``h``.
        """
        unit = jnp.asarray(grid.UNIT_POS)
        spacing_m = p["spacing_mm"] * 1e-3
        start = unit[state.pos] * spacing_m
        delta = (unit[action] - unit[state.pos]) * spacing_m
        durations, accels = move_phases(delta, p["speed_mm_s"] * 1e-3, p["accel_m_s2"], p["dwell_s"])
        total = jnp.sum(durations)
        h = total / self.n_sub
        tau = jnp.arange(self.n_sub, dtype=jnp.float32) * h
        x0, v0 = reference(durations, accels, tau)
        _, v1 = reference(durations, accels, tau + h)
        acc = (v1 - v0) / jnp.maximum(h, 1e-9)
        return start + x0, v0, acc, h

    def render_trajectory(self, path, params, actions, key=None, title="", steps=None) -> str:
        """PNG of the model and of a trajectory from a reset (see :mod:`.render`); how it was drawn.

        ``actions``: the actions, or a policy ``choose(obs, state) -> action`` followed for
        at most ``steps`` actions or until the bag is empty."""
        from hrljax.envs.bag_shake.render import render_png

        return render_png(path, self, params, actions, key=key, title=title, steps=steps)

    def step(self, key, state: MjxBagState, action, params, *, trace: bool = False):
        """One action: the move's physics steps, then its outcome. With ``trace`` (figures),
        ``info["trace"]`` is the :class:`MjxTrace` of those physics steps."""
        del key  # all randomness of an episode is drawn at reset
        ref_pos, ref_vel, ref_acc, h = self.move_reference(state, action, params)
        new, read, *traced = self.simulate(state, ref_pos, ref_vel, ref_acc, h, params, trace=trace)
        new = new.replace(pos=jnp.asarray(action, jnp.int32), step=state.step + 1,
                          read_reward=state.read_reward + read)
        emptied, info = self._outcome(state, new, action)
        if trace:
            info["trace"] = traced[0]
        reward = deliver_reward(read, new.read_reward, emptied | info["truncated"], params)
        return new.pos, new, reward, emptied, info

    def _outcome(self, state, new, action):
        n = new.reg_s.shape[0]
        registered = jnp.sum(jnp.isfinite(new.reg_s))
        emptied = registered == n
        truncated = (new.step >= self.max_steps) & ~emptied
        duration = jnp.where(emptied, jnp.max(jnp.where(jnp.isfinite(new.reg_s), new.reg_s, 0.0)), new.time_s)
        # physics gone non-finite (a setting past a stability bound that no check caught):
        # a NaN time, so that the runner counts the run among the non-finite ones, not a
        # bag that merely never emptied
        physics_ok = jnp.all(jnp.isfinite(new.qpos)) & jnp.all(jnp.isfinite(new.qvel))
        duration = jnp.where(physics_ok, duration, jnp.nan)
        unit = jnp.asarray(grid.UNIT_POS)
        delta = unit[action] - unit[state.pos]
        moved = jnp.sum(delta**2) > 0
        axis = jnp.argmax(jnp.abs(delta))
        info = {
            "duration_s": duration,
            "objects_out": registered.astype(jnp.float32),
            "success": emptied.astype(jnp.float32),
            "knot_opened": new.opened.astype(jnp.float32),
            "moves_x": (moved & (axis == 0)).astype(jnp.float32),
            "moves_y": (moved & (axis == 1)).astype(jnp.float32),
            "moves_z": (moved & (axis == 2)).astype(jnp.float32),
            "truncated": truncated,
        }
        return emptied, info

    # -- the physics --------------------------------------------------------------------
    def simulate(self, state: MjxBagState, ref_pos, ref_vel, ref_acc, h, p, *, trace: bool = False):
        """Advance the physics along a gripper reference, one physics step per row.

        Returns ``(state, reward)`` (and the :class:`MjxTrace` when ``trace``). Only the
        physics, knot, objects and scale of ``state`` change; ``pos`` and ``step`` are the
        caller's.
        """
        mx = self.physics_model(p, h)
        noise = state.noise
        m_obj = p["object_mass_g"] * 1e-3
        m_bag = p["bag_mass_g"] * 1e-3
        u, v = knot.knot_frame(p["knot_axis_deg"])
        alpha = jnp.deg2rad(p["handle_angle_deg"])
        theta = jnp.deg2rad(p["sector_angle_deg"])
        tau = p["relax_time_s"]
        period = p["scale_period_s"]
        kp = mx.actuator_gainprm[:, 0]
        kv = -mx.actuator_biasprm[:, 2]
        g_z = jnp.asarray([0.0, 0.0, G], jnp.float32)
        grip_dof, obj_dof = jnp.asarray(self.grip_dof), jnp.asarray(self.obj_dof)

        d = self.data0.replace(
            qpos=state.qpos, qvel=state.qvel, qacc_warmstart=state.qacc_warmstart, time=state.time_s)
        carry0 = (d, state.time_s, state.slip_mm, state.opened, state.open_s, state.hazard, state.leave_s,
                  state.impulse, state.reads, state.last_read_s, state.reg_s, state.scale_g, jnp.float32(0.0))

        def substep(carry, ref):
            d, t, slip, opened, open_s, hazard, leave, impulse, reads, last_read, reg, scale_g, reward = carry
            qpos0 = d.qpos
            x_ref, v_ref, a_ref = ref
            held = jnp.isinf(leave)
            # the servo (Eq.-free: the robot's position loop), feed-forward through ctrl
            m_ff = GRIPPER_MASS_KG + m_bag + m_obj * jnp.sum(held)
            ctrl = x_ref + (kv * v_ref + m_ff * (a_ref + g_z)) / kp
            d = d.replace(ctrl=ctrl, eq_active=held)
            d = mjx.step(mx, d)  # d.qacc, d.qfrc_constraint: this step's (start-of-step) values
            t1 = t + h
            if self.impl == "warp":  # a contact pool too small for the batch drops contacts: no result
                t1 = jnp.where(d._impl.nacon[0] >= d._impl.naconmax, jnp.nan, t1)

            # the knot, from the simulated accelerations of the held objects (knot Eqs. 13-17)
            acc = d.qacc[obj_dof]  # f32[n, 3]
            loads = jax.vmap(knot.load_force, in_axes=(None, 0))(m_obj, acc)
            load = fsum(jnp.where(held[:, None], loads, 0.0).T)  # fixed order: see core/numerics.py
            excess = knot.excess_force(load, noise.friction, alpha, theta, p["knot_preload_n"], u, v)
            excess = jnp.where(jnp.any(held), excess, 0.0)
            s_inf = p["slip_mobility"] * jnp.maximum(excess, 0.0) * tau
            slip = jnp.where(opened, slip, knot.slip_after(slip, s_inf, h, tau))
            opens = (~opened) & (slip >= noise.knot_length_mm)

            # leaving the open bag: hazard over the open part of the step
            grip_acc = d.qacc[grip_dof]
            rate = p["eject_rate_hz"] * (1.0 + p["eject_gain"] * norm3(grip_acc) / G)
            hazard = hazard + jnp.where(opened, rate * h, 0.0)
            open_s = jnp.where(opens, t1, open_s)
            opened = opened | opens
            leaves = held & opened & (noise.thresholds <= hazard)
            leave = jnp.where(leaves, t1, leave)

            # the scale: the table's vertical force on each released object over this step
            f_table = jnp.where(held, 0.0, d.qfrc_constraint[obj_dof[:, 2]])
            impulse = impulse + f_table * h
            due = jnp.floor(t1 / period + 1e-4).astype(jnp.int32)  # readings due by t1
            read = due > reads
            t_read = due.astype(jnp.float32) * period
            window = jnp.maximum(t1 - last_read, 1e-9)
            mean_f = impulse / window
            new_reg = read & jnp.isinf(reg) & ~held & (mean_f >= 0.5 * m_obj * G)
            reg = jnp.where(new_reg, t_read, reg)
            reward = reward + jnp.sum(new_reg) * p["reward_time_unit_s"] / jnp.where(read, t_read, 1.0)  # CQ Eq. 7
            scale_g = jnp.where(read, fsum(mean_f) / G * 1e3, scale_g)
            impulse = jnp.where(read, 0.0, impulse)
            reads = jnp.maximum(reads, due)
            last_read = jnp.where(read, t1, last_read)

            out = None
            if trace:
                xpos = d.xpos  # start-of-step kinematics of the step just taken
                knot_pos = xpos[self.bag_body] + d.xmat[self.bag_body] @ jnp.stack([0.0, 0.0, -p["bag_length_m"]])
                out = MjxTrace(
                    time_s=t, qpos=qpos0, ref_pos=x_ref, grip_pos=qpos0[jnp.asarray(self.grip_qpos)], grip_acc=grip_acc,
                    knot_pos=knot_pos, obj_pos=xpos[jnp.asarray(self.obj_body)], obj_acc=acc,
                    hold_force=d.qfrc_constraint[obj_dof], load=load, excess=excess, slip_mm=slip,
                    table_force=f_table,
                )
            carry = (d, t1, slip, opened, open_s, hazard, leave, impulse, reads, last_read, reg, scale_g, reward)
            return carry, out

        # full float32 products on every device: no TF32 in the physics (DESIGN.md sharp edges)
        with jax.default_matmul_precision("highest"):
            carry, tr = lax.scan(substep, carry0, (ref_pos, ref_vel, ref_acc), unroll=self.unroll)
        d, t, slip, opened, open_s, hazard, leave, impulse, reads, last_read, reg, scale_g, reward = carry
        new = state.replace(
            time_s=t, qpos=d.qpos, qvel=d.qvel, qacc_warmstart=d.qacc_warmstart, slip_mm=slip, opened=opened,
            open_s=open_s, hazard=hazard, leave_s=leave, impulse=impulse, reads=reads, last_read_s=last_read, reg_s=reg,
            scale_g=scale_g,
        )
        if trace:
            return new, reward.astype(jnp.float32), tr
        return new, reward.astype(jnp.float32)

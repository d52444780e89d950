"""Bag shaking with a kinematic gripper and the knot force model (the default backend).

What is simulated, step by step (one step = one action = one point-to-point move):

1. The move (CQ paper Sec. 4.2; knot paper Sec. III). The gripper moves in a straight
   line from its state to the target state of the action (Table 1 geometry, 30 mm
   spacing) with a trapezoidal velocity profile: constant acceleration ``accel_m_s2``
   up to the paper's 1000 mm/s, cruise, constant deceleration, or a triangular profile
   when the move is too short to reach full speed; then a short ``dwell_s`` while the
   controller settles. The acceleration is therefore piecewise constant with four
   phases per move, and everything below is integrated in closed form per phase (no
   step-size control, so a step costs the same whatever its duration).
2. The bag's swing. The objects hang ``bag_length_m`` below the gripper, at the knot
   (the bag is held upright by its bottom, opening down). Horizontally they follow the
   gripper through a damped pendulum, ``r'' + 2 zeta w r' + w^2 r = -a_grip`` for their
   offset ``r`` from under the gripper (small angles, ``w^2 = (g + a_z)+ / L``: the
   effective gravity, which vanishes when the gripper drops at g), solved exactly over
   ``substeps`` sub-intervals of each phase; vertically the taut bag moves with the
   gripper. The objects' acceleration ``a_obj = a_grip + r''`` is what loads the knot.
   This is why amplitude matters, as the knot paper says it does ("from locations as
   far as possible"): a quick short move barely swings the load, a long one swings it
   far, and a swing kept going along Y keeps pulling the handles apart.
3. The knot (knot paper Sec. V, :mod:`hrljax.envs.bag_shake.knot`). At every sub-step
   the objects' acceleration gives the excess force ``E`` of knot Eqs. 9 and 15-17, and the
   knot slips by ``ds/dt = c E+ - s / tau`` (solved exactly per sub-interval for the
   interval's mean excess); it opens for good when the slip reaches the knot
   half-length ``l``, at the end of that sub-interval.
4. The objects. Once the knot is open each object still in the bag leaves it with
   hazard ``eject_rate (1 + eject_gain |a| / g)`` per second (a stated assumption:
   gravity empties an open bag within about a second, shaking helps objects out), then
   falls ``drop_height_m`` (0.5 m, the paper's shaking position) onto the table in
   ``sqrt(2 h / g)`` s.
5. The reward (CQ Eq. 7). A digital scale is read every ``scale_period_s`` (0.25 s); an
   object that has landed by reading ``j`` at time ``t_j`` adds ``1 / t_j`` to the
   reward, with ``t_j`` in units of ``reward_time_unit_s``. The episode ends when the
   scale has registered every object (T of CQ Eq. 7, reported as ``duration_s``) or after
   ``max_actions`` actions (100), whichever is first. When the learner receives R_n is
   ``reward_timing``: ``"episode_end"`` (default) pays R_n with the episode's last step
   and 0 before, as the CQ paper describes its learner ("At the end of the learning
   episode the robot agent receives a numerical reward", Sec. 3; "performs a high
   number of state-action transitions and only then evaluates its performance and
   reward", Sec. 6); ``"per_reading"`` pays each step the part of CQ Eq. 7 the scale read
   during it (the knot paper's "the reward function is updated when a falling object
   event is detected", Sec. I). Either way an episode's rewards sum to R_n exactly.

Reading of CQ Eq. 7's time unit. With ``t_j`` in seconds, CQ Eq. 7 can never exceed
5 / 0.25 s = 20, yet the CQ paper's success threshold is R-bar = 20 (Eq. 5) and it
reports mean rewards of 28.8 and 47.2: the paper's rewards are only possible with
``t_j`` in minutes (five objects out by 6 s gives 5 / 0.1 = 50, beside the paper's
47.17 at 5.95 s). ``reward_time_unit_s = 60`` is that reading.

Randomness, drawn once per episode at ``reset`` (the paper re-ties the bag for every
episode): the knot's friction and length vary log-normally around their settings
(``friction_sd``, ``knot_sd``), and each object's leaving time is set by an Exp(1)
threshold on the cumulative hazard.

Constants that the papers do not give are env settings with stated reasons (see each
setting's ``doc``). Three have no physical reference value and set the time scale of
the knot: ``slip_mobility``, ``relax_time_s`` and ``swing_damping``. They were chosen
once, before any learner was run, by the grid search in
``experiments/calibration/bag_knot_timescale.py`` against two statements of the knot
paper (Sec. IV), not against any of its numbers: a random policy rarely opens the knot
within 100 actions ("in the first four learning episodes no items fell"; we asked for at
most 15 % of random episodes), and sustained shaking along Y opens it within a few
seconds (we asked for 90 % of Y3/Y-3 shaking episodes). The search result is recorded
in ``docs/modelling.md``. Nothing is adjusted toward the papers' reported times or
rewards.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from hrljax.core.numerics import dot3, fsum, norm3
from hrljax.core.settings import Bool, Choice, Float, Int, Schema
from hrljax.core.types import Env, EnvSpec, MetricSpec
from hrljax.envs.bag_shake import grid, knot

G = knot.G
EPISODE_END, PER_READING = 0, 1  # reward_timing


# the settings one backend reads and the other ignores (their docs say "(mjx backend)")
MJX_ONLY = ("mjx_substeps", "mjx_iterations", "mjx_ls_iterations", "mjx_warmstart", "mjx_unroll", "mjx_impl",
            "mjx_warp_bags", "mjx_table_contact", "servo_hz", "bag_mass_g")
KINEMATIC_ONLY = ("substeps",)
MJX_SUBSTEPS_HI = 4096  # env.mjx_substeps' bound (the MJX module's stability checks name it)


def bag_shake_schema() -> Schema:
    """Settings of the bag-shaking environment (all backends)."""
    src_cq = "CQ paper Sec. 4.2/4.4"
    return Schema((
        Choice("backend", "kinematic", ("kinematic", "mjx"), static=True,
               doc="physics backend: closed-form kinematic gripper, or MuJoCo MJX"),
        Int("max_actions", 100, lo=1, hi=100_000, static=True, source=src_cq,
            doc="fixed horizon: actions per episode (the paper's 100)"),
        # numerics settings never choose a run's random draws (keyed=False): a sweep over
        # them compares the same episodes, integrated more or less finely
        Int("substeps", 4, lo=1, hi=256, static=True, keyed=False, source="numerics",
            doc="sub-intervals per constant-acceleration phase for the swing and the knot"),
        Int("n_objects", 5, lo=1, hi=64, static=True, source=src_cq,
            doc="identical objects in the bag (the paper's five screws)"),
        Float("spacing_mm", 30.0, lo=0.0, lo_open=True, unit="mm", source=src_cq,
              doc="distance between adjacent grid states"),
        Float("speed_mm_s", 1000.0, lo=0.0, lo_open=True, unit="mm/s", source=src_cq,
              doc="cruise speed of the gripper"),
        Float("accel_m_s2", 10.0, lo=0.0, lo_open=True, unit="m/s^2", source="assumption",
              doc="acceleration of the trapezoidal profile; about g (Sec. V bounds a useful "
                  "downward acceleration by g - eps: at 10 > g a load moved downwards floats for "
                  "the acceleration phase, which only matters for Z moves, and those never open "
                  "the knot)"),
        Float("dwell_s", 0.05, lo=0.0, unit="s", source="assumption",
              doc="controller settling time after each move"),
        Float("bag_length_m", 0.25, lo=0.0, lo_open=True, unit="m", source="assumption",
              doc="L: pendulum length from the gripper to the objects resting on the knot"),
        Float("swing_damping", 0.3, lo=0.0, hi=1.0, hi_open=True, source="assumption",
              doc="zeta: damping ratio of the bag's swing"),
        Float("friction", 0.6, lo=0.0, hi=10.0, source="assumption",
              doc="friction coefficient mu between the handles; above the static "
                  "threshold 1/(2 cos alpha) = 0.53 so the hanging bag stays closed (knot Eq. 6)"),
        Float("friction_sd", 0.05, lo=0.0, hi=2.0, source="assumption",
              doc="log-normal spread of mu from episode to episode (the bag is re-tied)"),
        Float("handle_angle_deg", 20.0, lo=0.0, hi=90.0, lo_open=True, hi_open=True,
              unit="deg", source="assumption", doc="alpha: handle angle from the vertical (knot Eq. 4)"),
        Float("sector_angle_deg", 15.0, lo=0.0, hi=90.0, hi_open=True, unit="deg",
              source="assumption", doc="theta: spread of the handle stripes (knot Eqs. 11-12, 'small')"),
        Float("knot_axis_deg", 0.0, lo=-180.0, hi=180.0, unit="deg", source="knot paper Sec. VII",
              doc="direction of the knot in the horizontal plane, from Y towards X "
                  "(0: along Y, as the paper ties it)"),
        Float("knot_length_mm", 20.0, lo=0.0, lo_open=True, unit="mm", source="assumption",
              doc="l: slip that opens the knot (half its length 2l)"),
        Float("knot_sd", 0.1, lo=0.0, hi=2.0, source="assumption",
              doc="log-normal spread of l from episode to episode"),
        Float("knot_preload_n", 0.1, lo=0.0, unit="N", source="assumption",
              doc="N0: clamping force of the tied knot with nothing hanging in it"),
        Float("object_mass_g", 10.0, lo=0.0, lo_open=True, unit="g", source="assumption",
              doc="mass of one object (a screw)"),
        Float("slip_mobility", 60.0, lo=0.0, unit="mm/(N s)", source="time-scale constant",
              doc="c: slip rate per newton of excess force (see module doc)"),
        Float("relax_time_s", 2.0, lo=0.0, lo_open=True, unit="s", source="time-scale constant",
              doc="tau: elastic spring-back time of a partly pulled knot"),
        Float("eject_rate_hz", 1.0, lo=0.0, unit="1/s", source="assumption",
              doc="rate at which an object leaves an open, still bag"),
        Float("eject_gain", 1.0, lo=0.0, source="assumption",
              doc="extra leaving rate per g of gripper acceleration"),
        Float("drop_height_m", 0.5, lo=0.0, unit="m", source="CQ paper Sec. 4.2",
              doc="height of the bag above the table (50 cm)"),
        Float("scale_period_s", 0.25, lo=0.0, lo_open=True, unit="s", source="CQ paper Eq. 7",
              doc="interval between scale readings"),
        Choice("reward_timing", "episode_end", ("episode_end", "per_reading"), source="CQ paper Secs. 1, 3",
               doc="when the learner receives R_n: all at the episode's end, or as the scale reads it"),
        Float("reward_time_unit_s", 60.0, lo=0.0, lo_open=True, unit="s", source="reading of CQ Eq. 7",
              doc="unit of t_j in CQ Eq. 7 (minutes; see module doc)"),
        # -- settings of the MJX backend only (hrljax.envs.bag_shake.mjx) --
        Int("mjx_substeps", 48, lo=2, hi=MJX_SUBSTEPS_HI, static=True, keyed=False, source="numerics",
            doc="physics steps per action, of equal length (mjx backend): 3.3-6.9 ms at the defaults; "
                "sustained shaking opens ~8 points more knots than the fine-step limit (192: within "
                "1.2 %; 24 is unstable; see the mjx module docstring)"),
        Int("mjx_iterations", 1, lo=1, hi=100, static=True, keyed=False, source="numerics",
            doc="Newton solver iterations per physics step, warm-started (mjx backend); one is "
                "exact while the objects are held (see the mjx module docstring)"),
        Int("mjx_ls_iterations", 1, lo=1, hi=100, static=True, keyed=False, source="numerics",
            doc="line-search iterations of the Newton solver (mjx backend); under vmap every one is "
                "computed, and the first already converges (see the mjx module docstring)"),
        Bool("mjx_warmstart", True, static=True, keyed=False, source="numerics",
             doc="start the solver from the previous step's accelerations when they are the better "
                 "guess (mjx backend; MuJoCo's warmstart). Off skips two cost evaluations per physics "
                 "step and gave the same outcomes in 128 paired episodes, but its one Newton step "
                 "leaves a float32 residual (constraint force against m (a - g): 4e-6 N, 1e-4 relative)"),
        Int("mjx_unroll", 1, lo=1, hi=4096, static=True, keyed=False, source="numerics",
            doc="physics steps per iteration of the compiled substep loop (mjx backend; lax.scan's "
                "unroll): the same arithmetic, fewer loop iterations on a GPU, longer compiles"),
        Choice("mjx_impl", "jax", ("jax", "warp"), static=True, keyed=False, source="numerics",
               doc="MJX's implementation of MuJoCo (mjx backend): 'jax' (XLA, any device) or 'warp' (MuJoCo "
                   "Warp's kernels through XLA's FFI; needs the warp-lang package, pip install 'hrljax[warp]'; "
                   "one device; matches MuJoCo's C engine to float32 rounding where 'jax' differs by ~2 % in the "
                   "knot's slip, see the mjx module docstring)"),
        Int("mjx_warp_bags", 4096, lo=2, hi=1 << 22, static=True, keyed=False, source="numerics",
            doc="with mjx_impl = 'warp': the most bags one compiled program steps at once (MuJoCo Warp keeps one "
                "contact pool of n_objects x this for all of them); the engine cuts its chunks to it (a program "
                "carries at least 2 runs, runner.MIN_BATCH)"),
        Choice("mjx_table_contact", "frictionless", ("frictionless", "friction"), static=True, keyed=False,
               source="numerics", doc="contact of the objects with the table (mjx backend): frictionless "
               "(condim 1; the scale reads only the vertical force) or with MuJoCo's default friction (condim 3)"),
        Float("servo_hz", 10.0, lo=0.0, lo_open=True, hi=40.0, unit="Hz", source="assumption",
              doc="bandwidth of the gripper's position servo, critically damped (mjx backend); "
                  "an industrial arm's position loop"),
        Float("bag_mass_g", 5.0, lo=0.0, lo_open=True, unit="g", source="assumption",
              doc="mass of the bag's film, spread along its length (mjx backend; a plastic bag)"),
    ))


@struct.dataclass
class EpisodeNoise:
    """The randomness of one episode, drawn at reset (explicit so references can reuse it)."""

    friction: jax.Array  # this episode's mu
    knot_length_mm: jax.Array  # this episode's l
    thresholds: jax.Array  # f32[n_objects], sorted Exp(1) hazard thresholds


@struct.dataclass
class BagState:
    pos: jax.Array  # int32 gripper state index
    time_s: jax.Array  # elapsed shaking time
    swing_r: jax.Array  # f32[2] horizontal offset of the load from under the gripper (m)
    swing_v: jax.Array  # f32[2] its rate (m/s)
    slip_mm: jax.Array
    opened: jax.Array  # bool, latched
    open_s: jax.Array  # time the knot opened (inf: still closed)
    hazard: jax.Array  # cumulative leaving hazard since the knot opened
    leave_s: jax.Array  # f32[n_objects] time each object left the bag (inf: still in)
    read_reward: jax.Array  # CQ Eq. 7 read by the scale so far this episode
    step: jax.Array  # int32 actions taken
    noise: EpisodeNoise


def move_phases(delta_m, speed, accel, dwell):
    """The four constant-acceleration phases of a move: ``(durations[4], accels[4, 3])``.

    Trapezoid (accelerate, cruise, decelerate) or triangle when ``d < v^2 / a``, then
    the dwell. ``delta_m`` is the displacement in metres.
    """
    d = norm3(delta_m)
    direction = delta_m / jnp.maximum(d, 1e-12)
    d_full = speed * speed / accel
    trapezoid = d >= d_full
    t_acc = jnp.where(trapezoid, speed / accel, jnp.sqrt(d / accel))
    t_cruise = jnp.where(trapezoid, (d - d_full) / speed, 0.0)
    durations = jnp.stack([t_acc, t_cruise, t_acc, jnp.asarray(dwell, jnp.float32)])
    a = accel * direction
    zero = jnp.zeros(3, jnp.float32)
    accels = jnp.stack([a, zero, -a, zero])
    return durations, accels


def deliver_reward(read, read_total, ended, p):
    """What the learner receives this step (``reward_timing``, see module doc): the part of
    CQ Eq. 7 read now, or 0 until the episode's last step and then all of R_n."""
    at_end = jnp.where(ended, read_total, 0.0)
    return jnp.where(p["reward_timing"] == PER_READING, read, at_end)


def swing_propagator(omega, zeta, h):
    """Exact one-interval propagator of ``y'' + 2 zeta w y' + w^2 y = 0`` (underdamped)."""
    wd = omega * jnp.sqrt(1.0 - zeta * zeta)
    decay = jnp.exp(-zeta * omega * h)
    return decay * jnp.cos(wd * h), decay * jnp.sin(wd * h) / wd


def swing_advance(r, v, r_eq, omega, zeta, prop):
    """Advance the swing one interval under constant gripper acceleration (offset
    ``r_eq = -a_grip / w^2`` is the equilibrium of the forced pendulum)."""
    c, s = prop
    y = r - r_eq
    y_new = c * y + s * (v + zeta * omega * y)
    v_new = c * v - s * (omega * omega * y + zeta * omega * v)
    return y_new + r_eq, v_new


class KinematicBagShake(Env):
    """The default ``bag_shake`` backend; see the module docstring for the model."""

    kind = "env"
    name = "bag_shake"
    length_settings = ("max_actions",)
    schema = bag_shake_schema()
    summary = "knotted bag shaken by a fixed-arm robot (19 gripper states)"
    metrics = (
        MetricSpec("duration_s", "last", "time to empty the bag (T of CQ Eq. 7)", "s", -1),
        MetricSpec("objects_out", "last", "objects registered by the scale", "", +1),
        MetricSpec("success", "last", "the bag was emptied within the horizon", "", +1, indicator=True),
        MetricSpec("knot_opened", "last", "the knot opened during the episode", "", +1, indicator=True),
        MetricSpec("moves_x", "sum", "moves along X in the episode", "", 0),
        MetricSpec("moves_y", "sum", "moves along Y in the episode", "", 0),
        MetricSpec("moves_z", "sum", "moves along Z in the episode", "", 0),
    )

    @classmethod
    def resolve_static(cls, static, dynamic_values):
        """On the MJX backend, refuse physics steps too long for the gripper servo or for the
        empty bag's swing damping (:func:`hrljax.envs.bag_shake.mjx.check_step_stability`,
        :func:`~hrljax.envs.bag_shake.mjx.check_swing_stability`), cell by cell."""
        if static.get("backend", "kinematic") == "mjx":
            from hrljax.envs.bag_shake.mjx import check_step_stability, check_swing_stability

            def cells(names):  # each distinct combination of these settings among the cells
                n = max((len(dynamic_values[k]) for k in names if k in dynamic_values), default=1)
                columns = [dynamic_values.get(k, [cls.schema[k].default] * n) for k in names]
                return [dict(zip(names, row)) for row in sorted({tuple(map(float, r)) for r in zip(*columns)})]

            motion = ("spacing_mm", "speed_mm_s", "accel_m_s2", "dwell_s")
            substeps = int(static.get("mjx_substeps", cls.schema["mjx_substeps"].default))
            check_step_stability(substeps, cells(motion + ("servo_hz",)))
            check_swing_stability(substeps, int(static.get("n_objects", cls.schema["n_objects"].default)),
                                  cells(motion + ("swing_damping", "bag_mass_g", "object_mass_g", "bag_length_m")))
        return static

    @classmethod
    def cell_notes(cls, settings):
        """A setting of the other backend, changed here: it changes nothing in this cell."""
        backend = settings["env.backend"]
        other, unused = ("kinematic", KINEMATIC_ONLY) if backend == "mjx" else ("mjx", MJX_ONLY)
        return [f"env.{n} is a setting of env.backend = \"{other}\" only: the cells on the {backend} backend "
                "ignore it" for n in unused if settings[f"env.{n}"] != cls.schema[n].default]

    @classmethod
    def build(cls, static):
        if static.get("backend", "kinematic") == "mjx":
            from hrljax.envs.bag_shake.mjx import MjxBagShake

            return MjxBagShake(static)
        return cls(static)

    @property
    def spec(self) -> EnvSpec:
        return EnvSpec(grid.NUM_STATES, grid.NUM_ACTIONS)

    @property
    def max_steps(self) -> int:
        return int(self.static["max_actions"])

    # -- contract -----------------------------------------------------------------
    def sample_noise(self, key, params) -> EpisodeNoise:
        k_mu, k_l, k_obj = jax.random.split(key, 3)
        n = int(self.static["n_objects"])
        mu = params["friction"] * jnp.exp(params["friction_sd"] * jax.random.normal(k_mu))
        length = params["knot_length_mm"] * jnp.exp(params["knot_sd"] * jax.random.normal(k_l))
        thresholds = jnp.sort(jax.random.exponential(k_obj, (n,)))
        return EpisodeNoise(mu, length, thresholds)

    def reset(self, key, params):
        return self.reset_with(self.sample_noise(key, params))

    def reset_with(self, noise: EpisodeNoise):
        n = int(self.static["n_objects"])
        state = BagState(
            pos=jnp.int32(grid.CENTRE),
            time_s=jnp.float32(0.0),
            swing_r=jnp.zeros(2, jnp.float32),
            swing_v=jnp.zeros(2, jnp.float32),
            slip_mm=jnp.float32(0.0),
            opened=jnp.bool_(False),
            open_s=jnp.float32(jnp.inf),
            hazard=jnp.float32(0.0),
            leave_s=jnp.full((n,), jnp.inf, jnp.float32),
            read_reward=jnp.float32(0.0),
            step=jnp.int32(0),
            noise=noise,
        )
        return state.pos, state

    def action_mask(self, state, params):
        return jnp.asarray(grid.LEGAL)[state.pos]

    def step(self, key, state: BagState, action, params):
        del key  # all randomness of an episode is drawn at reset
        p = params
        unit = jnp.asarray(grid.UNIT_POS)
        spacing_m = p["spacing_mm"] * 1e-3
        delta = (unit[action] - unit[state.pos]) * spacing_m
        durations, accels = move_phases(delta, p["speed_mm_s"] * 1e-3, p["accel_m_s2"], p["dwell_s"])

        mass = p["object_mass_g"] * 1e-3 * jnp.sum(jnp.isinf(state.leave_s))
        u, v = knot.knot_frame(p["knot_axis_deg"])
        alpha = jnp.deg2rad(p["handle_angle_deg"])
        theta = jnp.deg2rad(p["sector_angle_deg"])
        tau = p["relax_time_s"]
        zeta = p["swing_damping"]
        noise = state.noise
        n_sub = int(self.static["substeps"])

        def excess_of(r, rv, acc, omega):
            # the load's acceleration: a_grip + r'' = -w^2 r - 2 zeta w r' horizontally
            a_h = -omega * omega * r - 2.0 * zeta * omega * rv
            force = knot.load_force(mass, jnp.concatenate([a_h, acc[2:]]))
            excess = knot.excess_force(force, noise.friction, alpha, theta, p["knot_preload_n"], u, v)
            return jnp.maximum(excess, 0.0)

        t, r, rv = state.time_s, state.swing_r, state.swing_v
        slip, opened, open_s = state.slip_mm, state.opened, state.open_s
        hazard, leave = state.hazard, state.leave_s
        for i in range(4):  # the four phases and their sub-steps, unrolled into one program
            dt, acc = durations[i], accels[i]
            h = dt / n_sub
            # effective gravity of the swing in this phase (floored: a free-falling load drifts)
            omega = jnp.sqrt(jnp.maximum(G + acc[2], 1e-3 * G) / p["bag_length_m"])
            prop = swing_propagator(omega, zeta, h)
            r_eq = -acc[:2] / (omega * omega)
            keep = jnp.exp(-h / tau)  # slip_after's factor for one interval
            e0 = excess_of(r, rv, acc, omega)
            for j in range(n_sub):
                r, rv = swing_advance(r, rv, r_eq, omega, zeta, prop)
                e1 = excess_of(r, rv, acc, omega)
                s_inf = p["slip_mobility"] * 0.5 * (e0 + e1) * tau  # trapezoid over the interval
                slip = jnp.where(opened, slip, s_inf + (slip - s_inf) * keep)
                opens = (~opened) & (slip >= noise.knot_length_mm)
                open_s = jnp.where(opens, t + (j + 1) * h, open_s)  # resolved to one interval
                opened = opened | opens
                e0 = e1
            # objects leave the open bag over the open part of the phase
            open_from = jnp.where(opened, jnp.clip(open_s - t, 0.0, dt), dt)
            rate = p["eject_rate_hz"] * (1.0 + p["eject_gain"] * norm3(acc) / G)
            hazard_end = hazard + rate * (dt - open_from)
            leaves = jnp.isinf(leave) & (noise.thresholds <= hazard_end) & opened
            when = t + open_from + (noise.thresholds - hazard) / jnp.maximum(rate, 1e-12)
            leave = jnp.where(leaves, when, leave)
            hazard = hazard_end
            t = t + dt

        # the scale (CQ Eq. 7): an object is registered at the first reading after it lands
        period = p["scale_period_s"]
        land = leave + jnp.sqrt(2.0 * p["drop_height_m"] / G)
        reg = jnp.where(jnp.isfinite(land), jnp.ceil(land / period - 1e-6) * period, jnp.inf)
        reg = jnp.maximum(reg, period)  # the first reading is at t_1 = period
        read_now = (reg > state.time_s) & (reg <= t)
        read = fsum(jnp.where(read_now, p["reward_time_unit_s"] / jnp.where(read_now, reg, 1.0), 0.0))
        registered = jnp.sum(reg <= t)
        n = leave.shape[0]
        emptied = registered == n
        step = state.step + 1
        truncated = (step >= self.max_steps) & ~emptied
        duration = jnp.where(emptied, jnp.max(jnp.where(jnp.isfinite(reg), reg, 0.0)), t)
        read_total = state.read_reward + read
        reward = deliver_reward(read, read_total, emptied | truncated, p)

        moved = dot3(delta, delta) > 0
        axis = jnp.argmax(jnp.abs(delta))
        info = {
            "duration_s": duration,
            "objects_out": registered.astype(jnp.float32),
            "success": emptied.astype(jnp.float32),
            "knot_opened": opened.astype(jnp.float32),
            "moves_x": (moved & (axis == 0)).astype(jnp.float32),
            "moves_y": (moved & (axis == 1)).astype(jnp.float32),
            "moves_z": (moved & (axis == 2)).astype(jnp.float32),
            "truncated": truncated,
        }
        new = BagState(
            pos=jnp.asarray(action, jnp.int32), time_s=t, swing_r=r, swing_v=rv, slip_mm=slip,
            opened=opened, open_s=open_s, hazard=hazard, leave_s=leave, read_reward=read_total, step=step,
            noise=noise,
        )
        return new.pos, new, reward.astype(jnp.float32), emptied, info

"""Table balancing with a human (Kim, Kim and Kang 2023, Sec. 3 and 4.1).

A human and a NAO hold a small table. The human raises or lowers their side; the robot
sees the table through its head camera and answers by raising or lowering its hip
(Eqs. 1-3, :mod:`.nao_leg`) so that the table is level again.

States (Sec. 3, Fig. 3a; Sec. 4.1): five levels of the table's tilt theta, positive when
the human's side is higher: ``downdown`` (theta <= -6 deg), ``down`` (-6 to -1), ``keep``
(-1 to 1), ``up`` (1 to 6) and ``upup`` (>= 6). The learner never sees the level: its
observation is the camera image (:mod:`.camera`), 128 x 170, 84 x 112 or 84 x 84, RGB or
grey (static settings ``image_size`` and ``colour``: they change the network's shapes).

Actions (Sec. 3, Fig. 3b): ``a_downdown, a_down, a_0, a_up, a_upup`` (indices 0-4) move
the hip, hence the robot's edge of the table, down or up by a fixed height. The height
of ``a_up`` cancels the human's ``up``: h = L sin(theta_up), L the table's length, and
likewise for ``upup``. The leg's reach bounds the hip (:func:`.nao_leg.move_hip`).

Reward (Sec. 3, Fig. 4): +0.5 when the action leaves the table balanced (|theta| <= 1 deg),
-0.3 otherwise.

Readings (the paper leaves these open; each is a setting):

* An episode is one tilt by the human followed by the robot's actions until the table is
  balanced (a terminal state: Eq. 6's "episode done at t + 1") or ``max_steps`` actions
  (3: room for two corrections; a time limit, bootstrapped). The human holds still
  meanwhile.
* The human's tilt. Each episode the human picks one of the five levels uniformly and
  tilts the table to its typical angle, 0, +-3.5 deg (the middle of 1-6 deg) or +-7 deg
  (the paper's table-balancing trials started at 7.47 and 8.2 deg, Table 3), give or
  take ``tilt_jitter_deg`` = 1 deg (uniform). With that jitter the matching action
  always balances the table (a residual of at most 1 deg), so the optimal policy of
  Sec. 4.2, "the appropriate robot action in each state", is the action of the same
  name: ``a_up`` in ``up`` and so on. A larger jitter is a sloppier human, for whom one
  move does not always level the table; the tests (``probes``) count the action named for
  the level the tilt reads as (``level_of``) as the best one, the paper's definition. Where
  a level's tilts cross the bounds (``balanced_deg``, ``big_deg``) some of them read as a
  neighbouring level, whose action is then the tests' best though it does not level the
  table: ``hrljax show`` and ``run`` say so for such cells (``TableBalance.cell_notes``).
* The heights of ``a_up``/``a_upup`` are taken from the same angles (3.5 and 7 deg); the
  paper's measured corrections, 2.34 and 6.81 deg (Table 3), are of the same size.
* Geometry: the paper's table, "31 cm wide, 23 cm long" (Sec. 4), held across its
  length (the robot and the human each hold a 31 cm side with both hands, facing each
  other), so the tilt is taken over 0.23 m (``table_length_m``; until 2026-12-17 an assumed
  0.40 m). The hip starts at mid-reach; the camera's placement is in :mod:`.camera`, an
  assumption sized for a NAO. The length does not change the dynamics (an action's hip
  move is ``L sin`` of its angle, so it cancels in the tilt), only the picture and the
  leg's reach.

Why no MJX here (DESIGN.md sketches ``table_balance/`` with an MJX pose): the paper's robot is
position-controlled and its model is kinematic (Eqs. 1-3 give the hip height from the knee,
nothing moves under forces), and the table is rigid and held at both ends, so its pose is a
closed form of the two hand heights. A physics step would compute the same pose at many
times the cost of the rest of a step; the camera (:mod:`.camera`) is the part that needs
rendering, and it is a JAX ray caster that runs inside the vmapped program.

Evaluation (``probes``): the optimal-policy test of Sec. 4.2 and the precision of Eq. 9
are read as the greedy action on fresh images of each of the five levels
(``probes_per_state`` each, tilts drawn as the human draws them, new camera noise). The
episodic trial asks for them (``trial.eval_every``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from hrljax.core.registry import register
from hrljax.core.settings import Choice, Float, Int, Prob, Schema
from hrljax.core.types import Env, EnvSpec, MetricSpec
from hrljax.envs.table_balance import camera, nao_leg

LEVELS = ("downdown", "down", "keep", "up", "upup")
ACTIONS = ("a_downdown", "a_down", "a_0", "a_up", "a_upup")
IMAGE_SIZES = {"128x170": (128, 170), "84x112": (84, 112), "84x84": (84, 84)}
SIGN = jnp.array([-1.0, -1.0, 0.0, 1.0, 1.0])  # direction of each level / action
BIG = jnp.array([True, False, False, False, True])  # upup / downdown sized


def table_balance_schema() -> Schema:
    src = "table-balancing paper"
    return Schema((
        Choice("image_size", "128x170", tuple(IMAGE_SIZES), static=True, source=f"{src} Table 1",
               doc="rows x columns of the camera image (the paper's best, 128 x 170, is the default)"),
        Choice("colour", "rgb", ("rgb", "grey"), static=True, source=f"{src} Table 1",
               doc="RGB or greyscale (BT.601 luma) image"),
        Int("max_steps", 3, lo=1, hi=100, static=True, source="assumption",
            doc="actions per episode before it ends unbalanced (the paper gives none; room for two corrections)"),
        Int("probes_per_state", 4, lo=1, hi=100, static=True, keyed=False, source="assumption",
            doc="test images per level for the optimal-policy test and precision (Sec. 4.2, Eq. 9)"),
        Float("up_deg", 3.5, lo=0.0, hi=30.0, unit="deg", source=f"{src} Sec. 4.1",
              doc="the human's typical 'up' tilt, the middle of 1-6 deg; a_up cancels it"),
        Float("upup_deg", 7.0, lo=0.0, hi=30.0, unit="deg", source=f"{src} Sec. 4.1, Table 3",
              doc="the human's typical 'upup' tilt (>= 6 deg; trials at 7.47 and 8.2 deg); a_upup cancels it"),
        Float("tilt_jitter_deg", 1.0, lo=0.0, hi=10.0, unit="deg", source="assumption",
              doc="half-width of the uniform scatter of the human's tilt about its typical angle"),
        Float("balanced_deg", 1.0, lo=0.0, hi=10.0, lo_open=True, unit="deg", source=f"{src} Sec. 4.1",
              doc="|tilt| up to which the table counts as balanced (state s_0: -1 to 1 deg)"),
        Float("big_deg", 6.0, lo=0.0, hi=30.0, lo_open=True, unit="deg", source=f"{src} Sec. 4.1",
              doc="|tilt| from which the state is upup / downdown"),
        Float("reward_balanced", 0.5, source=f"{src} Sec. 3, Fig. 4", doc="reward when the table ends balanced"),
        Float("reward_unbalanced", -0.3, source=f"{src} Sec. 3, Fig. 4", doc="reward otherwise"),
        Float("table_length_m", 0.23, lo=0.1, hi=2.0, unit="m", source=f"{src} Sec. 4 (31 cm wide, 23 cm long)",
              doc="distance between the robot's and the human's hands: the table's length"),
        Float("knee_deg", 96.0, lo=59.0, hi=180.0, unit="deg", source="assumption",
              doc="interior knee angle at the start of each episode: hip at mid-reach (151 mm)"),
        Float("pitch_jitter_deg", 0.5, lo=0.0, hi=10.0, unit="deg", source="assumption",
              doc="standard deviation of the head camera's pitch from image to image"),
        Prob("brightness_jitter", 0.1, source="assumption",
             doc="half-width of the uniform scatter of the light's brightness, image to image"),
        Float("pixel_noise", 0.02, lo=0.0, hi=1.0, source="assumption",
              doc="standard deviation of the sensor noise added to every pixel"),
    ))


@struct.dataclass
class TableState:
    human_m: jax.Array  # f32: height of the human's edge above the robot's hands at the start
    knee: jax.Array  # f32: interior knee angle (rad), the robot's proprioception (Eq. 1)
    knee0: jax.Array  # f32: knee at the start of the episode (robot edge at height 0)
    level: jax.Array  # i32: the level the human chose (0-4)
    step: jax.Array  # i32: actions taken


def level_of(tilt_deg, params):
    """The state (0 downdown .. 4 upup) of a tilt in degrees (Sec. 4.1's ranges)."""
    a = jnp.abs(tilt_deg)
    mag = jnp.where(a <= params["balanced_deg"], 0, jnp.where(a < params["big_deg"], 1, 2))
    return (2 + jnp.sign(tilt_deg).astype(jnp.int32) * mag).astype(jnp.int32)


def typical_deg(index, params):
    """The signed typical tilt of level ``index`` (also the angle action ``index`` cancels)."""
    return SIGN[index] * jnp.where(BIG[index], params["upup_deg"], params["up_deg"])


@register
class TableBalance(Env):
    """Table balancing with a human (module docstring)."""

    name = "table_balance"
    length_settings = ("max_steps",)
    schema = table_balance_schema()
    summary = "a NAO levels a table a human tilts, from its camera's images (table-balancing paper)"
    metrics = (
        MetricSpec("balanced", "last", "the table was balanced when the episode ended", "", +1),
        MetricSpec("tilt_deg", "last", "|tilt| of the table when the episode ended", "deg", -1),
    )

    @classmethod
    def cell_notes(cls, settings):
        """The levels whose tilts (typical angle +- jitter) cross the level's bounds
        (``level_of``): some of their tilts read as another level, and the tests count that
        level's action as the best one, which need not level the table."""
        get = lambda n: float(settings[f"env.{n}"])  # noqa: E731
        j, bal, big = get("tilt_jitter_deg"), get("balanced_deg"), get("big_deg")
        up, upup = get("up_deg"), get("upup_deg")
        inside = {"keep": (0.0, j, j <= bal), "up": (up - j, up + j, bal < up - j and up + j < big),
                  "upup": (upup - j, upup + j, upup - j >= big)}
        return [f"env: the human's '{level}' tilts ({max(lo, 0.0):g} to {hi:g} deg, env.tilt_jitter_deg = {j:g}) "
                f"cross the level's bounds (env.balanced_deg = {bal:g}, env.big_deg = {big:g}): some read as "
                "another level, and the tests count that level's action as the best one, which need not level "
                "the table" for level, (lo, hi, ok) in inside.items() if not ok]

    @property
    def shape(self) -> tuple[int, int, int]:
        rows, cols = IMAGE_SIZES[self.static["image_size"]]
        return rows, cols, 3 if self.static["colour"] == "rgb" else 1

    @property
    def spec(self) -> EnvSpec:
        return EnvSpec(num_states=len(LEVELS), num_actions=len(ACTIONS), obs_shape=self.shape)

    @property
    def max_steps(self) -> int:
        return int(self.static["max_steps"])

    # -- pose and picture --------------------------------------------------------------
    def tilt(self, state: TableState, params):
        """The table's tilt (rad): the human's edge against the robot's, over its length."""
        robot_m = (nao_leg.hip_height(state.knee) - nao_leg.hip_height(state.knee0)) / 1000.0
        return jnp.arcsin(jnp.clip((state.human_m - robot_m) / params["table_length_m"], -1.0, 1.0))

    def observe(self, key, tilt, params):
        """The camera image of the table at ``tilt`` radians, with this frame's nuisances."""
        k_pitch, k_light, k_noise = jax.random.split(key, 3)
        pitch = jnp.radians(camera.SCENE["pitch_deg"] + params["pitch_jitter_deg"] * jax.random.normal(k_pitch))
        brightness = 1.0 + params["brightness_jitter"] * jax.random.uniform(k_light, minval=-1.0, maxval=1.0)
        rows, cols, channels = self.shape
        return camera.render(tilt, params["table_length_m"], pitch, brightness, k_noise, params["pixel_noise"],
                             rows, cols, grey=channels == 1)

    def human_tilt(self, key, level, params):
        """The human's tilt (rad) for ``level``: its typical angle give or take the jitter."""
        jitter = params["tilt_jitter_deg"] * jax.random.uniform(key, minval=-1.0, maxval=1.0)
        return jnp.radians(typical_deg(level, params) + jitter)

    # -- the Env contract ----------------------------------------------------------------
    def reset(self, key, params):
        k_level, k_tilt, k_obs = jax.random.split(key, 3)
        level = jax.random.randint(k_level, (), 0, len(LEVELS))
        tilt = self.human_tilt(k_tilt, level, params)
        knee0 = jnp.radians(params["knee_deg"])
        state = TableState(human_m=params["table_length_m"] * jnp.sin(tilt), knee=knee0, knee0=knee0,
                           level=level.astype(jnp.int32), step=jnp.int32(0))
        return self.observe(k_obs, tilt, params), state

    def action_mask(self, state, params):
        return jnp.ones(len(ACTIONS), bool)

    def step(self, key, state: TableState, action, params):
        """Eqs. 1-2 move the hip by the action's height; the reward of Fig. 4."""
        action = jnp.asarray(action, jnp.int32)
        h_mm = 1000.0 * params["table_length_m"] * jnp.sin(jnp.radians(typical_deg(action, params)))
        knee, _ = nao_leg.move_hip(state.knee, h_mm)
        new = state.replace(knee=knee, step=state.step + 1)
        tilt = self.tilt(new, params)
        tilt_deg = jnp.degrees(tilt)
        balanced = jnp.abs(tilt_deg) <= params["balanced_deg"]
        reward = jnp.where(balanced, params["reward_balanced"], params["reward_unbalanced"])
        truncated = (new.step >= self.max_steps) & ~balanced
        info = {"truncated": truncated, "balanced": balanced.astype(jnp.float32),
                "tilt_deg": jnp.abs(tilt_deg).astype(jnp.float32)}
        return self.observe(key, tilt, params), new, reward.astype(jnp.float32), balanced, info

    # -- evaluation ------------------------------------------------------------------------
    def probes(self, key, params):
        """Test images and their optimal actions: ``probes_per_state`` fresh images of each
        level (module docstring). Returns (f32[P, rows, cols, C], i32[P])."""
        n = int(self.static["probes_per_state"])
        levels = jnp.repeat(jnp.arange(len(LEVELS)), n)
        ks = jax.random.split(key, 2 * levels.shape[0]).reshape(2, levels.shape[0])
        tilts = jax.vmap(lambda k, lv: self.human_tilt(k, lv, params))(ks[0], levels)
        images = jax.vmap(lambda k, t: self.observe(k, t, params))(ks[1], tilts)
        return images, level_of(jnp.degrees(tilts), params)


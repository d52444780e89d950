"""Wall following on the right with a Pioneer 3DX, for IT_bf (IT_bf paper Sec. VI).

The robot (IT_bf paper Sec. VI): a differential-drive Pioneer 3DX moving at a constant
linear velocity of 15.24 cm/s ("6 inch/s"), one motor command every ``control_period_s``
T = 0.3 s, the command being an angular velocity in [-0.8, 0.8] rad/s. The command set is
``n_actions`` evenly spaced angular velocities over that interval (the paper gives the
range, not the resolution: nine values, 0.2 rad/s apart, is our reading). The robot is a
disc of radius ``robot_radius_m`` (the 3DX is 45.5 x 38.1 cm; 0.25 m is our reading,
between the half-width 0.19 m and the half-diagonal 0.30 m of that box, so the disc does
not cover the corners: a 0.30 m disc would bump about 5 cm sooner), integrated exactly as
a unicycle over each period (constant v and omega: an arc). A command that would bring the disc into a wall leaves the
robot where it was (the bumpers stop it) and counts as a bump; it can still turn.

Sensors (Sec. VI): "541 laser readings - one reading every half degree in [-135, 135] deg
- and the measurements provided by the 16 ultrasound sensors". Each reading is a ray cast
from the robot's centre against the walls: the laser's ``laser_beams`` rays evenly over
[-135, 135] deg, and one ray for each of the Pioneer's 16 sonars at its ring angles (+-10,
30, 50, 90 deg at the front, +-90, 130, 150, 170 at the back; the real sonar's 15 deg cone
is not modelled). The Fuzzy ART needs inputs in [0, 1] (Sec. V), so a range ``d`` becomes
``min(d, range_cap_m) / range_cap_m``; the paper does not say how it scaled its readings,
and 4 m (twice a corridor's width) keeps the nearby structure, which is what the wall
follower needs, in most of the interval. The observation is the 557 numbers (laser then
sonar), f32[laser_beams + 16].

Maps. Orthogonal polygons in metres, vertices counter-clockwise, so walking along an edge
the room's interior is on the left and the wall on the right: following the right wall
is going round the polygon counter-clockwise, turning left at its convex corners and
right round its reflex ones. ``hall`` stands for the confined hall of Figs. 2-4 (an
L-shaped room of 7 x 5 m with one protruding corner); ``department`` for the rest of the
department the robot was released into (Fig. 5): 2 m wide corridors, a dead-end side
corridor and two more reflex corners, never seen during training. The geometry of the
real building is not given; these are stand-ins with the same kinds of features.

The reference path: the polygon inset by ``wall_distance_m`` (each vertex moved by d (n1 +
n2), n1 and n2 the inward normals of its two edges, exact for orthogonal polygons), i.e.
where a person expects a robot following the right wall to drive. It is what the
simulated human judges by (:class:`~hrljax.advisors.punisher.Punisher`), where the human
puts the robot after a punishment (``relocate``: by the nearest point of the path,
heading along it, scattered by ``place_noise_m`` and ``place_noise_deg`` as a hand places
a robot; Sec. II: the user moves the robot "a short distance to place it in a new
position, where user considers that the robot is safe"), and how laps are counted: the
robot's progress is the arc length of its nearest path point, tracked within
``track_window_m`` of the previous one so that the lane of a corridor's far side is not
mistaken for this one; a lap is one path length of progress.

``info`` of a step: ``deviation`` (distance from the path, m), ``heading_error`` (rad,
against the path's direction), ``offset`` (signed distance from the path, m, positive to
the left, away from the wall), ``drift`` (the robot's speed across the path, m/s,
positive to the left), ``bump``, ``progress`` (m, since the start on this map) and
``map`` (0 the training map, 1 the unseen one). The env gives no reward: in IT_bf the
reinforcement is the human's punishment.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hrljax.core.registry import register
from hrljax.core.settings import Choice, Float, Int, Schema
from hrljax.core.types import Env, EnvSpec

MAPS = {
    "hall": ((0, 0), (7, 0), (7, 5), (4, 5), (4, 3), (0, 3)),
    "department": (
        (0, 0), (14, 0), (14, 9), (12, 9), (12, 2), (9, 2), (9, 6), (7, 6), (7, 2), (2, 2), (2, 9), (0, 9),
    ),
}
SONAR_DEG = (90, 50, 30, 10, -10, -30, -50, -90, -90, -130, -150, -170, 170, 150, 130, 90)
SPEED_M_S = 0.1524  # Sec. VI: 15.24 cm/s = 6 inch/s
MAX_OMEGA = 0.8  # Sec. VI: angular velocities in [-0.8, 0.8] rad/s


def polygon_edges(vertices) -> np.ndarray:
    """f64[n, 2, 2]: the closed polygon's edges (start, end)."""
    v = np.asarray(vertices, np.float64)
    return np.stack([v, np.roll(v, -1, axis=0)], axis=1)


def check_map(name: str) -> None:
    """Maps must be simple orthogonal polygons, counter-clockwise (module docstring)."""
    edges = polygon_edges(MAPS[name])
    d = edges[:, 1] - edges[:, 0]
    if not np.all((d[:, 0] == 0) ^ (d[:, 1] == 0)):
        raise ValueError(f"map {name}: every edge must be axis-parallel")
    area = 0.5 * np.sum(edges[:, 0, 0] * edges[:, 1, 1] - edges[:, 1, 0] * edges[:, 0, 1])
    if area <= 0:
        raise ValueError(f"map {name}: vertices must run counter-clockwise")


for _name in MAPS:
    check_map(_name)


def wall_follow_schema() -> Schema:
    src = "IT_bf paper Sec. VI"
    return Schema((
        Choice("map", "hall", tuple(MAPS), static=True, source="IT_bf paper Figs. 2-4 (stand-in geometry)",
               doc="the map the robot learns in (the confined hall)"),
        Choice("unseen_map", "department", tuple(MAPS), static=True, source="IT_bf paper Fig. 5 (stand-in)",
               doc="the map it is released into after its training laps"),
        Int("laser_beams", 541, lo=3, hi=4096, static=True, source=src,
            doc="laser readings evenly over [-135, 135] deg (541: one every half degree)"),
        Int("n_actions", 9, lo=2, hi=101, static=True, source="assumption (the paper gives the range only)",
            doc="angular velocity commands, evenly over [-0.8, 0.8] rad/s"),
        Float("speed_m_s", SPEED_M_S, lo=0.0, hi=2.0, lo_open=True, unit="m/s", source=src,
              doc="constant linear velocity (15.24 cm/s)"),
        Float("control_period_s", 0.3, lo=0.01, hi=5.0, unit="s", source=src,
              doc="time between motor commands, T of Eqs. 2-4"),
        Float("robot_radius_m", 0.25, lo=0.05, hi=0.5, unit="m", source="assumption (Pioneer 3DX footprint)",
              doc="radius of the robot's disc for collisions"),
        Float("wall_distance_m", 0.6, lo=0.3, hi=0.9, unit="m", source="assumption",
              doc="distance from the right wall of the reference path (corridors are 2 m wide)"),
        Float("range_cap_m", 4.0, lo=0.5, hi=30.0, unit="m", source="assumption",
              doc="range that maps to 1.0 in the observation (readings beyond it saturate)"),
        Float("place_noise_m", 0.1, lo=0.0, hi=1.0, unit="m", source="assumption",
              doc="standard deviation of where across the path the human puts the robot down"),
        Float("place_noise_deg", 10.0, lo=0.0, hi=90.0, unit="deg", source="assumption",
              doc="standard deviation of the heading the human puts the robot down with"),
        Float("track_window_m", 1.0, lo=0.1, hi=10.0, unit="m", source="assumption",
              doc="how far along the path the progress may move in one step before a jump is ignored"),
    ))


@struct.dataclass
class WallFollowState:
    pos: jax.Array  # f32[2], metres
    theta: jax.Array  # f32, heading (rad, from +x)
    map: jax.Array  # int32, 0 the training map, 1 the unseen one
    arc: jax.Array  # f32, arc length of the nearest path point (m, in [0, length))
    progress: jax.Array  # f32, progress along the path since arriving on this map (m)


class Geometry(struct.PyTreeNode):
    """The two maps, padded to the same number of walls: walls f32[2, W, 2, 2], valid
    bool[2, W], vertices f32[2, V, 2] with valid bool[2, V] (padding repeats vertex 0)."""

    walls: jax.Array
    wall_valid: jax.Array
    vertices: jax.Array
    n_vertices: jax.Array


def _geometry(names) -> Geometry:
    nv = max(len(MAPS[n]) for n in names)
    walls = np.zeros((len(names), nv, 2, 2), np.float32)
    valid = np.zeros((len(names), nv), bool)
    verts = np.zeros((len(names), nv, 2), np.float32)
    counts = np.zeros(len(names), np.int32)
    for i, n in enumerate(names):
        v = np.asarray(MAPS[n], np.float32)
        walls[i, : len(v)] = polygon_edges(v)
        valid[i, : len(v)] = True
        verts[i, : len(v)] = v
        verts[i, len(v):] = v[0]
        counts[i] = len(v)
    return Geometry(jnp.asarray(walls), jnp.asarray(valid), jnp.asarray(verts), jnp.asarray(counts))


def cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def ray_distances(origin, angles, walls, valid, far=1e6):
    """f32[R]: distance along each ray (world angle) to the nearest wall (``far`` if none)."""
    d = jnp.stack([jnp.cos(angles), jnp.sin(angles)], axis=-1)[:, None, :]  # [R, 1, 2]
    p, s = walls[None, :, 0, :], (walls[:, 1, :] - walls[:, 0, :])[None]  # [1, W, 2]
    denom = cross(d, s)
    qp = p - origin
    safe = jnp.where(jnp.abs(denom) > 1e-9, denom, 1.0)
    t = cross(qp, s) / safe
    u = cross(qp, d) / safe
    hit = valid[None] & (jnp.abs(denom) > 1e-9) & (t > 0) & (u >= 0) & (u <= 1)
    return jnp.min(jnp.where(hit, t, far), axis=1)


def segment_nearest(point, a, b):
    """Nearest points on segments a->b (f32[S, 2]) to ``point``, their parameter in [0, 1]
    and distance."""
    ab = b - a
    length2 = jnp.maximum(jnp.sum(ab * ab, axis=-1), 1e-12)
    t = jnp.clip(jnp.sum((point - a) * ab, axis=-1) / length2, 0.0, 1.0)
    near = a + t[:, None] * ab
    return near, t, jnp.linalg.norm(point - near, axis=-1)


@register
class WallFollow(Env):
    """A Pioneer 3DX following the wall on its right (see module docstring)."""

    name = "wall_follow"
    schema = wall_follow_schema()
    summary = "Pioneer 3DX following the right wall, laser + sonar observation (IT_bf paper Sec. VI)"

    def __init__(self, static=None):
        super().__init__(static)
        self.geometry = _geometry((self.static["map"], self.static["unseen_map"]))
        n = int(self.static["laser_beams"])
        self.beam_angles = jnp.asarray(np.deg2rad(np.linspace(-135.0, 135.0, n)), jnp.float32)
        self.sonar_angles = jnp.asarray(np.deg2rad(SONAR_DEG), jnp.float32)
        self.omegas = jnp.linspace(-MAX_OMEGA, MAX_OMEGA, int(self.static["n_actions"]), dtype=jnp.float32)

    @property
    def obs_size(self) -> int:
        return int(self.static["laser_beams"]) + len(SONAR_DEG)

    @property
    def spec(self) -> EnvSpec:
        return EnvSpec(num_states=0, num_actions=int(self.static["n_actions"]))

    # -- geometry of one map --------------------------------------------------------
    def _map(self, m):
        g = self.geometry
        return g.walls[m], g.wall_valid[m], g.vertices[m], g.n_vertices[m]

    def path(self, m, params):
        """The reference path of map ``m``: segment starts and ends f32[V, 2] (padding
        segments have zero length), their arc-length offsets f32[V] and the total length."""
        _, valid, verts, nv = self._map(m)
        idx = jnp.arange(verts.shape[0])
        # inset the real polygon: roll within the first nv vertices
        prev = verts[jnp.where(idx == 0, nv - 1, idx - 1)]
        nxt = verts[jnp.where(idx == nv - 1, 0, jnp.minimum(idx + 1, verts.shape[0] - 1))]

        def normal(e):
            e = e / jnp.maximum(jnp.linalg.norm(e, axis=-1, keepdims=True), 1e-12)
            return jnp.stack([-e[..., 1], e[..., 0]], axis=-1)

        inset = verts + params["wall_distance_m"] * (normal(verts - prev) + normal(nxt - verts))
        inset = jnp.where(valid[:, None], inset, inset[0])
        a = inset
        b = inset[jnp.where(idx == nv - 1, 0, jnp.minimum(idx + 1, verts.shape[0] - 1))]
        b = jnp.where(valid[:, None], b, a)
        seg_len = jnp.linalg.norm(b - a, axis=-1)
        offsets = jnp.cumsum(seg_len) - seg_len
        return a, b, offsets, jnp.sum(seg_len)

    def locate(self, m, pos, params, prev_arc=None):
        """Nearest path point to ``pos``: (point, arc length, distance, tangent angle).
        With ``prev_arc``, segments whose nearest point is more than ``track_window_m`` of
        arc away from it are ignored (unless all are)."""
        a, b, offsets, length = self.path(m, params)
        near, t, dist = segment_nearest(pos, a, b)
        seg_len = jnp.linalg.norm(b - a, axis=-1)
        arc = offsets + t * seg_len
        usable = seg_len > 0
        if prev_arc is not None:
            gap = jnp.abs(jnp.mod(arc - prev_arc + 0.5 * length, length) - 0.5 * length)
            close = usable & (gap <= params["track_window_m"])
            usable = jnp.where(jnp.any(close), close, usable)
        i = jnp.argmin(jnp.where(usable, dist, jnp.inf))
        tangent = jnp.arctan2(b[i, 1] - a[i, 1], b[i, 0] - a[i, 0])
        return near[i], jnp.mod(arc[i], length), dist[i], tangent

    def place(self, m, arc, params):
        """The pose on map ``m``'s path at arc length ``arc``, heading along the path."""
        a, b, offsets, length = self.path(m, params)
        seg_len = jnp.linalg.norm(b - a, axis=-1)
        arc = jnp.mod(arc, length)
        inside = (arc >= offsets) & (arc < offsets + seg_len) & (seg_len > 0)
        i = jnp.argmax(inside)
        t = (arc - offsets[i]) / jnp.maximum(seg_len[i], 1e-12)
        pos = a[i] + t * (b[i] - a[i])
        return pos, jnp.arctan2(b[i, 1] - a[i, 1], b[i, 0] - a[i, 0])

    def path_length(self, m, params):
        return self.path(m, params)[3]

    # -- the Env contract -----------------------------------------------------------
    def observe(self, state, params):
        """f32[laser_beams + 16] in [0, 1]: laser then sonar ranges over ``range_cap_m``."""
        walls, valid, _, _ = self._map(state.map)
        angles = state.theta + jnp.concatenate([self.beam_angles, self.sonar_angles])
        d = ray_distances(state.pos, angles, walls, valid)
        cap = params["range_cap_m"]
        return (jnp.minimum(d, cap) / cap).astype(jnp.float32)

    def start(self, key, m, params):
        """The robot on map ``m`` at a uniformly drawn point of its path, heading along it."""
        length = self.path_length(m, params)
        arc = jax.random.uniform(key, (), jnp.float32) * length
        pos, theta = self.place(m, arc, params)
        state = WallFollowState(pos=pos.astype(jnp.float32), theta=theta.astype(jnp.float32),
                                map=jnp.asarray(m, jnp.int32), arc=arc.astype(jnp.float32),
                                progress=jnp.float32(0.0))
        return self.observe(state, params), state

    def reset(self, key, params):
        return self.start(key, 0, params)

    def action_mask(self, state, params):
        return jnp.ones(self.spec.num_actions, bool)

    def step(self, key, state, action, params):
        del key  # deterministic kinematics
        omega = self.omegas[action]
        v, dt = params["speed_m_s"], params["control_period_s"]
        theta1 = state.theta + omega * dt
        small = jnp.abs(omega) < 1e-6
        w = jnp.where(small, 1.0, omega)
        arc_move = jnp.stack([v / w * (jnp.sin(theta1) - jnp.sin(state.theta)),
                              -v / w * (jnp.cos(theta1) - jnp.cos(state.theta))])
        straight = v * dt * jnp.stack([jnp.cos(state.theta), jnp.sin(state.theta)])
        target = state.pos + jnp.where(small, straight, arc_move)
        walls, valid, _, _ = self._map(state.map)
        _, _, clearance = segment_nearest(target, walls[:, 0], walls[:, 1])
        bump = jnp.min(jnp.where(valid, clearance, jnp.inf)) < params["robot_radius_m"]
        pos = jnp.where(bump, state.pos, target)
        theta = jnp.mod(theta1 + jnp.pi, 2 * jnp.pi) - jnp.pi
        near, arc, deviation, tangent = self.locate(state.map, pos, params, state.arc)
        length = self.path_length(state.map, params)
        delta = jnp.mod(arc - state.arc + 0.5 * length, length) - 0.5 * length
        new = state.replace(pos=pos.astype(jnp.float32), theta=theta.astype(jnp.float32),
                            arc=arc.astype(jnp.float32), progress=(state.progress + delta).astype(jnp.float32))
        turned = jnp.mod(theta - tangent + jnp.pi, 2 * jnp.pi) - jnp.pi  # + to the left, away from the wall
        offset = cross(jnp.stack([jnp.cos(tangent), jnp.sin(tangent)]), pos - near)
        info = {"deviation": deviation, "heading_error": jnp.abs(turned), "bump": bump,
                "offset": offset, "drift": v * jnp.sin(turned),
                "progress": new.progress, "map": state.map, "truncated": jnp.bool_(False)}
        return self.observe(new, params), new, jnp.float32(0.0), jnp.bool_(False), info

    def relocate(self, key, state, params):
        """Where the human puts the robot after a punishment: by the nearest point of the
        path, heading along it, as well as a person places a robot by hand (across the
        path by N(0, ``place_noise_m``), heading N(0, ``place_noise_deg``); an exact
        placement would replay the same mistake from the same pose for ever); progress kept."""
        near, arc, _, tangent = self.locate(state.map, state.pos, params, state.arc)
        n_side, n_head = jax.random.normal(key, (2,))
        left = jnp.stack([-jnp.sin(tangent), jnp.cos(tangent)])
        pos = near + params["place_noise_m"] * n_side * left
        theta = tangent + jnp.deg2rad(params["place_noise_deg"]) * n_head
        walls, valid, _, _ = self._map(state.map)
        _, _, clearance = segment_nearest(pos, walls[:, 0], walls[:, 1])
        pos = jnp.where(jnp.min(jnp.where(valid, clearance, jnp.inf)) < params["robot_radius_m"], near, pos)
        length = self.path_length(state.map, params)
        delta = jnp.mod(arc - state.arc + 0.5 * length, length) - 0.5 * length
        new = state.replace(pos=pos.astype(jnp.float32), theta=theta.astype(jnp.float32),
                            arc=arc.astype(jnp.float32), progress=(state.progress + delta).astype(jnp.float32))
        return self.observe(new, params), new


    def draw_run(self, path, records, params, title=""):
        """The course of one learning run (``records`` of the lifelong trial's trace), one
        panel per map: the walls, the reference path, the robot's path coloured by lap with
        arrowheads in its direction of travel, a circle where each punishment was given (the
        paper's Figs. 3-5) and a dot where the human put the robot back, joined to it by a
        dotted line (the carry, not a path driven)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        live = np.asarray(records["live"], bool)
        x, y = np.asarray(records["x"])[live], np.asarray(records["y"])[live]
        lap, unseen = np.asarray(records["lap"])[live], np.asarray(records["unseen"])[live]
        punished = np.asarray(records["punished"], bool)[live]
        names = (self.static["map"], self.static["unseen_map"])
        maps = [m for m in (0, 1) if np.any(unseen == m)]
        fig, axes = plt.subplots(1, len(maps), figsize=(6.5 * len(maps), 5.5), squeeze=False)
        for ax, m in zip(axes[0], maps):
            walls = polygon_edges(MAPS[names[m]])
            for (x0, y0), (x1, y1) in walls:
                ax.plot([x0, x1], [y0, y1], color="black", lw=2)
            a, b, _, _ = self.path(m, params)
            for (x0, y0), (x1, y1) in zip(np.asarray(a), np.asarray(b)):
                ax.plot([x0, x1], [y0, y1], color="0.75", lw=1, ls="--")
            here = unseen == m
            laps = np.unique(lap[here])
            cmap = plt.get_cmap("viridis", max(len(laps), 2))
            for i, k in enumerate(laps):
                sel = here & (lap == k)
                cut = np.flatnonzero(punished[sel]) + 1  # the human carries the robot: no line
                ax.plot(np.insert(x[sel], cut, np.nan), np.insert(y[sel], cut, np.nan), color=cmap(i), lw=0.8,
                        label=f"lap {k + 1}: {int(punished[sel].sum())} punished")
                for stroke in np.split(np.flatnonzero(sel), cut):
                    _arrowheads(ax, x[stroke], y[stroke], cmap(i))
            hit = here & punished
            ax.scatter(x[hit], y[hit], s=60, facecolors="none", edgecolors="red", lw=1.2, zorder=5,
                       label="punished")
            frm, to = put_back(here, punished)
            ax.plot(np.stack([x[frm], x[to], np.full(len(to), np.nan)]).T.ravel(),
                    np.stack([y[frm], y[to], np.full(len(to), np.nan)]).T.ravel(), color="0.3", lw=0.6, ls=":")
            ax.scatter(x[to], y[to], s=9, color="0.15", zorder=6, label="put back by the human (dotted: carried)")
            ax.set_aspect("equal")
            ax.set_title(f"{names[m]} ({'unseen' if m else 'training'})", fontsize=10)
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3, frameon=False)  # off the path
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=120, bbox_inches="tight")  # the legends below the maps
        plt.close(fig)


def put_back(here: np.ndarray, punished: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices of each punishment on one map (``here``) that the run goes on from, and of the
    step after it, where the robot is again after the human put it back (``relocate``)."""
    idx = np.flatnonzero(here)
    frm = idx[:-1][punished[idx[:-1]]]
    return frm, idx[np.searchsorted(idx, frm) + 1]


def _arrowheads(ax, x: np.ndarray, y: np.ndarray, color, every_m: float = 1.5) -> None:
    """Arrowheads along one stroke of the robot's path, one per ``every_m`` metres travelled,
    pointing the way it drove."""
    if len(x) < 2:
        return
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    for d in np.arange(every_m / 2, travelled[-1], every_m):
        i = min(int(np.searchsorted(travelled, d)), len(x) - 1)
        ax.annotate("", xy=(x[i], y[i]), xytext=(x[i - 1], y[i - 1]),
                    arrowprops=dict(arrowstyle="-|>", color=color, lw=0.8, mutation_scale=7))


def nominal_lap_steps(env: WallFollow, m: int, params) -> int:
    """Control periods of one lap at full speed along the path (for step budgets)."""
    length = float(env.path_length(m, params))
    return int(math.ceil(length / (float(params["speed_m_s"]) * float(params["control_period_s"]))))

"""What the NAO's head camera sees of the table: a small ray caster in JAX.

The paper's states are photographs from the robot's lower camera (Sec. 1: "we utilized
the lower camera"; 320 x 240, resized to 128 x 170, 84 x 112 or 84 x 84, RGB or grey;
Sec. 4.1, Fig. 6). We have no photographs to
learn from in bulk, so each observation is rendered from the table's pose: one ray per
sub-pixel from the camera, the nearest of four surfaces it meets gives the colour.

Scene (metres; x from the robot towards the human, y to the robot's left, z up):

* the table top, a rectangle ``table_length`` x ``table_width`` whose near edge is held
  at the robot's hands (x = 0) and far edge by the human, tilted by the table angle
  (positive: the human's side higher), a light wood colour with a darker rim;
* the human's torso behind the far edge (a vertical rectangle, shirt colour);
* the floor (z = 0) and the room's far wall.

The camera is the NAO's lower camera (60.9 x 47.6 deg field of view, the same for both
cameras, NAO H25 datasheet; tilted about 40 deg down in the head, ``pitch_deg``) a little
behind the robot's hands, looking down at the table; it rides on the robot, so
when the hip moves the camera moves with the table's near edge (what the image shows is
the tilt, not the robot's height). Colours are shaded by a light from above (Lambert),
so a tilted table top is also a little darker or lighter.

Nuisances, each a dynamic setting of the environment (so a sweep over them is one
program): the head's pitch wobbles from image to image (``pitch_jitter_deg``), the room's
light changes the brightness (``brightness_jitter``), and the sensor adds noise
(``pixel_noise``). 2 x 2 sub-pixels are averaged per pixel (the resize of a sharper
image). Grey images are the BT.601 luma of the RGB ones (OpenCV's conversion).

Every number of the scene is an assumption (the paper shows its set-up only in Figs. 1,
3 and 11); they are collected in :data:`SCENE` with the reason for each.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from hrljax.core.numerics import dot3

SCENE = {
    "camera_back_m": 0.06,  # camera behind the hands: NAO's head above its shoulders
    "camera_up_m": 0.24,  # camera above the hands: NAO's head to wrist height, arms forward
    "pitch_deg": 40.0,  # the lower camera's own tilt in the head (39.7 deg, NAO H25), the head level
    "hfov_deg": 60.9,  # NAO H25 cameras (upper and lower alike)
    "vfov_deg": 47.6,
    "table_width_m": 0.31,  # the paper's table, Sec. 4 (its length is the env's table_length_m)
    "rim_m": 0.015,  # darker band round the top: the table's edge
    "torso_gap_m": 0.10,  # human's torso behind the far edge
    "torso_half_width_m": 0.22,
    "torso_top_m": 1.2,
    "wall_m": 2.5,  # the room's far wall, from the hands
    "hands_height_m": 0.22,  # the table above the floor (NAO's hands)
}
WOOD = (0.76, 0.60, 0.42)
RIM = (0.45, 0.32, 0.20)
SHIRT = (0.20, 0.30, 0.60)
FLOOR = (0.55, 0.55, 0.52)
WALL = (0.85, 0.83, 0.78)
LIGHT = (0.3, 0.2, 0.93)  # mostly from above, a little from behind the robot
SUPERSAMPLE = 2


def _unit(v):
    v = jnp.asarray(v, jnp.float32)
    return v / jnp.sqrt(jnp.sum(v * v))


def ray_directions(height: int, width: int, pitch):
    """f32[height*S, width*S, 3]: unit ray directions of every sub-pixel for a camera pitched
    down by ``pitch`` radians (rows top to bottom, columns left to right)."""
    s = SUPERSAMPLE
    th = math.tan(math.radians(SCENE["hfov_deg"]) / 2)
    tv = math.tan(math.radians(SCENE["vfov_deg"]) / 2)
    cols = (2.0 * (jnp.arange(width * s) + 0.5) / (width * s) - 1.0) * th
    rows = (1.0 - 2.0 * (jnp.arange(height * s) + 0.5) / (height * s)) * tv
    forward = jnp.stack([jnp.cos(pitch), 0.0, -jnp.sin(pitch)])
    up = jnp.stack([jnp.sin(pitch), 0.0, jnp.cos(pitch)])
    right = jnp.array([0.0, -1.0, 0.0])
    d = forward + cols[None, :, None] * right + rows[:, None, None] * up
    dm = jnp.moveaxis(d, -1, 0)
    return d / jnp.sqrt(dot3(dm, dm))[..., None]


def _plane_hit(origin, d, point, normal):
    """Distance along each ray to a plane (inf where it is behind or parallel)."""
    denom = dot3(jnp.moveaxis(d, -1, 0), normal)  # fixed-order dots: batch invariance (core/numerics.py)
    t = dot3(point - origin, normal) / jnp.where(jnp.abs(denom) < 1e-9, 1e-9, denom)
    return jnp.where(t > 1e-6, t, jnp.inf)


def render(tilt, length, pitch, brightness, noise_key, noise, height: int, width: int, grey: bool):
    """The camera image of a table tilted by ``tilt`` radians (f32[height, width, C] in [0, 1]).

    ``length`` is the table's length (m), ``pitch`` the camera's pitch this frame
    (radians down), ``brightness`` the light's scale, ``noise`` the sensor noise's standard
    deviation (drawn from ``noise_key``).
    """
    sc = SCENE
    origin = jnp.array([-sc["camera_back_m"], 0.0, sc["camera_up_m"]])  # hands at the origin
    d = ray_directions(height, width, pitch)
    light = _unit(LIGHT)

    along = jnp.stack([jnp.cos(tilt), 0.0, jnp.sin(tilt)])  # table axis, robot -> human
    normal = jnp.stack([-jnp.sin(tilt), 0.0, jnp.cos(tilt)])
    t_table = _plane_hit(origin, d, jnp.zeros(3), normal)
    hit = origin + t_table[..., None] * d
    u = dot3(jnp.moveaxis(hit, -1, 0), along)  # distance from the robot's edge along the table
    v = hit[..., 1]
    on_table = (u >= 0) & (u <= length) & (jnp.abs(v) <= sc["table_width_m"] / 2)
    t_table = jnp.where(on_table, t_table, jnp.inf)
    rim = (u < sc["rim_m"]) | (u > length - sc["rim_m"]) | (jnp.abs(v) > sc["table_width_m"] / 2 - sc["rim_m"])

    far_x = length * jnp.cos(tilt) + sc["torso_gap_m"]
    t_torso = _plane_hit(origin, d, jnp.stack([far_x, 0.0, 0.0]), jnp.array([-1.0, 0.0, 0.0]))
    p = origin + t_torso[..., None] * d
    z_floor = -sc["hands_height_m"]
    on_torso = (jnp.abs(p[..., 1]) <= sc["torso_half_width_m"]) & (p[..., 2] >= z_floor) & (
        p[..., 2] <= z_floor + sc["torso_top_m"])
    t_torso = jnp.where(on_torso, t_torso, jnp.inf)
    t_floor = _plane_hit(origin, d, jnp.array([0.0, 0.0, z_floor]), jnp.array([0.0, 0.0, 1.0]))
    t_wall = _plane_hit(origin, d, jnp.array([sc["wall_m"], 0.0, 0.0]), jnp.array([-1.0, 0.0, 0.0]))

    lambert = lambda n: 0.35 + 0.65 * jnp.maximum(dot3(n, light), 0.0)  # ambient + diffuse
    table_rgb = jnp.where(rim[..., None], jnp.array(RIM), jnp.array(WOOD)) * lambert(normal)
    torso_rgb = jnp.array(SHIRT) * lambert(jnp.array([-1.0, 0.0, 0.0]))
    floor_rgb = jnp.array(FLOOR) * lambert(jnp.array([0.0, 0.0, 1.0]))
    wall_rgb = jnp.array(WALL) * lambert(jnp.array([-1.0, 0.0, 0.0]))
    first = jnp.argmin(jnp.stack([t_table, t_torso, t_floor, t_wall], axis=-1), axis=-1)[..., None]
    # the nearest surface's colour, by selects (a gather from the stacked colours cost 3x as much)
    rgb = jnp.where(first == 0, table_rgb, jnp.where(first == 1, torso_rgb, jnp.where(first == 2, floor_rgb, wall_rgb)))
    s = SUPERSAMPLE
    sub = rgb.reshape(height, s, width, s, 3)
    rgb = sum(sub[:, i, :, j] for i in range(s) for j in range(s)) / (s * s)  # the resize: area average
    img = rgb * brightness
    if grey:
        img = dot3(jnp.moveaxis(img, -1, 0), (0.299, 0.587, 0.114))[..., None]  # BT.601 luma
    img = img + noise * jax.random.normal(noise_key, img.shape)
    return jnp.clip(img, 0.0, 1.0)

"""The kinematic bag-shaking model in plain NumPy/float64, one scalar at a time.

Written from the model's description in :mod:`hrljax.envs.bag_shake.kinematic` and
:mod:`hrljax.envs.bag_shake.knot`, not from their code: the swing is propagated with a
matrix exponential (``scipy.linalg.expm``) instead of the closed-form propagator, the
handle forces are solved as a 2x2 linear system for the two handle tensions, and the
objects are processed one by one. Tests compare it with the JAX environment step by
step; benchmarks use it (with :mod:`hrljax.reference.q_lambda_numpy`) as the "one
robot run at a time" baseline.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.linalg import expm

G = 9.81
SPACING_LEVELS = (-3, -2, -1, 1, 2, 3)


def position(state: int) -> np.ndarray:
    """Gripper position of a state in units of the grid spacing."""
    p = np.zeros(3)
    if state > 0:
        axis, k = divmod(state - 1, 6)
        p[axis] = SPACING_LEVELS[k]
    return p


def legal(state: int, action: int) -> bool:
    if state == 0:
        return action != 0
    axis, k = divmod(state - 1, 6)
    mirror = 1 + 6 * axis + (5 - k)
    return action in (0, mirror)


@functools.lru_cache(maxsize=4096)
def swing_matrix(omega: float, zeta: float, h: float) -> np.ndarray:
    """exp(A h) for the damped swing x' = A x (cached: a run has few distinct moves)."""
    return expm(np.array([[0.0, 1.0], [-omega**2, -2 * zeta * omega]]) * h)


def handle_tension(force: np.ndarray, alpha: float, theta: float, u: np.ndarray, v: np.ndarray) -> float:
    f_z = max(force[2], 0.0)
    if force[2] <= 0.0:
        return 0.0
    side = abs(force @ u) + math.sin(theta) * abs(force @ v)
    # two handles at +-alpha in the (u, z) plane share the load: solve for their tensions
    m = np.array([[math.sin(alpha), -math.sin(alpha)], [math.cos(alpha), math.cos(alpha)]])
    t_pulled, _ = np.linalg.solve(m, np.array([side, f_z]))
    return float(t_pulled)


class BagShakeNumpy:
    def __init__(self, params: dict, n_objects: int = 5, max_actions: int = 100, substeps: int = 4):
        self.p = {k: float(v) for k, v in params.items()}
        self.n, self.max_actions, self.substeps = n_objects, max_actions, substeps

    def reset(self, friction: float, knot_length_mm: float, thresholds) -> int:
        self.mu, self.l_knot = float(friction), float(knot_length_mm)
        self.thr = sorted(float(x) for x in thresholds)
        self.pos, self.t, self.steps = 0, 0.0, 0
        self.r = np.zeros(2)
        self.rv = np.zeros(2)
        self.slip, self.opened, self.open_s, self.hazard = 0.0, False, math.inf, 0.0
        self.leave = [math.inf] * self.n
        return self.pos

    def _excess(self, acc_z: float, omega: float) -> float:
        p = self.p
        a_h = -omega**2 * self.r - 2 * p["swing_damping"] * omega * self.rv
        in_bag = sum(1 for x in self.leave if math.isinf(x))
        mass = p["object_mass_g"] * 1e-3 * in_bag
        force = mass * np.array([a_h[0], a_h[1], acc_z + G])
        psi = math.radians(p["knot_axis_deg"])
        u = np.array([math.sin(psi), math.cos(psi), 0.0])
        v = np.array([math.cos(psi), -math.sin(psi), 0.0])
        tension = handle_tension(force, math.radians(p["handle_angle_deg"]), math.radians(p["sector_angle_deg"]), u, v)
        holding = self.mu * (max(force[2], 0.0) + p["knot_preload_n"])
        return max(tension - holding, 0.0)

    def step(self, action: int):
        p = self.p
        start_t = self.t
        delta = (position(action) - position(self.pos)) * p["spacing_mm"] * 1e-3
        d = float(np.linalg.norm(delta))
        direction = delta / d if d > 0 else np.zeros(3)
        vmax, amax = p["speed_mm_s"] * 1e-3, p["accel_m_s2"]
        if d >= vmax**2 / amax:
            t_acc, t_cruise = vmax / amax, (d - vmax**2 / amax) / vmax
        else:
            t_acc, t_cruise = math.sqrt(d / amax), 0.0
        phases = [(t_acc, amax * direction), (t_cruise, np.zeros(3)), (t_acc, -amax * direction),
                  (p["dwell_s"], np.zeros(3))]
        zeta, tau = p["swing_damping"], p["relax_time_s"]
        for dt, acc in phases:
            h = dt / self.substeps
            omega = math.sqrt(max(G + acc[2], 1e-3 * G) / p["bag_length_m"])
            # exact propagation of x' = A x + b per horizontal axis (x = offset, rate)
            prop = swing_matrix(omega, zeta, h)
            e0 = self._excess(acc[2], omega)
            for j in range(self.substeps):
                for k in range(2):
                    eq = -acc[k] / omega**2
                    x = prop @ np.array([self.r[k] - eq, self.rv[k]])
                    self.r[k], self.rv[k] = x[0] + eq, x[1]
                e1 = self._excess(acc[2], omega)
                if not self.opened:
                    s_inf = p["slip_mobility"] * 0.5 * (e0 + e1) * tau
                    self.slip = s_inf + (self.slip - s_inf) * math.exp(-h / tau)
                    if self.slip >= self.l_knot:
                        self.opened, self.open_s = True, self.t + (j + 1) * h
                e0 = e1
            if self.opened:
                open_from = min(max(self.open_s - self.t, 0.0), dt)
                rate = p["eject_rate_hz"] * (1 + p["eject_gain"] * float(np.linalg.norm(acc)) / G)
                for i in range(self.n):
                    if math.isinf(self.leave[i]) and self.thr[i] <= self.hazard + rate * (dt - open_from):
                        self.leave[i] = self.t + open_from + (self.thr[i] - self.hazard) / rate
                self.hazard += rate * (dt - open_from)
            self.t += dt
        # the scale reads every period; an object counts from the first reading after it lands
        period = p["scale_period_s"]
        drop = math.sqrt(2 * p["drop_height_m"] / G)
        reward, registered, last_reg = 0.0, 0, 0.0
        for x in self.leave:
            if math.isinf(x):
                continue
            reg = max(math.ceil((x + drop) / period - 1e-6) * period, period)
            if reg <= self.t:
                registered += 1
                last_reg = max(last_reg, reg)
                if reg > start_t:
                    reward += p["reward_time_unit_s"] / reg
        self.pos = action
        self.steps += 1
        emptied = registered == self.n
        truncated = self.steps >= self.max_actions and not emptied
        axis = int(np.argmax(np.abs(delta))) if d > 0 else -1
        info = {"duration_s": last_reg if emptied else self.t, "objects_out": registered, "success": emptied,
                "knot_opened": self.opened, "axis": axis, "truncated": truncated}
        return self.pos, reward, emptied, truncated, info

"""The MJX bag-shaking backend re-done on CPU MuJoCo (float64) with plain NumPy bookkeeping.

An independent reference for :mod:`hrljax.envs.bag_shake.mjx`: the same scene
(``bag_shake.xml``, the model definition is shared, nothing else) is stepped by
MuJoCo's C engine one physics step at a time, and the gripper's move, the knot (knot
paper Eqs. 13-17 as the ``knot`` module's docstring states them), the leaving hazard,
the scale and the reward of Eq. 7 are written again here, loop by loop, from the
docstrings, sharing no code with the JAX version. Tests compare the two step by step;
the benchmark times it as the one-bag-at-a-time CPU baseline.
"""

from __future__ import annotations

import math
from pathlib import Path

from hrljax.core.gl import choose_mujoco_gl

choose_mujoco_gl()  # before mujoco's first import (tests import this module first)
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from hrljax.reference.bag_shake_numpy import G  # noqa: E402
from hrljax.reference.bag_shake_numpy import position as grid_position  # noqa: E402  (the other reference's grid)

XML = Path(__file__).resolve().parents[1] / "envs" / "bag_shake" / "bag_shake.xml"


def trapezoid(distance, speed, accel):
    """(t_acc, t_cruise, peak speed) of a rest-to-rest move of ``distance`` metres."""
    if distance * accel >= speed * speed:
        return speed / accel, (distance - speed * speed / accel) / speed, speed
    t_acc = math.sqrt(distance / accel)
    return t_acc, 0.0, accel * t_acc


def along(tau, distance, speed, accel):
    """Distance covered and speed at time ``tau`` into the move (then at rest)."""
    t_acc, t_cruise, peak = trapezoid(distance, speed, accel)
    t_dec0 = t_acc + t_cruise
    t_end = t_dec0 + t_acc
    if tau <= t_acc:
        return 0.5 * accel * tau * tau, accel * tau
    if tau <= t_dec0:
        return 0.5 * accel * t_acc * t_acc + peak * (tau - t_acc), peak
    if tau <= t_end:
        left = t_end - tau
        return distance - 0.5 * accel * left * left, accel * left
    return distance, 0.0


def handle_excess(force, mu, alpha, theta, preload, psi):
    """Knot excess ``T - mu (F_z + N0)`` in newtons for the handles' force ``force``."""
    u = np.array([math.sin(psi), math.cos(psi), 0.0])
    v = np.array([math.cos(psi), -math.sin(psi), 0.0])
    fz = force[2]
    if fz > 0:
        side = abs(force @ u) + math.sin(theta) * abs(force @ v)
    else:
        fz, side = 0.0, 0.0
    # the two handles share the load for any sideways pull (knot.py: Eqs. 11-14)
    tension = fz / (2 * math.cos(alpha)) + side / (2 * math.sin(alpha))
    return tension - mu * (fz + preload)


class BagShakeMujocoReference:
    """One bag, stepped action by action like ``MjxBagShake.step``.

    ``p`` maps every dynamic bag-shaking setting to a float; ``friction``,
    ``knot_length_mm`` and ``thresholds`` are the episode's draws (no randomness here).
    """

    def __init__(self, p, friction, knot_length_mm, thresholds, substeps=48, iterations=2, ls_iterations=4):
        self.p = {k: float(v) for k, v in p.items()}
        self.mu, self.length_mm = float(friction), float(knot_length_mm)
        self.thresholds = np.asarray(thresholds, float)
        self.n = len(self.thresholds)
        self.substeps = int(substeps)
        m = mujoco.MjModel.from_xml_path(str(XML))
        if m.nbody - 3 != self.n:
            raise ValueError(f"the reference holds the shipped five objects, not {self.n}")
        m.opt.iterations, m.opt.ls_iterations = int(iterations), int(ls_iterations)
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
        self.m = m
        self._configure()
        self.d = mujoco.MjData(m)
        self.state, self.time = 0, 0.0
        self.slip, self.opened, self.open_s, self.hazard = 0.0, False, math.inf, 0.0
        self.leave = np.full(self.n, math.inf)
        self.reg = np.full(self.n, math.inf)
        self.impulse = np.zeros(self.n)
        self.reads, self.last_read = 0, 0.0

    def _body(self, name):
        return mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_BODY, name)

    def _dof(self, name):
        return self.m.jnt_dofadr[mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, name)]

    def _configure(self):
        m, p = self.m, self.p
        L, H = p["bag_length_m"], p["drop_height_m"]
        self.m_obj, self.m_bag = p["object_mass_g"] / 1000, p["bag_mass_g"] / 1000
        bag, grip = self._body("bag"), self._body("gripper")
        m.body_pos[grip] = [0, 0, H]
        m.body_mass[bag] = self.m_bag
        m.body_ipos[bag] = [0, 0, -L / 2]
        rod = self.m_bag * L * L / 12
        m.body_inertia[bag] = [rod, rod, 1e-3 * rod + 1e-9]
        self.obj_dofs = []
        for k in range(self.n):
            b = self._body(f"obj{k}")
            xy = np.array(m.body_pos[b][:2])  # the shipped file's places on the knot
            m.body_pos[b] = [xy[0], xy[1], H - L]
            m.body_mass[b] = self.m_obj
            m.body_inertia[b] = 0.4 * self.m_obj * 0.006**2
            # a body of slide joints only is "simple": the C engine takes its mass matrix
            # from the compiled dof_M0, not body_mass, so a changed mass must be written
            # there too (else it weighs the new mass with the old inertia)
            m.dof_M0[[self._dof(f"obj{k}_{a}") for a in "xyz"]] = self.m_obj
            eq = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"hold{k}")
            m.eq_data[eq, 0:3] = 0
            m.eq_data[eq, 3:6] = [xy[0], xy[1], -L]
            self.obj_dofs.append([self._dof(f"obj{k}_{a}") for a in "xyz"])
        self.obj_dofs = np.array(self.obj_dofs)
        self.grip_dofs = np.array([self._dof(f"grip_{a}") for a in "xyz"])
        load = self.n * self.m_obj
        inertia = self.m_bag * L * L / 3 + load * L * L
        omega = math.sqrt(G * (self.m_bag * L / 2 + load * L) / inertia)
        for a in "xy":
            m.dof_damping[self._dof(f"swing_{a}")] = 2 * p["swing_damping"] * inertia * omega
        w = 2 * math.pi * p["servo_hz"]
        mass = 1.0 + self.m_bag + load
        self.kp, self.kv = mass * w * w, 2 * mass * w
        m.actuator_gainprm[:, 0] = self.kp
        m.actuator_biasprm[:, 1] = -self.kp
        m.actuator_biasprm[:, 2] = -self.kv

    def step(self, action: int) -> float:
        """One action: the move to state ``action`` (or a hold if it is the current state)."""
        p = self.p
        start = grid_position(self.state) * p["spacing_mm"] / 1000
        delta = (grid_position(action) - grid_position(self.state)) * p["spacing_mm"] / 1000
        dist = float(np.linalg.norm(delta))
        direction = delta / dist if dist > 0 else np.zeros(3)
        speed, accel = p["speed_mm_s"] / 1000, p["accel_m_s2"]
        t_acc, t_cruise, _ = trapezoid(dist, speed, accel)
        total = 2 * t_acc + t_cruise + p["dwell_s"]
        h = total / self.substeps
        self.m.opt.timestep = h
        psi, alpha, theta = (math.radians(p[k]) for k in ("knot_axis_deg", "handle_angle_deg", "sector_angle_deg"))
        tau = p["relax_time_s"]
        reward = 0.0
        for k in range(self.substeps):
            s0, v0 = along(k * h, dist, speed, accel)
            _, v1 = along((k + 1) * h, dist, speed, accel)
            x_ref, v_ref, a_ref = start + s0 * direction, v0 * direction, (v1 - v0) / h * direction
            held = np.isinf(self.leave)
            m_ff = 1.0 + self.m_bag + self.m_obj * held.sum()
            self.d.ctrl[:] = x_ref + (self.kv * v_ref + m_ff * (a_ref + [0, 0, G])) / self.kp
            self.d.eq_active[:] = held
            mujoco.mj_step(self.m, self.d)
            t1 = self.time + h

            # the knot: the handles' force on the held objects, from their accelerations
            force = np.zeros(3)
            for j in range(self.n):
                if held[j]:
                    force += self.m_obj * (self.d.qacc[self.obj_dofs[j]] + [0, 0, G])
            excess = handle_excess(force, self.mu, alpha, theta, p["knot_preload_n"], psi) if held.any() else 0.0
            if not self.opened:
                s_inf = p["slip_mobility"] * max(excess, 0.0) * tau
                self.slip = s_inf + (self.slip - s_inf) * math.exp(-h / tau)
            opens = (not self.opened) and self.slip >= self.length_mm

            grip_acc = float(np.linalg.norm(self.d.qacc[self.grip_dofs]))
            if self.opened:
                self.hazard += p["eject_rate_hz"] * (1 + p["eject_gain"] * grip_acc / G) * h
            if opens:
                self.opened, self.open_s = True, t1
            for j in range(self.n):
                if held[j] and self.opened and self.thresholds[j] <= self.hazard:
                    self.leave[j] = t1

            # the scale
            for j in range(self.n):
                if not held[j]:
                    self.impulse[j] += self.d.qfrc_constraint[self.obj_dofs[j, 2]] * h
            due = math.floor(t1 / p["scale_period_s"] + 1e-4)
            if due > self.reads:
                t_read = due * p["scale_period_s"]
                mean = self.impulse / max(t1 - self.last_read, 1e-9)
                for j in range(self.n):
                    if math.isinf(self.reg[j]) and not held[j] and mean[j] >= 0.5 * self.m_obj * G:
                        self.reg[j] = t_read
                        reward += p["reward_time_unit_s"] / t_read
                self.impulse[:] = 0
                self.reads, self.last_read = due, t1
            self.time = t1
        self.state = action
        return reward

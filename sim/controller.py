"""The wrist controller: a PID on forces and torques, computed every physics step.

The paper drives its hand with "a PI controller, which computes every timestamp the required forces
and torques needed to be applied on the wrist". Here the position loop is

    F = m (wp^2 e + 2 zp wp (v_ref - v) + wp^2 / Ti * integral(e)) + m g z_hat

with ``e = p_ref - p`` (m), ``m`` the hand's mass, ``wp = 2 pi pos_frequency``; the orientation loop is
the same on the rotation vector ``e_r = rotvec(q_ref q^-1)`` (world frame, rad) scaled by the hand's
inertia. ``v_ref``/``w_ref`` are the target's velocity (feed-forward, from the interpolated target).
Both outputs are clipped to the configured limits and each integral term to its own force/torque
bound (anti-windup: pressing against the griddle never winds up a large push).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from sim.config import ControllerConfig
from sim.transforms import conjugate, multiply, to_rotvec


class WristController:
    """PID wrist controller for a body of ``mass`` (kg) and scalar ``inertia`` (kg m^2)."""

    def __init__(self, cfg: ControllerConfig, mass: float, inertia: float, gravity: float):
        self.cfg = cfg
        self.mass = mass
        self.inertia = inertia
        self.gravity = gravity
        wp = 2.0 * math.pi * cfg.pos_frequency
        wr = 2.0 * math.pi * cfg.rot_frequency
        self._kp, self._kd, self._ki = wp * wp, 2.0 * cfg.pos_damping * wp, wp * wp / cfg.pos_integral_time
        self._rkp, self._rkd, self._rki = wr * wr, 2.0 * cfg.rot_damping * wr, wr * wr / cfg.rot_integral_time
        self.reset()

    def reset(self) -> None:
        """Clear the integrals."""
        self._int_p = [0.0, 0.0, 0.0]
        self._int_r = [0.0, 0.0, 0.0]

    def compute(
        self,
        pos: Sequence[float],
        quat: Sequence[float],
        lin_vel: Sequence[float],
        ang_vel: Sequence[float],
        target_pos: Sequence[float],
        target_quat: Sequence[float],
        target_vel: Sequence[float],
        target_ang_vel: Sequence[float],
        dt: float,
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Force (3,) N and torque (3,) N m, world frame, to apply on the wrist this step.

        ``pos``/``quat``: the palm's pose (m, wxyz); ``lin_vel``/``ang_vel``: its velocity (m/s, rad/s);
        ``target_*``: the reference pose and its velocity; ``dt``: the step (s).
        """
        cfg = self.cfg
        m, inertia = self.mass, self.inertia
        # Plain float arithmetic (this runs every physics step; numpy on 3-vectors is slow).
        e = [float(target_pos[i] - pos[i]) for i in range(3)]
        lim_p = cfg.integral_force_limit / (m * self._ki)
        ip = self._int_p
        for i in range(3):
            ip[i] = min(lim_p, max(-lim_p, ip[i] + e[i] * dt))
        f = [
            m * (self._kp * e[i] + self._kd * float(target_vel[i] - lin_vel[i]) + self._ki * ip[i])
            for i in range(3)
        ]
        if cfg.gravity_compensation:
            f[2] += m * self.gravity
        n = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        if n > cfg.max_force:
            f = [v * cfg.max_force / n for v in f]
        er = to_rotvec(multiply(target_quat, conjugate(quat))).tolist()
        lim_r = cfg.integral_torque_limit / (inertia * self._rki)
        ir = self._int_r
        for i in range(3):
            ir[i] = min(lim_r, max(-lim_r, ir[i] + er[i] * dt))
        tq = [
            inertia
            * (self._rkp * er[i] + self._rkd * float(target_ang_vel[i] - ang_vel[i]) + self._rki * ir[i])
            for i in range(3)
        ]
        n = math.sqrt(tq[0] * tq[0] + tq[1] * tq[1] + tq[2] * tq[2])
        if n > cfg.max_torque:
            tq = [v * cfg.max_torque / n for v in tq]
        return (f[0], f[1], f[2]), (tq[0], tq[1], tq[2])

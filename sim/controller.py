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
from sim.transforms import rotvec_between


class WristController:
    """PID wrist controller for a body of ``mass`` (kg) and scalar ``inertia`` (kg m^2)."""

    def __init__(self, cfg: ControllerConfig, mass: float, inertia: float, gravity: float):
        self.cfg = cfg
        self.mass = mass
        self.inertia = inertia
        self.gravity = gravity
        wp = 2.0 * math.pi * cfg.pos_frequency
        wr = 2.0 * math.pi * cfg.rot_frequency
        self._gains_p = (wp * wp, 2.0 * cfg.pos_damping * wp, wp * wp / cfg.pos_integral_time)
        self._gains_r = (wr * wr, 2.0 * cfg.rot_damping * wr, wr * wr / cfg.rot_integral_time)
        # Integral bounds (m s, rad s): the integral term's force / torque at its configured limit.
        self._lim_p = cfg.integral_force_limit / (mass * self._gains_p[2])
        self._lim_r = cfg.integral_torque_limit / (inertia * self._gains_r[2])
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
        m = self.mass
        e = [target_pos[i] - pos[i] for i in range(3)]
        f = _pid(e, target_vel, lin_vel, self._int_p, self._gains_p, m, self._lim_p, dt)
        if cfg.gravity_compensation:
            f[2] += m * self.gravity
        er = rotvec_between(target_quat, quat)
        tq = _pid(er, target_ang_vel, ang_vel, self._int_r, self._gains_r, self.inertia, self._lim_r, dt)
        return _clip_norm(f, cfg.max_force), _clip_norm(tq, cfg.max_torque)


def _pid(
    error: list[float],
    target_rate: Sequence[float],
    rate: Sequence[float],
    integral: list[float],
    gains: tuple[float, float, float],
    scale: float,
    integral_limit: float,
    dt: float,
) -> list[float]:
    """``scale * (kp e + kd (target_rate - rate) + ki integral(e))`` per axis of 3, on plain floats
    (this runs every physics step; numpy on 3-vectors is slow); ``integral`` is advanced by
    ``e dt`` in place and held within +-``integral_limit``."""
    kp, kd, ki = gains
    out = []
    for i in range(3):
        ei = error[i]
        integral[i] = min(integral_limit, max(-integral_limit, integral[i] + ei * dt))
        out.append(scale * (kp * ei + kd * (target_rate[i] - rate[i]) + ki * integral[i]))
    return out


def _clip_norm(v: list[float], limit: float) -> tuple[float, float, float]:
    """``v`` (3,) scaled down to length ``limit`` when longer."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n > limit:
        return (v[0] * limit / n, v[1] * limit / n, v[2] * limit / n)
    return (v[0], v[1], v[2])

"""Wrist tracking error of the PID hand: static, and following a target moving at 0.5 m/s.

The free hand (grip open, nothing held) in the flip kitchen. Static: a fixed pose with a tilted
orientation, error averaged over the last second of three. Moving: the target runs along a 0.35 m
straight line at 0.5 m/s while turning at 1 rad/s about z, commands at 60 Hz; the error is measured at
each command's end against that command's target, skipping the first 0.2 s of the ramp.
Also with the spatula held (its 0.13 kg load carried by the integral term).

    python benchmarks/sim_tracking.py
"""

from __future__ import annotations

import numpy as np

from sim.config import KitchenConfig, PhaseSelect
from sim.kitchen import Command, Kitchen
from sim.motions import interpolate, spatula_grasp_keys
from sim.transforms import angle_between, from_axis_angle, from_euler, multiply


def errors(kitchen: Kitchen, commands: list[Command], skip: int) -> tuple[np.ndarray, np.ndarray]:
    pos, ang = [], []
    for i, c in enumerate(commands):
        s = kitchen.step(c).state
        if i >= skip:
            pos.append(np.linalg.norm(s.hand_pos - s.target_pos))
            ang.append(np.degrees(angle_between(s.hand_quat, s.target_quat)))
    return np.array(pos), np.array(ang)


def run(held: bool) -> None:
    cfg = KitchenConfig(phase=PhaseSelect.FLIP)
    kitchen = Kitchen(cfg)
    st = kitchen.reset(0)
    grip = 0.0
    q0 = from_euler(0.3, -0.2, 0.5)
    if held:
        kitchen.run(interpolate(spatula_grasp_keys(cfg, st.hand_pos), cfg.command_dt))
        st = kitchen.state
        grip, q0 = 1.0, st.hand_quat
    dt = cfg.command_dt
    p0 = np.array([-0.2, 0.0, 0.22])
    static = [Command(p0, q0, grip)] * 180
    pe, ae = errors(kitchen, static, skip=120)
    n = round(0.35 / 0.5 / dt)
    moving = [
        Command(
            p0 + np.array([0.5 * i * dt, 0.0, 0.0]),
            multiply(from_axis_angle((0, 0, 1), 1.0 * i * dt), q0),
            grip,
        )
        for i in range(1, n + 1)
    ]
    me, mae = errors(kitchen, moving, skip=int(0.2 / dt))
    label = "holding the spatula" if held else "free hand"
    print(f"{label}:")
    print(f"  static      position error mean {1e3 * pe.mean():7.3f} mm  max {1e3 * pe.max():7.3f} mm")
    print(f"              angle error    mean {ae.mean():7.3f} deg max {ae.max():7.3f} deg")
    print(f"  0.5 m/s     position error mean {1e3 * me.mean():7.3f} mm  max {1e3 * me.max():7.3f} mm")
    print(f"  (1 rad/s)   angle error    mean {mae.mean():7.3f} deg max {mae.max():7.3f} deg")
    kitchen.close()


if __name__ == "__main__":
    run(held=False)
    run(held=True)

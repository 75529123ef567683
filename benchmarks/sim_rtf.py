"""Real-time factor of the kitchen (simulated seconds per wall second, one process, one core).

Flip only (no fluid): five scripted flips over the outcome map's range, the full Kitchen.step path
(controller, grasp, events, state). Pour: the kitchen with the SPH batter at the game's resolution
(the fluid preset's spacing) in its cup, stepped for ``--pour-seconds`` with the full coupling (cup
boundary, wrench back, counts); the fluid's cost per step barely depends on whether the cup tilts.

    python benchmarks/sim_rtf.py            # both
    python benchmarks/sim_rtf.py --flip     # flip only
"""

from __future__ import annotations

import argparse
import math
import time

from sim.config import KitchenConfig, PhaseSelect
from sim.kitchen import Command, Kitchen
from sim.motions import play_flip


def flip_rtf() -> None:
    kitchen = Kitchen(KitchenConfig(phase=PhaseSelect.FLIP))
    play_flip(kitchen, math.radians(4), 0.3)  # warm up
    sim_t, t0 = 0.0, time.perf_counter()
    for angle, speed in [(4, 0.3), (30, 0.1), (12, 3.0), (8, 1.0), (16, 0.3)]:
        play_flip(kitchen, math.radians(angle), speed)
        sim_t += kitchen.t
    wall = time.perf_counter() - t0
    print(f"flip only: {sim_t:.1f} s simulated in {wall:.2f} s wall -> real-time factor {sim_t / wall:.1f}")
    kitchen.close()


def pour_rtf(seconds: float) -> None:
    kitchen = Kitchen(KitchenConfig(phase=PhaseSelect.POUR))
    st = kitchen.reset(0)
    cmd = Command(st.hand_pos, st.hand_quat, 0.0)
    kitchen.hold(0.25, cmd)  # compile the fluid kernels
    t0, s0 = time.perf_counter(), kitchen.t
    kitchen.hold(seconds, cmd)
    wall = time.perf_counter() - t0
    sim_t = kitchen.t - s0
    n = kitchen.batter.world.num_particles
    print(
        f"pour: {n} particles (spacing {1e3 * kitchen.batter.spacing:.1f} mm), {sim_t:.2f} s simulated in "
        f"{wall:.2f} s wall -> real-time factor {sim_t / wall:.3f}"
    )
    kitchen.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flip", action="store_true", help="only the flip")
    ap.add_argument("--pour", action="store_true", help="only the pour")
    ap.add_argument("--pour-seconds", type=float, default=0.5)
    args = ap.parse_args()
    both = not (args.flip or args.pour)
    if args.flip or both:
        flip_rtf()
    if args.pour or both:
        pour_rtf(args.pour_seconds)


if __name__ == "__main__":
    main()

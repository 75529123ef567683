"""Real-time factor of the kitchen (simulated seconds per wall second, one process, one core).

Flip only (no fluid): five scripted flips over the outcome map's range, the full Kitchen.step path
(controller, grasp, events, state). Pour: one scripted pour (take the cup, carry, tilt, set upright,
cook) with the SPH batter at the game's resolution (the fluid preset's spacing), full coupling;
the batter sleeps only while the cup rests untouched.

    python benchmarks/sim_rtf.py            # both
    python benchmarks/sim_rtf.py --flip     # flip only
"""

from __future__ import annotations

import argparse
import math
import time

from sim.config import KitchenConfig, PhaseSelect
from sim.kitchen import Kitchen
from sim.motions import CUP_GRASP_QUAT, play_flip, play_pour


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


def pour_rtf() -> None:
    cup = KitchenConfig().cup
    start = (cup.position[0] - 0.03, cup.position[1] - 0.11, 0.17)
    cfg = KitchenConfig(phase=PhaseSelect.POUR, hand_start=start, hand_start_quat=tuple(CUP_GRASP_QUAT))
    kitchen = Kitchen(cfg)
    t0 = time.perf_counter()
    (result,) = play_pour(kitchen, (0.0, 0.0), 0.1, cook_wait=3.0, tilt_time=0.9, hold=1.0)
    wall = time.perf_counter() - t0
    b = kitchen.batter
    steps = round(kitchen.t / cfg.command_dt)
    awake = steps - b.sleeping_steps
    print(
        f"pour: {b.initial_particles} particles (spacing {1e3 * b.spacing:.1f} mm), a scripted pour of "
        f"{kitchen.t:.1f} s simulated in {wall:.1f} s wall -> real-time factor {kitchen.t / wall:.3f} "
        f"(fluid awake {awake} of {steps} commands; outcome {result.outcome.value})"
    )
    kitchen.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flip", action="store_true", help="only the flip")
    ap.add_argument("--pour", action="store_true", help="only the pour")
    args = ap.parse_args()
    both = not (args.flip or args.pour)
    if args.flip or both:
        flip_rtf()
    if args.pour or both:
        pour_rtf()


if __name__ == "__main__":
    main()

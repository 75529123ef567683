"""Outcome map of the flip: sweep blade angle x slide speed, print the judged outcome of each cell.

The same scripted motion (sim.motions.flip_keys) is played for every cell; only the blade's angle to
the griddle during the slide and the slide's speed change. The physics decides each outcome.

    python benchmarks/sim_outcome_map.py                      # the default 8 x 7 grid
    python benchmarks/sim_outcome_map.py --angles 0 5 10 --speeds 0.1 0.3
"""

from __future__ import annotations

import argparse
import math
import time

from sim.config import KitchenConfig, PhaseSelect
from sim.kitchen import Kitchen
from sim.motions import play_flip

SHORT = {
    "ok": "OK",
    "pushed_off": "push",
    "fell_off": "fell",
    "not_turned": "not",
    "spatula_dropped": "drop",
    "aborted": "ABRT",
    "not_attempted": "-",
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--angles", type=float, nargs="+", default=[0, 4, 8, 12, 16, 20, 25, 30], help="deg")
    ap.add_argument(
        "--speeds", type=float, nargs="+", default=[0.1, 0.3, 0.6, 1.0, 2.0, 3.0, 4.0], help="m/s"
    )
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    kitchen = Kitchen(KitchenConfig(phase=PhaseSelect.FLIP))
    t0 = time.perf_counter()
    rows = []
    for angle in args.angles:
        row = []
        for speed in args.speeds:
            (result,) = play_flip(kitchen, math.radians(angle), speed, seed=args.seed)
            key = result.failure.value if result.failure is not None else result.outcome.value
            row.append(SHORT.get(key, key))
        rows.append(row)
    kitchen.close()
    print("flip outcome by blade angle (rows, deg) and slide speed (columns, m/s)")
    print("angle \\ speed " + "".join(f"{s:>7.2f}" for s in args.speeds))
    for angle, row in zip(args.angles, rows, strict=True):
        print(f"{angle:>13.1f} " + "".join(f"{c:>7}" for c in row))
    print("OK flipped; push pushed off before a lift; fell fell off after a lift; not not turned over")
    print(f"({len(args.angles) * len(args.speeds)} episodes in {time.perf_counter() - t0:.1f} s wall)")


if __name__ == "__main__":
    main()

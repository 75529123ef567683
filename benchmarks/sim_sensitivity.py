"""How much a flip's outcome turns on timing: replay scripted flips with a one-tick delay or a small
offset after the grasp and count how often the physics judges them otherwise.

Each scripted flip (``sim.players.session.scripted_commands``: closed loop, as the player played it)
is replayed open loop three times on one kitchen: as recorded, with one command repeated (a tick of
delay) 1.5 s after the spatula is in the hand, and with every command from then on shifted by
``--offset`` m along y. A chaotic flip would change its outcome under either; a robust one keeps it.

    python benchmarks/sim_sensitivity.py                       # 16 steady flips
    python benchmarks/sim_sensitivity.py --style careful --episodes 30 --offset 0.001
"""

from __future__ import annotations

import argparse
import collections
import time

from sim.config import default_config
from sim.episode import HeldObject
from sim.kitchen import Command, Kitchen
from sim.players.session import scripted_commands

AFTER_GRASP_S = 1.5
"""Seconds after the spatula is first held at which the perturbations start."""


def play(kitchen: Kitchen, seed: int, commands: list[Command]) -> tuple[str, int | None]:
    """Replay ``commands`` from a reset of ``seed``; the judged flip (``ok`` or the failure kind) and
    the index of the first command at which the spatula was held (None if never)."""
    kitchen.reset(seed)
    results = kitchen.run(commands)
    held_at = next((i for i, r in enumerate(results) if r.state.held is HeldObject.SPATULA), None)
    if not kitchen.done:
        kitchen.hold(1.0)
    (judged,) = kitchen.judge()
    return (judged.failure.value if judged.failure else judged.outcome.value), held_at


def shifted(command: Command, dy: float) -> Command:
    """``command`` with its target moved ``dy`` m along y."""
    x, y, z = command.position
    return Command((x, y + dy, z), command.quat, command.grip, command.fingers)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--style", default="steady")
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--seed", type=int, default=2000, help="first episode seed")
    ap.add_argument("--offset", type=float, default=5e-4, help="m, shift of the commands along y")
    args = ap.parse_args()
    cfg = default_config("flip")
    kitchen = Kitchen(cfg)
    outcomes: collections.Counter[str] = collections.Counter()
    delay_changed = offset_changed = 0
    t0 = time.perf_counter()
    for seed in range(args.seed, args.seed + args.episodes):
        kitchen_seed, commands = scripted_commands("flip", args.style, seed, cfg)
        base, held_at = play(kitchen, kitchen_seed, commands)
        start = (held_at or 0) + round(AFTER_GRASP_S / cfg.command_dt)
        delayed, _ = play(kitchen, kitchen_seed, [*commands[:start], commands[start], *commands[start:]])
        moved, _ = play(
            kitchen, kitchen_seed, commands[:start] + [shifted(c, args.offset) for c in commands[start:]]
        )
        outcomes[base] += 1
        delay_changed += delayed != base
        offset_changed += moved != base
        print(f"seed {seed}: {base:<15} delayed {delayed:<15} offset {moved}", flush=True)
    kitchen.close()
    n = args.episodes
    print(f"{args.style} flips: {dict(outcomes)}")
    print(
        f"outcome changed by a one-tick delay: {delay_changed}/{n}; by a {1e3 * args.offset:.1f} mm offset: {offset_changed}/{n}"
    )
    print(f"({3 * n} episodes in {time.perf_counter() - t0:.1f} s wall)")


if __name__ == "__main__":
    main()

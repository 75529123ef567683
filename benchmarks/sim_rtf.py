"""Real-time factor of the kitchen (simulated seconds per second of wall-clock or CPU time).

Flip only (no fluid): five scripted flips over the outcome map's range, the full Kitchen.step path
(controller, grasp, events, state). Pour: one scripted pour (take the cup, carry, tilt, set upright,
cook) with the SPH batter at the game's resolution (BatterConfig), full coupling; the batter sleeps
only while the cup rests untouched. Each pour runs in its own process with a controlled number of
fluid threads (one by default: a game server runs one session per core).

    python benchmarks/sim_rtf.py                          # both
    python benchmarks/sim_rtf.py --flip                   # flip only
    python benchmarks/sim_rtf.py --flip --baseline DIR    # also the same flips on an older tree
    python benchmarks/sim_rtf.py --pour --sessions 2      # two pours at once, as two game sessions
    python benchmarks/sim_rtf.py --pour --baseline DIR    # also the same pour on an older tree (before/after)
    python benchmarks/sim_rtf.py --pour --repeat 1        # one pour (default: three, and their range)

A baseline tree is a copy of the package's sources, e.g. ``git archive <commit> fluid sim | tar -x -C DIR``
(the flip needs only ``sim``). With a baseline the flips run in two processes per round, the
baseline's and this tree's in turn, for ``--repeat`` rounds, and the best run of each by CPU time is
compared (the machine is shared: CPU time is the steadier number, the best run the least disturbed).
Reported per pour: wall and CPU real-time factors, the setup time (kitchen creation and a first
reset; this tree compiles the fluid's kernels there, older ones in the pour's first step), and the
machine's load average (the machine is shared: rerun before trusting a ratio). Not a test.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable

from sim.config import KitchenConfig, PhaseSelect
from sim.kitchen import Kitchen
from sim.motions import CUP_GRASP_QUAT, play_flip, play_pour

FLIPS = [(4, 0.3), (30, 0.1), (12, 3.0), (8, 1.0), (16, 0.3)]
"""(blade angle deg, slide speed m/s) of the timed flips, over the outcome map's range."""


def flip_worker() -> dict:
    """The timed flips in this process; returns simulated time (s), wall and CPU time (s)."""
    kitchen = Kitchen(KitchenConfig(phase=PhaseSelect.FLIP))
    play_flip(kitchen, math.radians(4), 0.3)  # warm up
    sim_t, t0, c0 = 0.0, time.perf_counter(), time.process_time()
    for angle, speed in FLIPS:
        play_flip(kitchen, math.radians(angle), speed)
        sim_t += kitchen.t
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    kitchen.close()
    return {"sim": sim_t, "wall": wall, "cpu": cpu, "load": os.getloadavg()[0]}


def _flip_row(name: str, r: dict) -> str:
    if "error" in r:
        return f"| {name:<22} | failed: {r['error'][:90]}"
    return (
        f"| {name:<22} | {r['sim']:>5.1f} | {r['sim'] / r['wall']:>8.1f} | {r['sim'] / r['cpu']:>7.1f} | "
        f"{r['load']:>4.1f} |"
    )


BEFORE, AFTER = "before (baseline tree)", "after (this tree)"
"""Row names of a baseline tree's runs and this tree's."""


def _interleaved(
    repeat: int,
    trees: list[tuple[str, str | None]],
    start: Callable[[str | None], subprocess.Popen],
    row: Callable[[str, dict], str],
) -> dict[str, list[dict]]:
    """``repeat`` rounds of one run per (row name, tree), the trees in turn so that a burst of load
    on the shared machine hits each alike; prints every run's row and returns each name's finished
    runs (``start(tree)`` starts one, ``row`` formats it)."""
    runs: dict[str, list[dict]] = {name: [] for name, _ in trees}
    for _ in range(repeat):
        for name, tree in trees:
            r = _collect(start(tree))
            print(row(name, r), flush=True)
            if "error" not in r:
                runs[name].append(r)
    return runs


def flip_rtf(baseline: str | None, repeat: int) -> None:
    """Print the flips' real-time factors (wall and CPU), with a baseline tree's when given."""
    if baseline is None:
        r = flip_worker()
        print(
            f"flip only: {r['sim']:.1f} s simulated in {r['wall']:.2f} s wall, {r['cpu']:.2f} s CPU -> "
            f"real-time factor {r['sim'] / r['wall']:.1f} (wall), {r['sim'] / r['cpu']:.1f} (cpu)"
        )
        return
    print(f"# flip only, one process per run; machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
    print("| run                    | sim s | RTF wall | RTF cpu | load |")
    print("|------------------------|-------|----------|---------|------|")
    trees = [(BEFORE, baseline), (AFTER, None)]
    runs = _interleaved(repeat, trees, lambda tree: _start(1, tree, None, "--flip-worker"), _flip_row)
    if runs[BEFORE] and runs[AFTER]:
        b, a = (max(runs[k], key=lambda r: r["sim"] / r["cpu"]) for k in (BEFORE, AFTER))  # best by CPU
        print(
            f"best of {repeat}: before {b['sim'] / b['cpu']:.1f}, after {a['sim'] / a['cpu']:.1f} (cpu); "
            f"ratio after/before x{(a['sim'] / a['cpu']) / (b['sim'] / b['cpu']):.2f} (cpu), "
            f"x{(a['sim'] / a['wall']) / (b['sim'] / b['wall']):.2f} (wall)"
        )


def pour_worker() -> dict:
    """One scripted pour in this process; returns its measurements."""
    cup = KitchenConfig().cup
    start = (cup.position[0] - 0.03, cup.position[1] - 0.11, 0.17)
    cfg = KitchenConfig(phase=PhaseSelect.POUR, hand_start=start, hand_start_quat=tuple(CUP_GRASP_QUAT))
    t0 = time.perf_counter()
    kitchen = Kitchen(cfg)
    kitchen.reset(0)  # builds the batter (this tree: compiles its kernels; the pour's reset reuses it)
    setup = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), time.process_time()
    (result,) = play_pour(kitchen, (0.0, 0.0), 0.1, cook_wait=3.0, tilt_time=0.9, hold=1.0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    b = kitchen.batter
    steps = round(kitchen.t / cfg.command_dt)
    import fluid.backend

    out = {
        "particles": b.initial_particles,
        "spacing": b.spacing,
        "sim": kitchen.t,
        "wall": wall,
        "cpu": cpu,
        "setup": setup,
        "awake": steps - b.sleeping_steps,
        "steps": steps,
        "outcome": result.outcome.value,
        "threads": fluid.backend.num_threads(),
        "load": os.getloadavg()[0],
    }
    kitchen.close()
    return out


def _start(threads: int, tree: str | None, core: int | None, worker: str = "--worker") -> subprocess.Popen:
    env = dict(os.environ, PANCAKE_FLUID_THREADS=str(threads), OMP_NUM_THREADS=str(threads))
    if tree is not None:  # the older tree's packages come first on the path
        env["PYTHONPATH"] = os.path.abspath(tree) + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [sys.executable, os.path.abspath(__file__), worker]
    if core is not None:
        cmd = ["taskset", "-c", str(core), *cmd]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _collect(p: subprocess.Popen) -> dict:
    out, err = p.communicate()
    for line in reversed(out.splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    return {"error": f"exit {p.returncode}: {' | '.join(err.strip().splitlines()[-3:])}"}


def _row(name: str, r: dict) -> str:
    if "error" in r:
        return f"| {name:<26} | failed: {r['error'][:90]}"
    return (
        f"| {name:<26} | {r['particles']:>5} | {1e3 * r['spacing']:>4.1f} | {r['sim']:>5.1f} | "
        f"{r['sim'] / r['wall']:>7.3f} | {r['sim'] / r['cpu']:>6.3f} | {r['setup']:>5.1f} | "
        f"{r['awake']:>4}/{r['steps']:<4} | {r['outcome']:<6} | {r['threads']:>3} | {r['load']:>4.1f} |"
    )


def pour_rtf(sessions: int, threads: int, baseline: str | None, pin: bool, repeat: int) -> None:
    """Print the pour's real-time factors: ``repeat`` runs of this tree (and of a baseline tree, in
    turn), then ``sessions`` pours at once when more than one."""
    print(f"# pour, one process per run; machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
    print(
        "| run                        |     n | mm   | sim s | RTF wall | RTF cpu | setup | awake     "
        "| result | thr | load |"
    )
    print(
        "|----------------------------|-------|------|-------|----------|---------|-------|-----------"
        "|--------|-----|------|"
    )
    trees = ([(BEFORE, baseline)] if baseline is not None else []) + [(AFTER, None)]
    runs = _interleaved(repeat, trees, lambda tree: _start(threads, tree, None), _row)
    # each tree's best run by wall time
    rows = {name: max(r, key=lambda r: r["sim"] / r["wall"]) for name, r in runs.items() if r}
    if repeat > 1 and runs[AFTER]:
        rtf = sorted(r["sim"] / r["wall"] for r in runs[AFTER])
        print(
            f"this tree, {len(rtf)} runs: real-time factor {rtf[0]:.3f} to {rtf[-1]:.3f} (wall), "
            f"median {statistics.median(rtf):.3f}"
            + ("; the ratio below takes each tree's best run" if baseline else "")
        )
    if sessions > 1:
        procs = [_start(threads, None, k % (os.cpu_count() or 1) if pin else None) for k in range(sessions)]
        for k, p in enumerate(procs):
            print(_row(f"session {k + 1} of {sessions} at once", _collect(p)), flush=True)
    if BEFORE in rows and AFTER in rows:
        b, a = rows[BEFORE], rows[AFTER]
        print(
            f"ratio after/before: real-time factor x{(a['sim'] / a['wall']) / (b['sim'] / b['wall']):.1f} "
            f"(wall), x{(a['sim'] / a['cpu']) / (b['sim'] / b['cpu']):.1f} (cpu)"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flip", action="store_true", help="only the flip")
    ap.add_argument("--pour", action="store_true", help="only the pour")
    ap.add_argument("--sessions", type=int, default=1, help="also run this many pours at once")
    ap.add_argument("--threads", type=int, default=1, help="fluid threads per pour")
    ap.add_argument("--baseline", help="a tree with older fluid/ and sim/ packages to compare against")
    ap.add_argument(
        "--repeat", type=int, default=3,
        help="flip runs per tree with --baseline; pour runs per tree (each printed, then their range)",
    )  # fmt: skip
    ap.add_argument("--pin", action="store_true", help="pin concurrent sessions to one core each (taskset)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--flip-worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error(f"--repeat: at least 1, got {args.repeat}")
    if args.worker:
        print(json.dumps(pour_worker()))
        return
    if args.flip_worker:
        print(json.dumps(flip_worker()))
        return
    both = not (args.flip or args.pour)
    if args.flip or both:
        flip_rtf(args.baseline, args.repeat)
    if args.pour or both:
        pour_rtf(args.sessions, args.threads, args.baseline, args.pin, args.repeat)


if __name__ == "__main__":
    main()

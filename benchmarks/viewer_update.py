"""Viewer benchmark: what ``SessionViewer.update`` costs per call and what it sends to one browser.

    python benchmarks/viewer_update.py                 # 300 updates per scene
    python benchmarks/viewer_update.py --updates 600

Scenes: the flip kitchen (17 moving links, no batter); the same with 1,000 batter particles that move
every update (a stand-in batter object: the viewer reads only ``positions()`` and ``spacing``); and
the real pour kitchen (its SPH batter, ~750 particles, stepping). In each the hand sweeps a circle
(radius 5 cm, one turn per 4 s) so every update has links to move and a path to extend. The kitchen
steps two 60 Hz commands per update and updates are paced at 30 Hz, as in a session; only ``update``
is timed. One WebSocket client (viser's subprotocol) counts the bytes it receives.

Reported: wall ms per update (median, p95); CPU ms per update (the caller's thread in ``update`` and
viser's threads, read from their CPU clocks), and its share of one core; bytes per update and KB/s to
one client; each scene's ratio to the flip scene. Timings on a shared machine are noisy:
rerun before trusting a ratio. Not a test.
"""

from __future__ import annotations

import argparse
import math
import threading
import time

import numpy as np
import viser
from websockets.sync.client import connect

from server.viewer import SessionViewer
from sim.config import default_config
from sim.kitchen import Command, Kitchen

UPDATE_HZ = 30.0
COMMANDS_PER_UPDATE = 2  # 60 Hz commands
SUBPROTOCOL = f"viser-v{viser.__version__}"


class MovingBatter:
    """``n`` particles in a blob over the griddle that drift every call (what the viewer reads of a batter)."""

    spacing = 0.004

    def __init__(self, n: int, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.points = self.rng.normal(0.0, 0.02, (n, 3)) + np.array([0.0, 0.0, 0.03])

    def positions(self) -> np.ndarray:
        self.points += self.rng.normal(0.0, 0.001, self.points.shape)
        return self.points.copy()


class WithBatter:
    """The kitchen as the viewer sees it, with ``batter`` in place of its own (the kitchen steps as is)."""

    def __init__(self, kitchen: Kitchen, batter: MovingBatter):
        self._kitchen, self.batter = kitchen, batter

    def __getattr__(self, name: str):
        return getattr(self._kitchen, name)


class ByteCounter(threading.Thread):
    """A viewer client that counts the bytes of every frame it receives."""

    def __init__(self, port: int):
        super().__init__(daemon=True)
        self.ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], max_size=None)
        self.bytes = 0
        self.frames = 0
        self.last = time.monotonic()
        self.stop = False

    def run(self) -> None:
        while not self.stop:
            try:
                frame = self.ws.recv(timeout=0.1)
            except TimeoutError:
                continue
            except Exception:
                return
            self.bytes += len(frame)
            self.frames += 1
            self.last = time.monotonic()

    def quiet(self, seconds: float = 0.5, limit: float = 10.0) -> None:
        """Wait until nothing has arrived for ``seconds``."""
        deadline = time.monotonic() + limit
        while time.monotonic() - self.last < seconds and time.monotonic() < deadline:
            time.sleep(0.05)

    def close(self) -> None:
        self.stop = True
        self.join()
        self.ws.close()


def run_scene(phase: str, updates: int, particles: int | None) -> dict:
    """Step ``phase``'s kitchen for ``updates`` frames at 30 Hz, shown in a viewer with one client."""
    kitchen = Kitchen(default_config(phase))
    state = kitchen.reset(0)
    shown = kitchen if particles is None else WithBatter(kitchen, MovingBatter(particles))
    before = set(threading.enumerate())
    viewer = SessionViewer(shown)
    # viser's own threads (its event loop sends the frames): their CPU is the viewer's too.
    clocks = [time.pthread_getcpuclockid(t.ident) for t in set(threading.enumerate()) - before]
    counter = ByteCounter(viewer.port)
    counter.start()
    counter.quiet()
    scene_bytes = counter.bytes
    centre = state.hand_pos.copy()
    wall, cpu = [], 0.0
    viser_cpu = sum(time.clock_gettime(c) for c in clocks)
    tick = time.perf_counter()
    try:
        for i in range(updates):
            # Paced at 30 Hz: viser drops a queued update that a newer one of the same node replaces,
            # so unpaced updates would under-count what a browser really receives.
            tick += 1.0 / UPDATE_HZ
            time.sleep(max(0.0, tick - time.perf_counter()))
            for j in range(COMMANDS_PER_UPDATE):
                angle = 2 * math.pi * (i * COMMANDS_PER_UPDATE + j) / (4.0 * 60.0)
                target = centre + 0.05 * np.array([math.cos(angle) - 1.0, math.sin(angle), 0.0])
                result = kitchen.step(Command(position=target, quat=state.hand_quat))
                if result.done:
                    raise RuntimeError(
                        f"the {phase} episode ended early: {result.state.abort_reason or 'time up'}"
                    )
                state = result.state
            start, start_cpu = time.perf_counter(), time.thread_time()
            viewer.update(shown, state)
            wall.append(time.perf_counter() - start)
            cpu += time.thread_time() - start_cpu
        counter.quiet()
        viser_cpu = sum(time.clock_gettime(c) for c in clocks) - viser_cpu
        streamed = counter.bytes - scene_bytes
        n_particles = 0 if shown.batter is None else len(shown.batter.positions())
    finally:
        counter.close()
        viewer.close()
        kitchen.close()
    ms = 1e3 * np.array(wall)
    return {
        "particles": n_particles,
        "median_ms": float(np.median(ms)),
        "p95_ms": float(np.percentile(ms, 95)),
        "cpu_ms": 1e3 * (cpu + viser_cpu) / updates,
        "scene_kb": scene_bytes / 1e3,
        "bytes_per_update": streamed / updates,
        "kb_per_s": streamed / updates * UPDATE_HZ / 1e3,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--updates", type=int, default=300, help="viewer updates per scene")
    args = parser.parse_args()
    scenes = [
        ("flip", "flip", None),
        ("flip + 1,000 moving particles", "flip", 1000),
        ("pour (SPH batter)", "pour", None),
    ]
    rows = [(name, run_scene(phase, args.updates, particles)) for name, phase, particles in scenes]
    base = rows[0][1]
    print(f"\nSessionViewer.update, {args.updates} updates per scene at {UPDATE_HZ:.0f} Hz, one client\n")
    header = (
        f"{'scene':30} {'particles':>9} {'wall ms':>7} {'p95 ms':>7} {'CPU ms':>6} {'core':>6} "
        f"{'x flip':>6} {'scene KB':>8} {'B/update':>8} {'KB/s':>6} {'x flip':>6}"
    )
    print(header)
    print("-" * len(header))
    for name, r in rows:
        print(
            f"{name:30} {r['particles']:9d} {r['median_ms']:7.2f} {r['p95_ms']:7.2f} {r['cpu_ms']:6.2f} "
            f"{r['cpu_ms'] * UPDATE_HZ / 1e3:6.1%} {r['cpu_ms'] / base['cpu_ms']:6.2f} {r['scene_kb']:8.1f} "
            f"{r['bytes_per_update']:8.0f} {r['kb_per_s']:6.1f} {r['kb_per_s'] / base['kb_per_s']:6.2f}"
        )
    print(
        "\nwall ms: median time in update() (includes waits for viser's sending thread); CPU ms: the"
        "\ncaller's CPU in update() plus viser's threads' CPU, per update; core: that as a share of one"
        "\ncore at 30 Hz; scene KB: the initial replay to a new client"
    )


if __name__ == "__main__":
    main()

"""Viewer latency: from a pose sent by a player to the hand's move seen by a viewer client, on the real
``pancake serve`` over loopback, the viewer's WebSocket through the app's port (the proxy).

    nice -n 10 python benchmarks/viewer_latency.py
    nice -n 10 python benchmarks/viewer_latency.py --trials 100

The hand rests; a controller sends one pose 5 cm above (then below) it; the clock runs from that send
until (a) a spectator's ``state`` message and (b) the viewer's ``/kitchen/hand/palm`` pose first
show the palm moved by more than 1 mm. Both include the physics' own lag (the wrist controller needs
a few steps to move the palm 1 mm) and the 30 Hz sampling of state and viewer updates; (b) - (a) is
what the viewer path adds (viser's send window, the proxy hop, decoding). Goal (the issue): p99 <= 50 ms.
The machine's load average is printed, since it is shared. Not a test.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
import websockets

from server.protocol import PROTOCOL_VERSION
from server.viewer.wire import SUBPROTOCOL, decode_frame

STEP = 0.05
"""m, the pose's jump above or below the resting hand."""
MOVED = 0.001
"""m the palm must move for the move to count as seen."""
SETTLE_S = 0.8
"""s between trials (the hand comes to rest)."""
PALM = "/kitchen/hand/palm"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(data_dir: str) -> tuple[subprocess.Popen, str]:
    port = free_port()
    env = {
        **os.environ,
        "PANCAKE_DATA_DIR": data_dir,
        "PANCAKE_VIEWER_ENABLED": "1",
        "PANCAKE_WS_POSE_RATE_HZ": "1000",
    }
    log = open(Path(data_dir) / "server.log", "wb")  # noqa: SIM115 (the process owns it until it exits)
    process = subprocess.Popen(
        [sys.executable, "-m", "server.cli", "serve", "--port", str(port)],
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
        cwd=data_dir,
    )
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{base}/healthz", timeout=2).status_code == 200:
                return process, base
        except httpx.HTTPError:
            time.sleep(0.2)
    process.kill()
    raise RuntimeError(f"the server did not start; see {data_dir}/server.log")


async def viewer_socket(page_url: str):
    """The viewer's WebSocket as viser's client opens it for ``page_url``, once the viewer is up."""
    url = page_url.replace("http://", "ws://").removesuffix("/")
    async with asyncio.timeout(60):
        while True:
            ws = await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None)
            if ws.subprotocol == SUBPROTOCOL:
                return ws
            await ws.close()
            await asyncio.sleep(0.2)


async def measure(base: str, trials: int) -> tuple[list[float], list[float]]:
    async with httpx.AsyncClient(base_url=base, timeout=60) as client:
        created = (
            await client.post(
                "/api/sessions",
                json={"nickname": "bench", "consent": False, "phase": "flip", "device": "scripted"},
            )
        ).json()
    viewer = await viewer_socket(base + created["viewer_url"])
    game = await websockets.connect(base.replace("http", "ws") + created["ws_url"])
    spectator = await websockets.connect(base.replace("http", "ws") + created["ws_url"])
    await game.send(
        json.dumps({"type": "hello", "protocol_version": PROTOCOL_VERSION, "token": created["token"]})
    )
    await spectator.send(json.dumps({"type": "hello", "protocol_version": PROTOCOL_VERSION, "token": None}))
    palm = {"state": None, "viewer": None}  # the palm's position (3,) m as each source last showed it
    rest: dict[str, np.ndarray] = {}  # each source's palm position when a trial began
    seen = {"state": asyncio.Event(), "viewer": asyncio.Event()}

    def observe(source: str, position) -> None:
        palm[source] = np.asarray(position, dtype=np.float64)
        if source in rest and abs(palm[source][2] - rest[source][2]) > MOVED:
            seen[source].set()

    async def read_viewer():
        async for frame in viewer:
            for m in decode_frame(frame):
                if m["type"] == "SetPositionMessage" and m["name"] == PALM:
                    observe("viewer", m["position"])

    async def read_state():
        async for text in spectator:
            message = json.loads(text)
            if message["type"] == "state":
                observe("state", message["hand"]["position"])

    async def drain_controller():  # read, so its queue never fills and keepalive pongs get through
        async for _ in game:
            pass

    readers = [asyncio.create_task(read) for read in (read_viewer(), read_state(), drain_controller())]
    async with asyncio.timeout(30):
        while any(position is None for position in palm.values()):  # the scene replay, the first states
            await asyncio.sleep(0.05)
    state_ms, viewer_ms = [], []
    try:
        for trial in range(trials):
            rest.update({source: position.copy() for source, position in palm.items()})
            for event in seen.values():
                event.clear()
            target = rest["state"] + (0.0, 0.0, STEP if trial % 2 == 0 else -STEP)
            pose = {
                "type": "pose",
                "seq": trial + 1,
                "position": target.tolist(),
                "quaternion": [1, 0, 0, 0],
                "grip": 0,
            }
            sent = time.perf_counter()
            await game.send(json.dumps(pose))
            async with asyncio.timeout(10):
                await seen["state"].wait()
                state_ms.append(1e3 * (time.perf_counter() - sent))
                await seen["viewer"].wait()
                viewer_ms.append(1e3 * (time.perf_counter() - sent))
            rest.clear()
            await asyncio.sleep(SETTLE_S)
    finally:
        for task in readers:
            task.cancel()
        await asyncio.gather(*readers, return_exceptions=True)
        for ws in (viewer, game, spectator):
            await ws.close()
    return state_ms, viewer_ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=60, help="pose jumps to time")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as data_dir:
        process, base = start_server(data_dir)
        try:
            state_ms, viewer_ms = asyncio.run(measure(base, args.trials))
        finally:
            process.terminate()
            process.wait(30)
    state, view = np.array(state_ms), np.array(viewer_ms)
    extra = view - state
    print(
        f"\nPose sent -> palm moved {MOVED * 1e3:.0f} mm, {args.trials} trials, load {os.getloadavg()[0]:.1f}\n"
    )
    header = f"{'seen by':34} {'median ms':>9} {'p95 ms':>7} {'p99 ms':>7} {'max ms':>7} {'p99/goal':>8}"
    print(header)
    print("-" * len(header))
    for name, v in (
        ("a spectator's state", state),
        ("the viewer, through the proxy", view),
        ("the viewer's extra (b - a)", extra),
    ):
        p99 = np.percentile(v, 99)
        print(
            f"{name:34} {np.median(v):9.1f} {np.percentile(v, 95):7.1f} {p99:7.1f} {v.max():7.1f} {p99 / 50.0:8.2f}"
        )
    print("\ngoal: p99 <= 50 ms (p99/goal <= 1)")


if __name__ == "__main__":
    main()

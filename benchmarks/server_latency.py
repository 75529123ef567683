"""Game server latency and capacity, on the real ``pancake serve`` over loopback.

1. **Pose -> target**: from a pose's arrival in the server to the worker's use of it as the hand's
   target (the server's ``pancake_pose_apply_seconds`` histogram; p99 read as the bucket bound).
   Goal p99 <= 5 ms.
2. **Pose -> state**: from a client sending pose ``seq`` to a spectator receiving the first state that
   has applied it (``last_seq``). Goal p99 <= 50 ms.
3. **Capacity**: N flipping sessions at once, each streamed a scripted flip at 60 Hz by its own
   controller; the sessions' real-time factors (``pancake_session_rtf``) over the run. Goal: 16
   sessions at RTF >= 0.95.

Both tick rates are measured: ``--steps-per-command 4`` (the default: the worker reads the newest
pose at 60 Hz) and ``1`` (at 240 Hz). The machine's load average is printed with every table,
since the machine is shared::

    nice -n 10 python benchmarks/server_latency.py
    nice -n 10 python benchmarks/server_latency.py --sessions 1 4 8 16 --seconds 8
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
from prometheus_client.parser import text_string_to_metric_families

from server.protocol import PROTOCOL_VERSION
from sim.kitchen import Command
from sim.players.session import scripted_commands

SEED = 3


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``pancake serve`` on a free loopback port with a throwaway data dir."""

    def __init__(self, steps_per_command: int, max_sessions: int) -> None:
        self.dir = tempfile.TemporaryDirectory()
        self.port = _free_port()
        env = {
            **os.environ,
            "PANCAKE_DATA_DIR": self.dir.name,
            "PANCAKE_VIEWER_ENABLED": "0",
            "PANCAKE_MAX_SESSIONS": str(max_sessions),
            "PANCAKE_SESSION_STEPS_PER_COMMAND": str(steps_per_command),
            "PANCAKE_WS_POSE_RATE_HZ": "1000",
        }
        self.log = open(Path(self.dir.name) / "server.log", "wb")  # noqa: SIM115 (closed in stop)
        self.process = subprocess.Popen(
            [sys.executable, "-m", "server.cli", "serve", "--port", str(self.port)],
            env=env,
            stdout=self.log,
            stderr=subprocess.STDOUT,
            cwd=self.dir.name,
        )
        self.base = f"http://127.0.0.1:{self.port}"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.base}/healthz", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.2)
        raise RuntimeError("the server did not start")

    def stop(self) -> None:
        self.process.terminate()
        self.process.wait(30)
        self.log.close()
        self.dir.cleanup()

    def metrics(self) -> dict:
        text = httpx.get(f"{self.base}/metrics", timeout=10).text
        return {f.name: f for f in text_string_to_metric_families(text)}


def _pose(seq: int, c: Command) -> str:
    return json.dumps(
        {
            "type": "pose",
            "seq": seq,
            "position": list(c.position),
            "quaternion": list(c.quat),
            "grip": float(c.grip),
        }
    )


async def _connect(server: Server, created: dict, token: str | None):
    ws = await websockets.connect(f"ws://127.0.0.1:{server.port}{created['ws_url']}", max_size=None)
    await ws.send(json.dumps({"type": "hello", "protocol_version": PROTOCOL_VERSION, "token": token}))
    welcome = json.loads(await ws.recv())
    assert welcome["type"] == "welcome", welcome
    return ws


async def _wait_state(ws) -> None:
    while json.loads(await ws.recv())["type"] != "state":
        pass


async def play(server: Server, created: dict, commands: list[Command], seconds: float, sent: dict | None):
    """Stream ``commands`` at 60 Hz for ``seconds`` (from the session's first state)."""
    ws = await _connect(server, created, created["token"])
    await _wait_state(ws)

    async def drain():
        async for _ in ws:
            pass

    drainer = asyncio.create_task(drain())
    start = time.monotonic()
    for seq, command in enumerate(commands[: int(seconds * 60)]):
        if sent is not None:
            sent[seq] = time.monotonic()
        await ws.send(_pose(seq, command))
        await asyncio.sleep(max(0.0, start + (seq + 1) / 60 - time.monotonic()))
    drainer.cancel()
    await ws.close()


async def watch(server: Server, created: dict, sent: dict, delays: list, seconds: float) -> None:
    ws = await _connect(server, created, None)
    newest, deadline = -1, time.monotonic() + seconds + 15
    while time.monotonic() < deadline:
        try:
            message = json.loads(await asyncio.wait_for(ws.recv(), 2))
        except TimeoutError:
            break
        seq = message.get("last_seq") if message["type"] == "state" else None
        if seq is not None and seq > newest and seq in sent:
            delays.append(time.monotonic() - sent[seq])
            newest = seq
    await ws.close()


def _create(server: Server, seed: int) -> dict:
    body = {"nickname": "bench", "consent": False, "phase": "flip", "device": "scripted", "seed": seed}
    response = httpx.post(f"{server.base}/api/sessions", json=body, timeout=60)
    response.raise_for_status()
    return response.json()


def _histogram_quantile(family, q: float) -> tuple[float, int]:
    buckets = sorted((float(s.labels["le"]), s.value) for s in family.samples if s.name.endswith("_bucket"))
    total = buckets[-1][1]
    for bound, count in buckets:
        if count >= q * total:
            return bound, int(total)
    return float("inf"), int(total)


def latency(steps_per_command: int, commands: list[Command], seconds: float, seed: int) -> None:
    server = Server(steps_per_command, max_sessions=4)
    try:
        created = _create(server, seed)
        sent: dict[int, float] = {}
        delays: list[float] = []

        async def run():
            await asyncio.gather(
                play(server, created, commands, seconds, sent), watch(server, created, sent, delays, seconds)
            )

        asyncio.run(run())
        apply_p50, n = _histogram_quantile(server.metrics()["pancake_pose_apply_seconds"], 0.5)
        apply_p99, _ = _histogram_quantile(server.metrics()["pancake_pose_apply_seconds"], 0.99)
        d = np.array(delays) * 1e3
        print(
            f"| {steps_per_command} ({240 // steps_per_command} Hz) | {n} | <= {apply_p50 * 1e3:.1f} | "
            f"<= {apply_p99 * 1e3:.1f} | {apply_p99 * 1e3 / 5.0:.2f} | {len(d)} | {np.percentile(d, 50):.1f} | "
            f"{np.percentile(d, 99):.1f} | {np.percentile(d, 99) / 50.0:.2f} | {os.getloadavg()[0]:.1f} |"
        )
    finally:
        server.stop()


async def _capacity_run(
    server: Server, sessions: list[dict], commands: list[Command], seconds: float
) -> dict[str, list[float]]:
    """Stream every session; sample their RTF gauges once a second meanwhile."""
    samples: dict[str, list[float]] = {s["session_id"]: [] for s in sessions}

    async def sample():
        await asyncio.sleep(2.0)  # every session past its first stats report
        while True:
            metrics = await asyncio.to_thread(server.metrics)
            for s in metrics["pancake_session_rtf"].samples:
                samples.setdefault(s.labels["session"], []).append(s.value)
            await asyncio.sleep(1.0)

    sampler = asyncio.create_task(sample())
    await asyncio.gather(*(play(server, s, commands, seconds, None) for s in sessions))
    sampler.cancel()
    return samples


def capacity(
    steps_per_command: int, commands: list[Command], counts: list[int], seconds: float, seed: int
) -> None:
    for n in counts:
        server = Server(steps_per_command, max_sessions=max(counts))
        try:
            sessions = [_create(server, seed) for _ in range(n)]
            load_before = os.getloadavg()[0]
            samples = asyncio.run(_capacity_run(server, sessions, commands, seconds))
            rtfs = np.array([np.mean(v) for v in samples.values() if v])
            lag_p99, _ = _histogram_quantile(server.metrics()["pancake_tick_lag_seconds"], 0.99)
            held = bool(len(rtfs) == n and rtfs.min() >= 0.95)
            print(
                f"| {steps_per_command} | {n} | {np.median(rtfs):.3f} | {rtfs.min():.3f} | {rtfs.min() / 0.95:.2f} | "
                f"{'yes' if held else 'no'} | <= {lag_p99 * 1e3:.0f} | {load_before:.1f} -> {os.getloadavg()[0]:.1f} |"
            )
        finally:
            server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sessions", type=int, nargs="+", default=[1, 4, 8, 12, 16])
    parser.add_argument("--seconds", type=float, default=8.0, help="streaming time per run (s)")
    parser.add_argument("--steps-per-command", type=int, nargs="+", default=[4, 1], choices=[1, 2, 4])
    parser.add_argument("--skip-capacity", action="store_true")
    args = parser.parse_args()
    kitchen_seed, commands = scripted_commands("flip", "steady", SEED)
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at start\n")
    print("## Latency (one flipping session, a controller at 60 Hz and a spectator)\n")
    print(
        "| steps/command (tick) | poses | apply p50 ms | apply p99 ms | p99 / 5 ms | states | "
        "pose->state p50 ms | p99 ms | p99 / 50 ms | load |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for spc in args.steps_per_command:
        latency(spc, commands, args.seconds, kitchen_seed)
    if args.skip_capacity:
        return
    print("\n## Capacity (N flipping sessions, each streamed a scripted flip at 60 Hz)\n")
    print("| steps/command | sessions | median RTF | min RTF | min / 0.95 | held | tick lag p99 ms | load |")
    print("|---|---|---|---|---|---|---|---|")
    for spc in args.steps_per_command:
        capacity(spc, commands, args.sessions, args.seconds, kitchen_seed)


if __name__ == "__main__":
    main()

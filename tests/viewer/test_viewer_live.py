"""The viewer of a real game session through the real server's one port: ``pancake serve`` on a free
loopback port, a session created over REST, its viewer page fetched from the app, and the WebSocket
the page opens (at the address viser's client derives from the page URL) delivering the scene and
the hand's moves as a player drives it."""

from __future__ import annotations

import asyncio
import importlib.metadata
import json
import re
import tomllib
from pathlib import Path

import httpx
import numpy as np
import pytest
import websockets
from live_server import start_server
from viser_wire import SUBPROTOCOL, decode_frame, named, receive_until, replayed

from server.protocol import PROTOCOL_VERSION

ROOT = Path(__file__).resolve().parents[2]


def viser_websocket_url(page_url: str) -> str:
    """The WebSocket address viser 1.1.1's client opens for a page without ``?websocket=``
    (``getDefaultServerFromUrl`` in its ``client/src/App.tsx``): http -> ws, no query, no trailing slash."""
    url = page_url.replace("http://", "ws://").replace("https://", "wss://").split("?")[0]
    return url.removesuffix("/")


def test_viser_is_pinned_and_the_tests_speak_its_version():
    pins = [
        d
        for d in tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
        if d.startswith("viser")
    ]
    assert pins == ["viser==1.1.1"]
    assert importlib.metadata.version("viser") == "1.1.1" and SUBPROTOCOL == "viser-v1.1.1"
    with pytest.raises(ValueError, match="16-byte header"):
        decode_frame(b"short")


def test_a_session_viewer_loads_through_the_app_port_and_streams_the_hand_as_it_moves(tmp_path):
    with start_server(tmp_path) as server:
        created = httpx.post(
            f"{server.base_url}/api/sessions",
            json={"nickname": "ann", "consent": False, "phase": "flip", "device": "scripted", "seed": 1},
            timeout=60,  # a worker process starts on a loaded machine
        ).json()
        page_url = server.base_url + created["viewer_url"]
        page = httpx.get(page_url, timeout=30)
        assert page.status_code == 200 and "<title>Viser</title>" in page.text
        assert not re.search(r'(?:src|href)="(?!data:)[^"]+"', page.text)  # nothing else to fetch

        async def watch():
            async with asyncio.timeout(60):
                while True:  # the worker reports its viewer's port once its first episode starts
                    ws = await websockets.connect(
                        viser_websocket_url(page_url), subprotocols=[SUBPROTOCOL], max_size=None
                    )
                    if ws.subprotocol == SUBPROTOCOL:
                        break
                    await ws.close()
                    await asyncio.sleep(0.2)
            async with ws:
                scene = await receive_until(ws, replayed, timeout=30)
                start = next(
                    m["position"]
                    for m in reversed(scene)
                    if m.get("name") == "/kitchen/hand/palm" and "position" in m
                )
                async with websockets.connect(server.ws_base_url + created["ws_url"]) as game:
                    hello = {"type": "hello", "protocol_version": PROTOCOL_VERSION, "token": created["token"]}
                    await game.send(json.dumps(hello))
                    for seq in range(1, 31):
                        target = [start[0], start[1], start[2] + 0.002 * seq]
                        pose = {
                            "type": "pose",
                            "seq": seq,
                            "position": target,
                            "quaternion": [1, 0, 0, 0],
                            "grip": 0,
                        }
                        await game.send(json.dumps(pose))
                        await asyncio.sleep(1 / 60)
                    moves = await receive_until(
                        ws,
                        lambda m: any(
                            x["position"][2] > start[2] + 0.03
                            for x in named(m, "SetPositionMessage", "/kitchen/hand/palm")
                        ),
                        timeout=30,
                    )
            return scene, moves

        scene, moves = asyncio.run(watch())
    meshes = {m["name"] for m in named(scene, "MeshMessage")}
    assert {"/kitchen/hand/palm", "/kitchen/pancake", "/kitchen/spatula/blade", "/kitchen/griddle"} <= meshes
    heights = [m["position"][2] for m in named(moves, "SetPositionMessage", "/kitchen/hand/palm")]
    assert np.all(np.diff(heights) > -1e-3)  # the hand rises as it was told, frame after frame

"""The viewer through the app's one port: the page, its files, and the WebSocket proxied to a real
SessionViewer (and, for close codes and back-pressure, to a plain websockets server), on a real
uvicorn bound to a free loopback port."""

from __future__ import annotations

import asyncio
import http.client
import re
import time

import httpx
import msgpack
import numpy as np
import pytest
import websockets
from proxy_app import Sessions, viewer_app
from viser_wire import SUBPROTOCOL, named, receive_until, replayed

from server.viewer import proxy
from sim.kitchen import Command


def test_the_viewer_page_and_every_file_it_references_load_through_the_app(session):
    base, sid = session
    with httpx.Client(base_url=f"http://{base}") as client:
        page = client.get(f"/viewer/{sid}/")
        assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
        assert "<title>Viser</title>" in page.text
        refs = re.findall(r'(?:src|href)="([^"]+)"', page.text)
        local = [r for r in refs if not re.match(r"(data:|[a-z]+://|//|#)", r)]
        for ref in local:  # viser 1.1.1 inlines its JS and CSS; any file it names must load
            assert client.get(f"/viewer/{sid}/{ref}").status_code == 200, ref
        index = client.get(f"/viewer/{sid}/index.html")
        assert index.status_code == 307 and index.headers["location"] == "./"
        redirect = client.get(f"/viewer/{sid}", params={"darkMode": ""})
        assert redirect.status_code == 307 and redirect.headers["location"] == f"{sid}/?darkMode="
        assert client.get("/viewer/nobody/").status_code == 404
        assert client.get(f"/viewer/{sid}/nothing.js").status_code == 404


@pytest.mark.parametrize(
    "path",
    [
        "../../../pyproject.toml",
        "%2e%2e/%2e%2e/__init__.py",
        "..%2f..%2f__init__.py",
        "%5c..%5c..%5c__init__.py",
        "/etc/passwd",
        "%00index.html",
        ".",
    ],
)
def test_no_request_path_reaches_outside_the_client_build(session, path):
    base, sid = session
    host, port = base.split(":")
    conn = http.client.HTTPConnection(host, int(port), timeout=5)
    conn.request("GET", f"/viewer/{sid}/{path}")  # sent as is: http.client does not normalise dots
    response = conn.getresponse()
    assert response.status == 404 and b"Viser" not in response.read()
    conn.close()


def test_client_file_only_names_files_in_the_build():
    page = proxy.CLIENT_BUILD / "index.html"
    assert proxy.client_file("") == proxy.client_file("/") == proxy.client_file("index.html") == page
    for path in ("..", "a/../../x", "..\\x", "x\x00", "nothing", "../build/index.html"):
        assert proxy.client_file(path) is None, path


def test_the_proxied_websocket_delivers_scene_updates_and_carries_the_camera_back(session, kitchen, viewer):
    base, sid = session

    async def run():
        async with websockets.connect(
            f"ws://{base}/viewer/{sid}", subprotocols=[SUBPROTOCOL], max_size=None
        ) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            replay = await receive_until(ws, replayed)
            start = kitchen.state.hand_pos.copy()
            for i in range(1, 4):
                state = kitchen.step(
                    Command(position=start + np.array([0.0, 0.01 * i, 0.0]), quat=kitchen.state.hand_quat)
                ).state
                viewer.update(kitchen, state)
            palm = "/kitchen/hand/palm"
            await receive_until(
                ws,
                lambda m: any(
                    np.allclose(x["position"], state.hand_pos) for x in named(m, "SetPositionMessage", palm)
                ),
            )
            camera = {
                "type": "ViewerCameraMessage",
                "wxyz": (1.0, 0.0, 0.0, 0.0),
                "position": (0.5, -0.5, 0.5),
                "fov": 1.0,
                "near": 0.01,
                "far": 100.0,
                "image_height": 480,
                "image_width": 640,
                "look_at": (0.0, 0.0, 0.0),
                "up_direction": (0.0, 0.0, 1.0),
            }
            await ws.send(msgpack.packb(camera))
            async with asyncio.timeout(10):
                while not viewer.server.get_clients():  # viser counts a client once its camera arrives
                    await asyncio.sleep(0.02)
            return replay

    replay = asyncio.run(run())
    assert "/kitchen/hand/palm" in {m["name"] for m in named(replay, "MeshMessage")}


def closed_with(url: str) -> tuple[int | None, str]:
    """(close code, reason) of a WebSocket at ``url`` that the server closes without a message."""

    async def run():
        async with websockets.connect(url) as ws:
            with pytest.raises(websockets.exceptions.ConnectionClosed):
                await ws.recv()
            return ws.close_code, ws.close_reason

    return asyncio.run(run())


def test_an_unknown_session_is_closed_with_a_policy_code(app_server):
    base, _ = app_server
    assert closed_with(f"ws://{base}/viewer/nobody") == (1008, "unknown session")


def test_a_viewer_that_is_gone_closes_with_try_again(app_server, kitchen):
    from server.viewer import SessionViewer

    base, sessions = app_server
    gone = SessionViewer(kitchen)
    sessions.ports["gone"] = gone.port
    gone.close()
    try:
        assert closed_with(f"ws://{base}/viewer/gone")[0] == 1013
    finally:
        del sessions.ports["gone"]


async def _upstream(sessions: Sessions, name: str, handler):
    """A plain websockets server standing in for a viewer under session ``name``."""
    server = await websockets.serve(handler, "127.0.0.1", 0)
    sessions.ports[name] = server.sockets[0].getsockname()[1]
    return server


def test_a_browser_sends_only_viewing_messages_and_its_close_code_reaches_the_viewer(app_server):
    base, sessions = app_server
    seen: list[bytes] = []
    closed: list[int | None] = []

    async def echo(ws):
        try:
            async for data in ws:
                seen.append(data)
                await ws.send(data)
        finally:
            closed.append(ws.close_code)

    first = msgpack.packb({"type": "ViewerCameraMessage", "fov": 1.0})
    second = msgpack.packb({"type": "ViewerCameraMessage", "fov": 2.0})

    async def run():
        server = await _upstream(sessions, "echo", echo)
        try:
            async with websockets.connect(f"ws://{base}/viewer/echo") as ws:
                await ws.send(first)
                assert await ws.recv() == first
                await ws.send(msgpack.packb({"type": "ShareUrlRequest"}))  # would open a tunnel: dropped
                await ws.send("text")  # viser's reader takes binary only: dropped
                await ws.send(b"\xc1 not msgpack")
                await ws.send(second)
                assert await ws.recv() == second  # the echo of the dropped ones would have come first
                await ws.close(4001, "browser done")
            async with asyncio.timeout(5):
                while not closed:
                    await asyncio.sleep(0.02)
        finally:
            server.close()
            await server.wait_closed()
            del sessions.ports["echo"]

    asyncio.run(run())
    assert seen == [first, second]
    assert closed == [4001]


def test_an_upstream_close_code_reaches_the_browser(app_server):
    base, sessions = app_server

    async def closer(ws):
        await ws.send(b"hello")
        await ws.send("text too")
        await ws.close(4002, "upstream done")

    async def run():
        server = await _upstream(sessions, "closer", closer)
        try:
            async with websockets.connect(f"ws://{base}/viewer/closer") as ws:
                assert await ws.recv() == b"hello"
                assert await ws.recv() == "text too"
                with pytest.raises(websockets.exceptions.ConnectionClosed):
                    await ws.recv()
                return ws.close_code, ws.close_reason
        finally:
            server.close()
            await server.wait_closed()
            del sessions.ports["closer"]

    assert asyncio.run(run()) == (4002, "upstream done")


def test_a_browser_that_does_not_read_holds_the_viewer_back(app_server):
    """Back-pressure: the upstream's sends block while the browser reads nothing, and nothing is lost."""
    base, sessions = app_server
    frames, size = 200, 256 << 10  # 50 MB in all: far beyond every buffer on the way
    noise = np.random.default_rng(0).bytes(size - 4)  # incompressible (the hop to the browser deflates)
    sent = [0]

    async def flood(ws):
        for i in range(frames):
            await ws.send(i.to_bytes(4, "little") + noise)
            sent[0] += 1

    async def run():
        server = await _upstream(sessions, "flood", flood)
        try:
            async with websockets.connect(f"ws://{base}/viewer/flood", max_queue=1, max_size=None) as ws:
                stable_since, last = time.monotonic(), -1
                async with asyncio.timeout(30):
                    while time.monotonic() - stable_since < 1.0:  # until the upstream stops getting ahead
                        if sent[0] != last:
                            stable_since, last = time.monotonic(), sent[0]
                        await asyncio.sleep(0.05)
                held = sent[0]
                received = [int.from_bytes((await ws.recv())[:4], "little") for _ in range(frames)]
                return held, received
        finally:
            server.close()
            await server.wait_closed()
            del sessions.ports["flood"]

    held, received = asyncio.run(run())
    assert held < frames, held
    assert received == list(range(frames))


def test_a_session_whose_viewer_is_starting_gets_the_page_and_a_try_again(app_server):
    base, sessions = app_server
    sessions.starting.add("early")
    try:
        assert httpx.get(f"http://{base}/viewer/early/").status_code == 200
        assert closed_with(f"ws://{base}/viewer/early")[0] == 1013
    finally:
        sessions.starting.discard("early")


def test_a_server_without_viewers_says_so_instead_of_serving_a_page_that_never_connects():
    from types import SimpleNamespace

    from fastapi.testclient import TestClient

    app = viewer_app()
    app.state.sessions.starting.add("s")
    app.state.settings = SimpleNamespace(viewer_enabled=False)
    with TestClient(app) as client:
        response = client.get("/viewer/s/")
    assert response.status_code == 404 and "PANCAKE_VIEWER_ENABLED" in response.json()["detail"]

"""SessionViewer on a real flip kitchen and a real viser server, read the way a browser reads it:
a WebSocket on the viewer's port, viser's frames decoded (zstd + msgpack)."""

from __future__ import annotations

import asyncio
import collections
import itertools
import math
import threading
import time
import urllib.request

import numpy as np
import pytest
import websockets
from viser_wire import SUBPROTOCOL, named, receive_until, replayed

from server.viewer import SessionViewer
from server.viewer.bodies import POSITION_EPS
from server.viewer.geometry import link_poses
from server.viewer.session_viewer import ALERT_RGB
from sim.config import default_config
from sim.kitchen import Command, Kitchen
from sim.pancake import Pancake, PancakeShape
from sim.transforms import matrix, multiply

FLIP_NODES = {
    "/kitchen/counter",
    "/kitchen/griddle",
    "/kitchen/cup",
    "/kitchen/pancake",
    "/kitchen/spatula/blade",
    "/kitchen/spatula/blade/handle",
    "/kitchen/hand/palm",
    *(
        f"/kitchen/hand/palm/{finger}_{i}"
        for finger in ("index", "middle", "ring", "thumb")
        for i in range(3)
    ),
}


def connect(port: int):
    return websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], max_size=None)


def move_hand(kitchen: Kitchen, viewer: SessionViewer, offsets) -> list:
    """Step the kitchen towards each offset (m) from the hand's start, updating the viewer each step."""
    start = kitchen.state.hand_pos.copy()
    states = []
    for offset in offsets:
        result = kitchen.step(Command(position=start + np.asarray(offset), quat=kitchen.state.hand_quat))
        viewer.update(kitchen, result.state)
        states.append(result.state)
    return states


_markers = itertools.count()


async def flush(ws, viewer: SessionViewer) -> list[dict]:
    """Every message the viewer queued so far: viser sends in order, so a marker node added last
    arrives after them all."""
    marker = f"/test_marker_{next(_markers)}"
    viewer.server.scene.add_frame(marker, show_axes=False)
    messages = await receive_until(ws, lambda m: bool(named(m, "FrameMessage", marker)))
    return [m for m in messages if not m.get("name", "").startswith(marker)]


def test_viewer_serves_viser_on_its_real_port_with_every_body(viewer):
    assert viewer.port > 0
    page = urllib.request.urlopen(f"http://127.0.0.1:{viewer.port}/", timeout=5).read()
    assert b"<title>Viser</title>" in page

    async def run():
        async with connect(viewer.port) as ws:
            return await receive_until(ws, replayed)

    messages = asyncio.run(run())
    meshes = {m["name"]: m for m in named(messages, "MeshMessage")}
    assert set(meshes) >= FLIP_NODES
    palm = meshes["/kitchen/hand/palm"]["props"]
    assert palm["vertices"].dtype == np.float32 and len(palm["vertices"]) == 8 * 3  # a box
    assert named(messages, "GridMessage", "/kitchen/floor")


def test_update_sends_the_moved_hand_where_the_kitchen_has_it_and_not_the_static_bodies(kitchen, viewer):
    async def run():
        async with connect(viewer.port) as ws:
            replay = await receive_until(ws, replayed)
            state = move_hand(kitchen, viewer, [(0.0, 0.0, 0.01 * i) for i in range(1, 6)])[-1]
            palm = "/kitchen/hand/palm"
            messages = await receive_until(
                ws,
                lambda m: any(
                    np.allclose(x["position"], state.hand_pos) for x in named(m, "SetPositionMessage", palm)
                ),
            )
            return state, replay, messages + await flush(ws, viewer)

    state, replay, messages = asyncio.run(run())
    # node -> its pose as last sent, relative to its parent node (viser leaves out the identity)
    pose = collections.defaultdict(lambda: {"position": np.zeros(3), "wxyz": np.array([1.0, 0.0, 0.0, 0.0])})
    for m in replay + messages:
        if m["type"] in ("SetPositionMessage", "SetOrientationMessage"):
            key = "position" if "position" in m else "wxyz"
            pose[m["name"]][key] = np.array(m[key])
    palm = pose["/kitchen/hand/palm"]
    assert np.allclose(palm["position"], state.hand_pos)
    assert abs(float(np.dot(palm["wxyz"], state.hand_quat))) == pytest.approx(1.0, abs=1e-9)
    # A finger hangs under the palm: composed with the palm's pose it lies where pybullet has it.
    finger = pose["/kitchen/hand/palm/index_0"]
    world = palm["position"] + matrix(palm["wxyz"]) @ finger["position"]
    link_pos, link_wxyz = link_poses(kitchen.client, kitchen.hand.body, [0])
    assert np.allclose(world, link_pos[0], atol=2 * POSITION_EPS)
    assert abs(float(np.dot(multiply(palm["wxyz"], finger["wxyz"]), link_wxyz[0]))) == pytest.approx(
        1.0, abs=1e-6
    )
    moved = {m["name"] for m in named(messages, "SetPositionMessage")}
    assert not moved & {"/kitchen/griddle", "/kitchen/counter", "/kitchen/body5"}


def test_the_path_grows_in_chunks_and_an_update_never_resends_it_whole(kitchen, viewer):
    async def run():
        async with connect(viewer.port) as ws:
            await receive_until(ws, replayed)
            move_hand(kitchen, viewer, [(0.0, 0.0, 0.006 * i) for i in range(1, 15)])
            return await flush(ws, viewer)

    messages = asyncio.run(run())
    created = [m["name"] for m in named(messages, "LineSegmentsMessage")]
    assert len(created) >= 3 and created[:3] == [f"/trajectory/chunk_{i}" for i in range(3)]
    sent = [m["props"]["points"] for m in named(messages, "LineSegmentsMessage")]
    sent += [
        m["updates"]["points"] for m in named(messages, "SceneNodeUpdateMessage") if "points" in m["updates"]
    ]
    assert max(len(points) for points in sent) <= 4 * 2 * 3  # chunk_segments=4, float32 (n, 2, 3) flat
    latest = {}  # chunk name -> its points as last sent
    for m in messages:
        if m["type"] == "LineSegmentsMessage":
            latest[m["name"]] = m["props"]["points"]
        elif m["type"] == "SceneNodeUpdateMessage" and "points" in m["updates"]:
            latest[m["name"]] = m["updates"]["points"]
    path = np.concatenate([latest[name].reshape(-1, 2, 3) for name in created])
    assert np.allclose(path[1:, 0], path[:-1, 1])  # one unbroken path across the chunks
    assert np.allclose(path[-1, 1], kitchen.state.hand_pos, atol=1e-6)


def _live_nodes(messages: list[dict]) -> set[str]:
    """The scene nodes a client has after ``messages``: created (a message with props) and not removed."""
    alive: set[str] = set()
    for m in messages:
        if m["type"] == "RemoveSceneNodeMessage":
            alive.discard(m["name"])
        elif "name" in m and "props" in m:
            alive.add(m["name"])
    return alive


def _markdown_texts(messages: list[dict]) -> list[str]:
    """The final text of each GUI markdown element: viser creates it empty and sends the content as
    an update, which it may or may not have folded into the creation message before sending."""
    texts = {m["uuid"]: m["props"]["_markdown"] for m in named(messages, "GuiMarkdownMessage")}
    for m in named(messages, "GuiUpdateMessage"):
        if m["uuid"] in texts and "_markdown" in m["updates"]:
            texts[m["uuid"]] = m["updates"]["_markdown"]
    return list(texts.values())


def test_alerts_labels_and_scores_appear_and_reset_clears_them(kitchen, viewer):
    async def run():
        async with connect(viewer.port) as ws:
            await receive_until(ws, replayed)
            move_hand(kitchen, viewer, [(0.0, 0.0, 0.01), (0.0, 0.0, 0.02)])
            viewer.mark_alert("flip", (0.01, 0.02, 0.03), 2.5)
            viewer.label_event("spatula_grasped", (0.1, 0.0, 0.05), 1.25)
            viewer.set_score("flip", 0.3)
            shown = await flush(ws, viewer)
            kitchen.reset(1)
            viewer.reset(kitchen)
            return shown, await flush(ws, viewer)

    shown, after_reset = asyncio.run(run())
    (marker,) = named(shown, "IcosphereMessage", "/alerts/0")
    assert tuple(marker["props"]["color"]) == ALERT_RGB
    (place,) = named(shown, "SetPositionMessage", "/alerts/0")
    assert np.allclose(place["position"], (0.01, 0.02, 0.03))
    assert named(shown, "LabelMessage", "/alerts/0/label")[0]["props"]["text"] == "flip alert 2.50 s"
    assert named(shown, "LabelMessage", "/events/0")[0]["props"]["text"] == "spatula_grasped 1.25 s"
    assert any("0.300" in text for text in _markdown_texts(shown))
    # What a client shows after the reset: viser folds queued messages of one node (a removal and a
    # re-creation, or a creation and a removal), so the check is on the resulting scene.
    alive = _live_nodes(shown + after_reset)
    assert not {"/alerts/0", "/events/0", "/trajectory/chunk_0"} & alive
    assert {m["name"] for m in named(after_reset, "MeshMessage")} >= FLIP_NODES
    assert named(after_reset, "GuiRemoveMessage")


def test_two_viewers_asking_for_one_port_get_distinct_real_ports(kitchen, viewer):
    second = SessionViewer(kitchen, port=viewer.port)
    try:
        assert second.port != viewer.port
        for port in (viewer.port, second.port):
            assert urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5).status == 200
    finally:
        second.close()


def test_bodies_that_leave_or_join_the_world_leave_or_join_the_scene(kitchen, viewer):
    async def run():
        async with connect(viewer.port) as ws:
            await receive_until(ws, replayed)
            kitchen.pancake.remove()
            viewer.update(kitchen, kitchen.state)
            gone = await flush(ws, viewer)
            ck = kitchen.config.cooking
            kitchen.pancake = Pancake(
                kitchen.client,
                PancakeShape(0.05, 0.04, 0.008, 0.01),
                ck.pancake_density,
                0.5,
                (0.02, 0.0, 0.0),
            )
            viewer.update(kitchen, kitchen.state)
            return gone, await flush(ws, viewer)

    gone, back = asyncio.run(run())
    assert named(gone, "RemoveSceneNodeMessage", "/kitchen/pancake")
    (mesh,) = named(back, "MeshMessage", "/kitchen/pancake")
    assert mesh["props"]["vertices"].reshape(-1, 3)[:, 2].max() == pytest.approx(
        0.008 - 0.45 * 0.008, abs=1e-6
    )


def test_a_pouring_kitchen_shows_its_batter_and_no_pancake():
    kitchen = Kitchen(default_config("pour"))
    kitchen.reset(0)
    try:
        with SessionViewer(kitchen) as viewer:

            async def run():
                async with connect(viewer.port) as ws:
                    return await receive_until(ws, replayed)

            messages = asyncio.run(run())
    finally:
        positions = kitchen.batter.positions()
        kitchen.close()
    names = {m["name"] for m in named(messages, "MeshMessage")}
    assert "/kitchen/cup" in names and "/kitchen/pancake" not in names
    (cloud,) = named(messages, "PointCloudMessage", "/batter")
    points = cloud["props"]["points"].reshape(-1, 3)
    assert points.dtype == np.float16 and points.shape == positions.shape
    assert np.allclose(points, positions, atol=1e-3)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda v: v.mark_alert("flip", (0.0, math.nan, 0.0), 1.0), "position must be 3 finite numbers"),
        (lambda v: v.mark_alert("flip", (0.0, 0.0), 1.0), "position must be 3 finite numbers"),
        (lambda v: v.mark_alert("", (0.0, 0.0, 0.0), 1.0), "segment must be a non-empty string"),
        (lambda v: v.label_event("pour_started", (0.0, 0.0, 0.0), math.inf), "t must be a finite time"),
        (lambda v: v.label_event("pour_started", "abc", 1.0), "position must be 3 finite numbers"),
        (lambda v: v.set_score("flip", math.nan), "score must be finite"),
        (lambda v: v.set_score("flip", "high"), "score must be a number or None"),
    ],
)
def test_bad_annotations_are_refused_and_the_viewer_goes_on(kitchen, viewer, call, message):
    with pytest.raises(ValueError, match=message):
        call(viewer)
    viewer.update(kitchen, kitchen.state)
    viewer.set_score("flip", None)


def test_unusable_addresses_are_refused_before_viser_starts(kitchen):
    with pytest.raises(ValueError, match="port must be an integer"):
        SessionViewer(kitchen, port=70000)
    with pytest.raises(ValueError, match=r"cannot listen on host '203\.0\.113\.7'"):
        SessionViewer(kitchen, host="203.0.113.7")  # TEST-NET-3: never an address of this machine


def test_a_closed_viewer_refuses_updates(kitchen):
    viewer = SessionViewer(kitchen)
    viewer.close()
    viewer.close()
    with pytest.raises(RuntimeError, match="closed"):
        viewer.update(kitchen, kitchen.state)


def test_a_viewer_that_fails_to_start_leaves_no_server_running(kitchen):
    before = {t.ident for t in threading.enumerate()}
    with pytest.raises(ValueError, match="chunk_segments must be an integer >= 1"):
        SessionViewer(kitchen, chunk_segments=0)
    deadline = time.monotonic() + 10
    while {t.ident for t in threading.enumerate() if t.is_alive()} - before:
        assert time.monotonic() < deadline, "viser's server thread is still running"
        time.sleep(0.05)


def test_a_kitchen_reset_behind_the_viewers_back_is_rebuilt_on_the_next_update(kitchen, viewer):
    async def run():
        async with connect(viewer.port) as ws:
            await receive_until(ws, replayed)
            state = kitchen.reset(2)  # a new pybullet world, the viewer not told
            viewer.update(kitchen, state)
            return state, await flush(ws, viewer)

    state, messages = asyncio.run(run())
    assert {m["name"] for m in named(messages, "MeshMessage")} >= FLIP_NODES
    (palm,) = named(messages, "SetPositionMessage", "/kitchen/hand/palm")
    assert np.allclose(palm["position"], state.hand_pos)

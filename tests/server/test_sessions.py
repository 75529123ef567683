"""Game sessions end to end: the real ``pancake serve`` on a loopback port, WebSocket clients, the store.

The WebSocket clients are ``websockets``' synchronous client: a blocking ``recv(timeout=...)`` keeps
each test a plain sequence of steps, and it is the library uvicorn itself serves WebSockets with.
"""

from __future__ import annotations

import json
import math
import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import numpy as np
import pytest
from live_server import start_server
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from predictor.defaults import ALERTING_FLIP, default_model_path
from server.protocol import PROTOCOL_VERSION
from server.store import Store
from server.store.tables import EpisodeRow
from sim.episode import EpisodeStatus
from sim.players.session import scripted_commands

SEED = 3
SERVER_ENV = {"PANCAKE_VIEWER_ENABLED": "0"}
TIMEOUT_S = 30.0


@contextmanager
def _store(data_dir: Path) -> Iterator[Store]:
    """The server's store, opened beside it (read only: no recovery of anyone's episodes)."""
    store = Store.open(f"sqlite:///{data_dir / 'pancake.sqlite3'}", recover=False)
    try:
        yield store
    finally:
        store.close()


def _create(base_url: str, **body) -> dict:
    body = {"nickname": "ann", "consent": True, "phase": "flip", "device": "scripted", **body}
    response = httpx.post(
        f"{base_url}/api/sessions", json=body, timeout=TIMEOUT_S
    )  # the first waits for the fork server
    assert response.status_code == 201, response.text
    return response.json()


def _hello(ws: ClientConnection, token: str | None = None) -> dict:
    ws.send(json.dumps({"type": "hello", "protocol_version": PROTOCOL_VERSION, "token": token}))
    return json.loads(ws.recv(timeout=TIMEOUT_S))


def _next(ws: ClientConnection, wanted: str | set[str], timeout_s: float = TIMEOUT_S) -> dict:
    """The next message of a wanted type (others are skipped)."""
    wanted = {wanted} if isinstance(wanted, str) else wanted
    deadline = time.monotonic() + timeout_s
    while True:
        message = json.loads(ws.recv(timeout=max(0.01, deadline - time.monotonic())))
        if message["type"] in wanted:
            return message


def _pose(seq: int, position, quaternion=(1.0, 0.0, 0.0, 0.0), grip: float = 0.0) -> str:
    return json.dumps(
        {"type": "pose", "seq": seq, "position": list(position), "quaternion": list(quaternion), "grip": grip}
    )


def _until_seq(ws: ClientConnection, seq: int) -> dict:
    """The first state that has applied pose ``seq``."""
    while (state := _next(ws, "state"))["last_seq"] != seq:
        pass
    return state


class _Collector(threading.Thread):
    """Reads a connection's messages in the background until it closes or an outcome arrives."""

    def __init__(self, ws: ClientConnection) -> None:
        super().__init__(daemon=True)
        self.ws = ws
        self.messages: list[dict] = []

    def run(self) -> None:
        try:
            while True:
                message = json.loads(self.ws.recv(timeout=120))
                self.messages.append(message)
                if message["type"] == "outcome":
                    return
        except (ConnectionClosed, TimeoutError):
            return

    def of(self, kind: str) -> list[dict]:
        return [m for m in self.messages if m["type"] == kind]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A server without viewers, to save CPU (tests/viewer runs sessions with theirs)."""
    with start_server(tmp_path_factory.mktemp("sessions"), env=SERVER_ENV) as live:
        yield live


def _play(server, created: dict, commands: list) -> tuple[_Collector, _Collector]:
    """Stream ``commands`` at 60 Hz as the controller while a spectator watches; the collected
    messages of both, up to the episode's outcome (a reset ends an episode the remote physics did not
    finish)."""
    url = server.ws_base_url + created["ws_url"]
    with connect(url) as controller, connect(url) as spectator:
        welcome = _hello(controller, created["token"])
        assert welcome["role"] == "controller" and welcome["episode_id"] == created["episode_id"]
        assert welcome["viewer_url"] == f"/viewer/{created['session_id']}/"
        assert _hello(spectator)["role"] == "spectator"
        watcher = _Collector(spectator)
        watcher.start()
        player = _Collector(controller)
        player.start()
        deadline = time.monotonic() + TIMEOUT_S
        while not player.of("state") and time.monotonic() < deadline:  # the worker is up
            time.sleep(0.05)
        start = time.monotonic()
        for seq, command in enumerate(commands):
            controller.send(_pose(seq, command.position, command.quat, command.grip))
            time.sleep(max(0.0, start + (seq + 1) / 60.0 - time.monotonic()))
        # The task ends ~1 s after the spatula is put down: hold the last pose until then (a stepped
        # session only ticks on poses).
        last = commands[-1]
        for seq in range(len(commands), len(commands) + 300):
            if player.of("outcome"):
                break
            controller.send(_pose(seq, last.position, last.quat, last.grip))
            time.sleep(1 / 60)
        if not player.of("outcome"):
            controller.send(json.dumps({"type": "reset"}))
            player.join(timeout=TIMEOUT_S)
        watcher.join(timeout=TIMEOUT_S)
    return player, watcher


def test_a_scripted_flip_streamed_at_60_hz_is_played_judged_recorded_and_watched(server):
    kitchen_seed, commands = scripted_commands("flip", "steady", SEED)
    # Stepped: every streamed pose is one tick, so the open-loop commands meet the physics they were
    # made on however slowly a loaded machine runs the session (a real-time session lets them drift).
    created = _create(server.base_url, seed=kitchen_seed, pacing="stepped")
    player, watcher = _play(server, created, commands)
    assert player.of("outcome"), (
        f"no outcome; the controller got {[m['type'] for m in player.messages][-20:]}"
    )
    outcome = player.of("outcome")[0]
    assert outcome["episode_id"] == created["episode_id"]
    assert set(outcome["results"]) == {"flip"}
    assert outcome["score"] == (100 if outcome["results"]["flip"] == "ok" else 0)
    states = player.of("state")
    assert len(states) > 100 and states[-1]["last_seq"] is not None
    kinds = [m["kind"] for m in player.of("event")]
    assert kinds[0] == "episode_started" and "spatula_grasped" in kinds and kinds[-1] == "episode_ended", (
        kinds
    )
    assert [m["kind"] for m in watcher.of("event")] == kinds, "the spectator saw other events"
    assert watcher.of("outcome") == [outcome]
    with _store(server.data_dir) as store:
        episode = store.load_episode(created["episode_id"])
    assert episode.meta.status.value == outcome["status"]
    assert episode.meta.dataset == "contributed"  # the player consented
    assert episode.frames.num_rows >= len(states)  # 60 Hz frames, 30 Hz states
    assert [e.kind.value for e in episode.events] == kinds


def _expect_error(ws: ClientConnection, raw: str | bytes, code: str) -> dict:
    ws.send(raw)
    error = _next(ws, "error")
    assert error["code"] == code, error
    assert not error["fatal"]
    return error


def test_bad_input_is_answered_by_errors_and_the_session_goes_on(server):
    created = _create(server.base_url, consent=False)
    url = server.ws_base_url + created["ws_url"]
    with connect(url, max_size=None) as ws:
        _expect_error(ws, _pose(0, (0.0, 0.0, 0.2)), "hello_first")
        assert _hello(ws, created["token"])["type"] == "welcome"
        start = _next(ws, "state")["hand"]["position"]
        _expect_error(ws, "{not json", "malformed")
        _expect_error(ws, "[1, 2]", "malformed")
        _expect_error(ws, json.dumps({"type": "teleport"}), "unknown_type")
        _expect_error(ws, json.dumps({"type": "pose", "seq": "one", "position": [0, 0, 0.2]}), "invalid")
        _expect_error(ws, _pose(1, (0.0, 0.0, float("nan"))), "invalid")
        _expect_error(ws, _pose(2, (float("inf"), 0.0, 0.2)), "invalid")
        _expect_error(ws, _pose(3, (0.0, 0.0, 0.2), quaternion=(0.0, 0.0, 0.0, 0.0)), "invalid")
        _expect_error(ws, json.dumps({"type": "hello", "protocol_version": 1}), "invalid")
        _expect_error(ws, json.dumps({"type": "ping", "pad": "x" * 1_000_000}), "message_too_large")
        far = _expect_error(ws, _pose(4, (40.0, 0.0, 0.2)), "out_of_workspace")
        assert "clamped" in far["message"]
        clamped = _next(ws, "event")
        while clamped["kind"] != "target_clamped":
            clamped = _next(ws, "event")
        ws.send(json.dumps({"type": "ping", "client_time": 12.5}))
        assert _next(ws, "pong")["client_time"] == 12.5
        # A flood: 10,000 poses at once. Most are dropped; the hand then follows the next accepted pose.
        target = (start[0] + 0.05, start[1], start[2] + 0.05)
        for i in range(10_000):
            ws.send(_pose(10 + i, (start[0], start[1], start[2] + 0.02)))
        errors, hand, seq, deadline = [], None, None, time.monotonic() + 2 * TIMEOUT_S
        while time.monotonic() < deadline and not (seq == 20_000 and math.dist(hand, target) < 0.01):
            message = _next(ws, {"state", "error"})
            if message["type"] == "error":
                errors.append(message)
            elif message["last_seq"] != 20_000:
                ws.send(_pose(20_000, target))  # resent until the server, past the flood, accepts it
            else:
                hand, seq = message["hand"]["position"], message["last_seq"]
        assert seq == 20_000, "the pose after the flood was never applied"
        assert math.dist(hand, target) < 0.01, f"the hand at {hand} did not follow the target {target}"
        assert errors and {e["code"] for e in errors} == {"rate_limited"}
        assert len(errors) < 100  # one per second at most, not one per dropped pose
    with _store(server.data_dir) as store:
        assert store.summary(created["episode_id"]).meta.dataset == ""  # no consent: not shared


def test_tokens_roles_a_second_controller_and_reconnection(server):
    created = _create(server.base_url)
    url = server.ws_base_url + created["ws_url"]
    with connect(url) as wrong:
        error = _hello(wrong, "not-the-token")
        assert error["code"] == "not_authorised" and error["fatal"]
        with pytest.raises(ConnectionClosed) as closed:
            wrong.recv(timeout=TIMEOUT_S)
        assert closed.value.rcvd.code == 1008
    with connect(url) as spectator:
        _hello(spectator)
        _expect_error(spectator, _pose(0, (0.0, 0.0, 0.2)), "not_authorised")
        _expect_error(spectator, json.dumps({"type": "reset"}), "not_authorised")
    with connect(url) as first:
        assert _hello(first, created["token"])["role"] == "controller"
        with connect(url) as second:
            error = _hello(second, created["token"])
            assert error["code"] == "controller_taken"
            with pytest.raises(ConnectionClosed):
                second.recv(timeout=TIMEOUT_S)
        assert _next(first, "state")["type"] == "state"  # the first controller goes on
    with connect(url) as again:  # reconnecting with the token resumes the session and its episode
        welcome = _hello(again, created["token"])
        assert welcome["role"] == "controller" and welcome["episode_id"] == created["episode_id"]
        again.send(json.dumps({"type": "reset"}))
        outcome = _next(again, "outcome")
        assert outcome["episode_id"] == created["episode_id"]
        assert outcome["status"] == "aborted" and outcome["reason"] == "reset by the player"
        assert _next(again, "event")["kind"] == "episode_started"
        with connect(url) as late:  # a spectator joining mid-episode gets the episode so far
            assert _hello(late)["role"] == "spectator"
            assert json.loads(late.recv(timeout=TIMEOUT_S))["kind"] == "episode_started"
    shown = httpx.get(f"{server.base_url}/api/sessions/{created['session_id']}").json()
    assert shown["episode_id"] != created["episode_id"]
    assert "token" not in shown
    assert all("token" not in s for s in httpx.get(f"{server.base_url}/api/sessions").json())
    delete = f"{server.base_url}/api/sessions/{created['session_id']}"
    assert httpx.delete(delete, headers={"Authorization": "Bearer nope"}).status_code == 401
    assert httpx.delete(delete).status_code == 401
    assert httpx.delete(delete, headers={"Authorization": f"Bearer {created['token']}"}).status_code == 202
    with _store(server.data_dir) as store:
        first = store.summary(created["episode_id"])
    assert first.meta.status is EpisodeStatus.ABORTED and first.abort_reason == "reset by the player"


def test_unknown_sessions_and_bad_requests_are_refused(server):
    assert httpx.get(f"{server.base_url}/api/sessions/nope").status_code == 404
    assert httpx.delete(f"{server.base_url}/api/sessions/nope").status_code == 404
    bad = httpx.post(f"{server.base_url}/api/sessions", json={"nickname": "ann", "consent": "maybe"})
    assert bad.status_code == 422
    bad = httpx.post(
        f"{server.base_url}/api/sessions", json={"nickname": "ann", "consent": True, "phase": "x"}
    )
    assert bad.status_code == 422
    with connect(f"{server.ws_base_url}/ws/sessions/nope") as ws:
        assert json.loads(ws.recv(timeout=TIMEOUT_S))["code"] == "session_ended"
        with pytest.raises(ConnectionClosed) as closed:
            ws.recv(timeout=TIMEOUT_S)
        assert closed.value.rcvd.code == 1008


def _wait_for_frames(data_dir: Path, episode_id: str, timeout_s: float = TIMEOUT_S) -> None:
    """Until the episode's first frames are in the store (its writer flushes about once a second)."""
    deadline = time.monotonic() + timeout_s
    with _store(data_dir) as store:
        while store.summary(episode_id).n_frames == 0:
            assert time.monotonic() < deadline, f"no frames of {episode_id} stored in {timeout_s:g} s"
            time.sleep(0.1)


def _writer_pid(data_dir: Path, episode_id: str) -> int:
    """The pid of the process writing ``episode_id``: the session's worker, as the store records it."""
    with _store(data_dir) as store, store.session() as db:
        return db.get(EpisodeRow, episode_id).writer_pid


def test_a_crashed_worker_ends_only_its_session_and_limits_and_idle_timeouts_hold(tmp_path):
    env = {**SERVER_ENV, "PANCAKE_MAX_SESSIONS": "2", "PANCAKE_SESSION_IDLE_TIMEOUT_S": "10"}
    with start_server(tmp_path, env=env) as server:
        doomed, other = _create(server.base_url), _create(server.base_url)
        full = httpx.post(f"{server.base_url}/api/sessions", json={"nickname": "bo", "consent": False})
        assert full.status_code == 503 and int(full.headers["Retry-After"]) > 0
        with (
            connect(server.ws_base_url + doomed["ws_url"]) as ws_doomed,
            connect(server.ws_base_url + other["ws_url"]) as ws_other,
        ):
            _hello(ws_doomed, doomed["token"])
            _hello(ws_other, other["token"])
            ws_doomed.send(_pose(1, _next(ws_doomed, "state")["hand"]["position"]))
            hand = _next(ws_other, "state")["hand"]["position"]
            ws_other.send(_pose(1, hand))
            _wait_for_frames(server.data_dir, doomed["episode_id"])
            pid = _writer_pid(server.data_dir, doomed["episode_id"])
            assert pid not in (None, server.process.pid)
            os.kill(pid, signal.SIGKILL)
            error = _next(ws_doomed, "error")
            assert error["code"] == "session_ended" and error["fatal"]
            assert "died" in error["message"]
            with pytest.raises(ConnectionClosed):
                while True:
                    ws_doomed.recv(timeout=TIMEOUT_S)
            ws_other.send(_pose(2, hand))
            _until_seq(ws_other, 2)  # the other session goes on
            listed = [s["session_id"] for s in httpx.get(f"{server.base_url}/api/sessions").json()]
            assert listed == [other["session_id"]]
            with _store(server.data_dir) as store:
                crashed = store.summary(doomed["episode_id"])
            assert crashed.meta.status is EpisodeStatus.ABORTED and crashed.n_frames > 0
            # The other session, left without controller messages, times out.
            error = _next(ws_other, "error", timeout_s=TIMEOUT_S)
            assert error["code"] == "session_ended" and "no controller message" in error["message"]
        assert httpx.get(f"{server.base_url}/api/sessions").json() == []
        assert _create(server.base_url)["session_id"]  # room again


def test_kill_9_of_the_server_mid_episode_leaves_the_episode_aborted_with_its_frames(tmp_path):
    with start_server(tmp_path, env=SERVER_ENV) as server:
        created = _create(server.base_url)
        with connect(server.ws_base_url + created["ws_url"], close_timeout=1) as ws:
            _hello(ws, created["token"])
            hand = _next(ws, "state")["hand"]["position"]
            for seq in range(90):
                ws.send(_pose(seq, np.add(hand, (0.0, 0.0, 0.0005 * seq)).tolist()))
                time.sleep(1 / 60)
            _wait_for_frames(tmp_path, created["episode_id"])
            server.kill9()
    with _store(tmp_path) as store:
        assert store.summary(created["episode_id"]).meta.status is EpisodeStatus.IN_PROGRESS
    with start_server(tmp_path, env=SERVER_ENV), _store(tmp_path) as store:
        episode = store.summary(created["episode_id"])
        assert episode.meta.status is EpisodeStatus.ABORTED
        assert episode.n_frames > 0
        assert store.load_frames(created["episode_id"]).num_rows == episode.n_frames


def test_a_failing_flip_is_alerted_before_the_pancake_leaves_the_griddle(server):
    if default_model_path("flip") is None:
        pytest.skip("the package ships no default flip model (predictor/models/flip.npz)")
    kitchen_seed, commands = scripted_commands("flip", *ALERTING_FLIP)
    # Stepped, so the server plays the very flip the packaged model is checked to alert on
    # (tests/predictor/test_default_model.py): in real time a loaded machine makes the open-loop
    # commands drift from the physics and the flip fails otherwise, or later, or not at all.
    created = _create(server.base_url, seed=kitchen_seed, pacing="stepped")
    player, watcher = _play(server, created, commands)
    alerts = player.of("alert")
    assert len(alerts) == 1, f"expected one flip alert, got {alerts}"
    (alert,) = alerts
    assert alert["segment"] == "flip" and alert["score"] > alert["threshold"]
    assert watcher.of("alert") == alerts  # spectators see it too
    events = {m["kind"]: m for m in reversed(player.of("event"))}  # the first of each kind
    assert events["spatula_grasped"]["t"] <= alert["t"]
    if "pancake_off_griddle" in events:
        assert alert["t"] < events["pancake_off_griddle"]["t"], "the alert came after the pancake fell"
    scores = [m["score"] for m in player.of("state") if m["score"] is not None]
    assert scores and max(scores) >= alert["threshold"]  # the score streams with the state
    metrics = httpx.get(f"{server.base_url}/metrics").text
    assert 'pancake_alerts_total{segment="flip"}' in metrics

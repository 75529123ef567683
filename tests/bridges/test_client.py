"""The shared bridge client against a protocol-speaking server on 127.0.0.1: latest-wins streaming,
reconnect with the same token, server errors, outcomes, and the session-gone cases."""

from __future__ import annotations

import asyncio
import io
import os
import signal
import threading
from http import HTTPStatus

import pytest
from fake_server import FakeServer

from server.bridges.client import (
    BridgeClient,
    ClientConfig,
    InputSlot,
    PoseSample,
    SessionGone,
    run_bridge,
    session_ws_url,
)
from server.bridges.errors import BridgeError
from server.protocol import DeviceKind, Error, ErrorCode, Hello, OutcomeMessage, Pose, Reset


def sample(x: float, grip: float = 0.0) -> PoseSample:
    return PoseSample((x, 0.0, 0.25), (1.0, 0.0, 0.0, 0.0), grip)


def config(server: FakeServer, **kw) -> ClientConfig:
    values = {"backoff_initial_s": 0.05, "backoff_max_s": 0.2, "open_timeout_s": 5.0}
    return ClientConfig(
        server=server.url, session_id="s1", token="tok", device=DeviceKind.GENERIC, **{**values, **kw}
    )


def poses(messages) -> list[Pose]:
    return [m for m in messages if isinstance(m, Pose)]


def play(server: FakeServer, feed, timeout: float = 30.0, **kw):
    """Run a client against ``server`` while ``feed(slot)`` (a thread) writes into the slot."""
    out = io.StringIO()

    async def main():
        async with server.running():
            slot = InputSlot()
            client = BridgeClient(config(server, **kw), slot, out=out)
            thread = threading.Thread(target=feed, args=(slot,), daemon=True)
            thread.start()
            stats = await asyncio.wait_for(client.run(), timeout)
            thread.join(5.0)
            return stats

    return asyncio.run(main()), out.getvalue()


def test_hello_then_poses_latest_wins():
    server = FakeServer()
    server.script = lambda srv, ws, i: srv.record(ws, i, delay=0.002)  # a slow reader

    def feed(slot):
        slot.connected.wait(10.0)
        for i in range(2000):
            slot.put(sample(i * 1e-4))
        slot.close()

    stats, out = play(server, feed, max_rate_hz=500.0)
    hello = server.hellos[0]
    assert isinstance(hello, Hello) and hello.token == "tok" and hello.device == DeviceKind.GENERIC
    received = poses(server.messages[0])
    assert received[-1].position[0] == pytest.approx(1999e-4)  # the newest always arrives
    assert [p.seq for p in received] == sorted({p.seq for p in received})  # increasing, no repeats
    assert len(received) == stats.sent < 2000  # stale samples were replaced, never queued
    assert stats.overwritten > 0 and stats.sent + stats.overwritten <= 2000
    assert "connected to session s1, episode e0" in out


def test_reset_requests_are_all_sent():
    server = FakeServer()

    def feed(slot):
        slot.connected.wait(10.0)
        slot.put(sample(0.0))
        slot.request_reset()
        slot.request_reset()
        slot.close()

    stats, _ = play(server, feed)
    kinds = [type(m) for m in server.messages[0]]
    assert kinds.count(Reset) == 2 == stats.resets and Pose in kinds


def test_reconnects_with_the_same_token_and_resends_the_latest_pose():
    server = FakeServer()

    async def script(srv, ws, index):
        if index == 0:
            await srv.record(ws, index, limit=1)
            await ws.close(1011, "server going away")  # as a dying server would
            return
        await srv.record(ws, index)

    server.script = script

    def feed(slot):
        slot.connected.wait(10.0)
        slot.put(sample(0.01))
        while len(server.hellos) < 2:
            threading.Event().wait(0.01)
        slot.put(sample(0.5))
        slot.close()

    stats, out = play(server, feed)
    assert [h.token for h in server.hellos] == ["tok", "tok"]
    assert stats.connections == 2
    assert poses(server.messages[1])[-1].position[0] == pytest.approx(0.5)
    assert "lost or refused" in out and "resumed session s1, episode e1" in out


def test_a_wrong_token_stops_with_the_servers_reason():
    wrong = Error(code=ErrorCode.NOT_AUTHORISED, message="wrong token for this session", fatal=True)
    server = FakeServer(refuse={0: (wrong, 1008)})
    with pytest.raises(SessionGone, match=r"not_authorised\] wrong token"):
        play(server, lambda slot: None, timeout=10.0)
    assert len(server.messages) == 1  # not retried


def test_a_lost_session_says_to_create_a_new_one():
    lost = Error(code=ErrorCode.SESSION_ENDED, message="no live session 's1'", fatal=True)
    server = FakeServer(refuse={0: (lost, 1008)})
    with pytest.raises(SessionGone, match=r"session_ended.*restarted server has lost.*POST /api/sessions"):
        play(server, lambda slot: None, timeout=10.0)


def test_a_taken_seat_is_retried_until_it_frees():
    taken = Error(
        code=ErrorCode.CONTROLLER_TAKEN, message="another connection controls this session", fatal=True
    )
    server = FakeServer(refuse={0: (taken, 1013), 1: (taken, 1013)})

    def feed(slot):
        slot.connected.wait(10.0)
        slot.put(sample(0.2))
        slot.close()

    stats, out = play(server, feed)
    assert len(server.hellos) == 3 and stats.connections == 1
    assert poses(server.messages[2])[-1].position[0] == pytest.approx(0.2)
    assert out.count("server error [controller_taken]") == 2


def test_a_session_the_server_does_not_know_is_reported_not_retried():
    server = FakeServer()

    def not_found(connection, request):
        return connection.respond(HTTPStatus.NOT_FOUND, "no such session\n")

    async def main():
        async with server.running(process_request=not_found):
            await BridgeClient(config(server), InputSlot(), out=io.StringIO()).run()

    with pytest.raises(SessionGone, match=r"HTTP 404.*restarted server may have lost it.*POST /api/sessions"):
        asyncio.run(asyncio.wait_for(main(), 10.0))


def test_a_close_with_an_application_code_is_reported():
    server = FakeServer()

    async def script(srv, ws, index):
        await ws.close(4404, "session ended")

    server.script = script
    with pytest.raises(SessionGone, match="code 4404: session ended"):
        play(server, lambda slot: None, timeout=10.0)


def test_server_errors_are_printed_and_the_outcome_awaited():
    server = FakeServer()
    outcome = OutcomeMessage(
        episode_id="e0", status="complete", outcome="ok", results={"flip": "ok"}, score=100
    )

    async def script(srv, ws, index):
        await ws.send(Error(code=ErrorCode.RATE_LIMITED, message="slow down").model_dump_json())
        await srv.record(ws, index, limit=1)
        await asyncio.sleep(0.2)
        await ws.send(outcome.model_dump_json())
        await srv.record(ws, index)

    server.script = script

    def feed(slot):
        slot.connected.wait(10.0)
        slot.put(sample(0.0))
        slot.close()

    stats, out = play(server, feed, outcome_wait_s=10.0)
    assert stats.outcomes == [outcome]
    assert "server error [rate_limited]: slow down" in out
    assert "outcome: episode e0 complete: ok [flip: ok] score 100" in out


def test_an_invalid_sample_is_skipped_and_counted():
    server = FakeServer()

    def feed(slot):
        slot.connected.wait(10.0)
        slot.put(PoseSample((0.0, 0.0, 0.2), (2.0, 0.0, 0.0, 0.0), 0.0))  # not a unit quaternion
        slot.close()

    stats, out = play(server, feed)
    assert stats.invalid == 1 and stats.sent == 0 and "skipped an invalid pose" in out


def test_ctrl_c_stops_run_bridge_cleanly():
    server = FakeServer()
    slot = InputSlot()

    def interrupt():
        slot.connected.wait(10.0)
        slot.put(sample(0.1))
        os.kill(os.getpid(), signal.SIGINT)

    async def serve_in_background(ready, done):
        async with server.running():
            ready.set()
            await asyncio.get_running_loop().run_in_executor(None, done.wait)

    # What SIGINT did before: Python's default handler, or SIG_IGN when pytest was started in the
    # background by a shell without job control (which ignores SIGINT for background commands).
    before = signal.getsignal(signal.SIGINT)
    ready, done = threading.Event(), threading.Event()
    server_thread = threading.Thread(
        target=lambda: asyncio.run(serve_in_background(ready, done)), daemon=True
    )
    server_thread.start()
    ready.wait(10.0)
    threading.Thread(target=interrupt, daemon=True).start()
    try:
        stats = run_bridge(config(server), slot, out=io.StringIO())
    finally:
        done.set()
        server_thread.join(10.0)
    assert stats.connections == 1
    assert signal.getsignal(signal.SIGINT) is before  # restored


def test_ws_url_from_the_server_url():
    assert session_ws_url("http://127.0.0.1:8000", "abc") == "ws://127.0.0.1:8000/ws/sessions/abc"
    assert session_ws_url("https://game.example/base/", "abc") == "wss://game.example/base/ws/sessions/abc"
    assert session_ws_url("127.0.0.1:8000", "abc") == "ws://127.0.0.1:8000/ws/sessions/abc"
    with pytest.raises(BridgeError, match="expected a URL"):
        session_ws_url("ftp://x", "abc")
    with pytest.raises(ValueError, match="session id"):
        ClientConfig(server="http://x", session_id="", token="t", device=DeviceKind.GENERIC)

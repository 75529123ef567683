"""``pancake bridge``: argument checks and user errors end in one 'error:' line and status 1."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import threading

import pytest
from fake_server import FakeServer

from server.cli import build_parser, main
from server.protocol import DeviceKind, Pose
from server.sessions.manager import new_control_token


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["bridge", "hydra"], "--session and --token are needed to play (or run --calibrate alone)"),
        (["bridge", "hydra", "--session", "s", "--token", "t", "--device", "{tmp}/none"], "no such device"),
        (["bridge", "hydra", "--calibrate", "--glove", "tcp://x:1"], "expected udp://HOST:PORT"),
        (["bridge", "generic", "--session", "s", "--token", "t", "--server", "ftp://x"], "expected a URL"),
        (["bridge", "generic", "--session", "s", "--token", "t", "--udp", "nowhere"], "expected HOST:PORT"),
        (
            ["bridge", "replay", "nope", "--session", "s", "--token", "t", "--store", "sqlite:///{tmp}/s.db"],
            "no episode 'nope' in the store",
        ),
    ],
)
def test_user_errors(argv, message, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err


def test_session_and_token_are_required_for_generic_and_replay(capsys):
    for argv in (["bridge", "generic"], ["bridge", "replay", "x", "--session", "s"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
    assert "--token" in capsys.readouterr().err


def test_every_control_token_the_server_hands_out_passes_as_a_bridge_argument():
    """A token that began with ``-`` would read as an option (``--token -x...``: "expected one
    argument"); url-safe tokens did so once in 64 sessions."""
    for _ in range(500):
        token = new_control_token()
        args = build_parser().parse_args(["bridge", "generic", "--session", "s", "--token", token])
        assert args.token == token


SESSION = ("--session", "s1", "--token", "tok")


def test_generic_bridge_streams_stdin_lines_to_the_session(tmp_path):
    """``pancake bridge generic`` as a player runs it (a subprocess, poses piped to stdin)."""
    server = FakeServer()
    ready, done = threading.Event(), threading.Event()

    async def serve() -> None:
        async with server.running():
            ready.set()
            await asyncio.get_running_loop().run_in_executor(None, done.wait)

    thread = threading.Thread(target=lambda: asyncio.run(serve()), daemon=True)
    thread.start()
    assert ready.wait(10.0)
    lines = [
        json.dumps({"position": [0.01 * i, 0.0, 0.25], "quaternion": [1, 0, 0, 0], "grip": 0.1 * (i % 10)})
        for i in range(20)
    ]
    lines.insert(5, "garbage")
    try:
        result = subprocess.run(
            [sys.executable, "-m", "server.cli", "bridge", "generic", "--server", server.url, *SESSION],
            input="\n".join(lines) + "\n",
            capture_output=True,
            text=True,
            timeout=120,
            cwd=tmp_path,  # not tests/, whose folders are named like the packages
        )
    finally:
        done.set()
        thread.join(10.0)
    assert result.returncode == 0, result.stderr
    assert "line 6: skipped (not JSON" in result.stderr
    assert "20 inputs accepted, 1 skipped" in result.stderr
    poses = [m for m in server.messages[0] if isinstance(m, Pose)]
    assert poses and poses[-1].position == (0.19, 0.0, 0.25)  # the newest always arrives
    assert server.hellos[0].device == DeviceKind.GENERIC and server.hellos[0].token == "tok"

"""``pancake bridge``: argument checks and user errors end in one 'error:' line and status 1."""

from __future__ import annotations

import pytest

from server.cli import main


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

"""The generic bridge's input: JSON poses checked by the protocol's Pose model, bad lines skipped."""

from __future__ import annotations

import io
import json
import socket

import pytest
from polling import wait_for

from server.bridges.client import InputSlot, PoseSample
from server.bridges.errors import BridgeError
from server.bridges.generic import RESET, LineSource, UdpSource, parse_host_port, parse_pose_json

GOOD = {"position": [0.0, -0.1, 0.25], "quaternion": [1, 0, 0, 0], "grip": 0.5}


def test_a_good_line_is_a_sample():
    sample = parse_pose_json(json.dumps({**GOOD, "fingers": [0.1, 0.2, 0.3, 0.4]}))
    assert sample == PoseSample((0.0, -0.1, 0.25), (1.0, 0.0, 0.0, 0.0), 0.5, (0.1, 0.2, 0.3, 0.4))
    assert parse_pose_json('{"reset": true}') == RESET


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("not json", "not JSON"),
        ("[1, 2, 3]", "JSON object"),
        (json.dumps({**GOOD, "grip": 1.5}), "grip: Input should be less than or equal to 1"),
        (json.dumps({**GOOD, "quaternion": [2, 0, 0, 0]}), "quaternion: .*unit length"),
        (json.dumps({**GOOD, "position": [0, 0]}), "position"),
        (json.dumps({k: v for k, v in GOOD.items() if k != "grip"}), "grip: Field required"),
        (json.dumps({**GOOD, "colour": "red"}), "colour: Extra inputs are not permitted"),
    ],
)
def test_bad_lines_say_which_field(line, message):
    with pytest.raises(ValueError, match=message):
        parse_pose_json(line)


def test_line_source_skips_and_counts_bad_lines_and_closes_at_the_end():
    lines = [json.dumps(GOOD), "oops", "", json.dumps({**GOOD, "grip": 0.9}), '{"reset": true}']
    slot, err = InputSlot(), io.StringIO()
    source = LineSource(io.StringIO("\n".join(lines) + "\n"), slot, err=err).start()
    source.join(5.0)
    snap = slot.take()
    assert snap.closed and snap.version == 2 and snap.sample.grip == 0.9 and snap.resets == 1
    assert (source.accepted, source.skipped) == (3, 1)
    assert err.getvalue().startswith("bridge: line 2: skipped (not JSON")


def test_udp_source_takes_datagrams():
    slot, err = InputSlot(), io.StringIO()
    source = UdpSource("127.0.0.1", 0, slot, err=err).start()
    try:
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sender.sendto(b"{}", source.address)
        sender.sendto(json.dumps(GOOD).encode(), source.address)
        sender.close()
        assert wait_for(lambda: source.accepted + source.skipped == 2)
        assert slot.take().sample.grip == 0.5 and source.skipped == 1
        assert "datagram from 127.0.0.1:" in err.getvalue()
    finally:
        source.close()


def test_host_port():
    assert parse_host_port("127.0.0.1:9871") == ("127.0.0.1", 9871)
    for bad in ("127.0.0.1", ":9871", "host:0", "host:x"):
        with pytest.raises(BridgeError, match="HOST:PORT"):
            parse_host_port(bad)

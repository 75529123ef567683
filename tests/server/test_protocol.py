"""The WebSocket protocol: every bad client message maps to a clear error code; good ones round-trip."""

from __future__ import annotations

import json

import pytest

from server.protocol import (
    MAX_MESSAGE_BYTES,
    Alert,
    ErrorCode,
    Hello,
    Pose,
    ProtocolError,
    State,
    dump_server_message,
    parse_client_message,
    parse_server_message,
)

POSE = {
    "type": "pose",
    "seq": 3,
    "client_time": 1.5,
    "position": [0.1, 0.0, 0.2],
    "quaternion": [1, 0, 0, 0],
    "grip": 0.4,
}


def _pose(**changes) -> str:
    return json.dumps({**POSE, **changes})


@pytest.mark.parametrize(
    ("raw", "code", "text"),
    [
        ("{", ErrorCode.MALFORMED, "not valid JSON"),
        ("[1, 2]", ErrorCode.MALFORMED, "JSON object"),
        ('"pose"', ErrorCode.MALFORMED, "JSON object"),
        ('{"type": "teleport"}', ErrorCode.UNKNOWN_TYPE, "unknown message type"),
        ('{"seq": 1}', ErrorCode.UNKNOWN_TYPE, "unknown message type"),
        (_pose(position=[0, 0, "up"]), ErrorCode.INVALID, "position"),
        (_pose(position=[0, 0]), ErrorCode.INVALID, "position"),
        (_pose(grip=1.5), ErrorCode.INVALID, "grip"),
        (_pose(seq=-1), ErrorCode.INVALID, "seq"),
        (_pose(quaternion=[0, 0, 0, 0]), ErrorCode.INVALID, "zero length"),
        (_pose(quaternion=[2, 0, 0, 0]), ErrorCode.INVALID, "unit length"),
        (_pose(fingers=[0, 0, 0, 3]), ErrorCode.INVALID, "fingers"),
        (_pose(extra=1), ErrorCode.INVALID, "extra"),
        (_pose().replace("0.2]", "NaN]"), ErrorCode.INVALID, "finite"),
        (_pose().replace("0.2]", "Infinity]"), ErrorCode.INVALID, "finite"),
        (_pose().replace("0.2]", "1e999]"), ErrorCode.INVALID, "finite"),
        ('{"type": "hello", "protocol_version": "one"}', ErrorCode.INVALID, "protocol_version"),
        ('{"type": "hello", "protocol_version": 1, "device": "joystick9000"}', ErrorCode.INVALID, "device"),
        ("x" * (MAX_MESSAGE_BYTES + 1), ErrorCode.MESSAGE_TOO_LARGE, "exceeds the limit"),
    ],
)
def test_bad_client_messages_name_their_problem(raw, code, text):
    with pytest.raises(ProtocolError, match=text) as failure:
        parse_client_message(raw)
    assert failure.value.code is code
    assert failure.value.to_message().code is code


def test_good_client_messages_parse():
    pose = parse_client_message(_pose(quaternion=[0.0, 0.0, 0.0, 1.0001]))
    assert isinstance(pose, Pose)
    assert pose.quaternion == pytest.approx((0.0, 0.0, 0.0, 1.0))  # renormalised
    hello = parse_client_message('{"type": "hello", "protocol_version": 1, "device": "hydra", "token": "t"}')
    assert isinstance(hello, Hello) and hello.token == "t"
    assert parse_client_message('{"type": "ping", "client_time": 2.0}').client_time == 2.0


def test_server_messages_round_trip():
    body = {"position": (0.0, 0.0, 0.1), "quaternion": (1.0, 0.0, 0.0, 0.0)}
    state = State(
        t=1.0,
        frame_index=60,
        phase="flip",
        hand=body,
        grip=1.0,
        held="spatula",
        cup=body,
        spatula=body,
        pancake=None,
        fluid={"in_cup": 0, "on_griddle": 0, "spilled": 0},
        last_seq=5,
        score=0.2,
    )
    assert parse_server_message(dump_server_message(state)) == state
    alert = Alert(segment="flip", t=2.0, frame_index=120, score=0.8, threshold=0.5, position=(0.1, 0.0, 0.05))
    assert parse_server_message(dump_server_message(alert)) == alert

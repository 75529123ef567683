"""Fuzzing: every REST operation from the app's own OpenAPI schema (schemathesis), and the
WebSocket message parser (hypothesis), must answer bad input with a client error, never a 500 or a
crash. Seeded through hypothesis's derandomised mode so a failure reproduces."""

from __future__ import annotations

import json
import math
import time

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode

from server.app import create_app
from server.protocol import MAX_MESSAGE_BYTES, ErrorCode, ProtocolError, parse_client_message
from server.settings import Settings

EXAMPLES_PER_OPERATION = 25
FUZZ = settings(
    max_examples=EXAMPLES_PER_OPERATION,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
)


@pytest.fixture(scope="module")
def api_schema(tmp_path_factory):
    settings_ = Settings(data_dir=tmp_path_factory.mktemp("fuzz"), admin_token="fuzz-admin", max_sessions=2)
    app = create_app(settings_)
    with TestClient(app):
        yield schemathesis.openapi.from_asgi("/openapi.json", app)


def _operations(schema) -> list:
    return [result.ok() for result in schema.get_all_operations()]


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE], ids=str)
def test_no_rest_operation_answers_a_server_error(api_schema, mode):
    operations = _operations(api_schema)
    assert {op.path for op in operations} >= {"/api/episodes", "/api/models", "/healthz"}
    fuzzed = []
    for operation in operations:

        @given(case=operation.as_strategy(generation_mode=mode))
        @FUZZ
        def call(case) -> None:
            response = case.call()
            # The one server error that is part of the contract: at capacity, 503 with Retry-After.
            at_capacity = response.status_code == 503 and "retry-after" in response.headers
            assert response.status_code < 500 or at_capacity, (
                f"{case.method} {case.formatted_path} -> {response.status_code}: {response.text[:300]}"
            )

        try:
            call()
        except Unsatisfiable:
            # An operation without parameters or body has no invalid input to generate.
            assert mode is GenerationMode.NEGATIVE, operation
            continue
        fuzzed.append(f"{operation.method.upper()} {operation.path}")
    if mode is GenerationMode.POSITIVE:
        assert len(fuzzed) == len(operations)
    else:  # the operations whose parameters have constraints to break
        assert {"GET /api/episodes", "POST /api/models/train"} <= set(fuzzed), fuzzed


_json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | st.text(max_size=20),
    lambda children: (
        st.lists(children, max_size=5) | st.dictionaries(st.text(max_size=10), children, max_size=5)
    ),
    max_leaves=20,
)
_pose_like = st.fixed_dictionaries(
    {
        "type": st.sampled_from(["pose", "hello", "reset", "ping", "posе", ""]),
        "seq": st.integers(-5, 2**70) | st.floats(allow_nan=True) | st.text(max_size=3),
        "position": st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
        "quaternion": st.lists(st.floats(-2, 2) | st.just(math.nan), max_size=5),
        "grip": st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=3),
        "protocol_version": st.integers(-3, 3),
    },
    optional={"fingers": _json_values, "token": _json_values, "extra": _json_values},
)


@given(raw=st.binary(max_size=300) | st.text(max_size=300))
@FUZZ
def test_arbitrary_bytes_are_refused_with_a_protocol_error(raw):
    try:
        parse_client_message(raw)
    except ProtocolError as exc:
        assert exc.code in set(ErrorCode) and str(exc)


@given(message=_pose_like | st.dictionaries(st.text(max_size=8), _json_values, max_size=6) | _json_values)
@FUZZ
def test_arbitrary_json_is_either_a_valid_message_or_a_protocol_error(message):
    raw = json.dumps(message, allow_nan=True)
    try:
        parsed = parse_client_message(raw)
    except ProtocolError as exc:
        assert exc.code in set(ErrorCode)
        return
    if parsed.type == "pose":  # what got through is a usable target
        assert all(math.isfinite(v) for v in (*parsed.position, *parsed.quaternion, parsed.grip))
        assert abs(sum(c * c for c in parsed.quaternion) - 1.0) < 1e-9


def test_oversized_messages_are_refused_before_parsing():
    with pytest.raises(ProtocolError) as exc:
        parse_client_message(b"{" + b" " * MAX_MESSAGE_BYTES + b"}")
    assert exc.value.code is ErrorCode.MESSAGE_TOO_LARGE


def test_a_live_session_survives_fuzzed_websocket_messages(tmp_path):
    """Generated messages (valid and broken) into a real session's WebSocket: each is answered by an
    error or accepted, never a crash; afterwards the session still answers and still moves the hand."""
    import httpx
    from live_server import start_server
    from websockets.sync.client import connect

    from server.protocol import PROTOCOL_VERSION, parse_server_message

    with start_server(tmp_path / "server", env={"PANCAKE_VIEWER_ENABLED": "0"}) as server:
        body = {"nickname": "fuzz", "consent": False, "phase": "flip", "device": "generic"}
        created = httpx.post(f"{server.base_url}/api/sessions", json=body, timeout=60).json()
        with connect(server.ws_base_url + created["ws_url"], max_size=None) as ws:
            hello = {"type": "hello", "protocol_version": PROTOCOL_VERSION, "token": created["token"]}
            ws.send(json.dumps(hello))
            assert json.loads(ws.recv(timeout=30))["type"] == "welcome"
            probes = iter(range(10**9))

            def answered() -> list[dict]:
                """Everything the server sent until the pong of a fresh ping."""
                probe = float(next(probes))
                ws.send(json.dumps({"type": "ping", "client_time": probe}))
                seen = []
                while True:
                    raw = ws.recv(timeout=30)
                    parse_server_message(raw)  # every reply is a valid message of the protocol
                    message = json.loads(raw)
                    if message["type"] == "pong" and message["client_time"] == probe:
                        return seen
                    seen.append(message)

            @given(message=_pose_like | _json_values | st.binary(max_size=200))
            @settings(max_examples=60, deadline=None, derandomize=True, database=None)
            def send(message) -> None:
                ws.send(message if isinstance(message, bytes) else json.dumps(message, allow_nan=True))
                for reply in answered():
                    if reply["type"] == "error":
                        assert reply["code"] in set(ErrorCode) and not reply["fatal"], reply

            send()
            ws.send(
                json.dumps(
                    {
                        "type": "pose",
                        "seq": 10**6,
                        "position": [0.05, -0.1, 0.25],
                        "quaternion": [1, 0, 0, 0],
                        "grip": 0,
                    }
                )
            )
            deadline = time.monotonic() + 30
            while json.loads(ws.recv(timeout=30)).get("last_seq") != 10**6:
                assert time.monotonic() < deadline, "the hand stopped taking poses after the fuzz"
        assert httpx.get(f"{server.base_url}/api/sessions/{created['session_id']}").status_code == 200

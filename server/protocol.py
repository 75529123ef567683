"""The WebSocket protocol of a game session (``/ws/sessions/{id}``): the documented contract.

Every message is one JSON object with a ``type`` field. Units are SI (m, s, rad), positions are in the
world frame (z up, origin at the centre of the griddle's top), quaternions are ``wxyz``. The protocol
is versioned by :data:`PROTOCOL_VERSION`; a client says which version it speaks in ``hello`` and a
server that does not speak it answers with an ``error`` (code ``unsupported_version``).

Client -> server: :class:`Hello`, :class:`Pose`, :class:`Reset`, :class:`Ping`.
Server -> client: :class:`Welcome`, :class:`State`, :class:`EventMessage`, :class:`Alert`,
:class:`OutcomeMessage`, :class:`Error`, :class:`Pong`.

Input is latest-pose-wins: a pose replaces any pose not yet applied, so a flood never builds a
backlog. Spectators send ``hello`` without a token and only receive.
"""

from __future__ import annotations

import enum
import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator

PROTOCOL_VERSION = 1
MAX_MESSAGE_BYTES = 64 * 1024
"""Largest client message accepted; a larger one is answered with ``message_too_large``."""

Vec3 = Annotated[tuple[float, float, float], Field(description="x, y, z in m (world frame)")]
Quat = Annotated[tuple[float, float, float, float], Field(description="w, x, y, z (unit quaternion)")]


class ErrorCode(enum.StrEnum):
    """Machine-readable reasons of an :class:`Error`."""

    MALFORMED = "malformed"  # not JSON, or not an object
    UNKNOWN_TYPE = "unknown_type"
    INVALID = "invalid"  # a field is missing, of the wrong type or out of range
    MESSAGE_TOO_LARGE = "message_too_large"
    RATE_LIMITED = "rate_limited"
    UNSUPPORTED_VERSION = "unsupported_version"
    NOT_AUTHORISED = "not_authorised"  # a control message without a valid token
    CONTROLLER_TAKEN = "controller_taken"  # another connection controls this session
    HELLO_FIRST = "hello_first"
    SESSION_ENDED = "session_ended"
    OUT_OF_WORKSPACE = "out_of_workspace"  # a pose outside the workspace: applied clamped into it


class DeviceKind(enum.StrEnum):
    """What drives the hand."""

    KEYBOARD = "keyboard"
    GAMEPAD = "gamepad"
    WEBXR = "webxr"
    GIZMO = "gizmo"
    HYDRA = "hydra"
    GENERIC = "generic"
    REPLAY = "replay"
    SCRIPTED = "scripted"


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _finite(values: tuple[float, ...], name: str) -> tuple[float, ...]:
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be finite, got {list(values)}")
    return values


# --- client -> server ---------------------------------------------------------------------------


class Hello(_Message):
    """First message of every connection. ``token`` (the session's control token) makes it the
    controller; without a token the connection is a spectator."""

    type: Literal["hello"] = "hello"
    protocol_version: int = Field(description="the version the client speaks")
    device: DeviceKind = DeviceKind.GENERIC
    token: str | None = Field(default=None, max_length=256)


class Pose(_Message):
    """A target for the hand. ``seq`` increases per connection; ``client_time`` (s) is the client's
    clock, echoed for latency measurement. ``grip`` in [0, 1]; ``fingers`` (index, middle, ring, thumb)
    in [0, 1] replace the grip per finger when given."""

    type: Literal["pose"] = "pose"
    seq: int = Field(ge=0)
    client_time: float = 0.0
    position: Vec3
    quaternion: Quat
    grip: float = Field(ge=0.0, le=1.0)
    fingers: tuple[float, float, float, float] | None = None

    @field_validator("position")
    @classmethod
    def _position_finite(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        return _finite(v, "position")

    @field_validator("quaternion")
    @classmethod
    def _unit_quaternion(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        _finite(v, "quaternion")
        norm = math.sqrt(sum(c * c for c in v))
        if norm < 1e-6:
            raise ValueError(f"quaternion has zero length: {list(v)}")
        if abs(norm - 1.0) > 0.05:
            raise ValueError(f"quaternion must be unit length (wxyz), got norm {norm:.4f}")
        return tuple(c / norm for c in v)

    @field_validator("client_time", "grip")
    @classmethod
    def _scalar_finite(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError(f"must be finite, got {v}")
        return v

    @field_validator("fingers")
    @classmethod
    def _fingers_in_range(cls, v: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if v is not None and not all(math.isfinite(f) and 0.0 <= f <= 1.0 for f in v):
            raise ValueError(f"finger values must lie in [0, 1], got {list(v)}")
        return v


class Reset(_Message):
    """End the current episode (recorded as aborted if unfinished) and start a new one."""

    type: Literal["reset"] = "reset"


class Ping(_Message):
    """Latency probe; answered by a :class:`Pong` echoing ``client_time`` (s)."""

    type: Literal["ping"] = "ping"
    client_time: float = 0.0


ClientMessage = Annotated[Hello | Pose | Reset | Ping, Field(discriminator="type")]
_CLIENT = TypeAdapter(ClientMessage)
CLIENT_TYPES = ("hello", "pose", "reset", "ping")


# --- server -> client ---------------------------------------------------------------------------


class Welcome(_Message):
    """Answer to ``hello``: the session, the connection's role and the current episode."""

    type: Literal["welcome"] = "welcome"
    protocol_version: int = PROTOCOL_VERSION
    session_id: str
    episode_id: str
    role: Literal["controller", "spectator"]
    state_rate_hz: float
    viewer_url: str


class BodyPose(_Message):
    """A body's pose: ``position`` (m) and ``quaternion`` (wxyz)."""

    position: Vec3
    quaternion: Quat


class State(_Message):
    """The scene at simulated time ``t`` (s), sent at a fixed rate. ``phase`` is the task step the
    player is in (``grasp_cup``, ``pour``, ``cook``, ``grasp_spatula``, ``flip``, ``done``);
    ``last_seq`` the newest pose applied (for latency); fluid counts in particles."""

    type: Literal["state"] = "state"
    t: float
    frame_index: int
    phase: str
    hand: BodyPose
    grip: float
    held: str
    cup: BodyPose
    spatula: BodyPose
    pancake: BodyPose | None
    fluid: dict[str, int]
    last_seq: int | None = None
    score: float | None = Field(default=None, description="the online detector's current score")


class EventMessage(_Message):
    """A semantic event (kinds of :class:`sim.episode.EventKind`)."""

    type: Literal["event"] = "event"
    kind: str
    t: float
    frame_index: int
    data: dict[str, Any] = Field(default_factory=dict)


class Alert(_Message):
    """The online detector fired: the ``segment`` (pour or flip) is predicted to fail. ``score`` is
    eq. 10's left side at the time, ``threshold`` its right side; ``position`` the hand's (m)."""

    type: Literal["alert"] = "alert"
    segment: str
    t: float
    frame_index: int
    score: float
    threshold: float
    position: Vec3


class OutcomeMessage(_Message):
    """The judged episode: per phase ``ok`` or the failure kind, the overall outcome and a score."""

    type: Literal["outcome"] = "outcome"
    episode_id: str
    status: str
    outcome: str
    results: dict[str, str]
    score: int
    reason: str | None = None


class Error(_Message):
    """Something the client sent (or did) was refused; the session goes on unless it says otherwise."""

    type: Literal["error"] = "error"
    code: ErrorCode
    message: str
    fatal: bool = False


class Pong(_Message):
    """Answer to ``ping``."""

    type: Literal["pong"] = "pong"
    client_time: float
    server_time: float


ServerMessage = Annotated[
    Welcome | State | EventMessage | Alert | OutcomeMessage | Error | Pong, Field(discriminator="type")
]
_SERVER = TypeAdapter(ServerMessage)


class ProtocolError(ValueError):
    """A client message that cannot be accepted, with the :class:`ErrorCode` to answer it with."""

    def __init__(self, code: ErrorCode, message: str) -> None:
        super().__init__(message)
        self.code = code

    def to_message(self) -> Error:
        return Error(code=self.code, message=str(self))


def parse_client_message(raw: str | bytes) -> Hello | Pose | Reset | Ping:
    """Parse and validate one client message; :class:`ProtocolError` says what is wrong."""
    if len(raw) > MAX_MESSAGE_BYTES:
        raise ProtocolError(
            ErrorCode.MESSAGE_TOO_LARGE,
            f"message of {len(raw)} bytes exceeds the limit of {MAX_MESSAGE_BYTES}",
        )
    try:
        return _CLIENT.validate_json(raw)
    except ValidationError as exc:
        first = exc.errors()[0]
        if first["type"] == "json_invalid":
            raise ProtocolError(ErrorCode.MALFORMED, f"not valid JSON: {first['msg']}") from None
        if first["type"] in ("union_tag_invalid", "union_tag_not_found"):
            raise ProtocolError(
                ErrorCode.UNKNOWN_TYPE, f"unknown message type; expected one of {', '.join(CLIENT_TYPES)}"
            ) from None
        if not first["loc"] or first["type"] in ("model_attributes_type", "model_type"):
            raise ProtocolError(
                ErrorCode.MALFORMED, "a message is a JSON object with a 'type' field"
            ) from None
        where = ".".join(str(p) for p in first["loc"][1:]) or "message"
        raise ProtocolError(ErrorCode.INVALID, f"{where}: {first['msg']}") from None


def dump_server_message(message: BaseModel) -> str:
    """JSON text of a server message."""
    return message.model_dump_json()


def parse_server_message(
    raw: str | bytes,
) -> Welcome | State | EventMessage | Alert | OutcomeMessage | Error | Pong:
    """Parse a server message (for clients, bridges and tests)."""
    return _SERVER.validate_json(raw)

"""The episode data model shared by sim, predictor and server.

An episode is one game: metadata (:class:`EpisodeMeta`), a frame table at a constant
rate (:data:`FRAME_RATE_HZ`, rows of :class:`Frame`, columns of :data:`FRAME_SCHEMA`)
and a list of :class:`Event` records. Segments (:class:`Segment`) are frame ranges cut by
two events.

Units and frames (DESIGN.md): SI units (m, s, kg, rad); world frame z up with its origin at
the centre of the griddle's top surface; quaternions are ``wxyz``. Euler angles
``ax, ay, az`` are the extrinsic x-y-z (roll, pitch, yaw) angles of the hand quaternion,
unwrapped over time by the recorder.

This module imports neither pybullet nor taichi: the predictor and the server read it.
"""

from __future__ import annotations

import enum
import math
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from datetime import UTC, datetime
from importlib import metadata
from typing import Any, Protocol, TypeVar

import numpy as np
import pyarrow as pa

FRAME_RATE_HZ = 60.0
"""Recorded frames per second; every episode's frame table is at this constant rate."""

QUAT_NORM_TOLERANCE = 1e-3
"""A quaternion is accepted as unit when ``| |q| - 1 | <= QUAT_NORM_TOLERANCE``."""


class EventKind(enum.StrEnum):
    """Semantic events detected by the kitchen (debounced) and by the session around it."""

    EPISODE_STARTED = "episode_started"
    EPISODE_ENDED = "episode_ended"
    CUP_GRASPED = "cup_grasped"
    CUP_RELEASED = "cup_released"
    POUR_STARTED = "pour_started"
    POUR_STOPPED = "pour_stopped"
    BATTER_ON_GRIDDLE = "batter_on_griddle"
    BATTER_SPILLED = "batter_spilled"
    PANCAKE_FORMED = "pancake_formed"
    SPATULA_GRASPED = "spatula_grasped"
    SPATULA_RELEASED = "spatula_released"
    SPATULA_TOUCHES_GRIDDLE = "spatula_touches_griddle"
    BLADE_UNDER_PANCAKE = "blade_under_pancake"
    PANCAKE_LIFTED = "pancake_lifted"
    PANCAKE_TURNED = "pancake_turned"
    PANCAKE_LANDED = "pancake_landed"
    PANCAKE_OFF_GRIDDLE = "pancake_off_griddle"
    OBJECT_DROPPED = "object_dropped"
    TARGET_CLAMPED = "target_clamped"
    PHYSICS_ERROR = "physics_error"


class Phase(enum.StrEnum):
    """The two phases of the task; each is judged on its own."""

    POUR = "pour"
    FLIP = "flip"


class Outcome(enum.StrEnum):
    """Result of a phase or of the whole episode."""

    OK = "ok"
    FAILED = "failed"
    NOT_ATTEMPTED = "not_attempted"


class FailureKind(enum.StrEnum):
    """Why a phase failed. The first five belong to the pour, the next four to the flip."""

    SPILLED = "spilled"
    MISSED_GRIDDLE = "missed_griddle"
    TOO_LITTLE = "too_little"
    TOO_MUCH = "too_much"
    TORN = "torn"
    PUSHED_OFF = "pushed_off"
    FELL_OFF = "fell_off"
    NOT_TURNED = "not_turned"
    SPATULA_DROPPED = "spatula_dropped"
    ABORTED = "aborted"


POUR_FAILURES = frozenset(
    {
        FailureKind.SPILLED,
        FailureKind.MISSED_GRIDDLE,
        FailureKind.TOO_LITTLE,
        FailureKind.TOO_MUCH,
        FailureKind.TORN,
        FailureKind.ABORTED,
    }
)
FLIP_FAILURES = frozenset(
    {
        FailureKind.PUSHED_OFF,
        FailureKind.FELL_OFF,
        FailureKind.NOT_TURNED,
        FailureKind.SPATULA_DROPPED,
        FailureKind.ABORTED,
    }
)


class EpisodeStatus(enum.StrEnum):
    """Life cycle of a stored episode."""

    IN_PROGRESS = "in_progress"
    COMPLETE = "complete"
    ABORTED = "aborted"


class HeldObject(enum.StrEnum):
    """What the hand holds by an assisted grasp."""

    NONE = "none"
    CUP = "cup"
    SPATULA = "spatula"


E = TypeVar("E", bound=enum.Enum)


def parse_enum(enum_type: type[E], value: Any, field_name: str) -> E:
    """Convert ``value`` to ``enum_type`` or raise a ``ValueError`` that lists the valid values."""
    if isinstance(value, enum_type):
        return value
    try:
        return enum_type(value)
    except ValueError:
        valid = ", ".join(repr(m.value) for m in enum_type)
        raise ValueError(
            f"{field_name}: unknown {enum_type.__name__} {value!r}; expected one of {valid}"
        ) from None


@dataclass(frozen=True)
class PhaseResult:
    """The judged result of one phase: ``failure`` is set exactly when ``outcome`` is FAILED."""

    phase: Phase
    outcome: Outcome
    failure: FailureKind | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "phase", parse_enum(Phase, self.phase, "phase"))
        object.__setattr__(self, "outcome", parse_enum(Outcome, self.outcome, "outcome"))
        if self.failure is not None:
            object.__setattr__(self, "failure", parse_enum(FailureKind, self.failure, "failure"))
        if (self.outcome is Outcome.FAILED) != (self.failure is not None):
            raise ValueError(
                f"failure: a {self.phase.value} result with outcome {self.outcome.value!r} "
                f"must {'' if self.outcome is Outcome.FAILED else 'not '}name a failure kind"
            )
        allowed = POUR_FAILURES if self.phase is Phase.POUR else FLIP_FAILURES
        if self.failure is not None and self.failure not in allowed:
            raise ValueError(f"failure: {self.failure.value!r} is not a {self.phase.value} failure")

    def to_dict(self) -> dict[str, Any]:
        return {
            "phase": self.phase.value,
            "outcome": self.outcome.value,
            "failure": None if self.failure is None else self.failure.value,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PhaseResult:
        return cls(phase=data["phase"], outcome=data["outcome"], failure=data.get("failure"))


def overall_outcome(results: Iterable[PhaseResult]) -> Outcome:
    """The episode's outcome: FAILED if any phase failed, OK if any phase passed and none failed."""
    outcomes = [r.outcome for r in results]
    if Outcome.FAILED in outcomes:
        return Outcome.FAILED
    if Outcome.OK in outcomes:
        return Outcome.OK
    return Outcome.NOT_ATTEMPTED


def _json_safe(value: Any, path: str) -> Any:
    """Check that event data is plain JSON (str keys, finite numbers), converting numpy scalars/arrays."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, enum.Enum):
        return value.value
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{path}: non-finite number {value!r}")
        return value
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ValueError(f"{path}: keys must be strings, got {k!r}")
            out[k] = _json_safe(v, f"{path}.{k}")
        return out
    if isinstance(value, (list, tuple)):
        return [_json_safe(v, f"{path}[{i}]") for i, v in enumerate(value)]
    raise ValueError(f"{path}: {type(value).__name__} is not JSON data")


@dataclass(frozen=True)
class Event:
    """A semantic event: its kind, time ``t`` (s since episode start), frame index and JSON data."""

    kind: EventKind
    t: float
    frame_index: int
    data: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", parse_enum(EventKind, self.kind, "kind"))
        if not isinstance(self.t, (int, float, np.floating)) or not math.isfinite(self.t) or self.t < 0:
            raise ValueError(f"t: event time must be a finite number >= 0 s, got {self.t!r}")
        object.__setattr__(self, "t", float(self.t))
        if isinstance(self.frame_index, bool) or not isinstance(self.frame_index, (int, np.integer)):
            raise ValueError(f"frame_index: must be an integer, got {self.frame_index!r}")
        if self.frame_index < 0:
            raise ValueError(f"frame_index: must be >= 0, got {self.frame_index}")
        object.__setattr__(self, "frame_index", int(self.frame_index))
        object.__setattr__(self, "data", _json_safe(dict(self.data), "data"))

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind.value,
            "t": self.t,
            "frame_index": self.frame_index,
            "data": dict(self.data),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Event:
        return cls(
            kind=data["kind"], t=data["t"], frame_index=data["frame_index"], data=data.get("data") or {}
        )


def quat_to_euler(quat_wxyz: np.ndarray) -> np.ndarray:
    """Extrinsic x-y-z Euler angles ``(ax, ay, az)`` in rad of unit quaternions ``(..., 4)`` wxyz.

    The same convention as pybullet's ``getEulerFromQuaternion`` (roll about world x, then pitch about
    world y, then yaw about world z). Returns shape ``(..., 3)``; ``ay`` is clipped to [-pi/2, pi/2].
    """
    q = np.asarray(quat_wxyz, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    ax = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    ay = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    az = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([ax, ay, az], axis=-1)


def unwrap_angles(previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """``current`` angles (rad) shifted by multiples of 2 pi to lie within pi of ``previous``.

    Applied frame by frame this unwraps the Euler angles over time, so the predictor's
    derivatives never see a 2 pi jump.
    """
    previous = np.asarray(previous, dtype=np.float64)
    current = np.asarray(current, dtype=np.float64)
    return current + 2.0 * np.pi * np.round((previous - current) / (2.0 * np.pi))


# --- frames -------------------------------------------------------------------------------------

_VECTOR_FIELDS: dict[str, int] = {
    "hand_pos": 3,
    "hand_quat": 4,
    "hand_euler": 3,
    "target_pos": 3,
    "target_quat": 4,
    "fingers": 4,
    "cup_pos": 3,
    "cup_quat": 4,
    "spatula_pos": 3,
    "spatula_quat": 4,
    "pancake_pos": 3,
    "pancake_quat": 4,
}
_QUAT_FIELDS = ("hand_quat", "target_quat", "cup_quat", "spatula_quat", "pancake_quat")
_COUNT_FIELDS = ("fluid_in_cup", "fluid_on_griddle", "fluid_spilled")
IDENTITY_QUAT = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Frame:
    """One recorded frame (one row of the frame table).

    Positions in m (world frame), quaternions wxyz (unit), Euler angles in rad (``ax, ay, az``,
    unwrapped), ``grip`` and ``fingers`` in [0, 1] (0 open, 1 closed; fingers are index, middle,
    ring, thumb), fluid counts in particles. ``pancake_pos``/``pancake_quat`` are meaningful only
    when ``pancake_present`` (before the pancake forms they hold the origin and identity).
    Arrays are stored as float64 tuples; construction validates every field.
    """

    t: float
    frame_index: int
    hand_pos: Sequence[float]
    hand_quat: Sequence[float]
    hand_euler: Sequence[float]
    target_pos: Sequence[float]
    target_quat: Sequence[float]
    grip: float
    fingers: Sequence[float] = (0.0, 0.0, 0.0, 0.0)
    held_object: HeldObject = HeldObject.NONE
    cup_pos: Sequence[float] = (0.0, 0.0, 0.0)
    cup_quat: Sequence[float] = IDENTITY_QUAT
    spatula_pos: Sequence[float] = (0.0, 0.0, 0.0)
    spatula_quat: Sequence[float] = IDENTITY_QUAT
    pancake_present: bool = False
    pancake_pos: Sequence[float] = (0.0, 0.0, 0.0)
    pancake_quat: Sequence[float] = IDENTITY_QUAT
    fluid_in_cup: int = 0
    fluid_on_griddle: int = 0
    fluid_spilled: int = 0

    def __post_init__(self) -> None:
        _check_scalar("t", self.t, minimum=0.0)
        object.__setattr__(self, "t", float(self.t))
        _check_int("frame_index", self.frame_index)
        object.__setattr__(self, "frame_index", int(self.frame_index))
        for name, size in _VECTOR_FIELDS.items():
            object.__setattr__(self, name, _check_vector(name, getattr(self, name), size))
        for name in _QUAT_FIELDS:
            _check_unit_quat(name, getattr(self, name))
        _check_scalar("grip", self.grip, minimum=0.0, maximum=1.0)
        object.__setattr__(self, "grip", float(self.grip))
        for i, v in enumerate(self.fingers):
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"fingers: value {i} is {v}, expected within [0, 1]")
        object.__setattr__(self, "held_object", parse_enum(HeldObject, self.held_object, "held_object"))
        if not isinstance(self.pancake_present, (bool, np.bool_)):
            raise ValueError(f"pancake_present: must be a bool, got {self.pancake_present!r}")
        object.__setattr__(self, "pancake_present", bool(self.pancake_present))
        for name in _COUNT_FIELDS:
            _check_int(name, getattr(self, name))
            object.__setattr__(self, name, int(getattr(self, name)))

    def to_row(self) -> dict[str, Any]:
        """The frame as one row of :data:`FRAME_SCHEMA` (plain Python values)."""
        row = {f.name: getattr(self, f.name) for f in fields(self)}
        row["held_object"] = self.held_object.value
        for name in _VECTOR_FIELDS:
            row[name] = list(row[name])
        return row


def _check_scalar(name: str, value: Any, minimum: float | None = None, maximum: float | None = None) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: expected a number, got {type(value).__name__} {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name}: non-finite value {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name}: {value} is below the minimum {minimum}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name}: {value} is above the maximum {maximum}")


def _check_int(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name}: expected an integer, got {type(value).__name__} {value!r}")
    if value < 0:
        raise ValueError(f"{name}: must be >= 0, got {value}")


def _check_vector(name: str, value: Any, size: int) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {size} numbers, got {value!r}") from None
    if arr.shape != (size,):
        raise ValueError(f"{name}: expected shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: non-finite value in {arr.tolist()}")
    return tuple(arr.tolist())


def _check_unit_quat(name: str, q: Sequence[float]) -> None:
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
        raise ValueError(f"{name}: quaternion (wxyz) must have unit norm, got norm {norm:.6f} for {list(q)}")


def _vec(size: int) -> pa.DataType:
    return pa.list_(pa.float64(), size)


FRAME_SCHEMA = pa.schema(
    [
        pa.field("t", pa.float64(), nullable=False, metadata={"unit": "s"}),
        pa.field("frame_index", pa.int64(), nullable=False),
        pa.field("hand_pos", _vec(3), nullable=False, metadata={"unit": "m", "frame": "world"}),
        pa.field("hand_quat", _vec(4), nullable=False, metadata={"order": "wxyz"}),
        pa.field("hand_euler", _vec(3), nullable=False, metadata={"unit": "rad", "order": "ax,ay,az"}),
        pa.field("target_pos", _vec(3), nullable=False, metadata={"unit": "m", "frame": "world"}),
        pa.field("target_quat", _vec(4), nullable=False, metadata={"order": "wxyz"}),
        pa.field("grip", pa.float64(), nullable=False, metadata={"range": "0..1"}),
        pa.field("fingers", _vec(4), nullable=False, metadata={"order": "index,middle,ring,thumb"}),
        pa.field("held_object", pa.string(), nullable=False),
        pa.field("cup_pos", _vec(3), nullable=False, metadata={"unit": "m"}),
        pa.field("cup_quat", _vec(4), nullable=False, metadata={"order": "wxyz"}),
        pa.field("spatula_pos", _vec(3), nullable=False, metadata={"unit": "m"}),
        pa.field("spatula_quat", _vec(4), nullable=False, metadata={"order": "wxyz"}),
        pa.field("pancake_present", pa.bool_(), nullable=False),
        pa.field("pancake_pos", _vec(3), nullable=False, metadata={"unit": "m"}),
        pa.field("pancake_quat", _vec(4), nullable=False, metadata={"order": "wxyz"}),
        pa.field("fluid_in_cup", pa.int64(), nullable=False, metadata={"unit": "particles"}),
        pa.field("fluid_on_griddle", pa.int64(), nullable=False, metadata={"unit": "particles"}),
        pa.field("fluid_spilled", pa.int64(), nullable=False, metadata={"unit": "particles"}),
    ],
    metadata={"frame_rate_hz": str(FRAME_RATE_HZ), "units": "SI", "frame": "world z up, origin griddle top"},
)
"""Arrow schema of the frame table (one row per :class:`Frame`)."""


def frames_to_table(frames: Sequence[Frame]) -> pa.Table:
    """Frames as an Arrow table with :data:`FRAME_SCHEMA` (an empty table for no frames)."""
    columns = {name: [] for name in FRAME_SCHEMA.names}
    for frame in frames:
        for name, value in frame.to_row().items():
            columns[name].append(value)
    return pa.Table.from_pydict(columns, schema=FRAME_SCHEMA)


def table_to_frames(table: pa.Table) -> list[Frame]:
    """Frames from a table of :data:`FRAME_SCHEMA`; each row is validated as a :class:`Frame`."""
    missing = set(FRAME_SCHEMA.names) - set(table.column_names)
    if missing:
        raise ValueError(f"frame table lacks the columns {sorted(missing)}")
    return [Frame(**row) for row in table.select(FRAME_SCHEMA.names).to_pylist()]


def frame_arrays(table: pa.Table) -> dict[str, np.ndarray]:
    """Columns of a frame table as numpy arrays: vectors as ``(n, k)``, scalars as ``(n,)``."""
    out: dict[str, np.ndarray] = {}
    for name in FRAME_SCHEMA.names:
        column = table.column(name).combine_chunks()
        if name in _VECTOR_FIELDS:
            size = _VECTOR_FIELDS[name]
            out[name] = column.values.to_numpy(zero_copy_only=False).reshape(-1, size)
        elif name == "held_object":
            out[name] = np.asarray(column.to_pylist(), dtype=object)
        else:
            out[name] = column.to_numpy(zero_copy_only=False)
    return out


def validate_frame_table(table: pa.Table) -> pa.Table:
    """Check an incoming frame table column-wise (fast path for bulk imports) and return it cast.

    Raises ``ValueError`` naming the first bad column: a missing column, a non-finite value, a
    wrong vector size, a non-unit quaternion, a grip or finger value outside [0, 1] or a negative count.
    """
    missing = set(FRAME_SCHEMA.names) - set(table.column_names)
    if missing:
        raise ValueError(f"frame table lacks the columns {sorted(missing)}")
    try:
        table = table.select(FRAME_SCHEMA.names).cast(FRAME_SCHEMA)
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError) as exc:
        raise ValueError(f"frame table does not match the frame schema: {exc}") from None
    arrays = frame_arrays(table)
    for name, arr in arrays.items():
        if name == "held_object":
            bad = set(arr.tolist()) - {h.value for h in HeldObject}
            if bad:
                raise ValueError(f"held_object: unknown values {sorted(bad)}")
            continue
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: non-finite value in the frame table")
        if name in _COUNT_FIELDS and np.any(arr < 0):
            raise ValueError(f"{name}: negative particle count")
    for name in _QUAT_FIELDS:
        norms = np.linalg.norm(arrays[name], axis=1)
        if np.any(np.abs(norms - 1.0) > QUAT_NORM_TOLERANCE):
            raise ValueError(f"{name}: quaternion (wxyz) must have unit norm")
    for name in ("grip", "fingers"):
        if np.any((arrays[name] < 0.0) | (arrays[name] > 1.0)):
            raise ValueError(f"{name}: value outside [0, 1]")
    if np.any(np.diff(arrays["frame_index"]) <= 0):
        raise ValueError("frame_index: frame indices must increase strictly")
    return table


# --- episodes and segments ----------------------------------------------------------------------


def software_version() -> str:
    """The installed pancake-kitchen version ('' when running from a tree that was never installed)."""
    try:
        return metadata.version("pancake-kitchen")
    except metadata.PackageNotFoundError:
        return ""


def new_episode_id() -> str:
    """A fresh, globally unique episode id (a UUID4 hex string)."""
    return uuid.uuid4().hex


@dataclass(frozen=True)
class EpisodeMeta:
    """Metadata of one episode.

    ``scene_config`` is the kitchen's configuration as JSON data and ``seed`` its random seed, so an
    episode can be replayed; ``player_params`` holds a scripted player's sampled parameters (hidden
    from the predictor). ``results`` holds one :class:`PhaseResult` per judged phase.
    """

    episode_id: str = field(default_factory=new_episode_id)
    player: str = "anonymous"
    device: str = "unknown"
    seed: int = 0
    scene_config: Mapping[str, Any] = field(default_factory=dict)
    software_version: str = ""
    frame_rate_hz: float = FRAME_RATE_HZ
    started_at: datetime = field(default_factory=lambda: datetime.now(UTC))
    status: EpisodeStatus = EpisodeStatus.IN_PROGRESS
    results: tuple[PhaseResult, ...] = ()
    player_params: Mapping[str, Any] = field(default_factory=dict)
    dataset: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.episode_id, str) or not self.episode_id:
            raise ValueError(f"episode_id: must be a non-empty string, got {self.episode_id!r}")
        for name in ("player", "device"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f"{name}: must be a non-empty string, got {value!r}")
        _check_int("seed", self.seed)
        _check_scalar("frame_rate_hz", self.frame_rate_hz, minimum=1e-9)
        object.__setattr__(self, "status", parse_enum(EpisodeStatus, self.status, "status"))
        results = tuple(r if isinstance(r, PhaseResult) else PhaseResult.from_dict(r) for r in self.results)
        phases = [r.phase for r in results]
        if len(set(phases)) != len(phases):
            raise ValueError(f"results: one result per phase, got {[p.value for p in phases]}")
        object.__setattr__(self, "results", results)
        object.__setattr__(self, "scene_config", _json_safe(dict(self.scene_config), "scene_config"))
        object.__setattr__(self, "player_params", _json_safe(dict(self.player_params), "player_params"))
        if self.started_at.tzinfo is None:
            raise ValueError("started_at: must be timezone-aware (UTC)")

    @property
    def outcome(self) -> Outcome:
        """The overall outcome (see :func:`overall_outcome`)."""
        return overall_outcome(self.results)

    def result(self, phase: Phase) -> PhaseResult | None:
        """The result of ``phase``, or None when it was not judged."""
        return next((r for r in self.results if r.phase is Phase(phase)), None)

    def to_dict(self) -> dict[str, Any]:
        return {
            "episode_id": self.episode_id,
            "player": self.player,
            "device": self.device,
            "seed": self.seed,
            "scene_config": dict(self.scene_config),
            "software_version": self.software_version,
            "frame_rate_hz": self.frame_rate_hz,
            "started_at": self.started_at.isoformat(),
            "status": self.status.value,
            "results": [r.to_dict() for r in self.results],
            "outcome": self.outcome.value,
            "player_params": dict(self.player_params),
            "dataset": self.dataset,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EpisodeMeta:
        started = data.get("started_at")
        if isinstance(started, str):
            started = datetime.fromisoformat(started)
        kwargs = {k: data[k] for k in _META_FIELDS if k in data and k != "started_at"}
        if started is not None:
            kwargs["started_at"] = started
        return cls(**kwargs)


_META_FIELDS = tuple(f.name for f in fields(EpisodeMeta))


SEGMENT_BOUNDS: dict[Phase, tuple[EventKind, EventKind]] = {
    Phase.POUR: (EventKind.CUP_GRASPED, EventKind.CUP_RELEASED),
    Phase.FLIP: (EventKind.SPATULA_GRASPED, EventKind.SPATULA_RELEASED),
}
"""The events that open and close each segment kind (DESIGN.md)."""


@dataclass(frozen=True)
class Segment:
    """A named frame range ``[start_frame, end_frame)`` cut by two events."""

    phase: Phase
    start_frame: int
    end_frame: int
    start_event: EventKind
    end_event: EventKind

    def __post_init__(self) -> None:
        object.__setattr__(self, "phase", parse_enum(Phase, self.phase, "phase"))
        object.__setattr__(self, "start_event", parse_enum(EventKind, self.start_event, "start_event"))
        object.__setattr__(self, "end_event", parse_enum(EventKind, self.end_event, "end_event"))
        _check_int("start_frame", self.start_frame)
        _check_int("end_frame", self.end_frame)
        if self.end_frame <= self.start_frame:
            raise ValueError(f"end_frame: {self.end_frame} must be after start_frame {self.start_frame}")

    @property
    def length(self) -> int:
        return self.end_frame - self.start_frame

    def slice(self) -> slice:
        """A slice selecting the segment's rows of the frame table."""
        return slice(self.start_frame, self.end_frame)


def cut_segments(events: Sequence[Event], phase: Phase, n_frames: int | None = None) -> list[Segment]:
    """Segments of ``phase`` cut by its opening and closing events (:data:`SEGMENT_BOUNDS`).

    Each opening event pairs with the next closing event. An opening event without a closing one
    runs to ``n_frames`` when it is given (an episode that ended holding the object), else is
    dropped. Segments shorter than two frames are dropped.
    """
    start_kind, end_kind = SEGMENT_BOUNDS[Phase(phase)]
    segments: list[Segment] = []
    open_event: Event | None = None
    for event in sorted(events, key=lambda e: (e.frame_index, e.t)):
        if event.kind is start_kind and open_event is None:
            open_event = event
        elif event.kind is end_kind and open_event is not None:
            if event.frame_index - open_event.frame_index >= 2:
                segments.append(
                    Segment(phase, open_event.frame_index, event.frame_index, start_kind, end_kind)
                )
            open_event = None
    if open_event is not None and n_frames is not None and n_frames - open_event.frame_index >= 2:
        segments.append(Segment(phase, open_event.frame_index, n_frames, start_kind, end_kind))
    return segments


class EpisodeSink(Protocol):
    """Where a recorder writes an episode while it is played (the store implements it)."""

    def begin(self, meta: EpisodeMeta) -> None:
        """Start the episode (status in_progress)."""

    def append_frames(self, frames: Sequence[Frame]) -> None:
        """Append frames in order; a sink may buffer but must persist at least once a second."""

    def append_events(self, events: Sequence[Event]) -> None:
        """Append events in order."""

    def finish(self, status: EpisodeStatus, results: Sequence[PhaseResult]) -> None:
        """Close the episode with its final status and judged results, flushing everything."""


@dataclass
class MemorySink:
    """An in-memory :class:`EpisodeSink` for tests and for headless runs."""

    meta: EpisodeMeta | None = None
    frames: list[Frame] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    status: EpisodeStatus | None = None
    results: tuple[PhaseResult, ...] = ()

    def begin(self, meta: EpisodeMeta) -> None:
        self.meta, self.frames, self.events, self.status, self.results = meta, [], [], None, ()

    def append_frames(self, frames: Sequence[Frame]) -> None:
        self.frames.extend(frames)

    def append_events(self, events: Sequence[Event]) -> None:
        self.events.extend(events)

    def finish(self, status: EpisodeStatus, results: Sequence[PhaseResult]) -> None:
        self.status = parse_enum(EpisodeStatus, status, "status")
        self.results = tuple(results)

    def table(self) -> pa.Table:
        """The recorded frames as an Arrow table."""
        return frames_to_table(self.frames)

"""Synthetic episodes of known structure, built as real :class:`~sim.episode.Frame` and
:class:`~sim.episode.Event` records, for tests and benchmarks of the predictor.

Each episode holds one segment of ``phase`` (grasp .. release events) in which the hand moves
through five sub-motions (for the flip: to the griddle, down to the blade's angle, slide under,
lift, turn; for the pour: lift, carry, tilt, hold, tilt back) between key poses, each with a
minimum-jerk profile. Timing varies like a human's: a per-style tempo times a per-trial lognormal
factor per sub-motion. Position noise (``pos_noise_m``), angle noise (``angle_noise_rad``) and
timestamp jitter of the recorder are added.

Failures deviate early, in sub-motion 1 and 2: the blade (or cup) angle is off by
``tilt_error_rad`` in ``ay`` and the sub-motion 2 is faster by ``speed_factor``; the failure event
(pancake off the griddle / batter spilled) follows sub-motion 2. The deviations are recorded in
``meta.player_params`` (``tilt_error_rad``, ``speed_factor``, ``tempo``, ``style``), the hidden
parameters an oracle may read. The onset event (:data:`predictor.segmentation.ONSET_EVENTS`) comes
where the kitchen's would: the pour starts as the cup's tilt begins (sub-motion 2), the blade is
under the pancake as the slide ends (sub-motion 3 begins).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from predictor.segmentation import ONSET_EVENTS
from sim.episode import (
    EpisodeMeta,
    EpisodeStatus,
    Event,
    EventKind,
    FailureKind,
    Frame,
    HeldObject,
    Outcome,
    Phase,
    PhaseResult,
    frames_to_table,
    new_episode_id,
)

# Key poses (x, y, z m; ax, ay, az rad) at the boundaries of the five sub-motions.
_KEYS = {
    Phase.FLIP: np.array(
        [
            [0.25, 0.10, 0.15, 0.0, 0.0, 0.3],
            [0.12, 0.02, 0.06, 0.0, 0.20, 0.1],
            [0.08, 0.00, 0.012, 0.0, 0.12, 0.0],
            [0.00, 0.00, 0.006, 0.0, 0.05, 0.0],
            [0.00, 0.00, 0.10, 0.0, 0.05, 0.0],
            [0.00, 0.00, 0.12, 2.6, 0.05, 0.0],
        ]
    ),
    Phase.POUR: np.array(
        [
            [0.25, -0.10, 0.05, 0.0, 0.0, 0.0],
            [0.25, -0.10, 0.18, 0.0, 0.0, 0.0],
            [0.02, 0.00, 0.15, 0.0, 0.05, 0.2],
            [0.02, 0.00, 0.15, 1.6, 0.05, 0.2],
            [0.02, 0.00, 0.15, 1.7, 0.05, 0.2],
            [0.02, 0.00, 0.15, 0.2, 0.05, 0.2],
        ]
    ),
}
_MEAN_DURATIONS_S = (0.6, 0.7, 0.7, 0.5, 0.6)
_FAILURE = {Phase.FLIP: FailureKind.PUSHED_OFF, Phase.POUR: FailureKind.SPILLED}
_FAILURE_EVENT = {Phase.FLIP: EventKind.PANCAKE_OFF_GRIDDLE, Phase.POUR: EventKind.BATTER_SPILLED}
_ONSET_MOTION = {Phase.FLIP: 3, Phase.POUR: 2}
"""Per phase, the sub-motion its onset event (:data:`~predictor.segmentation.ONSET_EVENTS`) opens."""
_BOUNDS = {
    Phase.FLIP: (EventKind.SPATULA_GRASPED, EventKind.SPATULA_RELEASED, HeldObject.SPATULA),
    Phase.POUR: (EventKind.CUP_GRASPED, EventKind.CUP_RELEASED, HeldObject.CUP),
}


@dataclass(frozen=True)
class SyntheticEpisode:
    """An episode as the store returns it: metadata, frame table and events."""

    meta: EpisodeMeta
    frames: pa.Table
    events: list[Event]


def euler_to_quat(euler: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` wxyz of extrinsic x-y-z Euler angles ``(..., 3)`` rad
    (the inverse of :func:`sim.episode.quat_to_euler` for ``|ay| < pi/2``)."""
    e = np.asarray(euler, dtype=np.float64)
    cx, sx = np.cos(e[..., 0] / 2), np.sin(e[..., 0] / 2)
    cy, sy = np.cos(e[..., 1] / 2), np.sin(e[..., 1] / 2)
    cz, sz = np.cos(e[..., 2] / 2), np.sin(e[..., 2] / 2)
    w = cz * cy * cx + sz * sy * sx
    x = cz * cy * sx - sz * sy * cx
    y = cz * sy * cx + sz * cy * sx
    z = sz * cy * cx - cz * sy * sx
    return np.stack([w, x, y, z], axis=-1)


def _min_jerk(n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n, endpoint=False) + 1.0 / n
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def synthetic_trajectory(
    phase: Phase,
    durations_frames: np.ndarray,
    tilt_error_rad: float,
    rng: np.random.Generator,
    pos_noise_m: float = 5e-4,
    angle_noise_rad: float = 5e-3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hand positions ``(n, 3)`` m, Euler angles ``(n, 3)`` rad and the planted sub-motion index
    ``(n,)`` of one segment whose five sub-motions last ``durations_frames`` frames."""
    keys = _KEYS[Phase(phase)].copy()
    keys[[2, 3], 4] += tilt_error_rad  # the blade / cup angle during approach and slide
    poses, labels = [keys[0][None, :]], [np.zeros(1, dtype=np.int64)]
    for k, n in enumerate(durations_frames):
        s = _min_jerk(int(n))[:, None]
        poses.append(keys[k] + s * (keys[k + 1] - keys[k]))
        labels.append(np.full(int(n), k, dtype=np.int64))
    pose = np.concatenate(poses)
    label = np.concatenate(labels)
    pose[:, :3] += rng.normal(0.0, pos_noise_m, (pose.shape[0], 3))
    pose[:, 3:] += rng.normal(0.0, angle_noise_rad, (pose.shape[0], 3))
    return pose[:, :3], pose[:, 3:], label


def make_episode(
    phase: Phase | str,
    failed: bool,
    style: str,
    rng: np.random.Generator,
    rate_hz: float = 60.0,
    tempo: float = 1.0,
    dataset: str = "synthetic",
    lead_in_frames: int = 12,
    episode_id: str | None = None,
) -> SyntheticEpisode:
    """One synthetic episode (see the module docstring); ``failed`` plants an early deviation.
    ``episode_id`` names it (a fresh UUID when None)."""
    phase = Phase(phase)
    jitter = rng.lognormal(0.0, 0.15, size=5)
    durations = np.array(_MEAN_DURATIONS_S) * tempo * jitter
    tilt_error = float(rng.uniform(0.25, 0.45) if failed else abs(rng.normal(0.0, 0.04)))
    speed = float(rng.uniform(1.6, 2.2) if failed else rng.uniform(0.9, 1.2))
    durations[2] /= speed
    n_sub = np.maximum(np.round(durations * rate_hz).astype(int), 4)
    pos, euler, _ = synthetic_trajectory(phase, n_sub, tilt_error, rng)
    start_kind, end_kind, held = _BOUNDS[phase]
    rest = np.tile(np.concatenate([pos[0], euler[0]]), (lead_in_frames, 1))
    all_pos = np.concatenate([rest[:, :3], pos, np.tile(pos[-1], (6, 1))])
    all_euler = np.concatenate([rest[:, 3:], euler, np.tile(euler[-1], (6, 1))])
    quats = euler_to_quat(all_euler)
    grasp, release = lead_in_frames, lead_in_frames + pos.shape[0]
    frames = []
    for i in range(all_pos.shape[0]):
        t = max(0.0, i / rate_hz + float(rng.normal(0.0, 1e-3)))
        holding = grasp <= i < release
        frames.append(
            Frame(
                t=t,
                frame_index=i,
                hand_pos=all_pos[i],
                hand_quat=quats[i],
                hand_euler=all_euler[i],
                target_pos=all_pos[i],
                target_quat=quats[i],
                grip=1.0 if holding else 0.0,
                held_object=held if holding else HeldObject.NONE,
            )
        )
    n = len(frames)
    onset = grasp + 1 + int(n_sub[: _ONSET_MOTION[phase]].sum())
    events = [
        Event(EventKind.EPISODE_STARTED, 0.0, 0),
        Event(start_kind, grasp / rate_hz, grasp),
        Event(ONSET_EVENTS[phase], onset / rate_hz, onset),
        Event(end_kind, release / rate_hz, release),
        Event(EventKind.EPISODE_ENDED, (n - 1) / rate_hz, n - 1),
    ]
    if failed:
        mark = grasp + 1 + int(n_sub[:3].sum()) + 3
        events.insert(3, Event(_FAILURE_EVENT[phase], mark / rate_hz, mark, {"synthetic": True}))
    result = PhaseResult(phase, Outcome.FAILED if failed else Outcome.OK, _FAILURE[phase] if failed else None)
    meta = EpisodeMeta(
        episode_id=episode_id or new_episode_id(),
        player=f"scripted-{style}",
        device="scripted",
        seed=int(rng.integers(0, 2**31)),
        status=EpisodeStatus.COMPLETE,
        results=(result,),
        player_params={"style": style, "tilt_error_rad": tilt_error, "speed_factor": speed, "tempo": tempo},
        dataset=dataset,
        frame_rate_hz=rate_hz,
    )
    return SyntheticEpisode(meta, frames_to_table(frames), events)


def make_dataset(
    phase: Phase | str,
    n_ok: int,
    n_failed: int,
    n_styles: int = 4,
    seed: int = 0,
    dataset: str = "synthetic",
) -> list[SyntheticEpisode]:
    """``n_ok`` successful and ``n_failed`` failed episodes spread over ``n_styles`` player styles
    (each style with its own tempo), reproducible from ``seed``, their ids included (a hash of the
    arguments and the episode's index, so sets made with other arguments do not share ids)."""
    if n_styles < 1:
        raise ValueError(f"n_styles: must be >= 1, got {n_styles}")
    rng = np.random.default_rng(seed)
    tempos = rng.uniform(0.8, 1.25, size=n_styles)
    labels = [False] * n_ok + [True] * n_failed
    episodes = []
    for i, failed in enumerate(labels):
        style = i % n_styles
        key = f"{Phase(phase).value}/{dataset}/{seed}/{n_ok}/{n_failed}/{n_styles}/{i}"
        episodes.append(
            make_episode(
                phase,
                failed,
                f"style{style}",
                rng,
                tempo=float(tempos[style]),
                dataset=dataset,
                episode_id=hashlib.sha256(key.encode()).hexdigest()[:32],
            )
        )
    return episodes


def planted_sequences(
    n_sequences: int, n_states: int, n_features: int, rng: np.random.Generator, mean_length: int = 30
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Sequences ``(n_i, n_features)`` of ``n_states`` consecutive Gaussian blocks (block ``s`` has mean
    ``3 s`` in every feature, unit variance) and their planted state labels ``(n_i,)``."""
    xs, labels = [], []
    for _ in range(n_sequences):
        lengths = np.maximum(rng.poisson(mean_length, n_states), 3)
        label = np.repeat(np.arange(n_states), lengths)
        xs.append(3.0 * label[:, None] + rng.normal(0.0, 1.0, (label.size, n_features)))
        labels.append(label)
    return xs, labels


__all__ = [
    "SyntheticEpisode",
    "euler_to_quat",
    "make_dataset",
    "make_episode",
    "planted_sequences",
    "synthetic_trajectory",
]

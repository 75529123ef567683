"""Judging recorded episodes again: their commands replayed on a fresh kitchen, optionally offset.

A stored episode holds its kitchen's configuration and seed and, frame by frame, the command the
hand was given (:class:`server.bridges.replay.Recording`). Played again on a local kitchen of the
same configuration and seed, the physics judges it again. Unchanged, the replay is the recording up
to round-off: a frame holds the command's quaternion as the kitchen normalised it, and normalising it
again can move its last bit, so a flow as chaotic as poured batter can grow even that into another
label. With every commanded position shifted by a constant offset far below what a player or a
tracker can control (``offset_m``, say 0.1 mm), it measures how many labels hang on such detail:
outcomes that no predictor reading the hand's trajectory can foresee, where the hand kept to its
path (:attr:`Rejudged.path_deviation`). Once the replay's events diverge from the recording's (batter
lands elsewhere, a grasp comes a frame sooner), the scene pushes the hand otherwise and its path
follows; :attr:`Rejudged.deviation_before` is the hand's deviation up to that frame only, so a hand
the new flow pushed is told apart from one that strayed first and caused the new events.
"""

from __future__ import annotations

import multiprocessing
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from server.bridges.errors import BridgeError
from server.bridges.replay import Recording
from server.store import Store
from sim.config import KitchenConfig
from sim.episode import EpisodeStatus, Event, PhaseResult, frame_arrays
from sim.kitchen import Command, Kitchen


def result_text(results: Sequence[PhaseResult]) -> str:
    """``"pour:ok,flip:fell_off"``: each phase's failure kind, or its outcome when it did not fail."""
    parts = [f"{r.phase.value}:{r.failure.value if r.failure else r.outcome.value}" for r in results]
    return ",".join(parts) or "-"


@dataclass(frozen=True)
class Rejudged:
    """One episode judged again: ``recorded`` and ``replayed`` results, as :func:`result_text`
    writes them, the ``offset`` (3,) m added to every commanded position, and ``path_deviation``
    (m): how far the replayed hand strayed from its recorded path shifted by the offset, at most
    over the frames both have. ``diverged_at`` (s) is when the replay's events first differ from the
    recorded ones (None: they agree), ``deviation_before`` (m) the path deviation over the frames
    before it (all frames when they agree). A label that changes while the path stayed within a
    fraction of a millimetre until the events diverged is one the hand's trajectory does not decide."""

    episode_id: str
    player: str
    recorded: str
    replayed: str
    offset: tuple[float, float, float]
    path_deviation: float
    deviation_before: float
    diverged_at: float | None

    @property
    def changed(self) -> bool:
        return self.recorded != self.replayed


@dataclass(frozen=True)
class Replay:
    """A replay's judged ``results``, its ``events`` and the hand's position ``hand_pos`` (n, 3) m
    after each command, at frames ``frame_index`` (n,) (the recorded frames 1 .. n)."""

    results: list[PhaseResult]
    events: list[Event]
    hand_pos: np.ndarray
    frame_index: np.ndarray


def first_divergence(recorded: Sequence[Event], replayed: Sequence[Event]) -> Event | None:
    """The first event, of either list, where the two lists' kinds or frames differ (the earlier
    of the two at the first differing place; the longer list's next one when one list is a prefix
    of the other); None when they agree. Event data (particle counts, say) is not compared."""
    for a, b in zip(recorded, replayed, strict=False):
        if (a.kind, a.frame_index) != (b.kind, b.frame_index):
            return a if a.frame_index <= b.frame_index else b
    longer = recorded if len(recorded) > len(replayed) else replayed
    shorter = min(len(recorded), len(replayed))
    return longer[shorter] if len(longer) > shorter else None


def replay_results(recording: Recording, config: KitchenConfig, seed: int, offset: np.ndarray) -> Replay:
    """``recording``'s commands played on a fresh kitchen of ``config`` and ``seed``, every
    commanded position shifted by ``offset`` (3,) m, until the commands end or the episode is done;
    the episode is then ended as a recorder ends it (the grasp released) and judged."""
    commands = [
        Command(position=tuple(position + offset), quat=tuple(quat), grip=float(grip))
        for position, quat, grip in zip(
            recording.positions, recording.quaternions, recording.grip, strict=True
        )
    ]
    kitchen = Kitchen(config)
    try:
        kitchen.reset(seed)
        steps = kitchen.run(commands)
        kitchen.end()
        return Replay(
            kitchen.judge(),
            kitchen.events,
            np.array([step.state.hand_pos for step in steps]).reshape(-1, 3),
            np.array([step.state.frame_index for step in steps], dtype=np.int64),
        )
    finally:
        kitchen.close()


def rejudge_episode(store_url: str, episode_id: str, offset: tuple[float, float, float]) -> Rejudged:
    """Load one complete episode from the store at ``store_url`` and judge it again (the worker)."""
    store = Store.open(store_url, recover=False)
    try:
        episode = store.load_episode(episode_id)
    finally:
        store.close()
    meta = episode.meta
    if meta.status is not EpisodeStatus.COMPLETE:
        raise ValueError(f"episode {episode_id} is {meta.status.value}; only complete episodes have a label")
    try:
        recording = Recording.from_episode(episode)
    except BridgeError as exc:
        raise ValueError(str(exc)) from None
    shift = np.asarray(offset, dtype=np.float64)
    replay = replay_results(recording, KitchenConfig.from_dict(dict(meta.scene_config)), meta.seed, shift)
    recorded_path = frame_arrays(episode.frames)["hand_pos"][1:]
    n = min(len(replay.hand_pos), len(recorded_path))
    deviation = np.linalg.norm(replay.hand_pos[:n] - recorded_path[:n] - shift, axis=1)
    diverged = first_divergence(episode.events, replay.events)
    before = deviation if diverged is None else deviation[replay.frame_index[:n] < diverged.frame_index]
    return Rejudged(
        episode_id,
        meta.player,
        result_text(meta.results),
        result_text(replay.results),
        offset,
        float(deviation.max(initial=0.0)),
        float(before.max(initial=0.0)),
        None if diverged is None else diverged.t,
    )


def offsets(n: int, offset_m: float, seed: int) -> list[tuple[float, float, float]]:
    """``n`` offsets of length ``offset_m`` (m), each in a direction drawn uniformly on the sphere
    from ``seed``'s stream, in order (so the i-th episode's offset depends only on the seed and i)."""
    if not (offset_m >= 0.0 and np.isfinite(offset_m)):
        raise ValueError(f"offset: a length in m >= 0 expected, got {offset_m!r}")
    directions = np.random.default_rng(seed).normal(size=(n, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return [tuple(float(v) for v in d * offset_m) for d in directions]


def _rejudge_star(args: tuple[str, str, tuple[float, float, float]]) -> Rejudged:
    return rejudge_episode(*args)


def rejudge_all(
    store_url: str, episode_ids: Sequence[str], offset_m: float, seed: int = 0, workers: int = 1
) -> Iterator[Rejudged]:
    """Judge ``episode_ids`` again, each with its offset from :func:`offsets`, in their order, on
    ``workers`` processes (spawned: pybullet and taichi are not fork-safe)."""
    tasks = [
        (store_url, eid, off)
        for eid, off in zip(episode_ids, offsets(len(episode_ids), offset_m, seed), strict=True)
    ]
    if workers <= 1:
        yield from (_rejudge_star(t) for t in tasks)
        return
    with multiprocessing.get_context("spawn").Pool(workers, maxtasksperchild=50) as pool:
        yield from pool.imap(_rejudge_star, tasks)


def summary_lines(rejudged: Sequence[Rejudged]) -> list[str]:
    """How many episodes changed result, overall and by recorded result (Markdown table rows), and
    how far their hands strayed from the recorded paths."""
    by_label: Counter[str] = Counter(r.recorded for r in rejudged)
    changed: Counter[str] = Counter(r.recorded for r in rejudged if r.changed)
    n, k = len(rejudged), sum(changed.values())
    lines = [f"{k} of {n} episode(s) judged differently ({k / max(n, 1):.1%})"]
    for name, group in (("all", rejudged), ("changed", [r for r in rejudged if r.changed])):
        if group:
            for what, attr in (("", "path_deviation"), (" until the events diverged", "deviation_before")):
                mm = np.array([getattr(r, attr) for r in group]) * 1e3
                lines.append(
                    f"hand path's deviation from the recorded one{what}, mm ({name}): "
                    f"median {np.median(mm):.3f}, largest {mm.max():.3f}"
                )
    lines += [
        "",
        "| recorded | episodes | changed |",
        "|---|---:|---:|",
    ]
    for label in sorted(by_label):
        lines.append(
            f"| {label} | {by_label[label]} | {changed[label]} ({changed[label] / by_label[label]:.1%}) |"
        )
    moves = Counter((r.recorded, r.replayed) for r in rejudged if r.changed)
    if moves:
        lines += ["", "| recorded | replayed | episodes |", "|---|---|---:|"]
        lines += [f"| {a} | {b} | {m} |" for (a, b), m in sorted(moves.items())]
    return lines

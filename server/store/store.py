"""The episode store: every recorded game lands here, written incrementally while it is played.

The embedded default is a SQLite file (WAL mode, safe for several writer processes); any
SQLAlchemy URL works, PostgreSQL for a store shared by several servers. Opening a store applies
the migrations and marks episodes whose writer has died as ``aborted`` (kept, never deleted).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import pyarrow as pa
from sqlalchemy import Engine, Select, func, select, update
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session, sessionmaker

from server.store import migrate
from server.store.chunks import decode_frames, encode_frames
from server.store.engine import StoreError, make_engine
from server.store.liveness import WriterIdentity, current_writer, writer_is_alive
from server.store.tables import EpisodeRow, EventRow, FrameChunkRow, PlayerRow
from sim.episode import (
    FRAME_SCHEMA,
    EpisodeMeta,
    EpisodeStatus,
    Event,
    Outcome,
    Phase,
    PhaseResult,
    overall_outcome,
    parse_enum,
    validate_frame_table,
)

log = logging.getLogger(__name__)

DEFAULT_STALE_AFTER = timedelta(minutes=2)
"""A writer on another host whose heartbeat is older than this is taken as dead."""


class EpisodeNotFoundError(StoreError, LookupError):
    """No episode with that id is in the store."""


class EpisodeExistsError(StoreError):
    """An episode with that id is already in the store."""


@dataclass(frozen=True)
class EpisodeFilter:
    """Which episodes to select; every field left None matches everything."""

    outcome: Outcome | None = None
    status: EpisodeStatus | None = None
    device: str | None = None
    player: str | None = None
    dataset: str | None = None
    since: datetime | None = None
    until: datetime | None = None
    limit: int | None = None


@dataclass(frozen=True)
class EpisodeSummary:
    """An episode's metadata plus its stored sizes."""

    meta: EpisodeMeta
    n_frames: int
    n_events: int
    ended_at: datetime | None
    abort_reason: str | None


@dataclass(frozen=True)
class StoredEpisode:
    """A whole episode read back: metadata, frame table (:data:`FRAME_SCHEMA`) and events."""

    meta: EpisodeMeta
    frames: pa.Table
    events: list[Event]


def _utc(value: datetime | None) -> datetime | None:
    """SQLite returns naive datetimes; every stored datetime is UTC."""
    if value is None:
        return None
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def _now() -> datetime:
    return datetime.now(UTC)


class Store:
    """A connection to the episode store. Thread-safe; one per process is enough."""

    def __init__(self, engine: Engine, stale_after: timedelta = DEFAULT_STALE_AFTER) -> None:
        self.engine = engine
        self.stale_after = stale_after
        self._sessions = sessionmaker(engine, expire_on_commit=False)

    @classmethod
    def open(cls, url: str, stale_after: timedelta = DEFAULT_STALE_AFTER, recover: bool = True) -> Store:
        """Connect to ``url``, apply migrations, and (``recover``) abort episodes of dead writers.

        Raises :class:`StoreError` when the URL is malformed or the database does not answer.
        """
        engine = make_engine(url)
        safe_url = engine.url.render_as_string(hide_password=True)
        try:
            migrate.upgrade(engine)
        except SQLAlchemyError as exc:
            engine.dispose()
            orig = getattr(exc, "orig", None)
            reason = str(orig or exc).strip().splitlines()[0]
            raise StoreError(
                f"cannot open the store at {safe_url}: {reason}. "
                "Check PANCAKE_DATABASE_URL (or PANCAKE_DATA_DIR) and that the database server is running."
            ) from None
        store = cls(engine, stale_after=stale_after)
        if recover:
            aborted = store.recover_abandoned()
            if aborted:
                log.warning("marked %d abandoned episode(s) aborted: %s", len(aborted), ", ".join(aborted))
        return store

    def close(self) -> None:
        """Release the connection pool."""
        self.engine.dispose()

    def session(self) -> Session:
        """A new ORM session (use as a context manager)."""
        return self._sessions()

    # --- writing ------------------------------------------------------------------------------

    def _player_id(self, session: Session, name: str) -> int:
        player_id = session.scalar(select(PlayerRow.id).where(PlayerRow.name == name))
        if player_id is None:
            row = PlayerRow(name=name, created_at=_now())
            session.add(row)
            session.flush()
            player_id = row.id
        return player_id

    def _insert_episode(self, session: Session, meta: EpisodeMeta, writer: WriterIdentity | None) -> None:
        if session.get(EpisodeRow, meta.episode_id) is not None:
            raise EpisodeExistsError(f"episode {meta.episode_id} is already in the store")
        results = {r.phase: r for r in meta.results}
        pour, flip = results.get(Phase.POUR), results.get(Phase.FLIP)
        session.add(
            EpisodeRow(
                id=meta.episode_id,
                player_id=self._player_id(session, meta.player),
                device=meta.device,
                seed=meta.seed,
                scene_config=dict(meta.scene_config),
                player_params=dict(meta.player_params),
                software_version=meta.software_version,
                dataset=meta.dataset,
                frame_rate_hz=meta.frame_rate_hz,
                started_at=meta.started_at,
                status=meta.status.value,
                pour_outcome=pour.outcome.value if pour else None,
                pour_failure=pour.failure.value if pour and pour.failure else None,
                flip_outcome=flip.outcome.value if flip else None,
                flip_failure=flip.failure.value if flip and flip.failure else None,
                outcome=meta.outcome.value,
                n_frames=0,
                n_events=0,
                writer_host=writer.host if writer else None,
                writer_pid=writer.pid if writer else None,
                writer_process_start=writer.process_start if writer else None,
                heartbeat_at=_now() if writer else None,
            )
        )

    def begin_episode(self, meta: EpisodeMeta) -> None:
        """Insert a new ``in_progress`` episode written by this process."""
        if meta.status is not EpisodeStatus.IN_PROGRESS:
            raise ValueError(f"status: a new episode starts in_progress, got {meta.status.value}")
        with self.session() as session, session.begin():
            self._insert_episode(session, meta, current_writer())

    def append(
        self, episode_id: str, frames: pa.Table | None, events: Sequence[Event], first_event_seq: int
    ) -> None:
        """Append a chunk of frames and events to an episode in one transaction (a flush)."""
        with self.session() as session, session.begin():
            row = session.get(EpisodeRow, episode_id)
            if row is None:
                raise EpisodeNotFoundError(f"no episode {episode_id} in the store")
            if row.status != EpisodeStatus.IN_PROGRESS.value:
                raise StoreError(f"episode {episode_id} is {row.status}; it takes no more data")
            if frames is not None and frames.num_rows:
                self._add_chunk(session, row, frames)
            self._add_events(session, row, events, first_event_seq)
            row.heartbeat_at = _now()

    def _add_chunk(self, session: Session, row: EpisodeRow, frames: pa.Table) -> None:
        first = frames.column("frame_index")[0].as_py()
        if first != row.n_frames:
            raise StoreError(f"episode {row.id}: frames must continue at index {row.n_frames}, got {first}")
        chunk_index = session.scalar(
            select(func.count()).select_from(FrameChunkRow).where(FrameChunkRow.episode_id == row.id)
        )
        session.add(
            FrameChunkRow(
                episode_id=row.id,
                chunk_index=chunk_index,
                first_frame=first,
                n_frames=frames.num_rows,
                data=encode_frames(frames),
            )
        )
        row.n_frames += frames.num_rows

    def _add_events(self, session: Session, row: EpisodeRow, events: Sequence[Event], first_seq: int) -> None:
        for i, ev in enumerate(events):
            session.add(
                EventRow(
                    episode_id=row.id,
                    seq=first_seq + i,
                    kind=ev.kind.value,
                    t=ev.t,
                    frame_index=ev.frame_index,
                    data=dict(ev.data),
                )
            )
        row.n_events += len(events)

    def finish_episode(
        self,
        episode_id: str,
        status: EpisodeStatus,
        results: Sequence[PhaseResult],
        reason: str | None = None,
    ) -> None:
        """Close an episode: its final status, judged results and end time."""
        status = parse_enum(EpisodeStatus, status, "status")
        if status is EpisodeStatus.IN_PROGRESS:
            raise ValueError("status: finish with complete or aborted")
        by_phase = {r.phase: r for r in results}
        pour, flip = by_phase.get(Phase.POUR), by_phase.get(Phase.FLIP)
        with self.session() as session, session.begin():
            row = session.get(EpisodeRow, episode_id)
            if row is None:
                raise EpisodeNotFoundError(f"no episode {episode_id} in the store")
            row.status = status.value
            row.ended_at = _now()
            row.abort_reason = reason
            row.pour_outcome = pour.outcome.value if pour else None
            row.pour_failure = pour.failure.value if pour and pour.failure else None
            row.flip_outcome = flip.outcome.value if flip else None
            row.flip_failure = flip.failure.value if flip and flip.failure else None
            row.outcome = overall_outcome(results).value

    def save_episodes(self, episodes: Sequence[StoredEpisode]) -> None:
        """Store whole, finished episodes in one transaction (import): all of them or none.

        Validates every episode's frames first; raises :class:`EpisodeExistsError` if any id is taken.
        """
        checked = []
        for ep in episodes:
            if ep.meta.status is EpisodeStatus.IN_PROGRESS:
                raise ValueError(
                    f"status: episode {ep.meta.episode_id} is in_progress; only finished ones import"
                )
            frames = validate_frame_table(ep.frames)
            if frames.num_rows and frames.column("frame_index")[0].as_py() != 0:
                raise ValueError(f"frame_index: episode {ep.meta.episode_id} frames must start at 0")
            checked.append((ep.meta, frames, ep.events))
        with self.session() as session, session.begin():
            for meta, frames, events in checked:
                self._insert_episode(session, meta, writer=None)
                session.flush()
                row = session.get(EpisodeRow, meta.episode_id)
                if frames.num_rows:
                    self._add_chunk(session, row, frames)
                self._add_events(session, row, events, 0)
                row.ended_at = _now()

    def assign_dataset(self, episode_ids: Sequence[str], dataset: str) -> None:
        """Make the episodes ``episode_ids`` members of ``dataset`` (one transaction)."""
        if not episode_ids:
            return
        with self.session() as session, session.begin():
            session.execute(
                update(EpisodeRow).where(EpisodeRow.id.in_(list(episode_ids))).values(dataset=dataset)
            )

    def has_episode(self, episode_id: str) -> bool:
        """Whether an episode with this id is stored."""
        with self.session() as session:
            return session.get(EpisodeRow, episode_id) is not None

    def recover_abandoned(self) -> list[str]:
        """Mark ``in_progress`` episodes whose writer is gone as ``aborted``; returns their ids."""
        now = _now()
        with self.session() as session:
            rows = session.execute(
                select(
                    EpisodeRow.id,
                    EpisodeRow.writer_host,
                    EpisodeRow.writer_pid,
                    EpisodeRow.writer_process_start,
                    EpisodeRow.heartbeat_at,
                ).where(EpisodeRow.status == EpisodeStatus.IN_PROGRESS.value)
            ).all()
        dead: list[tuple[str, str]] = []
        for episode_id, host, pid, start, heartbeat in rows:
            if host is None or pid is None:
                dead.append((episode_id, "no writer recorded"))
                continue
            writer = WriterIdentity(host=host, pid=pid, process_start=start)
            if not writer_is_alive(writer, _utc(heartbeat), now, self.stale_after):
                dead.append((episode_id, f"writer process {pid} on {host} is gone"))
        for episode_id, reason in dead:
            with self.session() as session, session.begin():
                # Only flip rows still in progress: another process may have recovered or finished it.
                session.execute(
                    update(EpisodeRow)
                    .where(EpisodeRow.id == episode_id, EpisodeRow.status == EpisodeStatus.IN_PROGRESS.value)
                    .values(status=EpisodeStatus.ABORTED.value, ended_at=now, abort_reason=reason)
                )
        return [episode_id for episode_id, _ in dead]

    # --- reading ------------------------------------------------------------------------------

    def _meta(self, row: EpisodeRow, player: str) -> EpisodeMeta:
        results = []
        for phase, outcome, failure in (
            (Phase.POUR, row.pour_outcome, row.pour_failure),
            (Phase.FLIP, row.flip_outcome, row.flip_failure),
        ):
            if outcome is not None:
                results.append(PhaseResult(phase, outcome, failure))
        return EpisodeMeta(
            episode_id=row.id,
            player=player,
            device=row.device,
            seed=row.seed,
            scene_config=row.scene_config,
            software_version=row.software_version,
            frame_rate_hz=row.frame_rate_hz,
            started_at=_utc(row.started_at),
            status=row.status,
            results=tuple(results),
            player_params=row.player_params,
            dataset=row.dataset,
        )

    def _select(self, flt: EpisodeFilter) -> Select:
        query = select(EpisodeRow, PlayerRow.name).join(PlayerRow, EpisodeRow.player_id == PlayerRow.id)
        if flt.outcome is not None:
            query = query.where(EpisodeRow.outcome == parse_enum(Outcome, flt.outcome, "outcome").value)
        if flt.status is not None:
            query = query.where(EpisodeRow.status == parse_enum(EpisodeStatus, flt.status, "status").value)
        if flt.device is not None:
            query = query.where(EpisodeRow.device == flt.device)
        if flt.player is not None:
            query = query.where(PlayerRow.name == flt.player)
        if flt.dataset is not None:
            query = query.where(EpisodeRow.dataset == flt.dataset)
        if flt.since is not None:
            query = query.where(EpisodeRow.started_at >= flt.since)
        if flt.until is not None:
            query = query.where(EpisodeRow.started_at < flt.until)
        query = query.order_by(EpisodeRow.started_at, EpisodeRow.id)
        if flt.limit is not None:
            query = query.limit(flt.limit)
        return query

    def list_episodes(self, flt: EpisodeFilter | None = None) -> list[EpisodeSummary]:
        """Episodes matching ``flt``, oldest first."""
        with self.session() as session:
            rows = session.execute(self._select(flt or EpisodeFilter())).all()
            return [
                EpisodeSummary(
                    self._meta(row, name), row.n_frames, row.n_events, _utc(row.ended_at), row.abort_reason
                )
                for row, name in rows
            ]

    def dataset_counts(self) -> dict[str, dict[str, int]]:
        """Per named dataset: episodes per status, and complete episodes per overall outcome."""
        query = (
            select(EpisodeRow.dataset, EpisodeRow.status, EpisodeRow.outcome, func.count())
            .where(EpisodeRow.dataset != "")
            .group_by(EpisodeRow.dataset, EpisodeRow.status, EpisodeRow.outcome)
        )
        counts: dict[str, dict[str, int]] = {}
        with self.session() as session:
            for dataset, status, outcome, n in session.execute(query):
                entry = counts.setdefault(
                    dataset, {s.value: 0 for s in EpisodeStatus} | {o.value: 0 for o in Outcome}
                )
                entry[status] += n
                if status == EpisodeStatus.COMPLETE.value:
                    entry[outcome] += n
        return dict(sorted(counts.items()))

    def summary(self, episode_id: str) -> EpisodeSummary:
        """One episode's summary; :class:`EpisodeNotFoundError` if it is not there."""
        with self.session() as session:
            found = session.execute(
                select(EpisodeRow, PlayerRow.name)
                .join(PlayerRow, EpisodeRow.player_id == PlayerRow.id)
                .where(EpisodeRow.id == episode_id)
            ).first()
            if found is None:
                raise EpisodeNotFoundError(
                    f"no episode {episode_id!r} in the store (see: pancake episodes list)"
                )
            row, name = found
            return EpisodeSummary(
                self._meta(row, name), row.n_frames, row.n_events, _utc(row.ended_at), row.abort_reason
            )

    def _require(self, session: Session, episode_id: str) -> None:
        if session.get(EpisodeRow, episode_id) is None:
            raise EpisodeNotFoundError(f"no episode {episode_id!r} in the store (see: pancake episodes list)")

    @staticmethod
    def _frames(session: Session, episode_id: str) -> pa.Table:
        chunks = session.scalars(
            select(FrameChunkRow.data)
            .where(FrameChunkRow.episode_id == episode_id)
            .order_by(FrameChunkRow.chunk_index)
        ).all()
        if not chunks:
            return FRAME_SCHEMA.empty_table()
        return pa.concat_tables([decode_frames(c) for c in chunks]).combine_chunks()

    @staticmethod
    def _events(session: Session, episode_id: str) -> list[Event]:
        rows = session.scalars(
            select(EventRow).where(EventRow.episode_id == episode_id).order_by(EventRow.seq)
        )
        return [Event(r.kind, r.t, r.frame_index, r.data) for r in rows]

    def load_frames(self, episode_id: str) -> pa.Table:
        """The episode's frame table, all flushed chunks in order."""
        with self.session() as session:
            self._require(session, episode_id)
            return self._frames(session, episode_id)

    def load_events(self, episode_id: str) -> list[Event]:
        """The episode's events in recording order."""
        with self.session() as session:
            self._require(session, episode_id)
            return self._events(session, episode_id)

    def load_episode(self, episode_id: str) -> StoredEpisode:
        """Metadata, frames and events of one episode (one read of each)."""
        meta = self.summary(episode_id).meta
        with self.session() as session:
            return StoredEpisode(meta, self._frames(session, episode_id), self._events(session, episode_id))

"""Trained models in the store: every server instance on one store sees the same models.

A model is the predictor's ``.npz`` file as bytes plus its model card. The catalog does not read the
file (the store knows nothing of the predictor); :mod:`server.live_models` validates a model before
it is added and before a session uses it.
"""

from __future__ import annotations

import hashlib
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime

from sqlalchemy import select

from server.store.store import Store, _utc
from server.store.tables import ModelRow


class ModelNotFoundError(KeyError):
    """No model with that id in the store."""


@dataclass(frozen=True)
class ModelSummary:
    """A stored model's metadata (``n_bytes`` of the file, ``sha256`` of its bytes, hex)."""

    model_id: str
    segment: str
    dataset: str
    created_at: datetime
    source: str
    sha256: str
    n_bytes: int
    card: dict


def _summary(row) -> ModelSummary:
    """From a :class:`ModelRow` or a result row of :data:`_SUMMARY_COLUMNS`."""
    return ModelSummary(
        model_id=row.id,
        segment=row.segment,
        dataset=row.dataset,
        created_at=_utc(row.created_at),
        source=row.source,
        sha256=row.sha256,
        n_bytes=row.n_bytes,
        card=row.card,
    )


class ModelCatalog:
    """The models of one store, newest first."""

    def __init__(self, store: Store) -> None:
        self.store = store

    def add(
        self, segment: str, data: bytes, card: dict, dataset: str = "", source: str = "train"
    ) -> ModelSummary:
        """Store a model file's ``data`` for ``segment`` (``pour`` or ``flip``); returns its summary."""
        if not data:
            raise ValueError("a model file cannot be empty")
        row = ModelRow(
            id=uuid.uuid4().hex,
            segment=segment,
            dataset=dataset,
            created_at=datetime.now(UTC),
            source=source,
            sha256=hashlib.sha256(data).hexdigest(),
            n_bytes=len(data),
            card=card,
            data=data,
        )
        with self.store.session() as session, session.begin():
            session.add(row)
        return _summary(row)

    def list(self, segment: str | None = None) -> list[ModelSummary]:
        """Summaries of the stored models (of ``segment`` if given), newest first."""
        query = select(*_SUMMARY_COLUMNS).order_by(ModelRow.created_at.desc(), ModelRow.id)
        if segment is not None:
            query = query.where(ModelRow.segment == segment)
        with self.store.session() as session:
            return [_summary(row) for row in session.execute(query)]

    def latest(self, segment: str) -> ModelSummary | None:
        """The newest model of ``segment``, or None when none was stored."""
        query = (
            select(*_SUMMARY_COLUMNS)
            .where(ModelRow.segment == segment)
            .order_by(ModelRow.created_at.desc(), ModelRow.id)
            .limit(1)
        )
        with self.store.session() as session:
            row = session.execute(query).first()
        return None if row is None else _summary(row)

    def get(self, model_id: str) -> ModelSummary:
        """The summary of ``model_id``; :class:`ModelNotFoundError` if there is none."""
        with self.store.session() as session:
            row = session.execute(select(*_SUMMARY_COLUMNS).where(ModelRow.id == model_id)).first()
        if row is None:
            raise ModelNotFoundError(model_id)
        return _summary(row)

    def data(self, model_id: str) -> bytes:
        """The model file's bytes; :class:`ModelNotFoundError` if there is none."""
        with self.store.session() as session:
            data = session.scalar(select(ModelRow.data).where(ModelRow.id == model_id))
        if data is None:
            raise ModelNotFoundError(model_id)
        return data


# Everything but the file's bytes: listing models must not read megabytes of blobs.
_SUMMARY_COLUMNS = (
    ModelRow.id,
    ModelRow.segment,
    ModelRow.dataset,
    ModelRow.created_at,
    ModelRow.source,
    ModelRow.sha256,
    ModelRow.n_bytes,
    ModelRow.card,
)

"""Training the outcome predictor from the store: shared by ``pancake train`` and the models API.

:func:`train_model_file` runs in a worker process of the API's training jobs, so everything it needs
travels as plain arguments (a store URL, not a connection) and it returns plain data (file bytes
and the model card).
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import Sequence
from pathlib import Path

from predictor import OutcomePredictor, extract_segments, model_card, save_model
from predictor.segmentation import SegmentRecord
from server.store import EpisodeFilter, Store, StoredEpisode
from sim.episode import EpisodeStatus

log = logging.getLogger(__name__)


def stored_episodes(store: Store, dataset: str) -> list[StoredEpisode]:
    """The complete episodes of ``dataset``; ``ValueError`` when there are none."""
    summaries = store.list_episodes(EpisodeFilter(dataset=dataset, status=EpisodeStatus.COMPLETE))
    if not summaries:
        raise ValueError(
            f"no complete episodes of dataset {dataset!r} (see: pancake episodes list --dataset)"
        )
    return [store.load_episode(s.meta.episode_id) for s in summaries]


def labelled_segments(
    episodes: Sequence[StoredEpisode], phase: str, group_key: str = "style"
) -> list[SegmentRecord]:
    """The ``phase`` segments of ``episodes``, labelled by the judged outcome, grouped by ``group_key``."""
    if not episodes:
        raise ValueError("no episodes to cut segments from")
    segments = extract_segments(episodes, phase, group_key=group_key, skip_short=True)
    n_fail = sum(s.failed for s in segments)
    log.info("%d %s segments (%d failed) from %d episodes", len(segments), phase, n_fail, len(episodes))
    return segments


def train_model(
    segments: Sequence[SegmentRecord], params: dict, dataset: str, command: str
) -> tuple[OutcomePredictor, dict]:
    """Fit the predictor on ``segments`` with ``params`` (``OutcomePredictor`` keywords); returns it
    with its model card (``command`` is how it was made, for the card)."""
    model = OutcomePredictor(**params).fit(segments)
    card = model_card(model, dataset, {"inner_cv_balanced_accuracy": model.cv_balanced_accuracy_}, command)
    return model, card


def train_model_file(
    store_url: str, dataset: str, phase: str, params: dict, command: str
) -> tuple[bytes, dict]:
    """Train on ``dataset``'s ``phase`` segments in the store at ``store_url``; returns the model
    file's bytes (the predictor's ``.npz`` format) and its model card."""
    store = Store.open(store_url, recover=False)
    try:
        segments = labelled_segments(stored_episodes(store, dataset), phase)
    finally:
        store.close()
    model, card = train_model(segments, params, dataset, command)
    with tempfile.TemporaryDirectory(prefix="pancake-train-") as tmp:
        path = save_model(model, Path(tmp) / f"{phase}.npz", card)
        return path.read_bytes(), card

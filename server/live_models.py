"""Which outcome-detector model a new session uses, per segment (``pour``, ``flip``).

Resolution order, checked at every session start so a retrained model reaches new sessions of every
server instance on the store without a restart (hot swap):

1. the newest model of the segment in the store (:class:`~server.store.model_catalog.ModelCatalog`),
   cached on disk under ``cache_dir`` by the SHA-256 of its bytes;
2. ``<model_dir>/<segment>.npz`` when the settings name a model directory;
3. the default model shipped with the predictor package.

Every candidate is loaded with :func:`predictor.persistence.load_detector` (plain arrays, no pickle)
before it is used; one that does not load is skipped with a warning, never half-used.
"""

from __future__ import annotations

import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from predictor import default_model_path
from predictor.persistence import load_detector
from server.store.model_catalog import ModelCatalog

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ResolvedModel:
    """A model file a session can load: ``source`` is ``store``, ``model_dir`` or ``packaged``;
    ``model_id`` is the store's id for a stored model, else None."""

    segment: str
    path: Path
    source: str
    model_id: str | None = None


class ModelRegistry:
    """Resolves the model of a segment for new sessions (see the module docstring)."""

    def __init__(self, catalog: ModelCatalog, cache_dir: Path, model_dir: Path | None = None) -> None:
        self.catalog = catalog
        self.cache_dir = Path(cache_dir)
        self.model_dir = None if model_dir is None else Path(model_dir)
        self._valid: set[Path] = set()

    def resolve(self, segment: str) -> ResolvedModel | None:
        """The model new sessions use for ``segment``, or None when there is none anywhere."""
        stored = self.catalog.latest(segment)
        if stored is not None:
            path = self._cached(stored.model_id, stored.sha256)
            if path is not None:
                return ResolvedModel(segment, path, "store", stored.model_id)
        candidates = [("packaged", default_model_path(segment))]
        if self.model_dir is not None:
            candidates.insert(0, ("model_dir", self.model_dir / f"{segment}.npz"))
        for source, path in candidates:
            if path is not None and path.is_file() and self._loads(path):
                return ResolvedModel(segment, path, source)
        return None

    def _cached(self, model_id: str, sha256: str) -> Path | None:
        path = self.cache_dir / f"{sha256}.npz"
        if not path.is_file():
            self.cache_dir.mkdir(parents=True, exist_ok=True)
            # Written under a temporary name and renamed, so a concurrent reader never sees half a file.
            fd, tmp = tempfile.mkstemp(dir=self.cache_dir, suffix=".part")
            with os.fdopen(fd, "wb") as fh:
                fh.write(self.catalog.data(model_id))
            os.replace(tmp, path)
        return path if self._loads(path) else None

    def _loads(self, path: Path) -> bool:
        if path in self._valid:
            return True
        try:
            load_detector(path)
        except (OSError, ValueError, KeyError) as exc:
            log.warning("model file %s does not load, skipped: %s", path, exc)
            return False
        self._valid.add(path)
        return True

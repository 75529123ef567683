"""Background training jobs of the models API: retrain from the store without blocking the server.

Each job runs :func:`server.training.train_model_file` in a separate process (training is CPU bound
for seconds to minutes), one at a time; when it succeeds, the model is added to the store's catalog
and new sessions pick it up (see :mod:`server.live_models`).
"""

from __future__ import annotations

import enum
import logging
import multiprocessing
import threading
import uuid
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime

from server.store.model_catalog import ModelCatalog
from server.training import train_model_file

log = logging.getLogger(__name__)


class JobState(enum.StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"


@dataclass(frozen=True)
class TrainingJob:
    """One retraining request and what became of it (``model_id`` once done, ``error`` if failed)."""

    job_id: str
    dataset: str
    phase: str
    params: dict
    state: JobState = JobState.QUEUED
    created_at: datetime = field(default_factory=lambda: datetime.now(UTC))
    finished_at: datetime | None = None
    model_id: str | None = None
    error: str | None = None


class TrainingJobs:
    """Runs training jobs in one worker process and records the models they make."""

    def __init__(self, store_url: str, catalog: ModelCatalog, params: dict | None = None) -> None:
        self.store_url = store_url
        self.catalog = catalog
        self.params = dict(params or {})
        self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
        self._jobs: dict[str, TrainingJob] = {}
        self._futures: dict[str, Future] = {}
        self._lock = threading.Lock()

    def submit(self, dataset: str, phase: str) -> TrainingJob:
        """Queue a retraining of ``phase`` on ``dataset``; returns the queued job."""
        job = TrainingJob(uuid.uuid4().hex, dataset, phase, self.params)
        command = f"POST /api/models/train dataset={dataset} phase={phase}"
        future = self._pool.submit(train_model_file, self.store_url, dataset, phase, self.params, command)
        with self._lock:
            self._jobs[job.job_id] = job
            self._futures[job.job_id] = future
        future.add_done_callback(lambda f: self._finished(job.job_id, f))
        return self.get(job.job_id)

    def get(self, job_id: str) -> TrainingJob:
        """The job ``job_id``; ``KeyError`` if there is none."""
        with self._lock:
            return self._current(job_id)

    def list(self) -> list[TrainingJob]:
        """All jobs of this server instance, newest first."""
        with self._lock:
            jobs = [self._current(job_id) for job_id in self._jobs]
        return sorted(jobs, key=lambda j: j.created_at, reverse=True)

    def _current(self, job_id: str) -> TrainingJob:
        job = self._jobs[job_id]
        future = self._futures.get(job_id)
        if job.state is JobState.QUEUED and future is not None and future.running():
            return replace(job, state=JobState.RUNNING)
        return job

    def shutdown(self) -> None:
        """Stop the worker process (running jobs are abandoned)."""
        self._pool.shutdown(wait=False, cancel_futures=True)

    def _update(self, job_id: str, **changes) -> None:
        with self._lock:
            self._jobs[job_id] = replace(self._jobs[job_id], **changes)
            self._futures.pop(job_id, None)

    def _finished(self, job_id: str, future: Future) -> None:
        with self._lock:
            job = self._jobs[job_id]
        now = datetime.now(UTC)
        try:
            data, card = future.result()
            model = self.catalog.add(job.phase, data, card, dataset=job.dataset, source="train")
        except Exception as exc:  # a failed job is reported through the API, never raised into the pool
            log.warning("training job %s failed: %s", job_id, exc)
            self._update(job_id, state=JobState.FAILED, finished_at=now, error=f"{type(exc).__name__}: {exc}")
            return
        log.info("training job %s made model %s", job_id, model.model_id)
        self._update(job_id, state=JobState.DONE, finished_at=now, model_id=model.model_id)

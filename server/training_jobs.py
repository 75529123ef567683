"""Background training jobs of the models API: retrain from the store without blocking the server.

Jobs run one at a time, each in a process of its own (spawned: training is CPU bound for seconds to
minutes, and a fresh interpreter shares no state with the server), running
:func:`server.training.train_model_file`. When one succeeds, the model is added to the store's catalog
and new sessions pick it up (see :mod:`server.live_models`). :meth:`TrainingJobs.shutdown` ends a job
that is still running, so a stopped server leaves no training process behind.
"""

from __future__ import annotations

import enum
import logging
import multiprocessing
import queue
import threading
import uuid
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from multiprocessing.connection import Connection

from server.store.model_catalog import ModelCatalog
from server.training import train_model_file

log = logging.getLogger(__name__)

_CTX = multiprocessing.get_context("spawn")
_POLL_S = 0.2
"""s between looks at a running job (and at a shutdown request)."""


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


def _train_in_child(conn: Connection, args: tuple) -> None:
    """The job process: train, send ``("ok", (bytes, card))`` or ``("error", text)`` back."""
    try:
        conn.send(("ok", train_model_file(*args)))
    except Exception as exc:  # reported to the API as the job's error
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


class TrainingJobs:
    """Runs training jobs, one at a time, and records the models they make."""

    def __init__(self, store_url: str, catalog: ModelCatalog, params: dict | None = None) -> None:
        self.store_url = store_url
        self.catalog = catalog
        self.params = dict(params or {})
        self._jobs: dict[str, TrainingJob] = {}
        self._lock = threading.Lock()
        self._queue: queue.Queue[str] = queue.Queue()
        self._stopping = threading.Event()
        self._runner: threading.Thread | None = None

    def submit(self, dataset: str, phase: str) -> TrainingJob:
        """Queue a retraining of ``phase`` on ``dataset``; returns the queued job."""
        job = TrainingJob(uuid.uuid4().hex, dataset, phase, self.params)
        with self._lock:
            if self._stopping.is_set():
                raise RuntimeError("the server is shutting down")
            self._jobs[job.job_id] = job
            if self._runner is None:  # started on demand: a server that never trains has no thread
                self._runner = threading.Thread(target=self._run, name="training-jobs", daemon=True)
                self._runner.start()
        self._queue.put(job.job_id)
        return job

    def get(self, job_id: str) -> TrainingJob:
        """The job ``job_id``; ``KeyError`` if there is none."""
        with self._lock:
            return self._jobs[job_id]

    def list(self) -> list[TrainingJob]:
        """All jobs of this server instance, newest first."""
        with self._lock:
            return sorted(self._jobs.values(), key=lambda j: j.created_at, reverse=True)

    def shutdown(self) -> None:
        """Stop: a running job's process is terminated, queued jobs are dropped."""
        self._stopping.set()
        runner = self._runner
        if runner is not None:
            runner.join(timeout=10.0)

    def _update(self, job_id: str, **changes) -> None:
        with self._lock:
            self._jobs[job_id] = replace(self._jobs[job_id], **changes)

    def _run(self) -> None:
        while not self._stopping.is_set():
            try:
                job_id = self._queue.get(timeout=_POLL_S)
            except queue.Empty:
                continue
            self._run_job(self.get(job_id))

    def _run_job(self, job: TrainingJob) -> None:
        self._update(job.job_id, state=JobState.RUNNING)
        command = f"POST /api/models/train dataset={job.dataset} phase={job.phase}"
        args = (self.store_url, job.dataset, job.phase, job.params, command)
        parent, child = _CTX.Pipe(duplex=False)
        process = _CTX.Process(target=_train_in_child, args=(child, args), name=f"train-{job.job_id}")
        process.start()
        child.close()  # so a child that dies without answering reads as EOF here
        try:
            while not parent.poll(_POLL_S):
                if self._stopping.is_set():
                    process.terminate()
                    self._update(
                        job.job_id,
                        state=JobState.FAILED,
                        finished_at=datetime.now(UTC),
                        error="the server shut down while the job ran",
                    )
                    return
            try:
                kind, payload = parent.recv()
            except EOFError:
                kind, payload = "error", f"the training process died (exit code {process.exitcode})"
        finally:
            process.join(timeout=5.0)
            parent.close()
        now = datetime.now(UTC)
        if kind == "ok":
            data, card = payload
            try:
                model = self.catalog.add(job.phase, data, card, dataset=job.dataset, source="train")
            except Exception as exc:  # the store refused it: the job failed, the server goes on
                kind, payload = "error", f"{type(exc).__name__}: {exc}"
            else:
                log.info("training job %s made model %s", job.job_id, model.model_id)
                self._update(job.job_id, state=JobState.DONE, finished_at=now, model_id=model.model_id)
                return
        log.warning("training job %s failed: %s", job.job_id, payload)
        self._update(job.job_id, state=JobState.FAILED, finished_at=now, error=payload)

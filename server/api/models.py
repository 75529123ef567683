"""``/api/models``: the outcome-detector models, retraining from the store, and what sessions use.

Models live in the store, so every server instance on one store lists the same ones; a model made
by ``POST /api/models/train`` (admin token) is used by every new session from then on, on every
instance (see :mod:`server.live_models`). Models are never uploaded: a model file is only ever
made by training here or by ``pancake train``, and is read without unpickling anything.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Request, Response, status
from pydantic import BaseModel, Field

from server.api.deps import AdminDep, StoreDep
from server.live_models import ModelRegistry
from server.store.model_catalog import ModelCatalog, ModelNotFoundError, ModelSummary
from server.training_jobs import TrainingJob, TrainingJobs
from sim.episode import Phase

router = APIRouter(prefix="/api/models", tags=["models"])


def get_registry(request: Request) -> ModelRegistry:
    return request.app.state.models


def get_training(request: Request) -> TrainingJobs:
    return request.app.state.training


RegistryDep = Annotated[ModelRegistry, Depends(get_registry)]
TrainingDep = Annotated[TrainingJobs, Depends(get_training)]


class TrainRequest(BaseModel):
    """Retrain the detector of ``phase`` on the complete episodes of ``dataset``."""

    dataset: str = Field(min_length=1, max_length=200)
    phase: Phase = Phase.FLIP


def _model(summary: ModelSummary) -> dict[str, Any]:
    return {
        "model_id": summary.model_id,
        "segment": summary.segment,
        "dataset": summary.dataset,
        "created_at": summary.created_at.isoformat(),
        "source": summary.source,
        "sha256": summary.sha256,
        "n_bytes": summary.n_bytes,
        "card": summary.card,
    }


def _job(job: TrainingJob) -> dict[str, Any]:
    return {
        "job_id": job.job_id,
        "dataset": job.dataset,
        "phase": job.phase,
        "state": job.state.value,
        "created_at": job.created_at.isoformat(),
        "finished_at": job.finished_at.isoformat() if job.finished_at else None,
        "model_id": job.model_id,
        "error": job.error,
    }


@router.get("")
def list_models(store: StoreDep, segment: Phase | None = None) -> list[dict[str, Any]]:
    """The stored models (of ``segment`` if given), newest first."""
    return [_model(m) for m in ModelCatalog(store).list(None if segment is None else segment.value)]


@router.get("/active")
def active_models(registry: RegistryDep) -> dict[str, dict[str, Any] | None]:
    """Per segment, the model a session started now would use (``source``: store, model_dir, packaged)."""
    out: dict[str, dict[str, Any] | None] = {}
    for phase in Phase:
        resolved = registry.resolve(phase.value)
        out[phase.value] = (
            None if resolved is None else {"source": resolved.source, "model_id": resolved.model_id}
        )
    return out


@router.post("/train", status_code=status.HTTP_202_ACCEPTED)
def train(body: TrainRequest, _: AdminDep, training: TrainingDep) -> dict[str, Any]:
    """Retrain from the store in the background (admin token); poll ``/api/models/jobs/{job_id}``."""
    return _job(training.submit(body.dataset, body.phase.value))


@router.get("/jobs")
def list_jobs(_: AdminDep, training: TrainingDep) -> list[dict[str, Any]]:
    """This instance's training jobs, newest first (admin token)."""
    return [_job(j) for j in training.list()]


@router.get("/jobs/{job_id}")
def get_job(
    job_id: Annotated[str, Field(max_length=64)], _: AdminDep, training: TrainingDep
) -> dict[str, Any]:
    """One training job (admin token)."""
    try:
        return _job(training.get(job_id))
    except KeyError:
        raise HTTPException(
            status.HTTP_404_NOT_FOUND, f"no training job {job_id!r} on this instance"
        ) from None


@router.get("/{model_id}")
def get_model(model_id: str, store: StoreDep) -> dict[str, Any]:
    """A stored model's summary and model card."""
    try:
        return _model(ModelCatalog(store).get(model_id))
    except ModelNotFoundError:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no model {model_id!r}") from None


@router.get("/{model_id}/file", response_class=Response)
def download_model(model_id: str, store: StoreDep) -> Response:
    """The model file (the predictor's ``.npz``: plain arrays and JSON, loaded without pickle)."""
    catalog = ModelCatalog(store)
    try:
        summary = catalog.get(model_id)
        data = catalog.data(model_id)
    except ModelNotFoundError:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no model {model_id!r}") from None
    return Response(
        data,
        media_type="application/octet-stream",
        headers={"Content-Disposition": f'attachment; filename="{summary.segment}-{model_id}.npz"'},
    )

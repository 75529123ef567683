"""``/api/episodes`` and ``/api/datasets``: list, inspect, download and upload recorded episodes."""

from __future__ import annotations

import shutil
import tempfile
from datetime import datetime
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Request, status
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask

from server.api.deps import SettingsDep, StoreDep
from server.export import ExportFormatError, export_parquet, import_parquet
from server.store import EpisodeExistsError, EpisodeFilter, EpisodeNotFoundError, EpisodeSummary
from sim.episode import EpisodeStatus, Outcome

router = APIRouter(prefix="/api", tags=["episodes"])


def _summary(summary: EpisodeSummary) -> dict[str, Any]:
    meta = summary.meta.to_dict()
    meta.pop("player_params", None)  # hidden parameters of scripted players stay out of the public API
    return {
        **meta,
        "n_frames": summary.n_frames,
        "n_events": summary.n_events,
        "ended_at": summary.ended_at.isoformat() if summary.ended_at else None,
    }


@router.get("/episodes")
def list_episodes(
    store: StoreDep,
    outcome: Outcome | None = None,
    status_: Annotated[EpisodeStatus | None, Query(alias="status")] = None,
    device: Annotated[str | None, Query(max_length=100)] = None,
    player: Annotated[str | None, Query(max_length=200)] = None,
    dataset: Annotated[str | None, Query(max_length=200)] = None,
    since: datetime | None = None,
    until: datetime | None = None,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 500,
) -> list[dict[str, Any]]:
    """Episodes matching the filters, oldest first."""
    flt = EpisodeFilter(outcome, status_, device, player, dataset, since, until, limit)
    return [_summary(s) for s in store.list_episodes(flt)]


@router.get("/episodes/{episode_id}")
def get_episode(store: StoreDep, episode_id: str) -> dict[str, Any]:
    """One episode's metadata and events."""
    try:
        summary = store.summary(episode_id)
        events = store.load_events(episode_id)
    except EpisodeNotFoundError as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(exc)) from None
    return {**_summary(summary), "events": [e.to_dict() for e in events]}


@router.get("/episodes/{episode_id}/parquet", response_class=FileResponse)
def download_episode(store: StoreDep, episode_id: str) -> FileResponse:
    """The episode as a re-importable Parquet export."""
    if not store.has_episode(episode_id):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no episode {episode_id!r}")
    folder = Path(tempfile.mkdtemp())
    tmp = folder / f"{episode_id}.parquet"
    export_parquet(store, [episode_id], tmp)
    return FileResponse(
        tmp,
        media_type="application/vnd.apache.parquet",
        filename=tmp.name,
        background=BackgroundTask(shutil.rmtree, folder),
    )


@router.post("/episodes", status_code=status.HTTP_201_CREATED)
async def upload_episodes(request: Request, store: StoreDep, settings: SettingsDep) -> dict[str, Any]:
    """Upload a Parquet export (the body, ``application/vnd.apache.parquet``); validated as a whole."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "upload.parquet"
        size = 0
        with path.open("wb") as out:
            async for chunk in request.stream():
                size += len(chunk)
                if size > settings.max_upload_bytes:
                    raise HTTPException(
                        status.HTTP_413_CONTENT_TOO_LARGE,
                        f"uploads are limited to {settings.max_upload_bytes} bytes",
                    )
                out.write(chunk)
        try:
            report = import_parquet(store, path)
        except ExportFormatError as exc:
            raise HTTPException(
                status.HTTP_422_UNPROCESSABLE_CONTENT, str(exc).replace(str(path), "upload")
            ) from None
        except EpisodeExistsError as exc:
            raise HTTPException(status.HTTP_409_CONFLICT, str(exc).replace(str(path), "upload")) from None
    return {"imported": report.imported}


@router.get("/datasets")
def list_datasets(store: StoreDep) -> list[dict[str, Any]]:
    """The named datasets: episodes per status, and complete episodes per overall outcome."""
    return [{"dataset": name, **counts} for name, counts in store.dataset_counts().items()]

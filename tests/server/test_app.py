"""The app's REST API on a real store: episodes, downloads, uploads, datasets, health, metrics, admin."""

from __future__ import annotations

import io
import json

import httpx
import pyarrow.parquet as pq
import pytest
from factories import make_events, make_frames, make_meta
from fastapi.testclient import TestClient
from live_server import start_server

from server.app import create_app
from server.settings import Settings
from server.store import EpisodeWriter, Store
from sim.episode import EpisodeStatus, FailureKind, Outcome, Phase, PhaseResult


def _record(store, **meta):
    writer = EpisodeWriter(store)
    episode = make_meta(**meta)
    writer.begin(episode)
    writer.append_frames(make_frames(30))
    writer.append_events(make_events(30))
    writer.finish(EpisodeStatus.COMPLETE, [PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.FELL_OFF)])
    return episode.episode_id


@pytest.fixture
def client(tmp_path):
    settings = Settings(data_dir=tmp_path, max_upload_bytes=200_000, admin_token="s3cret")
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def test_episodes_can_be_listed_shown_downloaded_and_uploaded(client, tmp_path):
    store: Store = client.app.state.store
    episode_id = _record(store, dataset="flip-demo", player_params={"style": "hasty"})
    listed = client.get("/api/episodes", params={"outcome": "failed"}).json()
    assert [e["episode_id"] for e in listed] == [episode_id]
    assert "player_params" not in listed[0]  # hidden from the public API
    assert client.get("/api/episodes", params={"outcome": "ok"}).json() == []
    shown = client.get(f"/api/episodes/{episode_id}").json()
    assert [e["kind"] for e in shown["events"]] == ["episode_started", "cup_grasped", "cup_released"]
    assert client.get("/api/episodes/nope").status_code == 404

    download = client.get(f"/api/episodes/{episode_id}/parquet")
    assert download.status_code == 200
    assert pq.read_table(io.BytesIO(download.content)).num_rows == 30
    assert client.post("/api/episodes", content=download.content).status_code == 409  # already there

    other = Settings(data_dir=tmp_path / "other")
    with TestClient(create_app(other)) as second:
        created = second.post("/api/episodes", content=download.content)
        assert created.status_code == 201 and created.json() == {"imported": [episode_id]}
        assert second.app.state.store.load_frames(episode_id).num_rows == 30

    assert client.get("/api/datasets").json() == [
        {
            "dataset": "flip-demo",
            "in_progress": 0,
            "complete": 1,
            "aborted": 0,
            "ok": 0,
            "failed": 1,
            "not_attempted": 0,
        }
    ]


def test_bad_uploads_are_refused_and_change_nothing(client):
    assert client.post("/api/episodes", content=b"not parquet").status_code == 422
    too_big = client.post("/api/episodes", content=b"x" * 300_000)
    assert too_big.status_code == 413
    assert client.get("/api/episodes").json() == []
    bad_filter = client.get("/api/episodes", params={"outcome": "great"})
    assert bad_filter.status_code == 422


def test_health_metrics_and_openapi(client):
    assert client.get("/healthz").json()["status"] == "ok"
    client.get("/api/episodes")
    metrics = client.get("/metrics").text
    assert 'pancake_http_requests_total{method="GET",route="/api/episodes",status="200"}' in metrics
    assert "/api/episodes" in client.get("/openapi.json").json()["paths"]


def test_pancake_serve_answers_on_loopback(tmp_path):
    with start_server(tmp_path, env={"PANCAKE_LOG_JSON": "true"}) as server:
        assert httpx.get(f"{server.base_url}/healthz").json()["status"] == "ok"
        assert (tmp_path / "pancake.sqlite3").exists()
    # Structured logs: one JSON object per line (pybullet's import banner is the only other line).
    records = [json.loads(line) for line in server.log().splitlines() if line.startswith("{")]
    assert any(r["message"] == "store open" for r in records), records

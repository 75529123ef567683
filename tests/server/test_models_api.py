"""Models in the store, the resolution a new session uses, and the models REST API with retraining."""

from __future__ import annotations

import time

import pytest
from fastapi.testclient import TestClient

from predictor import default_model_path
from predictor.persistence import load_detector
from predictor.synthetic import make_dataset
from server.app import create_app
from server.live_models import ModelRegistry
from server.settings import Settings
from server.store import Store, StoredEpisode
from server.store.model_catalog import ModelCatalog, ModelNotFoundError
from server.training import labelled_segments, train_model_file
from server.training_jobs import TrainingJobs

DATA_SEED = 11
FAST_PARAMS = {
    "cv_splits": 2,
    "detector_kinds": ("tree", "nb"),
    "sigma_factors": (1.0,),
    "random_state": 0,
}


@pytest.fixture(scope="module")
def synthetic_store(tmp_path_factory):
    """A SQLite store holding a small synthetic flip dataset ``synthetic`` (seeded)."""
    print(f"synthetic flip dataset seed {DATA_SEED}")
    url = f"sqlite:///{tmp_path_factory.mktemp('models') / 'store.sqlite3'}"
    store = Store.open(url)
    episodes = make_dataset("flip", n_ok=12, n_failed=9, n_styles=3, seed=DATA_SEED)
    store.save_episodes([StoredEpisode(e.meta, e.frames, e.events) for e in episodes])
    store.close()
    return url


@pytest.fixture(scope="module")
def trained(synthetic_store):
    """The bytes and card of a model trained from the synthetic store."""
    return train_model_file(synthetic_store, "synthetic", "flip", FAST_PARAMS, "test")


def test_training_from_the_store_makes_a_loadable_model(trained, tmp_path):
    data, card = trained
    path = tmp_path / "flip.npz"
    path.write_bytes(data)
    spec = load_detector(path)
    assert spec.phase == "flip" and card["dataset"] == "synthetic"
    assert card["n_training_segments"] == 21


def test_training_an_unknown_dataset_says_what_is_missing(synthetic_store):
    with pytest.raises(ValueError, match="no complete episodes of dataset 'nothing'"):
        train_model_file(synthetic_store, "nothing", "flip", FAST_PARAMS, "test")
    with pytest.raises(ValueError, match="no episodes"):
        labelled_segments([], "flip")


def test_catalog_keeps_models_newest_first_without_reading_their_bytes(tmp_path, trained):
    store = Store.open(f"sqlite:///{tmp_path / 's.sqlite3'}")
    catalog = ModelCatalog(store)
    assert catalog.latest("flip") is None and catalog.list() == []
    data, card = trained
    first = catalog.add("flip", data, card, dataset="a")
    second = catalog.add("flip", data + b"", card, dataset="b")
    pour = catalog.add("pour", b"not a model", {}, dataset="c")
    assert [m.model_id for m in catalog.list("flip")] == [second.model_id, first.model_id]
    assert {m.model_id for m in catalog.list()} == {first.model_id, second.model_id, pour.model_id}
    assert catalog.latest("flip").model_id == second.model_id
    assert catalog.data(first.model_id) == data and catalog.get(first.model_id).n_bytes == len(data)
    with pytest.raises(ModelNotFoundError):
        catalog.data("nope")
    with pytest.raises(ValueError, match="empty"):
        catalog.add("flip", b"", {})
    store.close()


def test_registry_prefers_the_store_then_the_model_dir_and_skips_broken_files(tmp_path, trained):
    store = Store.open(f"sqlite:///{tmp_path / 's.sqlite3'}")
    catalog = ModelCatalog(store)
    model_dir = tmp_path / "models"
    model_dir.mkdir()
    registry = ModelRegistry(catalog, tmp_path / "cache", model_dir)
    data, card = trained
    packaged = ModelRegistry(catalog, tmp_path / "cache").resolve("flip")  # nothing stored, no model dir
    assert packaged is not None and (packaged.source, packaged.path) == (
        "packaged",
        default_model_path("flip"),
    )
    (model_dir / "pour.npz").write_bytes(b"garbage")  # does not load: skipped
    assert registry.resolve("pour") is None or registry.resolve("pour").source == "packaged"
    (model_dir / "flip.npz").write_bytes(data)
    assert registry.resolve("flip").source == "model_dir"
    stored = catalog.add("flip", data, card)
    resolved = registry.resolve("flip")
    assert (resolved.source, resolved.model_id) == ("store", stored.model_id)
    assert resolved.path.read_bytes() == data and resolved.path.parent == tmp_path / "cache"
    catalog.add("flip", b"broken bytes", card)  # the newest stored model does not load
    assert registry.resolve("flip").source == "model_dir"
    store.close()


@pytest.fixture
def client(tmp_path, synthetic_store):
    settings = Settings(data_dir=tmp_path, database_url=synthetic_store, admin_token="s3cret")
    with TestClient(create_app(settings)) as test_client:
        test_client.app.state.training.shutdown()
        test_client.app.state.training = TrainingJobs(
            synthetic_store, ModelCatalog(test_client.app.state.store), FAST_PARAMS
        )
        yield test_client
        test_client.app.state.training.shutdown()


def _wait_for_job(client, job_id: str, headers: dict, timeout_s: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = client.get(f"/api/models/jobs/{job_id}", headers=headers).json()
        if job["state"] in ("done", "failed"):
            return job
        time.sleep(0.2)
    raise AssertionError(f"training job {job_id} did not finish in {timeout_s} s")


def test_retraining_through_the_api_makes_the_model_new_sessions_use(client):
    admin = {"Authorization": "Bearer s3cret"}
    assert client.post("/api/models/train", json={"dataset": "synthetic"}).status_code == 401
    assert (
        client.post(
            "/api/models/train", json={"dataset": "synthetic"}, headers={"Authorization": "Bearer x"}
        ).status_code
        == 401
    )
    assert (
        client.post("/api/models/train", json={"dataset": "", "phase": "flip"}, headers=admin).status_code
        == 422
    )
    assert (
        client.post("/api/models/train", json={"dataset": "x", "phase": "stir"}, headers=admin).status_code
        == 422
    )
    before = client.get("/api/models/active").json()["flip"]
    assert before is None or before["source"] != "store"

    response = client.post("/api/models/train", json={"dataset": "synthetic", "phase": "flip"}, headers=admin)
    assert response.status_code == 202
    job = _wait_for_job(client, response.json()["job_id"], admin)
    assert job["state"] == "done", job
    models = client.get("/api/models").json()
    assert [m["model_id"] for m in models] == [job["model_id"]]
    assert models[0]["card"]["dataset"] == "synthetic" and "data" not in models[0]
    assert client.get("/api/models/active").json()["flip"] == {"source": "store", "model_id": job["model_id"]}
    assert client.get(f"/api/models/{job['model_id']}").json()["segment"] == "flip"
    download = client.get(f"/api/models/{job['model_id']}/file")
    assert download.status_code == 200 and download.content[:2] == b"PK"  # an .npz is a zip archive

    failed = client.post("/api/models/train", json={"dataset": "nothing", "phase": "flip"}, headers=admin)
    job = _wait_for_job(client, failed.json()["job_id"], admin)
    assert job["state"] == "failed" and "no complete episodes" in job["error"]
    assert client.get("/api/models/nope").status_code == 404
    assert client.get("/api/models/nope/file").status_code == 404
    assert client.get("/api/models/jobs/nope", headers=admin).status_code == 404
    assert [j["state"] for j in client.get("/api/models/jobs", headers=admin).json()] == ["failed", "done"]


def test_admin_routes_are_off_without_an_admin_token(tmp_path):
    with TestClient(create_app(Settings(data_dir=tmp_path))) as client:
        response = client.post(
            "/api/models/train", json={"dataset": "synthetic"}, headers={"Authorization": "Bearer "}
        )
        assert response.status_code == 403


def test_shutdown_ends_a_running_training_process(tmp_path, synthetic_store):
    import multiprocessing

    store = Store.open(synthetic_store)
    slow = {**FAST_PARAMS, "detector_kinds": ("forest",), "forest_n_estimators": 5000}
    jobs = TrainingJobs(synthetic_store, ModelCatalog(store), slow)
    job = jobs.submit("synthetic", "flip")
    deadline = time.monotonic() + 60
    while jobs.get(job.job_id).state != "running" or not multiprocessing.active_children():
        assert time.monotonic() < deadline, "the job never started"
        time.sleep(0.05)
    jobs.shutdown()
    assert multiprocessing.active_children() == []
    assert jobs.get(job.job_id).state == "failed" and "shut down" in jobs.get(job.job_id).error
    with pytest.raises(RuntimeError, match="shutting down"):
        jobs.submit("synthetic", "flip")
    store.close()

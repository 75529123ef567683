"""Two server instances on one real PostgreSQL store: sessions stay on the instance that made them;
episodes, datasets and models are shared, and a model retrained on one instance is what new
sessions on the other use."""

from __future__ import annotations

import json
import time

import httpx
import pytest
from live_server import start_server
from websockets.sync.client import connect

from predictor.synthetic import make_dataset
from server.protocol import PROTOCOL_VERSION
from server.store import Store, StoredEpisode

pytestmark = pytest.mark.postgres

ADMIN = {"Authorization": "Bearer multi-admin"}
TIMEOUT_S = 60.0
DATA_SEED = 11


def _instance_env(url: str) -> dict[str, str]:
    return {"PANCAKE_DATABASE_URL": url, "PANCAKE_ADMIN_TOKEN": "multi-admin", "PANCAKE_VIEWER_ENABLED": "0"}


def _eventually(probe, what: str, timeout_s: float = TIMEOUT_S):
    """``probe()``'s first truthy value, polled until ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if value := probe():
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")


def test_two_instances_share_episodes_and_models_but_not_sessions(postgres_url, tmp_path):
    print(f"synthetic flip dataset seed {DATA_SEED}")
    store = Store.open(postgres_url)
    episodes = make_dataset("flip", n_ok=12, n_failed=9, n_styles=3, seed=DATA_SEED)
    store.save_episodes([StoredEpisode(e.meta, e.frames, e.events) for e in episodes])
    store.close()

    env = _instance_env(postgres_url)
    with start_server(tmp_path / "a", env=env) as a, start_server(tmp_path / "b", env=env) as b:
        # Episodes and datasets: the same on both.
        listed_a = httpx.get(f"{a.base_url}/api/episodes", params={"dataset": "synthetic"}).json()
        listed_b = httpx.get(f"{b.base_url}/api/episodes", params={"dataset": "synthetic"}).json()
        assert len(listed_a) == 21 and {e["episode_id"] for e in listed_a} == {
            e["episode_id"] for e in listed_b
        }

        # A session lives on the instance that created it; its episode is recorded into the shared store.
        body = {"nickname": "ann", "consent": True, "phase": "flip", "device": "scripted"}
        created = httpx.post(f"{a.base_url}/api/sessions", json=body, timeout=60).json()
        session_id, episode_id = created["session_id"], created["episode_id"]
        assert httpx.get(f"{a.base_url}/api/sessions/{session_id}").status_code == 200
        assert httpx.get(f"{b.base_url}/api/sessions/{session_id}").status_code == 404
        assert session_id not in {s["session_id"] for s in httpx.get(f"{b.base_url}/api/sessions").json()}
        with connect(b.ws_base_url + created["ws_url"]) as ws:  # not B's session to serve
            assert json.loads(ws.recv(timeout=TIMEOUT_S))["code"] == "session_ended"
        with connect(a.ws_base_url + created["ws_url"]) as ws:
            ws.send(
                json.dumps({"type": "hello", "protocol_version": PROTOCOL_VERSION, "token": created["token"]})
            )
            assert json.loads(ws.recv(timeout=TIMEOUT_S))["type"] == "welcome"
            for seq in range(30):  # half a second of poses
                pose = {
                    "type": "pose",
                    "seq": seq,
                    "position": [0.0, -0.1, 0.2],
                    "quaternion": [1, 0, 0, 0],
                    "grip": 0,
                }
                ws.send(json.dumps(pose))
                time.sleep(1 / 60)

        def recorded_on_b():
            response = httpx.get(f"{b.base_url}/api/episodes/{episode_id}")
            return response.status_code == 200 and response.json()["n_frames"] > 0 and response.json()

        assert _eventually(recorded_on_b, "the episode's frames seen on B")["status"] == "in_progress"
        assert (
            httpx.delete(
                f"{a.base_url}/api/sessions/{session_id}",
                headers={"Authorization": f"Bearer {created['token']}"},
            ).status_code
            == 202
        )  # ending is asynchronous: the worker stops and flushes
        ended = _eventually(
            lambda: (e := recorded_on_b()) and e["status"] != "in_progress" and e,
            "the episode's end seen on B",
        )
        assert ended["status"] == "aborted"  # ended before the flip was done

        # A model retrained through A is listed by B and is what B's new sessions use.
        job = httpx.post(
            f"{a.base_url}/api/models/train", json={"dataset": "synthetic", "phase": "flip"}, headers=ADMIN
        )
        assert job.status_code == 202, job.text

        def finished():
            state = httpx.get(f"{a.base_url}/api/models/jobs/{job.json()['job_id']}", headers=ADMIN).json()
            return state["state"] in ("done", "failed") and state

        done = _eventually(finished, "the training job on A", timeout_s=180.0)
        assert done["state"] == "done", done
        assert [m["model_id"] for m in httpx.get(f"{b.base_url}/api/models").json()] == [done["model_id"]]
        active = httpx.get(f"{b.base_url}/api/models/active").json()["flip"]
        assert active == {"source": "store", "model_id": done["model_id"]}
        downloaded = httpx.get(f"{b.base_url}/api/models/{done['model_id']}/file")
        assert downloaded.status_code == 200 and downloaded.content[:2] == b"PK"

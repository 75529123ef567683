"""Generation on Ray gives the same episodes as the local pool for the same seed."""

from __future__ import annotations

import pytest

from server.generate import GenerationSpec, plan_task, run_local, run_ray
from server.store import Store

ray = pytest.importorskip("ray", reason="the ray extra is part of the test extra")


@pytest.fixture
def local_ray():
    yield "local"
    ray.shutdown()


def test_ray_and_the_local_pool_record_the_same_episodes(tmp_path, local_ray):
    spec = GenerationSpec(dataset="same", episodes=2, seed=7)
    tasks = [plan_task(spec, i) for i in range(spec.episodes)]
    stores = {}
    for name in ("ray", "local"):
        url = f"sqlite:///{tmp_path / name}.sqlite3"
        Store.open(url).close()
        runner = run_ray(url, tasks, local_ray) if name == "ray" else run_local(url, tasks, workers=1)
        outcomes = sorted(runner, key=lambda o: o.index)
        assert [o.episode_id for o in outcomes] == [t.episode_id for t in tasks]
        stores[name] = Store.open(url)
    for task in tasks:
        on_ray, on_pool = (stores[n].load_episode(task.episode_id) for n in ("ray", "local"))
        assert on_ray.frames.equals(on_pool.frames)
        assert on_ray.events == on_pool.events
        assert on_ray.meta.results == on_pool.meta.results

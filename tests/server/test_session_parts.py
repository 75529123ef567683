"""The parts of a game session on their own: rate limit, pose slot, task steps, outcome, live predictor,
and a worker session stepped by hand on a real kitchen and store."""

from __future__ import annotations

import multiprocessing

import numpy as np
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from predictor.online import first_trigger
from predictor.segmentation import extract_segments
from predictor.synthetic import make_dataset
from predictor.training import OutcomePredictor
from server.api import session_ws
from server.app import create_app
from server.protocol import Pose, parse_server_message
from server.sessions.channel import PoseSlot
from server.sessions.live import LivePredictor
from server.sessions.manager import Session, SessionSpec
from server.sessions.messages import TaskSteps, outcome_message
from server.sessions.pacing import PhaseLock
from server.sessions.ratelimit import TokenBucket
from server.sessions.worker import CONTRIBUTED_DATASET, WorkerConfig, WorkerSession
from server.settings import Settings
from server.store import Store
from sim.config import PhaseSelect
from sim.episode import Event, EventKind, FailureKind, Outcome, Phase, PhaseResult, frame_arrays


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_the_token_bucket_passes_its_burst_then_its_rate_and_warns_once_a_second():
    clock = _Clock()
    bucket = TokenBucket(rate=10.0, burst=5, clock=clock)
    assert [bucket.take() for _ in range(7)] == [True] * 5 + [False] * 2
    assert bucket.should_warn() and not bucket.should_warn()
    clock.now = 0.35  # 3.5 tokens refilled
    assert [bucket.take() for _ in range(4)] == [True] * 3 + [False]
    clock.now = 1.0
    assert bucket.should_warn()
    clock.now = 100.0  # never more than the burst saved up
    assert sum(bucket.take() for _ in range(50)) == 5
    with pytest.raises(ValueError, match="rate must be > 0"):
        TokenBucket(rate=0.0, burst=1)


def test_a_stepped_session_queues_every_pose_in_order_and_refuses_beyond_its_queue():
    ctx = multiprocessing.get_context("spawn")
    spec = SessionSpec(nickname="ann", consent=False, device="replay", phase="flip", pacing="stepped")
    session = Session(
        id="s", token="t", spec=spec, episode_id="e", seed=0, slot=PoseSlot(ctx),
        workspace=((-1.0, -1.0, 0.0), (1.0, 1.0, 1.0)), stepped_poses=ctx.Queue(3),
    )  # fmt: skip

    def pose(seq: int) -> Pose:
        return Pose(seq=seq, position=(0.0, 0.0, 0.1 * seq), quaternion=(1.0, 0.0, 0.0, 0.0), grip=0.0)

    assert [session.submit_pose(pose(seq)) for seq in range(4)] == [True, True, True, False]
    queued = [session.stepped_poses.get(timeout=5) for _ in range(3)]
    assert [q[0] for q in queued] == [0, 1, 2] and queued[2][1] == (0.0, 0.0, 0.2)
    assert session.slot.read_newer(0) is None  # the latest-pose slot stays out of it
    assert session.public()["pacing"] == "stepped"


def test_the_pose_slot_keeps_only_the_latest_pose():
    slot = PoseSlot(multiprocessing.get_context("spawn"))
    assert slot.read_newer(0) is None
    for seq in range(100):
        slot.write(seq, 1.0 + seq, (0.1, 0.2, 0.3 + seq), (1.0, 0.0, 0.0, 0.0), 0.5, None)
    pose = slot.read_newer(0)
    assert pose.seq == 99 and pose.writes == 100 and pose.position == (0.1, 0.2, 99.3)
    assert pose.received_at == 100.0 and pose.grip == 0.5 and pose.fingers is None
    assert slot.read_newer(pose.writes) is None  # nothing newer
    slot.write(100, 2.0, (0.0, 0.0, 0.2), (0.0, 1.0, 0.0, 0.0), 1.0, (0.1, 0.2, 0.3, 0.4))
    newer = slot.read_newer(pose.writes)
    assert newer.seq == 100 and newer.quaternion == (0.0, 1.0, 0.0, 0.0)
    assert newer.fingers == pytest.approx((0.1, 0.2, 0.3, 0.4))


def _events(*kinds: EventKind) -> list[Event]:
    return [Event(kind, 0.1 * i, i) for i, kind in enumerate(kinds)]


def test_task_steps_follow_the_events():
    flip = TaskSteps(PhaseSelect.FLIP)
    assert flip.step == "grasp_spatula"
    flip.update(_events(EventKind.SPATULA_GRASPED))
    assert flip.step == "flip"
    flip.update(_events(EventKind.SPATULA_RELEASED))  # put down before lifting anything
    assert flip.step == "grasp_spatula" and flip.done_at is None
    flip.update(_events(EventKind.SPATULA_GRASPED, EventKind.PANCAKE_LIFTED, EventKind.SPATULA_RELEASED))
    assert flip.step == "done" and flip.done_at == pytest.approx(0.2)
    both = TaskSteps(PhaseSelect.BOTH)
    both.update(_events(EventKind.CUP_GRASPED, EventKind.POUR_STARTED, EventKind.CUP_RELEASED))
    assert both.step == "cook"
    both.update(_events(EventKind.PANCAKE_FORMED, EventKind.SPATULA_GRASPED))
    assert both.step == "flip"
    pour = TaskSteps(PhaseSelect.POUR)
    pour.update(_events(EventKind.CUP_GRASPED, EventKind.CUP_RELEASED))  # nothing poured yet
    assert pour.step == "grasp_cup"
    pour.update(_events(EventKind.CUP_GRASPED, EventKind.POUR_STARTED, EventKind.CUP_RELEASED))
    assert pour.step == "done"
    pour.reset()
    assert pour.step == "grasp_cup" and pour.done_at is None


def test_the_outcome_scores_100_points_per_phase_done_right():
    results = [
        PhaseResult(Phase.POUR, Outcome.OK),
        PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.FELL_OFF),
    ]
    message = outcome_message("e1", "complete", results, None)
    assert message.score == 100 and message.outcome == "failed"
    assert message.results == {"pour": "ok", "flip": "fell_off"}
    assert outcome_message("e1", "complete", results[:1], "").score == 100


@pytest.fixture(scope="module")
def flip_model():
    episodes = make_dataset("flip", n_ok=18, n_failed=12, n_styles=3, seed=11)
    segments = extract_segments(episodes, "flip")
    model = OutcomePredictor(
        cv_splits=3,
        detector_kinds=("tree", "nb", "forest"),
        forest_n_estimators=5,
        forest_max_depth=6,
        sigma_factors=(0.5, 1.0),
        random_state=0,
    ).fit(segments)
    return model.to_spec(), episodes, segments


def test_the_live_predictor_alerts_where_the_offline_scores_first_cross_the_threshold(flip_model):
    spec, episodes, segments = flip_model
    by_id = {e.meta.episode_id: e for e in episodes}
    alerted = 0
    for segment in segments:
        episode = by_id[segment.episode_id]
        arrays = frame_arrays(episode.frames)
        live = LivePredictor({Phase.FLIP: spec})
        alerts, scores = [], []
        for f in range(episode.frames.num_rows):
            alerts += live.on_frame(f, f / 60.0, arrays["hand_pos"][f], arrays["hand_quat"][f])
            # A step's events arrive after the frame they name is recorded, as in a session.
            alerts += live.on_events([e for e in episode.events if e.frame_index == f])
            if live.score is not None and segment.start_frame <= f < segment.start_frame + segment.n_frames:
                scores.append(live.score)
        offline = spec.score_segment(segment.pos, segment.euler)
        np.testing.assert_allclose(scores, offline, rtol=1e-9)
        trigger = first_trigger(offline, spec.threshold)
        if trigger is None:
            assert alerts == []
            continue
        alerted += 1
        (alert,) = alerts
        assert alert.segment == "flip" and alert.frame_index == segment.start_frame + trigger
        assert alert.score > alert.threshold == spec.threshold
        assert alert.position == pytest.approx(tuple(segment.pos[trigger]))
    assert alerted > 0


def test_a_physics_blow_up_aborts_the_episode_with_its_reason_and_a_reset_plays_on(tmp_path):
    url = f"sqlite:///{tmp_path / 'store.sqlite3'}"
    Store.open(url).close()
    ctx = multiprocessing.get_context("spawn")
    server_end, worker_end = ctx.Pipe()
    cfg = WorkerConfig(
        session_id="s1",
        episode_id="episode-1",
        store_url=url,
        phase="flip",
        seed=2,
        player="ann",
        device="scripted",
        consent=True,
    )
    worker = WorkerSession(cfg, worker_end, PoseSlot(ctx))
    reports = []

    def drain() -> list:
        while server_end.poll():
            reports.append(server_end.recv())
        return reports

    try:
        worker.start_episode(cfg.episode_id, cfg.seed)
        for _ in range(5):
            worker.tick()
        kitchen = worker.kitchen
        kitchen.client.resetBaseVelocity(kitchen.pancake.body, [400.0, 0.0, 0.0])
        for _ in range(3):
            worker.tick()
        assert not worker.playing
        messages = [parse_server_message(p[1]) for kind, p in drain() if kind == "broadcast"]
        (outcome,) = [m for m in messages if m.type == "outcome"]
        assert outcome.status == "aborted" and outcome.episode_id == "episode-1"
        assert "pancake" in outcome.reason
        assert "physics_error" in [m.kind for m in messages if m.type == "event"]
        server_end.send(("reset", 7))
        worker.handle_control()
        worker.tick()
        assert worker.playing and worker.episode_id != "episode-1"
        assert ("episode", {"episode_id": worker.episode_id, "seed": 7}) in drain()
    finally:
        worker.close()
    store = Store.open(url, recover=False)
    try:
        first = store.summary("episode-1")
        assert first.meta.status.value == "aborted" and "pancake" in first.abort_reason
        assert first.meta.dataset == CONTRIBUTED_DATASET and first.n_frames >= 6
    finally:
        store.close()


def test_a_connection_that_never_says_hello_is_closed(tmp_path, monkeypatch):
    monkeypatch.setattr(session_ws, "HELLO_TIMEOUT_S", 0.5)
    with TestClient(create_app(Settings(data_dir=tmp_path, viewer_enabled=False))) as client:
        created = client.post("/api/sessions", json={"nickname": "ann", "consent": False, "phase": "flip"})
        assert created.status_code == 201
        with client.websocket_connect(created.json()["ws_url"]) as ws:
            error = ws.receive_json()
            assert error["code"] == "hello_first" and error["fatal"]
            with pytest.raises(WebSocketDisconnect) as closed:
                ws.receive_json()
            assert closed.value.code == 1008


def test_the_phase_lock_pulls_ticks_towards_a_steady_stream_and_leaves_an_irregular_one():
    lock = PhaseLock(margin_s=0.003, step_s=0.0005, window=11, min_poses=5)
    for _ in range(4):
        lock.observe(0.012)
    assert lock.shift() == 0.0  # too few poses to tell
    period, arrival, tick, waits = 1 / 60, 0.0005, 0.0125, []
    for _ in range(200):  # a client at 60 Hz, a worker at 60 Hz whose ticks start 12 ms late
        lock.observe((tick - arrival) % period)
        waits.append((tick - arrival) % period)
        tick += period - lock.shift()
        arrival += period
    assert waits[0] == pytest.approx(0.012) and waits[-1] == pytest.approx(0.003, abs=1e-4)
    assert min(waits) > 0.002  # never overshoots into ticks that run before their pose
    rng = np.random.default_rng(0)
    lock.reset()
    for wait in rng.uniform(0.0, period, 50):  # arrivals all over the period: nothing to lock to
        lock.observe(wait)
    assert lock.shift() == 0.0
    with pytest.raises(ValueError, match="margin_s"):
        PhaseLock(step_s=0.0)

"""The packaged default flip model: it loads with its card, serves a recorded flip frame by frame
exactly as the offline computation of eq. 10 scores it, and alerts on :data:`ALERTING_FLIP` before
the pancake leaves the griddle (the property the server's tests rely on)."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from predictor import ALERTING_FLIP, default_model_path, extract_segments, load_detector, segment_features
from predictor.defaults import packaged_model_file
from predictor.online import eq10_scores
from sim.episode import FailureKind, MemorySink, cut_segments, frame_arrays
from sim.players.session import play_scripted_episode


@pytest.fixture(scope="module")
def spec():
    path = default_model_path("flip")
    assert path is not None, f"the package must ship {packaged_model_file('flip')}"
    return load_detector()


@pytest.fixture(scope="module")
def alerting_flip():
    """The recorded episode of ALERTING_FLIP (played once, ~2 s of physics)."""
    style, seed = ALERTING_FLIP
    sink = MemorySink()
    meta, results = play_scripted_episode(sink, "flip", style, seed)
    judged = dataclasses.replace(meta, results=tuple(results))
    return SimpleNamespace(meta=judged, frames=sink.table(), events=sink.events)


def test_packaged_model_is_small_and_carries_its_card(spec):
    path = default_model_path("flip")
    assert path.stat().st_size < 500_000
    card = spec.card
    assert card["phase"] == "flip" and spec.phase == "flip"
    assert len(card["training_episode_ids"]) == card["n_training_segments"] >= 200
    assert card["software"]["pancake-kitchen"] and card["software"]["scikit-learn"]
    assert card["command"].startswith("pancake train")
    assert 0.5 < card["metrics"]["inner_cv_balanced_accuracy"] <= 1.0
    with pytest.raises(ValueError, match="segment"):
        default_model_path("stir")


def test_online_scores_of_a_recorded_flip_equal_the_offline_eq10(spec, alerting_flip):
    """Fed the recorder's frames as the server's session does (wrapped Euler angles, one frame per
    push), the online detector reproduces the batch features, detectors and eq. 10."""
    seg = cut_segments(alerting_flip.events, "flip", alerting_flip.frames.num_rows)[0]
    arrays = frame_arrays(alerting_flip.frames.slice(seg.start_frame, seg.length))
    session = spec.new_session()
    online = np.array(
        [session.push(p, e) for p, e in zip(arrays["hand_pos"], arrays["hand_euler"], strict=True)]
    )

    record = extract_segments([alerting_flip], "flip")[0]
    feats = segment_features(record.pos, record.euler, spec.rate_hz, spec.window, spec.polyorder)
    z = (feats - spec.mean) / spec.scale
    proba = np.column_stack([ev.proba(z) for ev in spec.evaluators])
    votes = (proba > 0.5).astype(np.float64) if spec.vote == "hard" else proba
    offline = eq10_scores(votes, spec.acc, spec.mu, spec.sigma, spec.time_prior)
    np.testing.assert_allclose(online, offline, rtol=1e-9, atol=1e-15)


def test_default_model_alerts_on_the_alerting_flip_before_the_pancake_leaves(spec, alerting_flip):
    result = alerting_flip.meta.result("flip")
    assert result.failure in (FailureKind.FELL_OFF, FailureKind.PUSHED_OFF), (
        f"{ALERTING_FLIP} must be a flip the physics judges fell_off or pushed_off, got {result}"
    )
    record = extract_segments([alerting_flip], "flip")[0]
    session = spec.new_session()
    for t, (p, e) in enumerate(zip(record.pos, record.euler, strict=True)):
        session.push(p, e)
        if session.triggered or t >= record.failure_frame:
            break
    assert session.triggered, f"no alert on {ALERTING_FLIP} before the pancake left the griddle"
    assert session.trigger_frame < record.failure_frame

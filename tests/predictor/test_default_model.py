"""The packaged default models: each loads with its card and serves a recorded segment frame by frame
exactly as the offline computation of eq. 10 scores it; the flip model alerts on
:data:`ALERTING_FLIP` before the pancake leaves the griddle (the property the server's tests rely on)."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from predictor import ALERTING_FLIP, default_model_path, extract_segments, load_detector, segment_features
from predictor.defaults import DEFAULT_MODEL_COMMANDS, SEGMENTS, packaged_model_file
from predictor.features import with_elapsed_time
from predictor.online import eq10_scores
from sim.episode import FailureKind, MemorySink, cut_segments, frame_arrays
from sim.players.session import play_scripted_episode

RECORDED = {"flip": ALERTING_FLIP, "pour": ("steady", 7)}
"""The scripted episode each segment's model is replayed on: ``(style, seed)``."""


def _spec(segment: str):
    path = default_model_path(segment)
    assert path is not None, f"the package must ship {packaged_model_file(segment)}"
    return load_detector(segment=segment)


def _recorded(segment: str) -> SimpleNamespace:
    style, seed = RECORDED[segment]
    sink = MemorySink()
    meta, results = play_scripted_episode(sink, segment, style, seed)
    judged = dataclasses.replace(meta, results=tuple(results))
    return SimpleNamespace(meta=judged, frames=sink.table(), events=sink.events)


@pytest.fixture(scope="module")
def spec():
    return _spec("flip")


@pytest.fixture(scope="module")
def alerting_flip():
    """The recorded episode of ALERTING_FLIP (played once, ~2 s of physics)."""
    return _recorded("flip")


@pytest.mark.parametrize("segment", SEGMENTS)
def test_packaged_model_is_small_and_carries_its_card(segment):
    spec = _spec(segment)
    path = default_model_path(segment)
    assert path.stat().st_size < 500_000
    card = spec.card
    assert card["phase"] == segment and spec.phase == segment
    assert len(card["training_episode_ids"]) == card["n_training_segments"] >= 200
    assert card["software"]["pancake-kitchen"] and card["software"]["scikit-learn"]
    assert card["command"] == DEFAULT_MODEL_COMMANDS[segment][-1]
    assert 0.5 < card["metrics"]["inner_cv_balanced_accuracy"] <= 1.0
    with pytest.raises(ValueError, match="segment"):
        default_model_path("stir")


def _online_equals_offline(spec, episode) -> None:
    """Fed the recorder's frames as the server's session does (wrapped Euler angles, one frame per
    push), the online detector reproduces the batch features, detectors and eq. 10."""
    seg = cut_segments(episode.events, spec.phase, episode.frames.num_rows)[0]
    arrays = frame_arrays(episode.frames.slice(seg.start_frame, seg.length))
    session = spec.new_session()
    online = np.array(
        [session.push(p, e) for p, e in zip(arrays["hand_pos"], arrays["hand_euler"], strict=True)]
    )

    record = extract_segments([episode], spec.phase)[0]
    feats = segment_features(record.pos, record.euler, spec.rate_hz, spec.window, spec.polyorder)
    if spec.elapsed_time:
        feats = with_elapsed_time(feats, spec.rate_hz)
    z = (feats - spec.mean) / spec.scale
    proba = np.column_stack([ev.proba(z) for ev in spec.evaluators])
    votes = (proba > 0.5).astype(np.float64) if spec.vote == "hard" else proba
    offline = eq10_scores(votes, spec.acc, spec.mu, spec.sigma, spec.time_prior)
    np.testing.assert_allclose(online, offline, rtol=1e-9, atol=1e-15)


def test_online_scores_of_a_recorded_flip_equal_the_offline_eq10(spec, alerting_flip):
    _online_equals_offline(spec, alerting_flip)


@pytest.mark.slow
def test_online_scores_of_a_recorded_pour_equal_the_offline_eq10():
    """The same on a scripted pour (about 10 s of fluid)."""
    _online_equals_offline(_spec("pour"), _recorded("pour"))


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

"""The left-to-right HMM: structure survives Baum-Welch, Viterbi recovers planted segments, guards."""

from __future__ import annotations

import numpy as np
import pytest

from predictor.alignment import LeftRightHMM
from predictor.synthetic import planted_sequences

SEED = 21


def _fit(n_states=5, seed=SEED, **kw):
    rng = np.random.default_rng(seed)
    xs, labels = planted_sequences(12, n_states, 4, rng, mean_length=25)
    model = LeftRightHMM(n_states, **kw).fit(np.concatenate(xs), [x.shape[0] for x in xs])
    return model, xs, labels


def test_left_to_right_structure_survives_training():
    model, _, _ = _fit()
    a = model.transmat_
    assert model.n_iter_ >= 1, f"seed {SEED}"
    np.testing.assert_array_equal(np.triu(a, 2), 0.0)  # no skips
    np.testing.assert_array_equal(np.tril(a, -1), 0.0)  # no way back
    np.testing.assert_allclose(a.sum(axis=1), 1.0)
    assert a[-1, -1] == 1.0
    np.testing.assert_array_equal(model.startprob_, [1, 0, 0, 0, 0])
    # state means stay in planted order (block s has mean 3 s)
    assert np.all(np.diff(model.means_[:, 0]) > 1.5), model.means_[:, 0]


def test_viterbi_recovers_planted_segments():
    model, xs, labels = _fit()
    rng = np.random.default_rng(SEED + 1)
    test_x, test_labels = planted_sequences(5, 5, 4, rng, mean_length=25)
    for x, lab in zip(xs + test_x, labels + test_labels, strict=True):
        path = model.align(x)
        assert np.all(np.diff(path) >= 0)
        assert (path == lab).mean() > 0.97, f"seed {SEED}: {(path == lab).mean():.3f}"
    gamma = model.posteriors(test_x[0])
    np.testing.assert_allclose(gamma.sum(axis=1), 1.0)
    assert (gamma.argmax(axis=1) == test_labels[0]).mean() > 0.97


def test_anchors_follow_eq_7_and_8():
    model, _, _ = _fit()
    d = 1.0 / (1.0 - np.diag(model.transmat_)[:-1])
    np.testing.assert_allclose(model.expected_durations_[:-1], d)
    assert np.isinf(model.expected_durations_[-1])
    end = model.anchors("end")
    np.testing.assert_allclose(end[:-1], np.cumsum(d))
    assert np.isinf(end[-1])
    np.testing.assert_allclose(model.anchors("arrival"), np.concatenate([[1.0], 1.0 + np.cumsum(d)]))
    np.testing.assert_allclose(model.anchors("middle")[:-1], model.anchors("arrival")[:-1] + (d - 1) / 2)


def test_collapsed_variance_is_floored():
    rng = np.random.default_rng(SEED)
    xs, _ = planted_sequences(6, 3, 3, rng)
    for x in xs:
        x[:, 2] = 1.0  # a constant feature: its variance would collapse to 0
    model = LeftRightHMM(3, min_covar=1e-3).fit(np.concatenate(xs), [x.shape[0] for x in xs])
    assert np.isfinite(model.means_).all() and np.isfinite(model.covars_).all()
    assert model.covars_.min() >= 1e-3
    assert np.isfinite(model.prefix_log_likelihood(xs[0])).all()


def test_prefix_log_likelihood_ends_at_the_total():
    model, xs, _ = _fit(n_iter=5)
    prefix = model.prefix_log_likelihood(xs[0])
    assert prefix[-1] == pytest.approx(model.model_.score(xs[0]), rel=1e-9)


def test_bad_input_raises_value_error():
    x = np.zeros((20, 2))
    with pytest.raises(ValueError, match=r"at least n_states=5 frames, got \[3\]"):
        LeftRightHMM(5).fit(np.zeros((23, 2)), [20, 3])
    bad = x.copy()
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite value at frame 4"):
        LeftRightHMM(2).fit(bad)
    with pytest.raises(ValueError, match="n_states"):
        LeftRightHMM(1).fit(x)
    with pytest.raises(ValueError, match="anchor"):
        _fit(n_iter=1)[0].anchors("start")

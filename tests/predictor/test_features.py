"""Causal Savitzky-Golay features: exact on polynomials, close on smooth signals, online == batch."""

from __future__ import annotations

import numpy as np
import pytest

from predictor.features import (
    FEATURE_NAMES,
    CausalFeatureFilter,
    causal_savgol_coefficients,
    segment_features,
)

RATE = 60.0


def _pose_from(signal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return signal[:, :3], signal[:, 3:]


def test_quadratic_derivatives_are_exact_at_every_frame():
    t = np.arange(40) / RATE
    coeffs = np.array(
        [
            [0.1, -0.3, 2.0],
            [0.0, 0.5, -1.0],
            [1.0, 0.0, 0.25],
            [0.2, 1.5, -3.0],
            [0.0, -2.0, 0.5],
            [3.0, 0.1, 0.1],
        ]
    )
    sig = np.stack([a + b * t + c * t**2 for a, b, c in coeffs], axis=1)
    feats = segment_features(*_pose_from(sig), RATE, window=9, polyorder=2)
    assert feats.shape == (40, len(FEATURE_NAMES))
    # from the third frame on a quadratic through the available frames is exact
    np.testing.assert_allclose(feats[2:, :6], sig[2:], atol=1e-9)
    np.testing.assert_allclose(feats[2:, 6:12], coeffs[:, 1] + 2 * coeffs[:, 2] * t[2:, None], atol=1e-7)
    np.testing.assert_allclose(feats[2:, 12:], np.tile(2 * coeffs[:, 2], (38, 1)), atol=1e-5)
    # first frame: no derivative information; second: a two-point difference
    np.testing.assert_array_equal(feats[0, 6:], 0.0)
    np.testing.assert_allclose(feats[1, 6:12], (sig[1] - sig[0]) * RATE, atol=1e-9)


def test_sine_derivatives_match_the_analytic_ones():
    t = np.arange(300) / RATE
    omega = 2 * np.pi * 0.5
    sig = np.tile(np.sin(omega * t)[:, None], (1, 6))
    feats = segment_features(*_pose_from(sig), RATE, window=7, polyorder=3)
    np.testing.assert_allclose(feats[10:, 6], omega * np.cos(omega * t[10:]), atol=2e-3)
    # the causal fit lags a little: the second derivative is within 2 % of its amplitude
    np.testing.assert_allclose(feats[10:, 12], -(omega**2) * np.sin(omega * t[10:]), atol=0.02 * omega**2)


def test_filter_suppresses_recorder_noise():
    rng = np.random.default_rng(3)
    t = np.arange(600) / RATE
    clean = np.tile((0.2 * t)[:, None], (1, 6))
    noisy = clean + rng.normal(0, 1e-3, clean.shape)
    naive = np.diff(noisy[:, 0]) * RATE
    feats = segment_features(*_pose_from(noisy), RATE, window=15, polyorder=2)
    assert np.std(feats[20:, 6] - 0.2) < 0.25 * np.std(naive - 0.2)


def test_online_filter_equals_batch_features_and_unwraps():
    rng = np.random.default_rng(5)
    pos = np.cumsum(rng.normal(0, 0.01, (80, 3)), axis=0)
    euler = np.cumsum(rng.normal(0, 0.2, (80, 3)), axis=0)
    wrapped = (euler + np.pi) % (2 * np.pi) - np.pi
    batch = segment_features(pos, euler, RATE, window=9, polyorder=2)
    filt = CausalFeatureFilter(RATE, 9, 2)
    online = np.array([filt.push(p, e) for p, e in zip(pos, wrapped, strict=True)])
    np.testing.assert_allclose(online, batch, atol=1e-9)
    filt.reset()
    np.testing.assert_allclose(filt.push(pos[0], wrapped[0]), batch[0], atol=1e-12)


def test_coefficients_shapes_and_bad_parameters():
    coefs = causal_savgol_coefficients(5, 2, RATE)
    assert [c.shape for c in coefs] == [(3, k) for k in range(1, 6)]
    with pytest.raises(ValueError, match="window"):
        causal_savgol_coefficients(2, 2, RATE)
    with pytest.raises(ValueError, match="polyorder"):
        causal_savgol_coefficients(5, 5, RATE)
    with pytest.raises(ValueError, match="rate_hz"):
        causal_savgol_coefficients(5, 2, 0.0)


def test_nan_pose_is_rejected_with_its_frame():
    pos = np.zeros((20, 3))
    pos[7, 1] = np.nan
    with pytest.raises(ValueError, match="channel 'y' at frame 7"):
        segment_features(pos, np.zeros((20, 3)), RATE)
    with pytest.raises(ValueError, match="non-finite pose"):
        CausalFeatureFilter(RATE).push((0.0, float("nan"), 0.0), (0.0, 0.0, 0.0))

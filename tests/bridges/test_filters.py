"""One-Euro filter properties: constants pass exactly, jitter is attenuated, lag shrinks with beta."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from server.bridges.filters import OneEuroConfig, OneEuroFilter, OneEuroQuaternionFilter, smoothing_factor
from sim.transforms import angle_between, from_axis_angle, multiply

RATE_HZ = 250.0  # the Hydra's report rate
DT = 1.0 / RATE_HZ


def test_a_constant_passes_through_exactly():
    f = OneEuroFilter(OneEuroConfig(min_cutoff_hz=1.0, beta=2.0))
    x = np.array([0.1234567, -2.5, 1e-9])
    for i in range(500):
        assert np.array_equal(f(x, i * DT), x)


def test_a_constant_orientation_passes_through():
    f = OneEuroQuaternionFilter()
    q = from_axis_angle((1.0, 2.0, 3.0), 0.7)
    for i in range(500):
        out = f(q, i * DT)
    np.testing.assert_allclose(out, q, atol=1e-12)


def test_jitter_is_attenuated():
    rng = np.random.default_rng(3)
    noise = rng.normal(0.0, 1e-3, size=(2000, 3))  # 1 mm tracker jitter about a point at rest
    f = OneEuroFilter(OneEuroConfig(min_cutoff_hz=1.0, beta=0.0))
    out = np.array([f(n, i * DT) for i, n in enumerate(noise)])[200:]
    assert out.std() < 0.2 * noise.std()


def test_orientation_jitter_is_attenuated():
    rng = np.random.default_rng(4)
    base = from_axis_angle((0.0, 0.0, 1.0), 0.3)
    f = OneEuroQuaternionFilter(OneEuroConfig(min_cutoff_hz=1.0, beta=0.0))
    raw_err, out_err = [], []
    for i in range(2000):
        q = multiply(from_axis_angle(rng.normal(size=3), rng.normal(0.0, 0.01)), base)
        out = f(q, i * DT)
        if i >= 200:
            raw_err.append(angle_between(q, base))
            out_err.append(angle_between(out, base))
    assert np.mean(out_err) < 0.3 * np.mean(raw_err)


def samples_to_reach(beta: float, fraction: float = 0.9) -> int:
    """Samples until the output covers ``fraction`` of a 0.2 m step."""
    f = OneEuroFilter(OneEuroConfig(min_cutoff_hz=1.0, beta=beta))
    f(np.zeros(3), 0.0)
    for i in range(1, 5000):
        if f(np.array([0.2, 0.0, 0.0]), i * DT)[0] >= fraction * 0.2:
            return i
    raise AssertionError("the step was never followed")


def test_a_step_is_followed_with_lag_that_shrinks_with_beta():
    lags = [samples_to_reach(beta) for beta in (0.0, 1.0, 10.0, 100.0)]
    assert all(a > b for a, b in itertools.pairwise(lags)), lags
    # beta 0 is a plain first-order low-pass at 1 Hz: 90 % after ln(10) * tau = 0.366 s
    assert lags[0] == pytest.approx(np.log(10) / (2 * np.pi) * RATE_HZ, rel=0.02)


def test_smoothing_factor_and_config_checks():
    assert smoothing_factor(1.0, 1e9) == pytest.approx(1.0)
    assert smoothing_factor(1.0, DT) == pytest.approx(DT / (DT + 1 / (2 * np.pi)))
    with pytest.raises(ValueError, match="min_cutoff_hz"):
        OneEuroConfig(min_cutoff_hz=0.0)
    with pytest.raises(ValueError, match="beta"):
        OneEuroConfig(beta=-1.0)


def test_reset_forgets_the_past():
    f = OneEuroFilter()
    f(np.zeros(3), 0.0)
    f.reset()
    assert np.array_equal(f(np.ones(3), 1.0), np.ones(3))

"""Human-like motion: bell-shaped velocity, tremor in band and amplitude, timing variance, no teleports."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sim.motions import KeyPose
from sim.players.humanize import Humanity, Tremor, human_commands, humanize
from sim.players.styles import STYLES, Dist, get_style

Q = (1.0, 0.0, 0.0, 0.0)
DT = 1 / 60


def _reach() -> list[KeyPose]:
    return [KeyPose(0.0, (0.0, 0.0, 0.2), Q, 0.0), KeyPose(1.0, (0.3, 0.0, 0.2), Q, 0.0)]


def _positions(commands) -> np.ndarray:
    return np.array([c.position for c in commands])


def test_a_reach_has_a_bell_shaped_velocity_profile():
    still = Humanity(timing_sigma=0, hesitation_prob=0, overshoot_prob=0, tremor_m=0, tremor_rad=0)
    path = _positions(human_commands(_reach(), still, np.random.default_rng(0), DT))
    speed = np.linalg.norm(np.diff(path, axis=0), axis=1) / DT
    peak = int(np.argmax(speed))
    assert abs(peak - len(speed) / 2) <= 2  # symmetric: the peak in the middle
    assert np.all(np.diff(speed[: peak - 1]) > 0) and np.all(np.diff(speed[peak + 1 :]) < 0)
    assert speed.max() == pytest.approx(1.875 * 0.3, rel=0.02)  # minimum jerk: peak = 15/8 mean speed
    assert speed[0] < 0.05 * speed.max() and speed[-1] < 0.05 * speed.max()


def test_tremor_lies_in_the_physiological_band_with_the_asked_amplitude():
    humanity = Humanity(tremor_m=3e-4)
    tremor = Tremor(humanity, np.random.default_rng(1))
    t = np.arange(0, 20, 1 / 240)
    dp = np.array([tremor.offset(ti)[0] for ti in t])
    rms = np.sqrt((dp**2).mean(axis=0))
    np.testing.assert_allclose(rms, 3e-4, rtol=0.35)
    spectrum = np.abs(np.fft.rfft(dp[:, 0])) ** 2
    freqs = np.fft.rfftfreq(len(t), 1 / 240)
    in_band = spectrum[(freqs >= 8) & (freqs <= 12)].sum()
    assert in_band / spectrum.sum() > 0.99


def test_humanize_varies_timing_adds_pauses_and_overshoots_but_keeps_the_poses():
    keys = [
        KeyPose(0.0, (0.0, 0.0, 0.2), Q, 0.0),
        KeyPose(1.0, (0.3, 0.0, 0.2), Q, 0.0),  # a reach that ends at rest: may overshoot
        KeyPose(1.3, (0.3, 0.0, 0.2), Q, 0.0),
        KeyPose(2.3, (0.3, 0.0, 0.05), Q, 0.0),  # a reach to take something: never overshoots
        KeyPose(2.8, (0.3, 0.0, 0.05), Q, 1.0),
        KeyPose(3.8, (0.3, 0.2, 0.05), Q, 1.0),
    ]
    humanity = Humanity(timing_sigma=0.2, hesitation_prob=0.5, overshoot_prob=1.0, overshoot_frac=0.1)
    durations, overshoots = [], 0
    for seed in range(20):
        out = humanize(keys, humanity, np.random.default_rng(seed))
        durations.append(out[-1].t)
        kept = {tuple(np.round(k.position, 12)) for k in out}
        assert all(tuple(np.round(k.position, 12)) in kept for k in keys)  # every key pose is still visited
        np.testing.assert_allclose(out[-1].position, keys[-1].position)
        assert all(b.t >= a.t for a, b in itertools.pairwise(out))
        xs = [k.position[0] for k in out]
        overshoots += max(xs) > 0.3 + 1e-9
        assert min(k.position[2] for k in out) >= 0.05 - 1e-9  # never below the object it takes
    assert np.std(durations) > 0.1  # timing varies from player to player
    assert overshoots >= 15


def test_commands_never_teleport_and_are_deterministic():
    style = get_style("clumsy")
    a = human_commands(_reach(), style.humanity, np.random.default_rng(5), DT)
    b = human_commands(_reach(), style.humanity, np.random.default_rng(5), DT)
    assert [c.position for c in a] == [c.position for c in b]
    steps = np.linalg.norm(np.diff(_positions(a), axis=0), axis=1)
    assert steps.max() < 0.02  # < 1.2 m/s between 60 Hz commands


def test_styles_sample_within_their_documented_ranges():
    rng = np.random.default_rng(3)
    for style in STYLES.values():
        for _ in range(50):
            flip = style.sample_flip(rng)
            assert style.blade_angle.lo <= flip.blade_angle <= style.blade_angle.hi
            assert style.slide_speed.lo <= flip.slide_speed <= style.slide_speed.hi
            pour = style.sample_pour(rng)
            assert style.pour_height.lo <= pour.pour_height <= style.pour_height.hi
    with pytest.raises(ValueError, match="unknown player style 'lazy'"):
        get_style("lazy")
    with pytest.raises(ValueError, match="lo <= mean <= hi"):
        Dist(5.0, 1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="timing_sigma"):
        Humanity(timing_sigma=float("nan"))

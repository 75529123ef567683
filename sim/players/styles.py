"""Player styles: documented distributions of the task parameters and of how human the motion is.

Every scripted episode samples a :class:`PlayerStyle` (by name) and from it its task parameters
(:class:`PourParams`, :class:`FlipParams`) and its :class:`~sim.players.humanize.Humanity`. The
distributions are wide enough that every style produces successes and failures: a style only shifts
the odds, the physics decides each episode. The sampled parameters are stored with the episode
(``EpisodeMeta.player_params``: hidden from the predictor, used for analysis and the oracle ceiling).

Units: m, s, rad; angles of the blade are measured edge down from the griddle plane.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from sim.players.humanize import Humanity


@dataclass(frozen=True)
class Dist:
    """A normal distribution ``N(mean, sd^2)`` truncated to ``[lo, hi]`` (by resampling)."""

    mean: float
    sd: float
    lo: float
    hi: float

    def __post_init__(self) -> None:
        if not (self.lo <= self.mean <= self.hi) or self.sd < 0:
            raise ValueError(f"Dist: need lo <= mean <= hi and sd >= 0, got {self}")

    def sample(self, rng: np.random.Generator) -> float:
        for _ in range(100):
            value = rng.normal(self.mean, self.sd)
            if self.lo <= value <= self.hi:
                return float(value)
        return float(min(max(self.mean, self.lo), self.hi))


@dataclass(frozen=True)
class PourParams:
    """How a pour is performed. ``pour_offset`` is the x y spot the cup is carried over, relative to
    the griddle centre (m); ``pour_height`` the cup bottom's height above the griddle top (m); ``tilt_angle`` the cup's
    tilt from upright at the pour (rad); ``tilt_speed`` (rad/s); ``pour_hold`` how long the cup stays
    tilted (s)."""

    pour_offset_x: float
    pour_offset_y: float
    pour_height: float
    tilt_angle: float
    tilt_speed: float
    pour_hold: float


@dataclass(frozen=True)
class FlipParams:
    """How a flip is performed: ``blade_angle`` of the approach (rad), ``slide_speed`` (m/s), the
    ``slide_offset`` of the slide line across the pancake (m), ``lift_height`` (m), ``turn_time`` for the
    half turn (s; the turn speed is pi / turn_time), and ``release_at``: seconds into the flip at which
    the hand opens by mistake (a clumsy player), or None."""

    blade_angle: float
    slide_speed: float
    slide_offset: float
    lift_height: float
    turn_time: float
    release_at: float | None = None


@dataclass(frozen=True)
class PlayerStyle:
    """A named kind of player: distributions of every task parameter and its motion's humanity."""

    name: str
    description: str
    pour_offset: Dist
    pour_height: Dist
    tilt_angle: Dist
    tilt_speed: Dist
    pour_hold: Dist
    blade_angle: Dist
    slide_speed: Dist
    slide_offset: Dist
    lift_height: Dist
    turn_time: Dist
    release_prob: float = 0.0
    humanity: Humanity = field(default_factory=Humanity)

    def sample_pour(self, rng: np.random.Generator) -> PourParams:
        return PourParams(
            pour_offset_x=self.pour_offset.sample(rng),
            pour_offset_y=self.pour_offset.sample(rng),
            pour_height=self.pour_height.sample(rng),
            tilt_angle=self.tilt_angle.sample(rng),
            tilt_speed=self.tilt_speed.sample(rng),
            pour_hold=self.pour_hold.sample(rng),
        )

    def sample_flip(self, rng: np.random.Generator) -> FlipParams:
        release = rng.random() < self.release_prob
        return FlipParams(
            blade_angle=self.blade_angle.sample(rng),
            slide_speed=self.slide_speed.sample(rng),
            slide_offset=self.slide_offset.sample(rng),
            lift_height=self.lift_height.sample(rng),
            turn_time=self.turn_time.sample(rng),
            release_at=float(rng.uniform(1.5, 3.0)) if release else None,
        )


def params_dict(style: PlayerStyle, pour: PourParams | None, flip: FlipParams | None) -> dict:
    """The sampled parameters as JSON data for ``EpisodeMeta.player_params``."""
    return {
        "style": style.name,
        "pour": None if pour is None else asdict(pour),
        "flip": None if flip is None else asdict(flip),
        "humanity": asdict(style.humanity),
    }


_DEG = math.pi / 180.0

STYLES: dict[str, PlayerStyle] = {
    style.name: style
    for style in (
        PlayerStyle(
            name="careful",
            description="slow and deliberate: low pour, flat blade, moderate slide; little tremor",
            pour_offset=Dist(0.0, 0.025, -0.12, 0.12),
            pour_height=Dist(0.09, 0.02, 0.04, 0.3),
            tilt_angle=Dist(115 * _DEG, 12 * _DEG, 60 * _DEG, 170 * _DEG),
            tilt_speed=Dist(1.2, 0.3, 0.3, 4.0),
            pour_hold=Dist(2.5, 0.5, 0.5, 6.0),
            blade_angle=Dist(8 * _DEG, 6 * _DEG, 0.0, 45 * _DEG),
            slide_speed=Dist(0.25, 0.08, 0.05, 1.5),
            slide_offset=Dist(0.0, 0.008, -0.04, 0.04),
            lift_height=Dist(0.045, 0.008, 0.02, 0.12),
            turn_time=Dist(0.25, 0.04, 0.15, 1.0),
            humanity=Humanity(timing_sigma=0.08, hesitation_prob=0.25, overshoot_prob=0.1, tremor_m=2e-4),
        ),
        PlayerStyle(
            name="steady",
            description="an average player: moderate everything",
            pour_offset=Dist(0.0, 0.04, -0.15, 0.15),
            pour_height=Dist(0.12, 0.04, 0.04, 0.3),
            tilt_angle=Dist(120 * _DEG, 18 * _DEG, 60 * _DEG, 170 * _DEG),
            tilt_speed=Dist(1.8, 0.5, 0.3, 4.0),
            pour_hold=Dist(2.0, 0.6, 0.5, 6.0),
            blade_angle=Dist(10 * _DEG, 7 * _DEG, 0.0, 45 * _DEG),
            slide_speed=Dist(0.4, 0.15, 0.05, 1.5),
            slide_offset=Dist(0.0, 0.012, -0.04, 0.04),
            lift_height=Dist(0.05, 0.012, 0.02, 0.12),
            turn_time=Dist(0.27, 0.06, 0.15, 1.0),
        ),
        PlayerStyle(
            name="hasty",
            description="in a hurry: high, fast pours; fast slides with a steep blade",
            pour_offset=Dist(0.0, 0.05, -0.15, 0.15),
            pour_height=Dist(0.18, 0.05, 0.04, 0.3),
            tilt_angle=Dist(135 * _DEG, 15 * _DEG, 60 * _DEG, 170 * _DEG),
            tilt_speed=Dist(3.0, 0.6, 0.3, 4.0),
            pour_hold=Dist(1.5, 0.5, 0.5, 6.0),
            blade_angle=Dist(16 * _DEG, 9 * _DEG, 0.0, 45 * _DEG),
            slide_speed=Dist(0.8, 0.25, 0.05, 1.5),
            slide_offset=Dist(0.0, 0.015, -0.04, 0.04),
            lift_height=Dist(0.06, 0.015, 0.02, 0.12),
            turn_time=Dist(0.2, 0.04, 0.15, 1.0),
            humanity=Humanity(
                timing_sigma=0.15, hesitation_prob=0.05, overshoot_prob=0.5, overshoot_frac=0.08
            ),
        ),
        PlayerStyle(
            name="clumsy",
            description="unsteady: wide spread in every parameter, strong tremor, sometimes lets go",
            pour_offset=Dist(0.0, 0.07, -0.15, 0.15),
            pour_height=Dist(0.15, 0.07, 0.04, 0.3),
            tilt_angle=Dist(125 * _DEG, 25 * _DEG, 60 * _DEG, 170 * _DEG),
            tilt_speed=Dist(2.0, 0.9, 0.3, 4.0),
            pour_hold=Dist(2.0, 1.0, 0.5, 6.0),
            blade_angle=Dist(14 * _DEG, 12 * _DEG, 0.0, 45 * _DEG),
            slide_speed=Dist(0.5, 0.3, 0.05, 1.5),
            slide_offset=Dist(0.0, 0.02, -0.04, 0.04),
            lift_height=Dist(0.06, 0.025, 0.02, 0.12),
            turn_time=Dist(0.35, 0.15, 0.15, 1.0),
            release_prob=0.08,
            humanity=Humanity(
                timing_sigma=0.2,
                hesitation_prob=0.3,
                hesitation_s=0.5,
                overshoot_prob=0.5,
                tremor_m=6e-4,
                tremor_rad=4e-3,
            ),
        ),
    )
}
"""The named styles, by name."""


def get_style(name: str) -> PlayerStyle:
    """The style called ``name``; ``ValueError`` listing the known styles otherwise."""
    try:
        return STYLES[name]
    except KeyError:
        raise ValueError(f"unknown player style {name!r}; known styles: {', '.join(STYLES)}") from None

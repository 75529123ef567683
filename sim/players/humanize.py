"""Make a scripted key-pose motion look like a person's: timing variance, hesitation, overshoot, tremor.

The nominal motion is a list of :class:`sim.motions.KeyPose` (minimum-jerk segments between timed key
poses, whose velocity profile is bell-shaped as in human reaching, Flash and Hogan 1985). A person
does not move like that exactly, so :func:`humanize` rewrites the keys:

- **timing variance**: each segment's duration is scaled by a log-normal factor;
- **hesitation**: with some probability a pause before the motion starts (the hand holds still);
- **overshoot**: a reach that ends at rest may pass its target by a small fraction of its length and
  come back in a short corrective sub-movement, as fast human reaches do;

and :class:`Tremor` adds physiological tremor to the sampled commands: a band-limited 8-12 Hz signal
of a few tenths of a millimetre and a few milliradians (a sum of sinusoids with random frequencies,
phases and directions). Everything is deterministic given the ``numpy.random.Generator``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from sim.kitchen import Command
from sim.motions import KeyPose, interpolate, pose_between
from sim.transforms import from_axis_angle, multiply, normalize


@dataclass(frozen=True)
class Humanity:
    """How human a motion is made; every field is a distribution parameter, SI units.

    ``timing_sigma``: standard deviation of the log of each segment's duration factor;
    ``hesitation_prob`` / ``hesitation_s``: chance of a pause before a motion and its mean length (s,
    exponential); ``overshoot_prob`` / ``overshoot_frac``: chance that an eased move of at least
    ``overshoot_min_m`` overshoots, and the mean overshoot as a fraction of the move's length;
    ``tremor_m`` / ``tremor_rad``: RMS tremor per position (m) and rotation (rad) axis.
    """

    timing_sigma: float = 0.12
    hesitation_prob: float = 0.15
    hesitation_s: float = 0.3
    overshoot_prob: float = 0.3
    overshoot_frac: float = 0.06
    overshoot_min_m: float = 0.05
    tremor_m: float = 3e-4
    tremor_rad: float = 2e-3

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {value}")
        for name in ("hesitation_prob", "overshoot_prob"):
            if getattr(self, name) > 1.0:
                raise ValueError(f"{name}: a probability, got {getattr(self, name)}")
        if self.overshoot_frac > 0.3:
            raise ValueError(f"overshoot_frac: {self.overshoot_frac} is not a small overshoot (<= 0.3)")


OVERSHOOT_CORRECTION = 0.3
"""Duration of the corrective sub-movement after an overshoot, as a fraction of the segment's."""


def _is_hold(a: KeyPose, b: KeyPose) -> bool:
    """Whether the segment from ``a`` to ``b`` keeps the hand still (same pose, any grip change)."""
    return bool(np.allclose(a.position, b.position) and np.allclose(a.quat, b.quat))


def humanize(keys: Sequence[KeyPose], humanity: Humanity, rng: np.random.Generator) -> list[KeyPose]:
    """A human-like version of ``keys`` (sorted by time): same poses, varied timing, pauses, overshoots.

    A pause (hesitation) can come only before the first segment, when the hand is at rest between two
    stages of the task; people do not stop half-way through a turn. An overshoot can happen only on an
    eased reach that ends at rest (the motion's last key, or one followed by a hold with the same grip),
    where a corrective sub-movement brings the hand back, never on a reach to take or put down an
    object; constant-speed segments (``ease=False``, a deliberate slide) get
    timing variance only.
    """
    if not keys:
        return []
    out = [keys[0]]
    if rng.random() < humanity.hesitation_prob:
        out.append(replace(keys[0], t=keys[0].t + float(rng.exponential(humanity.hesitation_s))))
    for i, (a, b) in enumerate(itertools.pairwise(keys)):
        span = (b.t - a.t) * float(np.exp(rng.normal(0.0, humanity.timing_sigma)))
        end = out[-1].t + span
        # at rest afterwards, and not reaching to take or set down an object (a grip change follows):
        # the hand does not pass through what it is about to hold
        ends_at_rest = i + 2 == len(keys) or (_is_hold(b, keys[i + 2]) and keys[i + 2].grip == b.grip)
        distance = float(np.linalg.norm(np.subtract(b.position, a.position)))
        if (
            b.ease
            and ends_at_rest
            and distance >= humanity.overshoot_min_m
            and rng.random() < humanity.overshoot_prob
        ):
            frac = min(float(rng.exponential(humanity.overshoot_frac)), 0.3)
            past, past_quat = pose_between(a, b, 1.0 + frac)  # on past the target, along the same arc
            out.append(KeyPose(end, tuple(past), tuple(normalize(past_quat)), b.grip, True, b.pivot))
            end += OVERSHOOT_CORRECTION * span
        out.append(replace(b, t=end))
    return out


class Tremor:
    """Physiological tremor: a sum of ``n`` sinusoids per axis in ``band`` Hz with random phases.

    ``offset(t)`` returns ``(dp (3,) m, rotvec (3,) rad)`` whose per-axis RMS is ``tremor_m`` and
    ``tremor_rad`` of the :class:`Humanity`.
    """

    def __init__(
        self,
        humanity: Humanity,
        rng: np.random.Generator,
        band: tuple[float, float] = (8.0, 12.0),
        n: int = 6,
    ) -> None:
        self.freqs = rng.uniform(band[0], band[1], size=(n, 6))
        self.phases = rng.uniform(0.0, 2.0 * math.pi, size=(n, 6))
        # n sinusoids of amplitude a have an RMS of a * sqrt(n / 2)
        scale = math.sqrt(2.0 / n)
        self.amps = np.array([humanity.tremor_m] * 3 + [humanity.tremor_rad] * 3) * scale

    def offset(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        wave = np.sin(2.0 * math.pi * self.freqs * t + self.phases).sum(axis=0) * self.amps
        return wave[:3], wave[3:]

    def apply(self, t: float, command: Command) -> Command:
        """``command`` at time ``t`` (s) with the tremor added to its pose."""
        dp, rotvec = self.offset(t)
        angle = float(np.linalg.norm(rotvec))
        quat = np.asarray(command.quat)
        if angle > 0.0:
            quat = normalize(multiply(from_axis_angle(rotvec, angle), quat))
        return Command(tuple(np.asarray(command.position) + dp), tuple(quat), command.grip, command.fingers)


def human_commands(
    keys: Sequence[KeyPose], humanity: Humanity, rng: np.random.Generator, dt: float
) -> list[Command]:
    """The command stream every ``dt`` s of a humanized ``keys`` motion, with tremor."""
    tremor = Tremor(humanity, rng)
    timed = humanize(keys, humanity, rng)
    t0 = timed[0].t
    return [tremor.apply(t0 + (i + 1) * dt, c) for i, c in enumerate(interpolate(timed, dt))]

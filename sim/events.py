"""Debounced semantic events, detected from the physical state every physics step.

Conditions (contact, lifted, turned, ...) switch only after holding for ``debounce_steps`` steps, so a
single-step contact flicker never makes an event. :class:`EventDetector` reads a :class:`Sensors`
snapshot the kitchen fills from pybullet and the fluid each step and returns new :class:`Event` records.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from sim.config import EventConfig
from sim.episode import FRAME_RATE_HZ, Event, EventKind, HeldObject


class Debounced:
    """A boolean that follows a raw condition after it has held for ``steps`` consecutive updates."""

    def __init__(self, steps: int, value: bool = False):
        self.steps = steps
        self.value = value
        self._count = 0

    def update(self, raw: bool) -> bool | None:
        """Feed this step's raw value; returns the new value when it switched, else None."""
        if raw == self.value:
            self._count = 0
            return None
        self._count += 1
        if self._count >= self.steps:
            self.value, self._count = raw, 0
            return raw
        return None


@dataclass
class Sensors:
    """One step's readings the detectors need (world frame, SI).

    ``pancake_*`` fields are meaningful only when ``pancake_present``; fluid counts are particles.
    """

    t: float
    spatula_on_griddle: bool = False  # any spatula link touches the griddle
    blade_under_pancake: bool = False  # blade touches the pancake with its edge inside the footprint
    spatula_touches_pancake: bool = False
    pancake_present: bool = False
    pancake_bottom_z: float = 0.0  # m, lowest point of the pancake
    pancake_on_griddle_xy: bool = True  # centre of mass over the griddle
    pancake_touches_griddle: bool = False
    pancake_up_z: float = 1.0  # z of the pancake's +z axis
    pancake_speed: float = 0.0  # m/s
    pancake_com_z: float = 0.0  # m
    fluid_in_cup: int = 0
    fluid_on_griddle: int = 0
    fluid_spilled: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


def frame_index_at(t: float) -> int:
    """The 60 Hz frame index of time ``t`` (s)."""
    return math.floor(t * FRAME_RATE_HZ + 1e-6)


class EventDetector:
    """Turns a stream of :class:`Sensors` into debounced events."""

    def __init__(self, cfg: EventConfig):
        self.cfg = cfg
        n = cfg.debounce_steps
        self._touch = Debounced(n)
        self._under = Debounced(n)
        self._lifted = Debounced(n)
        self._turned = Debounced(n)
        self._landed = Debounced(n)
        self._off = Debounced(n)
        self._pouring = Debounced(n)
        self._on_griddle = Debounced(n)
        self._spilled = Debounced(n)
        self._was_lifted = False
        self._off_reported = False
        self._batter_reported = False
        self._spill_reported = False
        self._cup_history: list[int] = []
        self._released: dict[HeldObject, tuple[float, float]] = {}

    def event(self, kind: EventKind, t: float, **data: Any) -> Event:
        """An event of ``kind`` at ``t`` with its 60 Hz frame index."""
        return Event(kind, t, frame_index_at(t), data)

    def update(self, s: Sensors) -> list[Event]:
        """Detect this step's events from ``s``."""
        out: list[Event] = []
        t = s.t
        if self._touch.update(s.spatula_on_griddle):
            out.append(self.event(EventKind.SPATULA_TOUCHES_GRIDDLE, t))
        if s.pancake_present:
            if self._under.update(s.blade_under_pancake):
                out.append(self.event(EventKind.BLADE_UNDER_PANCAKE, t))
            lifted = (
                s.pancake_bottom_z > self.cfg.lift_height
                and not s.pancake_touches_griddle
                and s.pancake_on_griddle_xy
            )
            if self._lifted.update(lifted):
                self._was_lifted = True
                out.append(self.event(EventKind.PANCAKE_LIFTED, t, height=s.pancake_bottom_z))
            if self._turned.update(s.pancake_up_z < self.cfg.turned_cos):
                out.append(self.event(EventKind.PANCAKE_TURNED, t, up_z=s.pancake_up_z))
            landed = (
                self._was_lifted
                and s.pancake_touches_griddle
                and not s.spatula_touches_pancake
                and s.pancake_speed < self.cfg.landed_speed
            )
            if self._landed.update(landed):
                self._was_lifted = False
                out.append(
                    self.event(
                        EventKind.PANCAKE_LANDED,
                        t,
                        turned=s.pancake_up_z < self.cfg.turned_cos,
                        up_z=s.pancake_up_z,
                    )
                )
            off = (not s.pancake_on_griddle_xy) or s.pancake_com_z < 0.0
            if self._off.update(off) and not self._off_reported:
                self._off_reported = True
                out.append(self.event(EventKind.PANCAKE_OFF_GRIDDLE, t, lifted=self._lifted.value))
        # Fluid: pouring while particles leave the cup over the pour window.
        self._cup_history.append(s.fluid_in_cup)
        if len(self._cup_history) > self.cfg.pour_window + 1:
            self._cup_history.pop(0)
        outflow = self._cup_history[0] - self._cup_history[-1]
        change = self._pouring.update(outflow >= self.cfg.pour_min_particles)
        if change is True:
            out.append(self.event(EventKind.POUR_STARTED, t, in_cup=s.fluid_in_cup))
        elif change is False:
            out.append(self.event(EventKind.POUR_STOPPED, t, in_cup=s.fluid_in_cup))
        if self._on_griddle.update(s.fluid_on_griddle > 0) and not self._batter_reported:
            self._batter_reported = True
            out.append(self.event(EventKind.BATTER_ON_GRIDDLE, t, particles=s.fluid_on_griddle))
        if self._spilled.update(s.fluid_spilled > 0) and not self._spill_reported:
            self._spill_reported = True
            out.append(self.event(EventKind.BATTER_SPILLED, t, particles=s.fluid_spilled))
        return out

    def released(self, kind: HeldObject, t: float, z: float) -> None:
        """Note that ``kind`` was let go at ``t`` with its centre at height ``z`` (m)."""
        self._released[kind] = (t, z)

    def pending_releases(self) -> list[HeldObject]:
        """Objects released under 0.5 s ago that may still turn out dropped."""
        return list(self._released)

    def check_dropped(self, kind: HeldObject, t: float, vz: float, grasped_again: bool) -> Event | None:
        """An OBJECT_DROPPED event when ``kind``, released under 0.5 s ago, falls faster than 0.3 m/s."""
        if kind not in self._released:
            return None
        t0, z0 = self._released[kind]
        if grasped_again or t - t0 > 0.5:
            del self._released[kind]
            return None
        if vz < -0.3:
            del self._released[kind]
            return self.event(EventKind.OBJECT_DROPPED, t, object=kind.value, released_at=t0, height=z0)
        return None

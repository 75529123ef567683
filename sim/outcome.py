"""The outcome judge: each phase's result from the physical state and the events only.

Nothing here knows what the player meant to do. The pour is judged from the fluid counts and the
``pancake_formed`` event (its measured diameter, blobs and whether it reaches past the griddle's
edge); the flip from the pancake's final pose and contacts and from the ``pancake_lifted``,
``pancake_off_griddle`` and ``object_dropped`` events, in this order:

pour: aborted > not attempted (nothing poured) > missed griddle (under ``min_on_griddle_fraction`` of
the poured batter landed on it) > spilled (over ``max_spill_fraction`` spilled) > torn (several blobs)
> too little / too much (diameter outside [min, max], or reaching past the edge) > ok.

flip: aborted > not attempted (no pancake or the spatula never taken) > ok (turned over, resting on
the griddle) > spatula dropped (before the pancake left the griddle) > pushed off (left before it was
ever lifted) > fell off (left after a lift) > not turned.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from sim.config import KitchenConfig, PhaseSelect
from sim.episode import Event, EventKind, FailureKind, Outcome, Phase, PhaseResult

if TYPE_CHECKING:
    from sim.kitchen import KitchenState

RESTING_SPEED = 0.05
"""m/s; a pancake slower than this is at rest."""


def _first(events: Sequence[Event], kind: EventKind, **match: object) -> Event | None:
    for e in events:
        if e.kind is kind and all(e.data.get(k) == v for k, v in match.items()):
            return e
    return None


def judge_pour(
    cfg: KitchenConfig, state: KitchenState, events: Sequence[Event], poured: int, total: int
) -> PhaseResult:
    """The pour's result. ``poured``: particles that left the cup; ``total``: particles at reset."""
    ck = cfg.cooking
    if state.aborted:
        return PhaseResult(Phase.POUR, Outcome.FAILED, FailureKind.ABORTED)
    if poured < ck.min_particles:
        return PhaseResult(Phase.POUR, Outcome.NOT_ATTEMPTED)
    formed = _first(events, EventKind.PANCAKE_FORMED)
    on_griddle = state.fluid_on_griddle
    if on_griddle < ck.min_on_griddle_fraction * poured or (formed is None and on_griddle < ck.min_particles):
        return PhaseResult(Phase.POUR, Outcome.FAILED, FailureKind.MISSED_GRIDDLE)
    if state.fluid_spilled > ck.max_spill_fraction * poured:
        return PhaseResult(Phase.POUR, Outcome.FAILED, FailureKind.SPILLED)
    if formed is None:
        # Batter on the griddle that has not become a pancake yet: judged by its amount only.
        return PhaseResult(Phase.POUR, Outcome.NOT_ATTEMPTED)
    d = formed.data
    if d["blobs"] > 1:
        return PhaseResult(Phase.POUR, Outcome.FAILED, FailureKind.TORN)
    if d["diameter"] < ck.min_diameter:
        return PhaseResult(Phase.POUR, Outcome.FAILED, FailureKind.TOO_LITTLE)
    if d["diameter"] > ck.max_diameter or d["over_edge"]:
        return PhaseResult(Phase.POUR, Outcome.FAILED, FailureKind.TOO_MUCH)
    return PhaseResult(Phase.POUR, Outcome.OK)


def judge_flip(cfg: KitchenConfig, state: KitchenState, events: Sequence[Event]) -> PhaseResult:
    """The flip's result from the pancake's final state and the events."""
    if state.aborted:
        return PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.ABORTED)
    if not state.pancake_present or _first(events, EventKind.SPATULA_GRASPED) is None:
        return PhaseResult(Phase.FLIP, Outcome.NOT_ATTEMPTED)
    turned = state.pancake_up_z < cfg.events.turned_cos
    resting = state.pancake_touches_griddle and state.pancake_speed < RESTING_SPEED
    if turned and resting and state.pancake_on_griddle_xy and state.pancake_pos[2] > -0.005:
        return PhaseResult(Phase.FLIP, Outcome.OK)
    off = _first(events, EventKind.PANCAKE_OFF_GRIDDLE)
    dropped = _first(events, EventKind.OBJECT_DROPPED, object="spatula")
    if dropped is not None and (off is None or dropped.t <= off.t):
        return PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.SPATULA_DROPPED)
    if off is not None or not state.pancake_on_griddle_xy:
        lifted = _first(events, EventKind.PANCAKE_LIFTED)
        off_t = off.t if off is not None else state.t
        if lifted is not None and lifted.t < off_t:
            return PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.FELL_OFF)
        return PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.PUSHED_OFF)
    return PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.NOT_TURNED)


def judge(
    cfg: KitchenConfig, state: KitchenState, events: Sequence[Event], poured: int = 0, total: int = 0
) -> list[PhaseResult]:
    """Results of the phases ``cfg.phase`` plays (pour, flip or both)."""
    out = []
    if cfg.phase in (PhaseSelect.POUR, PhaseSelect.BOTH):
        out.append(judge_pour(cfg, state, events, poured, total))
    if cfg.phase in (PhaseSelect.FLIP, PhaseSelect.BOTH):
        out.append(judge_flip(cfg, state, events))
    return out

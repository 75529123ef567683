"""The kitchen's state, events and judged results as protocol messages, and the task step a player is in."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from server.protocol import BodyPose, EventMessage, OutcomeMessage, State
from sim.config import PhaseSelect
from sim.episode import Event, EventKind, Outcome, PhaseResult, overall_outcome
from sim.kitchen import KitchenState

POINTS_PER_PHASE = 100
"""The outcome's score: this many points for every phase judged ``ok``, none for a failed one."""


def _pose(position: np.ndarray, quaternion: np.ndarray) -> BodyPose:
    return BodyPose(position=tuple(position.tolist()), quaternion=tuple(quaternion.tolist()))


def state_message(s: KitchenState, phase: str, last_seq: int | None, score: float | None) -> State:
    """A :class:`~server.protocol.State` of kitchen state ``s``; ``phase`` is the task step."""
    return State(
        t=s.t,
        frame_index=s.frame_index,
        phase=phase,
        hand=_pose(s.hand_pos, s.hand_quat),
        grip=s.grip,
        held=s.held.value,
        cup=_pose(s.cup_pos, s.cup_quat),
        spatula=_pose(s.spatula_pos, s.spatula_quat),
        pancake=_pose(s.pancake_pos, s.pancake_quat) if s.pancake_present else None,
        fluid={
            "in_cup": s.fluid_in_cup,
            "on_griddle": s.fluid_on_griddle,
            "spilled": s.fluid_spilled,
            "total": s.fluid_total,
        },
        last_seq=last_seq,
        score=score,
    )


def event_message(event: Event) -> EventMessage:
    """An :class:`~server.protocol.EventMessage` of a kitchen event (its data made JSON-safe)."""
    return EventMessage(
        kind=event.kind.value, t=event.t, frame_index=event.frame_index, data=dict(event.data)
    )


def outcome_message(
    episode_id: str, status: str, results: Sequence[PhaseResult], reason: str | None
) -> OutcomeMessage:
    """The judged episode: per phase ``ok``, the failure kind or ``not_attempted``, and the score
    (:data:`POINTS_PER_PHASE` per phase judged ok)."""
    per_phase = {
        r.phase.value: (r.failure.value if r.failure is not None else r.outcome.value) for r in results
    }
    score = POINTS_PER_PHASE * sum(r.outcome is Outcome.OK for r in results)
    return OutcomeMessage(
        episode_id=episode_id,
        status=status,
        outcome=overall_outcome(results).value,
        results=per_phase,
        score=score,
        reason=reason or None,
    )


class TaskSteps:
    """The task step the player is in, followed from the events.

    Steps: ``grasp_cup`` -> ``pour`` (cup held) -> ``cook`` (cup put back after pouring, until the
    pancake forms) -> ``grasp_spatula`` -> ``flip`` (spatula held) -> ``done``. A pour-only episode is
    done when the cup is put back after pouring; a flip is done when the spatula is put down after
    the pancake was lifted (or it left the griddle). Putting an object down before using it goes
    back to grasping it. :attr:`done_at` is the simulated time (s) the task was done.
    """

    def __init__(self, phase: PhaseSelect) -> None:
        self.phase = PhaseSelect(phase)
        self.reset()

    def reset(self) -> None:
        self.step = "grasp_spatula" if self.phase is PhaseSelect.FLIP else "grasp_cup"
        self.done_at: float | None = None
        self._poured = False
        self._flipped = False

    def update(self, events: Sequence[Event]) -> None:
        """Advance by one step's events."""
        for event in events:
            self._apply(event)

    def _apply(self, event: Event) -> None:
        kind = event.kind
        if kind is EventKind.POUR_STARTED:
            self._poured = True
        elif kind in (EventKind.PANCAKE_LIFTED, EventKind.PANCAKE_OFF_GRIDDLE, EventKind.PANCAKE_TURNED):
            self._flipped = True
        if kind is EventKind.EPISODE_ENDED:
            self._finish(event.t)
        elif kind is EventKind.CUP_GRASPED and self.step == "grasp_cup":
            self.step = "pour"
        elif kind is EventKind.CUP_RELEASED and self.step == "pour":
            if not self._poured:
                self.step = "grasp_cup"
            elif self.phase is PhaseSelect.POUR:
                self._finish(event.t)
            else:
                self.step = "cook"
        elif kind is EventKind.PANCAKE_FORMED and self.step == "cook":
            self.step = "grasp_spatula"
        elif kind is EventKind.SPATULA_GRASPED and self.step == "grasp_spatula":
            self.step = "flip"
        elif kind in (EventKind.SPATULA_RELEASED, EventKind.OBJECT_DROPPED) and self.step == "flip":
            if self._flipped:
                self._finish(event.t)
            elif kind is EventKind.SPATULA_RELEASED:
                self.step = "grasp_spatula"

    def _finish(self, t: float) -> None:
        if self.step != "done":
            self.step = "done"
            self.done_at = t

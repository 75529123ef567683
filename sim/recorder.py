"""The recorder: wraps a :class:`sim.kitchen.Kitchen` and writes its episode to an ``EpisodeSink``.

It lives outside the kitchen (as robosuite's data-collection wrapper does): the kitchen steps the
physics; the recorder turns its states into 60 Hz :class:`sim.episode.Frame` rows (Euler angles
unwrapped over time), passes the events on, and stores the scene config and seed in the episode's
metadata so the episode can be replayed. Frames and events go to the sink every ``flush_every``
frames (every frame by default: the sink decides when to persist, the store's writer at least once a
second, so buffering here too would add to what a killed process loses) and when the episode ends.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from sim.episode import (
    FRAME_RATE_HZ,
    EpisodeMeta,
    EpisodeSink,
    EpisodeStatus,
    Event,
    Frame,
    PhaseResult,
    new_episode_id,
    quat_to_euler,
    software_version,
    unwrap_angles,
)
from sim.kitchen import Command, Kitchen, KitchenState, StepResult

STEPS_PER_FRAME = 4
"""Physics steps (1/240 s) per recorded frame (1/60 s)."""


class Recorder:
    """Records the episodes a kitchen plays into ``sink``.

    Use :meth:`reset` and :meth:`step` in place of the kitchen's; :meth:`finish` ends the episode,
    judges it and closes it in the sink (it is called on its own when the kitchen reports done).
    ``steps_per_command`` of the kitchen must divide 4 (commands at 60, 120 or 240 Hz).
    """

    def __init__(
        self,
        kitchen: Kitchen,
        sink: EpisodeSink,
        player: str = "anonymous",
        device: str = "unknown",
        player_params: Mapping[str, Any] | None = None,
        flush_every: int = 1,
        dataset: str = "",
    ):
        spc = kitchen.config.steps_per_command
        if STEPS_PER_FRAME % spc:
            raise ValueError(
                f"steps_per_command {spc} does not divide {STEPS_PER_FRAME}: frames could not be recorded at "
                f"{FRAME_RATE_HZ:g} Hz; use 1, 2 or 4"
            )
        if flush_every < 1:
            raise ValueError(f"flush_every must be >= 1, got {flush_every}")
        self.kitchen = kitchen
        self.sink = sink
        self.player = player
        self.device = device
        self.player_params = dict(player_params or {})
        self.flush_every = flush_every
        self.dataset = dataset
        self._every = STEPS_PER_FRAME // spc
        self.meta: EpisodeMeta | None = None
        self.results: list[PhaseResult] | None = None
        self.commands: list[Command] = []

    def reset(self, seed: int = 0, episode_id: str | None = None) -> KitchenState:
        """Reset the kitchen, open a new episode in the sink and record frame 0.

        ``episode_id`` names the episode (a fresh UUID when None), so a generator can make ids
        that are a function of its seed.
        """
        state = self.kitchen.reset(seed)
        self.meta = EpisodeMeta(
            episode_id=episode_id or new_episode_id(),
            dataset=self.dataset,
            player=self.player,
            device=self.device,
            seed=int(seed),
            scene_config=self.kitchen.config.to_dict(),
            software_version=software_version(),
            player_params=self.player_params,
        )
        self.sink.begin(self.meta)
        self._frames: list[Frame] = []
        self._events: list[Event] = list(self.kitchen.events)
        self._euler: np.ndarray | None = None
        self._count = 0
        self._n_frames = 0
        self._open = True
        self.results = None
        self.commands = []
        self._record(state)
        return state

    def step(self, command: Command) -> StepResult:
        """Step the kitchen, record the frame when one is due and the events; finish when done."""
        if not getattr(self, "_open", False):
            raise RuntimeError("call Recorder.reset(seed) before step (or after the episode finished)")
        result = self.kitchen.step(command)
        self.commands.append(command)
        self._count += 1
        self._events.extend(result.events)
        if self._count % self._every == 0:
            self._record(result.state)
        if len(self._frames) >= self.flush_every:
            self.flush()
        if result.done:
            self.finish()
        return result

    def run(self, commands: Iterable[Command]) -> list[StepResult]:
        """Step through ``commands`` until they end or the episode is done."""
        out = []
        for c in commands:
            out.append(self.step(c))
            if out[-1].done:
                break
        return out

    def _record(self, s: KitchenState) -> None:
        euler = quat_to_euler(s.hand_quat)
        if self._euler is not None:
            euler = unwrap_angles(self._euler, euler)
        self._euler = euler
        self._frames.append(
            Frame(
                t=self._n_frames / FRAME_RATE_HZ,
                frame_index=self._n_frames,
                hand_pos=s.hand_pos,
                hand_quat=s.hand_quat,
                hand_euler=euler,
                target_pos=s.target_pos,
                target_quat=s.target_quat,
                grip=s.grip,
                fingers=np.clip(s.fingers, 0.0, 1.0),
                held_object=s.held,
                cup_pos=s.cup_pos,
                cup_quat=s.cup_quat,
                spatula_pos=s.spatula_pos,
                spatula_quat=s.spatula_quat,
                pancake_present=s.pancake_present,
                pancake_pos=s.pancake_pos,
                pancake_quat=s.pancake_quat,
                fluid_in_cup=s.fluid_in_cup,
                fluid_on_griddle=s.fluid_on_griddle,
                fluid_spilled=s.fluid_spilled,
            )
        )
        self._n_frames += 1

    def flush(self) -> None:
        """Write the buffered frames and events to the sink."""
        if self._frames:
            self.sink.append_frames(self._frames)
            self._frames = []
        if self._events:
            self.sink.append_events(self._events)
            self._events = []

    def finish(self) -> list[PhaseResult]:
        """End the episode: release the grasp, judge it, flush and close it in the sink."""
        if not getattr(self, "_open", False):
            if self.results is None:
                raise RuntimeError("no episode is being recorded")
            return self.results
        end = self.kitchen.end()
        self._events.extend(end.events)
        self.results = self.kitchen.judge()
        self.flush()
        status = EpisodeStatus.ABORTED if end.state.aborted else EpisodeStatus.COMPLETE
        self.sink.finish(status, self.results)
        self._open = False
        return self.results

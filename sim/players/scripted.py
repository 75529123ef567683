"""The scripted player: plays the whole task through commands only, seeing what a person sees.

A :class:`ScriptedPlayer` is a closed-loop agent like a person at the controls: at the start of each
stage it looks at the scene (object poses in the :class:`~sim.kitchen.KitchenState`, never forces,
contacts or internal physics), plans that stage's key poses with :mod:`sim.motions`, makes them human
(:mod:`sim.players.humanize`) and streams the resulting commands. It never sets anything in the world
and never decides an outcome: whether the pancake ends upside down on the griddle is the physics'.

Stages: pour episodes grasp the cup, carry it over the griddle, tilt, pour, return upright and put the
cup back; flip episodes take the spatula, slide it under the pancake, lift and turn, and put the
spatula down; ``both`` pours, waits for the pancake to form, then flips.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable

import numpy as np

from sim.config import KitchenConfig, PhaseSelect
from sim.episode import HeldObject, quat_to_euler
from sim.kitchen import Command, KitchenState
from sim.motions import (
    KeyPose,
    cup_grasp_keys,
    flip_keys,
    hand_for_object,
    pour_keys,
    relative_pose,
    spatula_grasp_keys,
)
from sim.players.humanize import Tremor, human_commands
from sim.players.styles import FlipParams, PlayerStyle, PourParams, params_dict

Stage = Callable[[KitchenState], list[KeyPose] | None]
"""A stage plans key poses from what is visible now; None means the stage is still waiting."""

WAIT_STEP_S = 0.25
"""How long the player holds still between looks while it waits (for the pancake to form or land)."""
PANCAKE_WAIT_S = 20.0
"""The longest a player waits for poured batter to become a pancake before it gives up the flip."""
LANDING_WAIT_S = 3.0
"""The longest a player watches the flipped pancake come to rest before putting the spatula down."""
GRASP_TRIES = 3
"""How many times a player tries to take an object before going on without it."""
AT_REST_SPEED = 0.02
"""m/s; a pancake moving slower than this looks at rest."""


class ScriptedPlayer:
    """A scripted player of one ``style`` for one episode of ``config.phase``; deterministic per seed."""

    def __init__(self, config: KitchenConfig, style: PlayerStyle, seed: int) -> None:
        self.config = config
        self.style = style
        self.rng = np.random.default_rng(seed)
        plays_pour = config.phase in (PhaseSelect.POUR, PhaseSelect.BOTH)
        plays_flip = config.phase in (PhaseSelect.FLIP, PhaseSelect.BOTH)
        self.pour: PourParams | None = style.sample_pour(self.rng) if plays_pour else None
        self.flip: FlipParams | None = style.sample_flip(self.rng) if plays_flip else None
        self.tremor = Tremor(style.humanity, self.rng)
        self.dt = config.command_dt
        self._queue: deque[Command] = deque()
        self._last: Command | None = None
        self._waiting_since: float | None = None
        self._grasp_tries = 0
        self._initial: KitchenState | None = None
        stages: list[Stage] = []
        if plays_pour:
            stages += [self._grasp_cup, self._check_cup_held, self._pour_stage, self._put_cup_down]
        if plays_pour:
            stages += [self._wait_for_pancake]  # a player watches the batter cook before going on
        if plays_flip:
            stages += [
                self._grasp_spatula,
                self._check_spatula_held,
                self._flip_stage,
                self._wait_for_landing,
                self._put_spatula_down,
            ]
        stages.append(self._watch)
        self._stages = deque(stages)

    @property
    def params(self) -> dict:
        """The sampled parameters (stored as ``EpisodeMeta.player_params``)."""
        return params_dict(self.style, self.pour, self.flip)

    def act(self, state: KitchenState) -> Command | None:
        """The next command given the visible ``state``; None when the player is done."""
        if self._initial is None:
            self._initial = state  # where things stand at the start: where they are put back
        while not self._queue:
            if not self._stages:
                return None
            keys = self._stages[0](state)
            if keys is None:  # waiting: hold the last target a moment, then look again
                hold = self._last or Command(tuple(state.target_pos), tuple(state.target_quat), state.grip)
                self._queue.extend([hold] * max(1, round(WAIT_STEP_S / self.dt)))
                break
            self._stages.popleft()
            self._waiting_since = None
            self._queue.extend(human_commands(keys, self.style.humanity, self.rng, self.dt))
        command = self._queue.popleft()
        self._last = command
        return self.tremor.apply(state.t, command)

    # --- stages -----------------------------------------------------------------------------------

    def _start_key(self, state: KitchenState, grip: float) -> KeyPose:
        return KeyPose(state.t, tuple(state.target_pos), tuple(state.target_quat), grip)

    def _grasp_cup(self, state: KitchenState) -> list[KeyPose]:
        return cup_grasp_keys(self.config, state.target_pos, t0=state.t)

    def _pour_stage(self, state: KitchenState) -> list[KeyPose]:
        p = self.pour
        return pour_keys(
            relative_pose(state, state.cup_pos, state.cup_quat),
            (p.pour_offset_x, p.pour_offset_y),
            p.pour_height,
            state.target_pos,
            state.target_quat,
            state.t,
            tilt=p.tilt_angle,
            tilt_time=p.tilt_angle / p.tilt_speed,
            hold=p.pour_hold,
        )

    def _put_cup_down(self, state: KitchenState) -> list[KeyPose]:
        rel = relative_pose(state, state.cup_pos, state.cup_quat)
        return self._put_down(state, self._initial.cup_pos, rel)

    def _waited(self, state: KitchenState) -> float:
        """Seconds this waiting stage has been waiting."""
        if self._waiting_since is None:
            self._waiting_since = state.t
        return state.t - self._waiting_since

    def _hold_keys(self, state: KitchenState, seconds: float) -> list[KeyPose]:
        target = (tuple(state.target_pos), tuple(state.target_quat))
        return [self._start_key(state, state.grip), KeyPose(state.t + seconds, *target, state.grip)]

    def _wait_for_pancake(self, state: KitchenState) -> list[KeyPose] | None:
        if state.pancake_present:
            return self._hold_keys(state, 0.3)
        if self._waited(state) < PANCAKE_WAIT_S:
            return None
        # No pancake came of the pour: the flip (if any) is not played; only the final watch remains.
        self._stages = deque([self._stages[0], self._watch])
        return self._hold_keys(state, 0.3)

    def _wait_for_landing(self, state: KitchenState) -> list[KeyPose] | None:
        waited = self._waited(state)
        if waited < 0.5 or (state.pancake_speed > AT_REST_SPEED and waited < LANDING_WAIT_S):
            return None
        return self._hold_keys(state, 0.2)

    def _check_held(self, state: KitchenState, wanted: HeldObject, grasp: Stage) -> list[KeyPose]:
        """After a grasp: if the object is not in the hand, back off and try again (up to
        :data:`GRASP_TRIES` times, as a person would); after that the player goes on regardless."""
        if state.held is wanted or self._grasp_tries + 1 >= GRASP_TRIES:
            self._grasp_tries = 0
            return self._hold_keys(state, 0.1)
        self._grasp_tries += 1
        self._stages.insert(1, self._stages[0])  # check again after the retry
        self._stages.insert(1, grasp)
        back_off = np.asarray(state.target_pos) + np.array([0.0, 0.0, 0.08])
        return [
            self._start_key(state, state.grip),
            KeyPose(state.t + 0.6, tuple(back_off), tuple(state.target_quat), 0.0),
        ]

    def _check_cup_held(self, state: KitchenState) -> list[KeyPose]:
        return self._check_held(state, HeldObject.CUP, self._grasp_cup)

    def _check_spatula_held(self, state: KitchenState) -> list[KeyPose]:
        return self._check_held(state, HeldObject.SPATULA, self._grasp_spatula)

    def _grasp_spatula(self, state: KitchenState) -> list[KeyPose]:
        # Reach for the spatula where it is seen now (it may have been knocked since the start).
        yaw = float(quat_to_euler(state.spatula_quat)[2])
        seen = dataclasses.replace(self.config.spatula, position=tuple(state.spatula_pos), yaw=yaw)
        return spatula_grasp_keys(
            dataclasses.replace(self.config, spatula=seen), state.target_pos, t0=state.t
        )

    def _flip_stage(self, state: KitchenState) -> list[KeyPose]:
        f = self.flip
        rel = relative_pose(state, state.spatula_pos, state.spatula_quat)
        pancake_xy = (float(state.pancake_pos[0]), float(state.pancake_pos[1]) + f.slide_offset)
        radius = 0.25 * float(sum(self.config.pancake.diameter))
        return flip_keys(
            self.config,
            rel,
            pancake_xy,
            radius,
            blade_angle=f.blade_angle,
            slide_speed=f.slide_speed,
            start_pos=state.target_pos,
            start_quat=state.target_quat,
            t0=state.t,
            release_at=f.release_at,
            lift=f.lift_height,
            turn_time=f.turn_time,
        )

    def _put_spatula_down(self, state: KitchenState) -> list[KeyPose]:
        rel = relative_pose(state, state.spatula_pos, state.spatula_quat)
        return self._put_down(state, self._initial.spatula_pos, rel)

    def _put_down(
        self, state: KitchenState, rest: np.ndarray, rel: tuple[np.ndarray, np.ndarray]
    ) -> list[KeyPose]:
        """Carry the held object upright over ``rest`` (where its origin was at the start, m), lower it
        onto its place, open the hand and withdraw."""
        level = np.array([1.0, 0.0, 0.0, 0.0])
        above, quat = hand_for_object(rest + np.array([0.0, 0.0, 0.06]), level, rel[0], rel[1])
        down, _ = hand_for_object(rest + np.array([0.0, 0.0, 0.002]), level, rel[0], rel[1])
        grip = state.grip
        return [
            self._start_key(state, grip),
            KeyPose(state.t + 1.2, tuple(above), tuple(quat), grip),
            KeyPose(state.t + 1.7, tuple(down), tuple(quat), grip),
            KeyPose(state.t + 2.0, tuple(down), tuple(quat), 0.0),
            KeyPose(state.t + 2.6, tuple(down + np.array([0.0, 0.0, 0.1])), tuple(quat), 0.0),
        ]

    def _watch(self, state: KitchenState) -> list[KeyPose]:
        # Hold still while the result settles, like a player watching the pancake land.
        return [
            self._start_key(state, state.grip),
            KeyPose(state.t + 1.5, tuple(state.target_pos), tuple(state.target_quat), state.grip),
        ]

"""One scripted episode end to end: a kitchen, a scripted player, the recorder, a sink; or just the
commands a scripted player streams, for a client that plays them to a server."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sim.config import KitchenConfig, default_config
from sim.episode import EpisodeMeta, EpisodeSink, PhaseResult
from sim.kitchen import Command, Kitchen
from sim.players.scripted import ScriptedPlayer
from sim.players.styles import get_style
from sim.recorder import Recorder

MAX_COMMANDS = 60 * 120
"""A scripted episode never runs longer than two minutes of commands at 60 Hz."""


def episode_seeds(seed: int) -> tuple[int, int]:
    """The kitchen's and the player's seeds (each in [0, 2**32)) of a scripted episode of ``seed``:
    two streams spawned from it."""
    kitchen_seed, player_seed = (int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(2))
    return kitchen_seed, player_seed


def play_scripted_episode(
    sink: EpisodeSink,
    phase: str,
    style: str,
    seed: int,
    episode_id: str | None = None,
    dataset: str = "",
    generation: Mapping[str, Any] | None = None,
    config: KitchenConfig | None = None,
) -> tuple[EpisodeMeta, list[PhaseResult]]:
    """Play and record one episode of ``phase`` by a scripted player of ``style``.

    ``seed`` determines everything: the kitchen's seed and the player's (two streams spawned from
    it). ``generation`` (dataset seed, index, attempt) is stored in the player parameters so a
    generator can resume. Returns the episode's metadata and the physics' judged results.
    """
    kitchen_seed, player_seed = episode_seeds(seed)
    cfg = config or default_config(phase)
    player = ScriptedPlayer(cfg, get_style(style), player_seed)
    params = {**player.params, "generation": dict(generation)} if generation else player.params
    kitchen = Kitchen(cfg)
    try:
        recorder = Recorder(
            kitchen,
            sink,
            player=f"scripted-{style}",
            device="scripted",
            player_params=params,
            dataset=dataset,
        )
        state = recorder.reset(kitchen_seed, episode_id=episode_id)
        for _ in range(MAX_COMMANDS):
            command = player.act(state)
            if command is None:
                break
            result = recorder.step(command)
            state = result.state
            if result.done:
                break
        results = recorder.finish()
    finally:
        kitchen.close()
    return recorder.meta, results


def scripted_commands(
    phase: str, style: str, seed: int, config: KitchenConfig | None = None
) -> tuple[int, list[Command]]:
    """The kitchen seed and the 60 Hz commands of the scripted episode :func:`play_scripted_episode`
    plays for ``seed``, played closed-loop on a local kitchen until the player is done or the
    episode ends.

    A client that streams the commands to a game session of the same phase and kitchen seed replays
    the episode, up to the timing of the network and of the server's ticks.
    """
    kitchen_seed, player_seed = episode_seeds(seed)
    cfg = config or default_config(phase)
    kitchen = Kitchen(cfg)
    try:
        state = kitchen.reset(kitchen_seed)
        player = ScriptedPlayer(cfg, get_style(style), player_seed)
        commands: list[Command] = []
        while len(commands) < MAX_COMMANDS and (command := player.act(state)) is not None:
            commands.append(command)
            result = kitchen.step(command)
            state = result.state
            if result.done:
                break
    finally:
        kitchen.close()
    return kitchen_seed, commands

"""Determinism and replay: the same seed and command stream give the same episode, frame for frame."""

from __future__ import annotations

import io
import math

import numpy as np

from sim.cli import play_file, read_command_file, write_command_file
from sim.config import KitchenConfig, PhaseSelect
from sim.episode import EpisodeStatus, EventKind, MemorySink
from sim.kitchen import Kitchen
from sim.motions import flip_keys, interpolate, relative_pose, spatula_grasp_keys
from sim.recorder import Recorder


def record_flip(cfg: KitchenConfig, seed: int) -> tuple[MemorySink, Recorder]:
    kitchen = Kitchen(cfg)
    sink = MemorySink()
    rec = Recorder(kitchen, sink, player="test", device="script")
    st = rec.reset(seed)
    rec.run(interpolate(spatula_grasp_keys(cfg, st.hand_pos), cfg.command_dt))
    st = kitchen.state
    rel = relative_pose(st, st.spatula_pos, st.spatula_quat)
    keys = flip_keys(
        cfg, rel, st.pancake_pos[:2], 0.05, math.radians(4), 0.3, st.hand_pos, st.hand_quat, kitchen.t
    )
    rec.run(interpolate(keys, cfg.command_dt))
    rec.finish()
    kitchen.close()
    return sink, rec


def test_recorded_command_stream_replays_exactly(tmp_path):
    cfg = KitchenConfig(phase=PhaseSelect.FLIP, randomize_start=0.01)
    sink, rec = record_flip(cfg, seed=7)
    assert sink.status is EpisodeStatus.COMPLETE
    assert sink.meta.seed == 7 and KitchenConfig.from_dict(dict(sink.meta.scene_config)) == cfg
    path = tmp_path / "flip.jsonl"
    write_command_file(path, rec.commands, cfg, seed=7)
    _, seed, commands = read_command_file(path)
    assert seed == 7 and len(commands) == len(rec.commands)
    out = io.StringIO()
    replay, results = play_file(path, out=out)
    assert len(replay.frames) == len(sink.frames) > 100
    for a, b in zip(sink.frames, replay.frames, strict=True):
        assert a == b
    assert [e.to_dict() for e in replay.events] == [e.to_dict() for e in sink.events]
    assert replay.results == sink.results == tuple(results)
    text = out.getvalue()
    assert "spatula_grasped" in text and "flip: " in text


def test_different_seed_changes_the_start_when_randomized():
    cfg = KitchenConfig(phase=PhaseSelect.FLIP, randomize_start=0.02)
    a, b = Kitchen(cfg), Kitchen(cfg)
    sa, sb, sa2 = a.reset(1), b.reset(2), Kitchen(cfg).reset(1)
    assert not np.allclose(sa.hand_pos, sb.hand_pos)
    assert np.allclose(sa.hand_pos, sa2.hand_pos) and np.allclose(sa.pancake_pos, sa2.pancake_pos)


def test_recorder_writes_60_hz_frames_for_240_hz_commands():
    cfg = KitchenConfig(phase=PhaseSelect.FLIP, steps_per_command=1)
    kitchen = Kitchen(cfg)
    sink = MemorySink()
    rec = Recorder(kitchen, sink, flush_every=5)
    st = rec.reset(0)
    cmds = interpolate(spatula_grasp_keys(cfg, st.hand_pos), cfg.command_dt)
    rec.run(cmds[:240])  # one second
    assert len(sink.frames) >= 60 - 5  # flushed in chunks of 5
    results = rec.finish()
    assert len(sink.frames) == 61  # frames 0 .. 60
    assert [f.frame_index for f in sink.frames] == list(range(61))
    assert np.allclose(np.diff([f.t for f in sink.frames]), 1 / 60)
    assert (
        sink.events[0].kind is EventKind.EPISODE_STARTED and sink.events[-1].kind is EventKind.EPISODE_ENDED
    )
    assert sink.results == tuple(results)
    kitchen.close()

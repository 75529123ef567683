"""``pancake play``: the argparse sub-command and its handling of bad files."""

from __future__ import annotations

import argparse

from sim.cli import add_play_command, main, write_command_file
from sim.config import KitchenConfig, PhaseSelect
from sim.kitchen import Command


def test_play_replays_a_file_and_prints_the_outcome(tmp_path, capsys):
    path = tmp_path / "idle.jsonl"
    write_command_file(path, [Command((0.0, 0.0, 0.25))] * 30, KitchenConfig(phase=PhaseSelect.FLIP), seed=3)
    ap = argparse.ArgumentParser()
    add_play_command(ap.add_subparsers(dest="cmd"))
    args = ap.parse_args(["play", "--player", str(path)])
    assert args.run(args) == 0
    out = capsys.readouterr().out
    assert "episode_started" in out and "episode_ended" in out
    assert "flip: not_attempted" in out and "frames: 31" in out


def test_play_rejects_missing_and_malformed_files(tmp_path, capsys):
    assert main(["play", "--player", str(tmp_path / "nope.jsonl")]) == 2
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"position": [0, 0, 0.2]}\nnot json\n')
    assert main(["play", "--player", str(bad), "--phase", "flip"]) == 2
    assert "bad.jsonl:2" in capsys.readouterr().err
    assert main(["play", "--player", "scripted", "--style", "lazy"]) == 2
    assert "unknown player style 'lazy'" in capsys.readouterr().err


def test_pancake_play_scripted_runs_a_scripted_episode(capsys):
    from server.cli import main

    code = main(["play", "--player", "scripted", "--style", "careful", "--seed", "3"])
    out = capsys.readouterr().out
    assert "spatula_grasped" in out and "flip:" in out
    assert code == (1 if "flip: failed" in out else 0)

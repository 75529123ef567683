"""``pancake play``: run a headless kitchen episode and print its events and outcome.

``--player FILE`` replays a command file: JSON lines, each ``{"position": [x, y, z], "quat": [w, x, y, z],
"grip": g}`` (optionally ``"fingers": [4 values]``), one per ``Kitchen.step`` (60 Hz by default). An
optional first line ``{"config": {...}, "seed": n}`` gives the kitchen config (``KitchenConfig.to_dict``
form) and seed; ``--phase`` and ``--seed`` override them. :func:`write_command_file` writes such files.
``--player scripted`` plays one episode by a scripted player of ``--style`` (:mod:`sim.players`).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from sim.config import KitchenConfig, PhaseSelect
from sim.episode import MemorySink, PhaseResult
from sim.kitchen import Command, Kitchen
from sim.recorder import Recorder


def write_command_file(
    path: str | Path, commands: Sequence[Command], config: KitchenConfig, seed: int
) -> None:
    """Write ``commands`` with a header line holding ``config`` and ``seed`` (see the module docstring)."""
    with open(path, "w") as fh:
        fh.write(json.dumps({"config": config.to_dict(), "seed": int(seed)}) + "\n")
        for c in commands:
            fh.write(json.dumps(c.to_dict()) + "\n")


def read_command_file(path: str | Path) -> tuple[dict[str, Any] | None, int | None, list[Command]]:
    """Read a command file: (config dict or None, seed or None, commands). Raises ``ValueError`` with
    the line number on a malformed line."""
    config, seed, commands = None, None, []
    with open(path) as fh:
        for n, line in enumerate(fh, start=1):
            line = line.strip()
            if not line:
                continue
            try:
                data = json.loads(line)
            except json.JSONDecodeError as exc:
                raise ValueError(f"{path}:{n}: not JSON ({exc.msg})") from None
            if not isinstance(data, dict):
                raise ValueError(f"{path}:{n}: expected a JSON object, got {type(data).__name__}")
            if "config" in data or "seed" in data:
                if commands:
                    raise ValueError(f"{path}:{n}: the config/seed header must come before the commands")
                config, seed = data.get("config"), data.get("seed")
                continue
            try:
                commands.append(Command.from_dict(data))
            except (ValueError, TypeError) as exc:
                raise ValueError(f"{path}:{n}: {exc}") from None
    return config, seed, commands


def play_file(
    path: str | Path, phase: str | None = None, seed: int | None = None, out: TextIO | None = None
) -> tuple[MemorySink, list[PhaseResult]]:
    """Replay the command file at ``path`` in a fresh kitchen, recording into a :class:`MemorySink`.

    Prints each event (time, frame, kind, data) and the outcome per phase to ``out`` when given.
    """
    cfg_data, file_seed, commands = read_command_file(path)
    cfg = KitchenConfig.from_dict(cfg_data) if cfg_data else KitchenConfig()
    if phase is not None:
        cfg = KitchenConfig.from_dict({**cfg.to_dict(), "phase": PhaseSelect(phase).value})
    seed = seed if seed is not None else (file_seed or 0)
    kitchen = Kitchen(cfg)
    sink = MemorySink()
    recorder = Recorder(kitchen, sink, player=f"replay:{Path(path).name}", device="file")
    try:
        recorder.reset(seed)
        recorder.run(commands)
        results = recorder.finish()
    finally:
        kitchen.close()
    if out is not None:
        print_episode(sink, results, out)
    return sink, results


def print_episode(sink: MemorySink, results: Sequence[PhaseResult], out: TextIO) -> None:
    """Print each event (time, frame, kind, data) and the outcome per phase."""
    for e in sink.events:
        data = json.dumps(dict(e.data), sort_keys=True) if e.data else ""
        out.write(f"{e.t:8.3f} s  frame {e.frame_index:6d}  {e.kind.value:24s} {data}\n")
    for r in results:
        failure = f" ({r.failure.value})" if r.failure is not None else ""
        out.write(f"{r.phase.value}: {r.outcome.value}{failure}\n")
    out.write(f"status: {sink.status.value if sink.status else 'unknown'}, frames: {len(sink.frames)}\n")


def _exit_code(results: Sequence[PhaseResult]) -> int:
    return 0 if all(r.outcome.value != "failed" for r in results) else 1


def _run_play(args: argparse.Namespace) -> int:
    if args.player == "scripted":
        from sim.players.session import play_scripted_episode

        sink = MemorySink()
        try:
            _, results = play_scripted_episode(sink, args.phase or "flip", args.style, args.seed or 0)
        except ValueError as exc:
            print(f"pancake play: {exc}", file=sys.stderr)
            return 2
        print_episode(sink, results, sys.stdout)
        return _exit_code(results)
    path = Path(args.player)
    if not path.is_file():
        print(f"pancake play: no command file at {path}", file=sys.stderr)
        return 2
    try:
        _, results = play_file(path, phase=args.phase, seed=args.seed, out=sys.stdout)
    except ValueError as exc:
        print(f"pancake play: {exc}", file=sys.stderr)
        return 2
    return _exit_code(results)


def add_play_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``play`` to an argparse sub-command set; the parser's ``run`` runs it and returns an exit code
    (0 no phase failed, 1 a phase failed, 2 bad input)."""
    p = subparsers.add_parser("play", help="run a headless kitchen episode and print its events and outcome")
    p.add_argument("--player", required=True, help="a command file (JSON lines) to replay, or 'scripted'")
    p.add_argument(
        "--phase", choices=[ph.value for ph in PhaseSelect], default=None, help="override the phase"
    )
    p.add_argument("--seed", type=int, default=None, help="override the seed")
    p.add_argument(
        "--style", default="steady", help="the scripted player's style (careful, steady, hasty, clumsy)"
    )
    p.set_defaults(run=_run_play)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry (``python -m sim.cli play --player FILE``)."""
    ap = argparse.ArgumentParser(prog="pancake")
    sub = ap.add_subparsers(dest="command", required=True)
    add_play_command(sub)
    args = ap.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    raise SystemExit(main())

"""The ``pancake`` command line: one entry point, a sub-command per job.

Each sub-command module registers itself with :func:`add_parser`-style functions listed in
``_COMMANDS``; errors that a user can fix (a missing episode, a bad path, a store that does not
connect) print one ``error:`` line and exit with status 1.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence

from server import cli_episodes, cli_generate, cli_predict, cli_serve
from server.bridges import cli as cli_bridge
from server.store import StoreError
from sim.cli import add_play_command

_COMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [
    cli_serve.add_parser,
    cli_episodes.add_parser,
    cli_generate.add_parser,
    add_play_command,
    cli_predict.add_parser,
    cli_bridge.add_parser,
]


class UserError(Exception):
    """A problem with the user's input or environment, reported without a traceback."""


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (every sub-command registered)."""
    parser = argparse.ArgumentParser(
        prog="pancake", description="pancake-kitchen: pour and flip pancakes with a simulated robot hand."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for register in _COMMANDS:
        register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``pancake`` with ``argv`` (default: ``sys.argv[1:]``); returns the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(name)s: %(message)s"
    )
    # Migrations are applied on every open; their progress lines are noise unless debugging.
    logging.getLogger("alembic").setLevel(logging.DEBUG if args.verbose else logging.WARNING)
    try:
        return int(args.run(args) or 0)
    except (UserError, StoreError, ValueError, FileNotFoundError, FileExistsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())

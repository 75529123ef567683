"""``pancake serve``: the game server on uvicorn, on embedded defaults."""

from __future__ import annotations

import argparse

import uvicorn

from server.app import create_app
from server.logs import configure_logging
from server.settings import Settings


def run_serve(args: argparse.Namespace) -> int:
    overrides = {k: v for k, v in (("host", args.host), ("port", args.port)) if v is not None}
    settings = Settings(**overrides)
    configure_logging(settings.log_json)
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_config=None)
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``pancake serve``."""
    p = subparsers.add_parser("serve", help="run the game server (default 127.0.0.1:8000)")
    p.add_argument("--host", help="address to bind (PANCAKE_HOST; 0.0.0.0 exposes it)")
    p.add_argument("--port", type=int, help="port (PANCAKE_PORT)")
    p.set_defaults(run=run_serve)

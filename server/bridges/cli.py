"""``pancake bridge hydra|generic|replay``: drive a game session from a device, any tracker or a recording.

Every bridge connects to ``--server`` (the game server's base URL) as the controller of
``--session`` with its ``--token`` (both from ``POST /api/sessions``), streams poses latest-wins,
reconnects with backoff when the server drops and prints the server's errors and each episode's
outcome. Problems the player can fix print one ``error:`` line and exit with status 1.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from server.bridges.calibration import Calibration, default_calibration_path
from server.bridges.client import ClientConfig, ClientStats, InputSlot, describe_outcome, run_bridge
from server.bridges.errors import BridgeError
from server.bridges.generic import LineSource, UdpSource, parse_host_port
from server.bridges.glove import GloveReceiver, parse_glove_url
from server.bridges.hydra import (
    HydraOptions,
    HydraTracker,
    capture_calibration,
    motion_mode,
    open_hydra,
    stream_hydra,
)
from server.bridges.replay import Recording, ReplaySource, SessionClock, load_recording
from server.protocol import DeviceKind, OutcomeMessage
from server.settings import Settings
from sim.episode import overall_outcome

LATE_START_S = 0.1
"""s of session time before a replay's first command beyond which its outcome may well differ."""
ALIGN_WITHIN_S = 1.0
"""s: a session episode younger than this when the replay joins it is replayed from its start."""


def _client_config(args: argparse.Namespace, device: DeviceKind, outcome_wait_s: float = 0.0) -> ClientConfig:
    try:
        return ClientConfig(
            server=args.server,
            session_id=args.session,
            token=args.token,
            device=device,
            max_rate_hz=args.max_rate,
            outcome_wait_s=outcome_wait_s,
        )
    except ValueError as exc:
        raise BridgeError(str(exc)) from None


def _summary(stats: ClientStats) -> str:
    return (
        f"bridge: {stats.sent} poses sent ({stats.overwritten} replaced by newer ones before sending, "
        f"{stats.invalid} invalid), {stats.resets} resets, {stats.connections} connections"
    )


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt like Ctrl-C, so ``finally`` blocks run on either."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(*_: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_hydra(args: argparse.Namespace) -> int:
    if not args.calibrate and not (args.session and args.token):
        raise BridgeError("--session and --token are needed to play (or run --calibrate alone)")
    options = HydraOptions(hand=args.hand)
    config = _client_config(args, DeviceKind.HYDRA) if args.session else None
    calibration_path = args.calibration or default_calibration_path()
    glove = GloveReceiver(*parse_glove_url(args.glove)).start() if args.glove else None
    try:
        with _sigterm_as_interrupt(), open_hydra(args.device) as device, motion_mode(device):
            if args.calibrate:
                print(
                    f"bridge: hold the {args.hand} controller still where the hand should be at the docking "
                    "pose (above the griddle's centre, palm down) ...",
                    file=sys.stderr,
                    flush=True,
                )
                calibration = capture_calibration(device, args.hand)
                calibration.save(calibration_path)
                print(f"bridge: calibration saved to {calibration_path}", file=sys.stderr)
                if config is None:
                    return 0
            elif calibration_path.is_file():
                calibration = Calibration.load(calibration_path)
            else:
                print(
                    f"bridge: no calibration at {calibration_path}: the first pose is taken as the docking "
                    "pose (run with --calibrate to save one)",
                    file=sys.stderr,
                )
                calibration = None
            tracker = HydraTracker(calibration, options, fingers=glove.latest if glove else None)
            stats = stream_hydra(device, tracker, config)
            seq = tracker.stats.sequence
            print(_summary(stats), file=sys.stderr)
            print(
                f"bridge: Hydra: {tracker.stats.reports} reports, {seq.dropped} dropped (by the sequence "
                f"counter), {tracker.stats.bad} undecodable",
                file=sys.stderr,
            )
    finally:
        if glove is not None:
            if glove.bad:
                print(f"bridge: glove: {glove.received} datagrams used, {glove.bad} bad", file=sys.stderr)
            glove.close()
    return 0


def run_generic(args: argparse.Namespace) -> int:
    config = _client_config(args, DeviceKind.GENERIC)
    slot = InputSlot()
    if args.udp:
        source = UdpSource(*parse_host_port(args.udp), slot).start()
        print(
            f"bridge: listening for JSON poses on udp://{source.address[0]}:{source.address[1]}",
            file=sys.stderr,
        )
        try:
            stats = run_bridge(config, slot)
        finally:
            source.close()
    else:
        source = LineSource(sys.stdin, slot).start()
        stats = run_bridge(config, slot)
    print(_summary(stats), file=sys.stderr)
    print(f"bridge: {source.accepted} inputs accepted, {source.skipped} skipped", file=sys.stderr)
    return 0


def _results(outcome: str, results: dict[str, str]) -> str:
    return f"{outcome} [{', '.join(f'{k}: {v}' for k, v in results.items()) or 'no phase'}]"


def recorded_results(recording: Recording) -> dict[str, str]:
    """Per phase ``ok`` or the failure kind, as an :class:`~server.protocol.OutcomeMessage` has them."""
    return {
        r.phase.value: (r.failure.value if r.failure else r.outcome.value) for r in recording.meta.results
    }


def run_replay(args: argparse.Namespace) -> int:
    recording = load_recording(args.episode, args.store or Settings().store_url(), args.episode_id)
    meta = recording.meta
    print(
        f"bridge: replaying episode {meta.episode_id} ({len(recording.t)} frames, {recording.duration:.1f} s, "
        f"seed {meta.seed}, phase {meta.scene_config.get('phase', '?')}) at {args.speed:g}x",
        file=sys.stderr,
    )
    config = _client_config(args, DeviceKind.REPLAY, outcome_wait_s=args.outcome_wait)
    slot = InputSlot()
    session_clock = SessionClock()
    clock = session_clock if args.pace == "session" else time.monotonic
    source = ReplaySource(
        recording,
        slot,
        speed=args.speed,
        clock=clock,
        wake=session_clock.changed,
        align_within_s=ALIGN_WITHIN_S if args.pace == "session" else None,
        lossless=args.pace == "steps",
    )

    def on_message(message: object) -> None:
        session_clock.on_message(message)
        if isinstance(message, OutcomeMessage):
            source.finish()  # the episode is judged: later commands would play into nothing

    source.start()
    try:
        stats = run_bridge(config, slot, on_message=on_message)
    finally:
        source.stop()
    print(_summary(stats), file=sys.stderr)
    if args.pace == "session" and source.joined_at is not None and source.joined_at > LATE_START_S:
        print(
            f"bridge: the session's episode had run {source.joined_at:.1f} s before the replay began, so its "
            "scene was not the recording's at the start: create the session just before replaying",
            file=sys.stderr,
        )
    recorded = _results(overall_outcome(meta.results).value, recorded_results(recording))
    print(f"recorded: {recorded}")
    if stats.outcomes:
        last = stats.outcomes[-1]
        replayed = _results(last.outcome, dict(last.results))
        same = "same" if replayed == recorded else "different"
        print(f"replayed: {replayed} ({same}; {describe_outcome(last)})")
    else:
        print("replayed: no outcome received")
    return 0


def _session_args(parser: argparse.ArgumentParser, required: bool = True) -> None:
    settings = Settings()
    group = parser.add_argument_group("session")
    group.add_argument(
        "--server",
        default=f"http://{settings.host}:{settings.port}",
        help="the game server's base URL (default: %(default)s)",
    )
    group.add_argument("--session", required=required, help="session id (from POST /api/sessions)")
    group.add_argument("--token", required=required, help="the session's control token")
    group.add_argument(
        "--max-rate", type=float, default=200.0, help="poses sent per second at most (default: %(default)s)"
    )


def _guard(run):
    def guarded(args: argparse.Namespace) -> int:
        try:
            return run(args)
        except BridgeError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print("bridge: interrupted", file=sys.stderr)
            return 130

    return guarded


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``pancake bridge`` and its three bridges."""
    parser = subparsers.add_parser(
        "bridge", help="drive a game session from a device, a tracker or a recording"
    )
    bridges = parser.add_subparsers(dest="bridge", required=True, metavar="BRIDGE")

    hydra = bridges.add_parser("hydra", help="a Razer Hydra (hidraw, Linux), optionally with a data glove")
    _session_args(hydra, required=False)
    hydra.add_argument("--device", type=Path, help="the Hydra's hidraw node (default: found in sysfs)")
    hydra.add_argument(
        "--hand", choices=("left", "right"), default="right", help="which controller drives the hand"
    )
    hydra.add_argument(
        "--calibrate", action="store_true", help="capture the docking pose's reference and save it, then play"
    )
    hydra.add_argument(
        "--calibration", type=Path, help=f"calibration file (default: {default_calibration_path()})"
    )
    hydra.add_argument(
        "--glove", metavar="udp://HOST:PORT", help="listen for finger values from a data glove"
    )
    hydra.set_defaults(run=_guard(run_hydra))

    generic = bridges.add_parser(
        "generic", help="poses as JSON lines on stdin, or UDP datagrams, from any tracker"
    )
    _session_args(generic)
    generic.add_argument(
        "--udp", metavar="HOST:PORT", help="read one JSON pose per datagram here instead of stdin"
    )
    generic.set_defaults(run=_guard(run_generic))

    replay = bridges.add_parser("replay", help="stream a recorded episode's commands in real time")
    replay.add_argument(
        "episode", metavar="EPISODE", help="an episode id in the store, or an exported .parquet file"
    )
    _session_args(replay)
    replay.add_argument("--episode-id", help="which episode of a multi-episode .parquet file")
    replay.add_argument("--store", help="store URL (default: the settings' store)")
    replay.add_argument("--speed", type=float, default=1.0, help="playback speed factor (default: 1)")
    replay.add_argument(
        "--pace",
        choices=("session", "wall", "steps"),
        default="session",
        help="play by the session's simulated clock (from its states; default), the wall clock, or "
        "'steps': every command in order, each once the last went out (for a stepped session)",
    )
    replay.add_argument(
        "--outcome-wait",
        type=float,
        default=30.0,
        help="seconds to wait for the episode's outcome after the last frame (default: %(default)s)",
    )
    replay.set_defaults(run=_guard(run_replay))

"""``pancake episodes list|show|export|import|rejudge``: look into the store, move episodes in and
out, and judge recorded episodes again (:mod:`server.rejudge`)."""

from __future__ import annotations

import argparse
import json
from datetime import UTC, datetime
from pathlib import Path

from server.export import export_lerobot, export_parquet, import_parquet
from server.rejudge import rejudge_all, result_text, summary_lines
from server.settings import Settings
from server.store import EpisodeFilter, EpisodeSummary, Store
from sim.episode import EpisodeStatus, Outcome


def _date(text: str) -> datetime:
    try:
        value = datetime.fromisoformat(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not an ISO date such as 2026-12-13 or 2026-12-13T10:00"
        ) from None
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value


def _add_filters(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("filters")
    group.add_argument("--outcome", choices=[o.value for o in Outcome], help="overall outcome")
    group.add_argument("--status", choices=[s.value for s in EpisodeStatus])
    group.add_argument("--device", help="input device, e.g. keyboard, hydra, scripted")
    group.add_argument("--player", help="player name")
    group.add_argument("--dataset", help="dataset name the episode was generated for")
    group.add_argument("--since", type=_date, help="started at or after this date (UTC)")
    group.add_argument("--until", type=_date, help="started before this date (UTC)")
    group.add_argument("--limit", type=int, help="at most this many episodes")


def _filter(args: argparse.Namespace) -> EpisodeFilter:
    return EpisodeFilter(
        outcome=args.outcome,
        status=args.status,
        device=args.device,
        player=args.player,
        dataset=args.dataset,
        since=args.since,
        until=args.until,
        limit=args.limit,
    )


def _store_url(args: argparse.Namespace) -> str:
    return args.store or Settings().store_url()


def _open(args: argparse.Namespace) -> Store:
    return Store.open(_store_url(args))


def _summary_dict(summary: EpisodeSummary) -> dict:
    return {
        **summary.meta.to_dict(),
        "n_frames": summary.n_frames,
        "n_events": summary.n_events,
        "ended_at": summary.ended_at.isoformat() if summary.ended_at else None,
        "abort_reason": summary.abort_reason,
    }


def run_list(args: argparse.Namespace) -> int:
    store = _open(args)
    summaries = store.list_episodes(_filter(args))
    if args.json:
        print(json.dumps([_summary_dict(s) for s in summaries], indent=2))
        return 0
    header = f"{'episode_id':32}  {'started (UTC)':19}  {'player':14}  {'device':10}  {'status':11}  {'outcome':13}  {'frames':>6}  results"
    print(header)
    for s in summaries:
        m = s.meta
        print(
            f"{m.episode_id:32}  {m.started_at:%Y-%m-%d %H:%M:%S}  {m.player[:14]:14}  {m.device[:10]:10}  "
            f"{m.status.value:11}  {m.outcome.value:13}  {s.n_frames:>6}  {result_text(s.meta.results)}"
        )
    print(f"{len(summaries)} episode(s)")
    return 0


def run_show(args: argparse.Namespace) -> int:
    store = _open(args)
    summary = store.summary(args.episode_id)
    events = store.load_events(args.episode_id)
    if args.json:
        print(json.dumps({**_summary_dict(summary), "events": [e.to_dict() for e in events]}, indent=2))
        return 0
    for key, value in _summary_dict(summary).items():
        print(f"{key:17} {json.dumps(value) if isinstance(value, (dict, list)) else value}")
    if summary.n_frames:
        # frames are at a constant rate, so the duration follows from their count
        duration = (summary.n_frames - 1) / summary.meta.frame_rate_hz
        print(f"{'duration':17} {duration:.3f} s over {summary.n_frames} frames")
    print("events:")
    for event in events:
        print(
            f"  {event.t:9.3f} s  frame {event.frame_index:6}  {event.kind.value:24} {json.dumps(dict(event.data))}"
        )
    return 0


def run_export(args: argparse.Namespace) -> int:
    store = _open(args)
    if args.episode_ids:
        for episode_id in args.episode_ids:
            store.summary(episode_id)  # a clear error for an unknown id, before writing anything
        ids = list(args.episode_ids)
    else:
        ids = [s.meta.episode_id for s in store.list_episodes(_filter(args))]
    out = Path(args.out)
    if args.format == "parquet":
        n_frames = export_parquet(store, ids, out)
        print(f"wrote {len(ids)} episode(s), {n_frames} frames to {out}")
    else:
        info = export_lerobot(store, ids, out)
        print(
            f"wrote a LeRobot {info['codebase_version']} dataset of {info['total_episodes']} episode(s), {info['total_frames']} frames to {out}"
        )
    return 0


def run_import(args: argparse.Namespace) -> int:
    store = _open(args)
    report = import_parquet(store, Path(args.file), skip_existing=args.skip_existing)
    print(
        f"imported {len(report.imported)} episode(s) from {args.file}; skipped {len(report.skipped)} already stored"
    )
    return 0


def run_rejudge(args: argparse.Namespace) -> int:
    if not args.offset_mm >= 0.0:
        raise ValueError(f"--offset-mm: a length >= 0 expected, got {args.offset_mm!r}")
    if args.every < 1 or args.workers < 1:
        raise ValueError(
            f"--every and --workers: integers >= 1 expected, got {args.every} and {args.workers}"
        )
    store = _open(args)
    try:
        if args.episode_ids:
            summaries = [store.summary(episode_id) for episode_id in args.episode_ids]
        else:
            summaries = store.list_episodes(_filter(args))[:: args.every]
    finally:
        store.close()
    complete = [s.meta.episode_id for s in summaries if s.meta.status is EpisodeStatus.COMPLETE]
    if len(complete) < len(summaries):
        print(f"left out {len(summaries) - len(complete)} episode(s) that are not complete (no label)")
    print(
        f"{'episode_id':32}  {'player':18}  {'path mm':>8}  {'until mm':>8}  {'diverged s':>10}  "
        f"{'recorded':22}  replayed"
    )
    rejudged = []
    for r in rejudge_all(_store_url(args), complete, args.offset_mm * 1e-3, args.seed, args.workers):
        rejudged.append(r)
        mark = "  (changed)" if r.changed else ""
        diverged = "-" if r.diverged_at is None else f"{r.diverged_at:.3f}"
        print(
            f"{r.episode_id:32}  {r.player[:18]:18}  {r.path_deviation * 1e3:8.3f}  "
            f"{r.deviation_before * 1e3:8.3f}  {diverged:>10}  {r.recorded:22}  {r.replayed}{mark}",
            flush=True,
        )
    print(f"every commanded position offset by {args.offset_mm:g} mm (directions from seed {args.seed})")
    print("\n".join(summary_lines(rejudged)))
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``pancake episodes``."""
    parser = subparsers.add_parser(
        "episodes", help="list, show, export, import and judge again recorded episodes"
    )
    parser.add_argument(
        "--store", help="store URL (default: PANCAKE_DATABASE_URL or the SQLite file in PANCAKE_DATA_DIR)"
    )
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")

    p = actions.add_parser("list", help="list episodes matching the filters")
    _add_filters(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(run=run_list)

    p = actions.add_parser("show", help="show one episode's metadata and events")
    p.add_argument("episode_id")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_show)

    p = actions.add_parser("export", help="export episodes to Parquet or the LeRobot v3.0 layout")
    p.add_argument("episode_ids", nargs="*", help="episodes to export (default: all that match the filters)")
    _add_filters(p)
    p.add_argument("--format", choices=["parquet", "lerobot"], default="parquet")
    p.add_argument("--out", required=True, help="output file (parquet) or empty directory (lerobot)")
    p.set_defaults(run=run_export)

    p = actions.add_parser(
        "rejudge",
        help="replay recorded episodes' commands on a fresh kitchen and judge them again",
        description="Replay each complete episode's recorded commands on a local kitchen of its "
        "configuration and seed, every commanded position shifted by --offset-mm in a random "
        "direction, and compare the physics' new judgement with the recorded one. With 0 mm the "
        "replay is the recording up to round-off; with a tiny offset it counts the labels that hang "
        "on detail. Each line says how far the replayed hand strayed from its recorded path "
        "(path mm), how far until the replay's events first diverged from the recorded ones (until "
        "mm), and when they diverged (diverged s; - if they never did).",
    )
    p.add_argument(
        "episode_ids", nargs="*", help="episodes to judge again (default: all that match the filters)"
    )
    _add_filters(p)
    p.add_argument(
        "--every",
        type=int,
        default=1,
        help="take every n-th episode that matches the filters (--limit first)",
    )
    p.add_argument(
        "--offset-mm", type=float, default=0.0, help="length of each episode's position offset, mm"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the offsets' directions")
    p.add_argument("--workers", type=int, default=1, help="processes replaying episodes at once")
    p.set_defaults(run=run_rejudge)

    p = actions.add_parser("import", help="import a Parquet export into the store")
    p.add_argument("file")
    p.add_argument("--skip-existing", action="store_true", help="skip episodes already in the store")
    p.set_defaults(run=run_import)

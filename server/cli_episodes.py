"""``pancake episodes list|show|export|import``: look into the store and move episodes in and out."""

from __future__ import annotations

import argparse
import json
from datetime import UTC, datetime
from pathlib import Path

from server.export import export_lerobot, export_parquet, import_parquet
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


def _open(args: argparse.Namespace) -> Store:
    settings = Settings()
    return Store.open(args.store or settings.store_url())


def _summary_dict(summary: EpisodeSummary) -> dict:
    return {
        **summary.meta.to_dict(),
        "n_frames": summary.n_frames,
        "n_events": summary.n_events,
        "ended_at": summary.ended_at.isoformat() if summary.ended_at else None,
        "abort_reason": summary.abort_reason,
    }


def _results_text(summary: EpisodeSummary) -> str:
    parts = [
        f"{r.phase.value}:{r.failure.value if r.failure else r.outcome.value}" for r in summary.meta.results
    ]
    return ",".join(parts) or "-"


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
            f"{m.status.value:11}  {m.outcome.value:13}  {s.n_frames:>6}  {_results_text(s)}"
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


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``pancake episodes``."""
    parser = subparsers.add_parser("episodes", help="list, show, export and import recorded episodes")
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

    p = actions.add_parser("import", help="import a Parquet export into the store")
    p.add_argument("file")
    p.add_argument("--skip-existing", action="store_true", help="skip episodes already in the store")
    p.set_defaults(run=run_import)

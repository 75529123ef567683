"""``pancake generate`` (scripted episodes into the store) and ``pancake datasets`` (what it holds)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from tqdm import tqdm

from server.generate import GenerationSpec, Quota, dataset_card, generate, pending_tasks
from server.settings import Settings
from server.store import Store


def _store_url(args: argparse.Namespace) -> str:
    return args.store or Settings().store_url()


def run_generate(args: argparse.Namespace) -> int:
    spec = GenerationSpec(
        dataset=args.dataset or f"{args.phase}-seed{args.seed}",
        episodes=args.episodes,
        seed=args.seed,
        phase=args.phase,
        styles=tuple(args.style) if args.style else GenerationSpec.__dataclass_fields__["styles"].default,
        quotas=tuple(Quota.parse(q) for q in args.quota or ()),
    )
    url = _store_url(args)
    store = Store.open(url)
    command = "pancake " + shlex.join(sys.argv[1:]) if sys.argv[1:2] == ["generate"] else "pancake generate"
    # with quotas the number played is not known ahead: the bar counts up to the index cap
    with tqdm(total=spec.episodes, desc=spec.dataset, unit="ep", disable=args.quiet) as bar:
        if not spec.quotas:
            bar.update(spec.episodes - len(pending_tasks(store, spec)))

        def progress(outcome) -> None:
            bar.set_postfix_str(",".join(f"{k}={v}" for k, v in outcome.results.items()) or outcome.status)
            bar.update(1)

        generate(store, url, spec, workers=args.workers, ray_address=args.ray_address, on_result=progress)
    card = dataset_card(store, spec.dataset, command)
    text = card.markdown()
    print(text)
    if args.card:
        Path(args.card).write_text(text)
    return 0


def run_datasets(args: argparse.Namespace) -> int:
    counts = Store.open(_store_url(args)).dataset_counts()
    print(f"{'dataset':32}  {'complete':>8}  {'ok':>6}  {'failed':>6}  {'aborted':>7}  {'in progress':>11}")
    for name, c in counts.items():
        print(
            f"{name:32}  {c['complete']:>8}  {c['ok']:>6}  {c['failed']:>6}  {c['aborted']:>7}  {c['in_progress']:>11}"
        )
    print(f"{len(counts)} dataset(s)")
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``pancake generate`` and ``pancake datasets``."""
    p = subparsers.add_parser("generate", help="play scripted episodes into the store (resumable)")
    p.add_argument("--episodes", type=int, required=True, help="number of episodes in the dataset")
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    p.add_argument("--seed", type=int, default=0, help="dataset seed: same seed, same episodes")
    p.add_argument("--phase", choices=["pour", "flip", "both"], default="flip")
    p.add_argument("--style", action="append", help="player style to draw from (repeatable; default: all)")
    p.add_argument("--dataset", help="dataset name (default: PHASE-seedSEED)")
    p.add_argument(
        "--quota",
        action="append",
        help="class balance LABEL[,LABEL]=N (repeatable), e.g. --quota ok=26 --quota pushed_off,fell_off=19; "
        "--episodes is then the most indices to play",
    )
    p.add_argument(
        "--ray-address", help="run on a Ray cluster at this address ('local' starts one here; the ray extra)"
    )
    p.add_argument("--store", help="store URL (default: PANCAKE_DATABASE_URL or PANCAKE_DATA_DIR)")
    p.add_argument("--card", help="also write the dataset card (Markdown) to this file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_generate)

    p = subparsers.add_parser("datasets", help="list the datasets the store holds")
    p.add_argument("--store", help="store URL")
    p.set_defaults(run=run_datasets)

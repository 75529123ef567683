"""``pancake train`` and ``pancake evaluate``: the task outcome predictor on a stored dataset.

Both read the episodes of ``--dataset`` from the store (``--store URL``, default the settings'
store) or from a Parquet export (``--parquet FILE``) and cut the ``--phase`` segments.
``--dataset a,b`` pools the episodes of several datasets (say a generated set and the players'
contributions, or sets of several seeds): more episodes per player style for the same grouped folds.

* ``pancake train --dataset NAME --phase flip`` fits the predictor on every segment and writes the
  model file (default ``<data dir>/models/<phase>.npz``) the server loads for live alerts;
* ``pancake evaluate --dataset NAME --phase flip`` runs the grouped cross-validation and writes the
  report (``report.md``, ``metrics.json``, PNGs; default ``<data dir>/reports/<dataset>-<phase>/``),
  Table I next to the paper's.
"""

from __future__ import annotations

import argparse
import logging
import math
import shlex
import sys
from pathlib import Path

from predictor import OutcomePredictor, cross_validate, save_model, write_report
from predictor.detectors import DEFAULT_DETECTOR_KINDS, DETECTOR_KINDS, check_detector_kinds
from predictor.evaluation import SPLITS
from predictor.segmentation import SegmentRecord
from predictor.training import SELECTIONS, state_name
from server.export import read_parquet_export
from server.settings import Settings
from server.store import Store
from server.training import labelled_segments, stored_episodes, train_model
from sim.episode import Phase

log = logging.getLogger(__name__)


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--dataset",
        required=True,
        type=_dataset_names,
        help="dataset name the episodes were generated for; several, comma-separated, are pooled",
    )
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--store", help="store URL (default: PANCAKE_DATABASE_URL or the data dir's SQLite)")
    source.add_argument("--parquet", type=Path, help="read the episodes from a Parquet export instead")
    parser.add_argument("--phase", choices=[p.value for p in Phase], default=Phase.FLIP.value)
    parser.add_argument("--group-key", default="style", help="player_params key that names the CV group")
    parser.add_argument("--n-states", type=int, default=5, help="HMM states (default 5, as the paper)")
    parser.add_argument("--cv-splits", type=int, default=5, help="grouped folds of the inner choices")
    parser.add_argument("--vote", choices=["hard", "soft"], default="hard", help="detector votes c_i(t)")
    parser.add_argument("--frame-stride", type=int, default=1, help="keep every n-th training frame")
    parser.add_argument(
        "--detectors",
        type=_detector_kinds,
        default=DEFAULT_DETECTOR_KINDS,
        help=f"detector kinds per chosen state, comma-separated, of {', '.join(DETECTOR_KINDS)} (default "
        f"{','.join(DEFAULT_DETECTOR_KINDS)}; j48 is Weka's J48, the weka extra and Java to train)",
    )
    parser.add_argument("--seed", type=int, default=0, help="random state of the forests")
    parser.add_argument(
        "--selection",
        choices=SELECTIONS,
        default=SELECTIONS[0],
        help="inner-CV score that picks the states, anchor and sigma: the balanced accuracy at each "
        "one's best threshold (default), or the ROC AUC of the segments' maximum scores (the "
        "threshold is then the best balanced accuracy's)",
    )
    parser.add_argument(
        "--elapsed-time",
        action="store_true",
        help="give the HMM and the detectors the seconds since the segment's first frame as a 19th feature",
    )
    parser.add_argument(
        "--onset-window",
        type=_onset_window,
        help="START,END s around the phase's onset event (the pour's start, the blade under the "
        "pancake): train detectors on the failures' frames there as one more candidate state",
    )
    parser.add_argument(
        "--no-time-prior",
        action="store_true",
        help="weigh the chosen detectors' votes by their accuracies alone, at every frame (eq. 10 with N = 1)",
    )
    parser.add_argument(
        "--max-states",
        type=int,
        default=3,
        help="at most how many HMM states get detectors (default 3); 0 with --onset-window leaves the "
        "onset window alone",
    )
    parser.add_argument(
        "--false-alarm-budget",
        type=float,
        help="the threshold catching the most failures among those alarming on at most this fraction "
        "of the successes in inner CV (default: no bound, the best balanced accuracy)",
    )


def _dataset_names(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(","))
    if not all(names) or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(
            f"one dataset name or several distinct ones, comma-separated, got {text!r}"
        )
    return names


def _onset_window(text: str) -> tuple[float, float]:
    try:
        start, end = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"START,END in seconds, got {text!r}") from None
    if not (math.isfinite(start) and math.isfinite(end) and start <= end):
        raise argparse.ArgumentTypeError(f"START,END in seconds with START <= END, got {text!r}")
    return start, end


def _detector_kinds(text: str) -> tuple[str, ...]:
    kinds = tuple(k.strip() for k in text.split(",") if k.strip())
    try:
        check_detector_kinds(kinds)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"a comma-separated list of distinct kinds of {', '.join(DETECTOR_KINDS)}, got {text!r}"
        ) from None
    return kinds


def _params(args: argparse.Namespace) -> dict:
    return {
        "detector_kinds": args.detectors,
        "n_states": args.n_states,
        "cv_splits": args.cv_splits,
        "vote": args.vote,
        "frame_stride": args.frame_stride,
        "random_state": args.seed,
        "false_alarm_budget": args.false_alarm_budget,
        "selection": args.selection,
        "elapsed_time": args.elapsed_time,
        "onset_window": args.onset_window,
        "max_states": args.max_states,
        "time_prior": not args.no_time_prior,
    }


def load_segments(args: argparse.Namespace) -> list[SegmentRecord]:
    """The labelled ``--phase`` segments of the ``--dataset`` names' episodes, pooled (complete
    episodes only); ``ValueError`` when a named dataset has none."""
    if args.parquet is not None:
        episodes = [e for e in read_parquet_export(args.parquet) if e.meta.dataset in args.dataset]
        found = {e.meta.dataset for e in episodes}
        for name in args.dataset:
            if name not in found:
                raise ValueError(f"no episodes of dataset {name!r} in {args.parquet}")
    else:
        store = Store.open(args.store or Settings().store_url())
        try:
            episodes = [e for name in args.dataset for e in stored_episodes(store, name)]
        finally:
            store.close()
    return labelled_segments(episodes, args.phase, group_key=args.group_key)


def run_train(args: argparse.Namespace) -> int:
    segments = load_segments(args)
    command = "pancake " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    model, card = train_model(segments, _params(args), ",".join(args.dataset), command)
    out = args.out or Settings().data_dir / "models" / f"{args.phase}.npz"
    path = save_model(model, Path(out), card)
    print(
        f"wrote {path}: states {', '.join(state_name(s) for s in model.states_)}, "
        f"{len(model.detectors_)} detectors, inner-CV balanced accuracy {model.cv_balanced_accuracy_:.3f}"
    )
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    unknown = sorted(set(args.train_on) - set(args.dataset))
    if unknown:
        raise ValueError(f"--train-on: {unknown} not among the --dataset names {list(args.dataset)}")
    segments = load_segments(args)
    params = _params(args)
    evaluation = cross_validate(
        segments,
        params,
        n_splits=args.folds,
        baselines=not args.no_baselines,
        progress=log.info,
        weka_j48=args.weka_j48,
        split=args.split,
        train_on=args.train_on,
    )
    training = [s for s in segments if s.dataset in args.train_on] if args.train_on else segments
    full = OutcomePredictor(**params).fit(training)
    out = args.out or Settings().data_dir / "reports" / f"{'+'.join(args.dataset)}-{args.phase}"
    path = write_report(evaluation, segments, full, Path(out), ",".join(args.dataset), args.dimension)
    m = evaluation.metrics()["hmm_detector"]
    (tn, fp), (fn, tp) = m["confusion"]
    print(
        f"wrote {path}: Table I [[{tn}, {fp}], [{fn}, {tp}]] (paper [[20, 6], [7, 12]]), "
        f"accuracy {m['accuracy']:.3f} (paper 0.71), balanced accuracy {m['balanced_accuracy']:.3f}"
    )
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``pancake train`` and ``pancake evaluate``."""
    train = subparsers.add_parser("train", help="train the outcome predictor of a phase and save the model")
    _add_common(train)
    train.add_argument("--out", type=Path, help="model file (default: <data dir>/models/<phase>.npz)")
    train.set_defaults(run=run_train)

    evaluate = subparsers.add_parser(
        "evaluate", help="grouped cross-validation report with Table I and baselines"
    )
    _add_common(evaluate)
    evaluate.add_argument(
        "--out", type=Path, help="report directory (default: <data dir>/reports/<dataset>-<phase>)"
    )
    evaluate.add_argument(
        "--folds", type=int, default=5, help="outer folds, at most one per group (default 5)"
    )
    evaluate.add_argument(
        "--split",
        choices=SPLITS,
        default=SPLITS[0],
        help="outer folds: hold each player style out whole (default), or deal the episodes into as many "
        "folds so every fold's model has seen every style (how much of the error is the unseen style)",
    )
    evaluate.add_argument(
        "--train-on",
        type=_dataset_names,
        default=(),
        help="train every fold on its training segments of these of the --dataset names only; the test "
        "folds keep every dataset's (what the others add, or how a model of generated sets does on players')",
    )
    evaluate.add_argument("--no-baselines", action="store_true", help="evaluate the HMM detector only")
    evaluate.add_argument(
        "--weka-j48",
        action="store_true",
        help="add a row with Weka's own J48 as the tree detector, the paper's toolkit (the weka extra, Java)",
    )
    evaluate.add_argument(
        "--dimension", type=int, help="feature index of Fig. 4 (default: the most separating)"
    )
    evaluate.set_defaults(run=run_evaluate)

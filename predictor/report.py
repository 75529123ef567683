"""The evaluation report: Markdown (``report.md``), a JSON copy of the metrics and PNG figures."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from predictor.evaluation import PAPER_TABLE_I, Evaluation
from predictor.plots import plot_confusion, plot_lead_times, plot_roc, plot_state_scatter, plot_trajectory
from predictor.segmentation import SegmentRecord
from predictor.training import ONSET, OutcomePredictor, state_name

METHOD_TITLES = {
    "hmm_detector": "HMM-aligned detectors, eq. 10 (paper's method)",
    "weka_j48": "HMM-aligned detectors with Weka's J48 as the tree, eq. 10 (the paper's toolkit)",
    "no_time_prior": "HMM-aligned detectors without the time prior, eq. 10 with N = 1",
    "no_hmm": "same detectors (soft votes), no HMM weighting or time prior",
    "prefix_loglik": "prefix log-likelihood under the success HMM",
    "oracle": "oracle on the players' hidden parameters (ceiling)",
}


def method_titles(model: OutcomePredictor) -> dict[str, str]:
    """:data:`METHOD_TITLES` for a report on ``model``'s options: with an onset window the detector
    rows say which candidates they hold (the HMM's states and the onset window, or the window
    alone) and whether eq. 10 weighs time."""
    if model.onset_window is None:
        return METHOD_TITLES
    which = "onset-window detectors" if model.max_states == 0 else "HMM-aligned and onset-window detectors"
    prior = "" if model.time_prior else " without the time prior"
    return {
        **METHOD_TITLES,
        "hmm_detector": f"{which}, eq. 10{prior}",
        "weka_j48": f"{which} with Weka's J48 as the tree, eq. 10{prior} (the paper's toolkit)",
        "no_time_prior": f"{which} without the time prior, eq. 10 with N = 1",
    }


def _pct(value: float) -> str:
    return (
        "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{100 * value:.1f} %"
    )


def _num(value: float, unit: str = "") -> str:
    return (
        "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.2f}{unit}"
    )


def table_i(confusion: Sequence[Sequence[int]]) -> str:
    """Markdown of our confusion matrix next to the paper's Table I."""
    c, p = np.asarray(confusion), PAPER_TABLE_I
    ours_acc = np.trace(c) / c.sum() if c.sum() else float("nan")
    paper_acc = np.trace(p) / p.sum()
    lines = [
        "| true \\ predicted | ours: success | ours: fail | paper: success | paper: fail |",
        "|---|---:|---:|---:|---:|",
        f"| success | {c[0, 0]} | {c[0, 1]} | {p[0, 0]} | {p[0, 1]} |",
        f"| fail | {c[1, 0]} | {c[1, 1]} | {p[1, 0]} | {p[1, 1]} |",
        f"| accuracy | {_pct(ours_acc)} | | {_pct(paper_acc)} | |",
    ]
    return "\n".join(lines)


def _breakdown(
    all_metrics: dict[str, dict],
    key: str,
    heading: str,
    blurb: str,
    columns: tuple[str, ...],
    counts: Callable[[dict], list[str]],
    cell: Callable[[dict], str],
    titles: dict[str, str],
) -> list[str]:
    """Markdown lines of a table with one row per entry of the metrics' ``key`` breakdown: the
    entry's name, its ``counts`` (the main method's row), then each method's ``cell``; empty when the
    main method's breakdown is."""
    rows = all_metrics["hmm_detector"].get(key, {})
    if not rows:
        return []
    names = list(all_metrics)
    short = [titles.get(n, n).split(",")[0] for n in names]
    lines = [
        f"## {heading}",
        "",
        blurb,
        "",
        "| " + " | ".join([*columns, *short]) + " |",
        "|---|" + "---:|" * (len(columns) - 1 + len(names)),
    ]
    for entry, row in rows.items():
        cells = [cell(all_metrics[name][key].get(entry, {})) for name in names]
        lines.append("| " + " | ".join([entry, *counts(row), *cells]) + " |")
    lines.append("")
    return lines


def by_failure_kind(all_metrics: dict[str, dict], titles: dict[str, str] = METHOD_TITLES) -> list[str]:
    """Markdown lines of the per-failure-kind table: segments, then each method's recall and median
    lead time (empty when the segments carry no failure kinds); ``titles`` name the methods."""
    return _breakdown(
        all_metrics,
        "by_failure_kind",
        "By failure kind",
        "Recall / median lead time of each method on the failed segments of each kind.",
        ("failure", "segments"),
        lambda row: [str(row["n"])],
        lambda k: f"{_pct(k.get('recall'))} / {_num(k.get('median_lead_time_s'), ' s')}",
        titles,
    )


def by_group(
    all_metrics: dict[str, dict], split: str = "group", titles: dict[str, str] = METHOD_TITLES
) -> list[str]:
    """Markdown lines of the per-group table: each group's successes and failures, then each method's
    false-alarm rate on those successes and recall of those failures (empty without groups). With
    ``split="group"`` each group was held out whole; with ``"episode"`` its other episodes trained the
    models that scored it."""
    held_out = split == "group"
    return _breakdown(
        all_metrics,
        "by_group",
        "By held-out group" if held_out else "By group (every group in training)",
        "False alarms on the group's successes / recall of its failures, each method's model trained "
        + (
            "without the group (the fold that holds it out)."
            if held_out
            else "on the other folds' episodes, the group's among them."
        ),
        ("group", "successes", "failures"),
        lambda row: [str(row["n_ok"]), str(row["n_failed"])],
        lambda g: f"{_pct(g.get('false_alarm_rate'))} / {_pct(g.get('failure_recall'))}",
        titles,
    )


def write_report(
    evaluation: Evaluation,
    segments: Sequence[SegmentRecord],
    full_model: OutcomePredictor,
    out_dir: Path,
    dataset: str,
    dimension: int | None = None,
) -> Path:
    """Write ``report.md``, ``metrics.json`` and the PNGs to ``out_dir``; returns the Markdown path.

    ``full_model`` (fitted on all ``segments``, or on all of those of the datasets
    ``evaluation.train_on``) draws Fig. 4 in feature ``dimension`` (5 = az, the paper's); None picks
    the best feature of the most separable state.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    all_metrics = evaluation.metrics()
    titles = method_titles(full_model)
    (out_dir / "metrics.json").write_text(json.dumps(all_metrics, indent=2, allow_nan=True))
    main = evaluation.methods["hmm_detector"]
    m = all_metrics["hmm_detector"]
    plot_confusion(np.array(m["confusion"]), out_dir / "confusion.png", "HMM detector (grouped CV)")
    plot_roc(list(evaluation.methods.values()), out_dir / "roc.png")
    plot_lead_times(m["lead_time_s"], out_dir / "lead_time.png")

    figures = ["confusion.png", "roc.png", "lead_time.png"]
    if full_model.hmm_ is not None:
        feats = [full_model.features(s) for s in segments]
        paths = [full_model.hmm_.align(f) for f in feats]
        sep = full_model.separability_
        if dimension is None:
            dimension = int(sep.best_feature[int(np.argmax(sep.scores))])
        plot_state_scatter(
            feats,
            paths,
            [s.failed for s in segments],
            full_model.n_states,
            dimension,
            out_dir / "fig4_states.png",
            sep.scores,
        )
        figures.append("fig4_states.png")
    detected = [i for i in range(len(segments)) if main.y_true[i] and main.trigger_frame[i] >= 0]
    pick = detected[0] if detected else int(np.argmax(main.y_true)) if main.y_true.any() else 0
    trigger = int(main.trigger_frame[pick]) if main.trigger_frame[pick] >= 0 else None
    plot_trajectory(
        segments[pick],
        main.scores[pick],
        main.thresholds[main.fold[pick]],
        trigger,
        out_dir / "fig5_trajectory.png",
    )
    figures.append("fig5_trajectory.png")

    n_fail = int(sum(s.failed for s in segments))
    trained_on = ", ".join(f"`{name}`" for name in evaluation.train_on)
    lines = [
        f"# Task outcome prediction: {evaluation.phase} on dataset `{dataset}`",
        "",
        f"{len(segments)} segments ({len(segments) - n_fail} ok, {n_fail} failed), "
        f"{len(evaluation.groups)} groups ({', '.join(evaluation.groups)}), "
        f"{evaluation.n_folds}-fold cross-validation "
        + (
            "grouped by player style (no group in both training and test)."
            if evaluation.split == "group"
            else "split by episode (every group in training and test; the inner choices grouped by "
            "style): how the models do on styles they have seen, beside the grouped split's unseen ones."
        )
        + (
            f" Every fold's models are trained on its training part's segments of {trained_on} only; "
            "its test part holds every dataset's."
            if evaluation.train_on
            else ""
        ),
        "",
        "## Table I",
        "",
        table_i(m["confusion"]),
        "",
        "The paper's set: 26 successes and 19 flip-off failures; ours is the dataset above.",
        "",
        "## Metrics (failure = positive class)",
        "",
        "| method | accuracy | balanced acc. | precision | recall | F1 | false alarms | ROC AUC | median lead | median earliness |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, mm in all_metrics.items():
        lines.append(
            f"| {titles.get(name, name)} | {_pct(mm['accuracy'])} | {_pct(mm['balanced_accuracy'])} | "
            f"{_pct(mm['failure_precision'])} | {_pct(mm['failure_recall'])} | {_num(mm['failure_f1'])} | "
            f"{_pct(mm['false_alarm_rate'])} | {_num(mm['roc_auc'])} | {_num(mm['median_lead_time_s'], ' s')} | "
            f"{_pct(mm['median_earliness'])} |"
        )
    lines += [
        "",
        "Lead time: seconds from the alarm to the failure event (positive = before it); earliness: fraction "
        "of the segment elapsed at the alarm. The oracle reads `meta.player_params` and has no lead time; "
        "with a false-alarm budget its threshold follows the detector's rule (inner grouped CV). "
        + (
            "Without the time prior, the HMM states' detectors vote with their accuracy weights at every "
            "frame: the row shows what eq. 9's time weight adds. "
            if "no_time_prior" in evaluation.methods
            else "The detectors vote without the time prior already, so no row repeats them without it. "
        )
        + "The no-HMM detectors vote with their probabilities: with hard votes, some frame of nearly every "
        "segment gets the full vote and the baseline cannot tell segments apart.",
        "",
        *by_failure_kind(all_metrics, titles),
        *by_group(all_metrics, evaluation.split, titles),
        "## The model trained on all segments" + (f" of {trained_on}" if evaluation.train_on else ""),
        "",
    ]
    if full_model.hmm_ is not None:
        sep = full_model.separability_.scores
        lines += [
            f"- HMM: {full_model.n_states} states, expected durations (frames) "
            f"{', '.join(f'{d:.1f}' for d in full_model.hmm_.expected_durations_[:-1])}, last state absorbing",
            f"- separability per state: {', '.join(f'{v:.2f}' for v in sep)}; chosen states "
            f"{', '.join(state_name(s) for s in full_model.states_)}"
            + (" (1-based)" if any(s != ONSET for s in full_model.states_) else ""),
        ]
    ranked_by = "ROC AUC" if full_model.selection == "auc" else "balanced accuracy"
    lines += [
        "- detectors (state, kind, grouped-CV accuracy): "
        + "; ".join(
            f"{state_name(s)} {k} {a:.3f}"
            for (s, k, _), a in zip(full_model.detectors_, full_model.acc_, strict=True)
        ),
        (
            f"- time prior (states, anchor and sigma by inner-CV {ranked_by}): "
            f"anchor `{full_model.anchor_}`, sigma {full_model.sigma_:.1f} frames, threshold "
            if full_model.weighs_time()
            else f"- no time prior (states by inner-CV {ranked_by}): threshold "
        )
        + f"{full_model.threshold_:.3g} (inner-CV balanced accuracy {_pct(full_model.cv_balanced_accuracy_)}"
        + (
            ""
            if full_model.false_alarm_budget is None
            else f"; the threshold catching the most failures among those alarming on at most "
            f"{_pct(full_model.false_alarm_budget)} of successes"
        )
        + ")",
        "",
        "## Figures",
        "",
    ]
    lines += [f"![{f}]({f})" for f in figures]
    if evaluation.notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in evaluation.notes]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path

"""PNG figures of the report: Fig. 4 (per-state scatter), Fig. 5 (trajectory with the detection),
confusion matrix, ROC curves, lead-time histogram. Figures are drawn on matplotlib's Agg canvas
directly (no pyplot, no global backend state) and written to the given path.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from sklearn.metrics import roc_curve

from predictor.evaluation import MethodResult
from predictor.features import feature_names
from predictor.segmentation import SegmentRecord

OK_COLOUR, FAIL_COLOUR = "tab:blue", "tab:red"


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def plot_state_scatter(
    features: Sequence[np.ndarray],
    states: Sequence[np.ndarray],
    failed: Sequence[bool],
    n_states: int,
    dimension: int,
    path: Path,
    scores: np.ndarray | None = None,
    seed: int = 0,
) -> Path:
    """Fig. 4: every frame's value of feature ``dimension`` (standardised) at its Viterbi state
    (x, jittered), successes blue, failures red; per-state separability in the tick labels."""
    rng = np.random.default_rng(seed)
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    for bad, colour, label in ((False, OK_COLOUR, "success"), (True, FAIL_COLOUR, "failure")):
        xs = [st for st, b in zip(states, failed, strict=True) if b == bad]
        ys = [f[:, dimension] for f, b in zip(features, failed, strict=True) if b == bad]
        if not xs:
            continue
        x, y = np.concatenate(xs), np.concatenate(ys)
        offset = 0.18 if bad else -0.18
        ax.scatter(
            x + offset + rng.uniform(-0.12, 0.12, x.size), y, s=2, alpha=0.35, color=colour, label=label
        )
    ticks = [f"{s + 1}" if scores is None else f"{s + 1}\nsep {scores[s]:.2f}" for s in range(n_states)]
    ax.set_xticks(range(n_states), ticks)
    ax.set_xlabel("HMM state (Viterbi)")
    name = feature_names(elapsed_time=True)[dimension]
    ax.set_ylabel(f"{name} (standardised)")
    ax.set_title(f"Samples per state in the {name} dimension")
    ax.legend(markerscale=5, loc="best")
    return _save(fig, path)


def plot_confusion(confusion: np.ndarray, path: Path, title: str) -> Path:
    """A 2x2 confusion matrix (rows true success/fail, columns predicted)."""
    confusion = np.asarray(confusion)
    fig = Figure(figsize=(3.6, 3.2))
    ax = fig.add_subplot()
    ax.imshow(confusion, cmap="Blues")
    for (r, c), v in np.ndenumerate(confusion):
        ax.text(c, r, str(v), ha="center", va="center", fontsize=14)
    ax.set_xticks([0, 1], ["success", "fail"])
    ax.set_yticks([0, 1], ["success", "fail"])
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title)
    return _save(fig, path)


def plot_roc(results: Sequence[MethodResult], path: Path) -> Path:
    """ROC curves of the episode scores of each method."""
    fig = Figure(figsize=(4.5, 4.2))
    ax = fig.add_subplot()
    for res in results:
        y = res.y_true.astype(int)
        if y.min() == y.max():
            continue
        fpr, tpr, _ = roc_curve(y, res.pooled_scores())
        ax.plot(fpr, tpr, label=res.name)
    ax.plot([0, 1], [0, 1], color="grey", linestyle=":")
    ax.set_xlabel("false-alarm rate (successes)")
    ax.set_ylabel("failure recall")
    ax.set_title("ROC over the threshold")
    ax.legend(loc="lower right")
    return _save(fig, path)


def plot_lead_times(lead_times_s: Sequence[float], path: Path) -> Path:
    """Histogram of detection lead times before the failure event (s)."""
    fig = Figure(figsize=(4.5, 3.2))
    ax = fig.add_subplot()
    lead = np.asarray(lead_times_s, dtype=np.float64)
    if lead.size:
        ax.hist(lead, bins=min(20, max(5, lead.size // 2)), color=FAIL_COLOUR, alpha=0.8)
    ax.axvline(0.0, color="black", linewidth=1)
    ax.set_xlabel("lead time before the failure event (s)")
    ax.set_ylabel("detected failures")
    return _save(fig, path)


def plot_trajectory(
    segment: SegmentRecord, scores: np.ndarray, threshold: float, trigger: int | None, path: Path
) -> Path:
    """Fig. 5: the hand's path (x-z side view and x-y top view) with the detection marked, and the
    score over time against the threshold."""
    fig = Figure(figsize=(11, 3.4))
    axes = fig.subplots(1, 3)
    colour = FAIL_COLOUR if segment.failed else OK_COLOUR
    for ax, (a, b, la, lb) in zip(
        axes[:2], ((0, 2, "x (m)", "z (m)"), (0, 1, "x (m)", "y (m)")), strict=True
    ):
        ax.plot(segment.pos[:, a], segment.pos[:, b], color=colour)
        if trigger is not None:
            ax.plot(
                segment.pos[trigger, a],
                segment.pos[trigger, b],
                "o",
                color="red",
                markersize=10,
                markerfacecolor="none",
                markeredgewidth=2,
                label="detection",
            )
            ax.legend(loc="best")
        ax.set_xlabel(la)
        ax.set_ylabel(lb)
        ax.set_aspect("equal", adjustable="datalim")
    t = np.arange(scores.size) / segment.rate_hz
    ax = axes[2]
    ax.plot(t, scores, color=colour, label="score (eq. 10)")
    ax.axhline(threshold, color="black", linestyle="--", label="threshold")
    if segment.failure_frame is not None:
        ax.axvline(
            segment.failure_frame / segment.rate_hz, color="grey", linestyle=":", label="failure event"
        )
    if trigger is not None:
        ax.axvline(trigger / segment.rate_hz, color="red", label="detection")
    ax.set_xlabel("time in segment (s)")
    ax.legend(loc="best", fontsize=7)
    fig.suptitle(f"episode {segment.episode_id[:12]} ({'failure' if segment.failed else 'success'})")
    return _save(fig, path)

"""How early the pour's outcome shows in the hand's trajectory, relative to the pour's start.

A spilled or missed pour is decided a fraction of a second after the cup starts to pour (the
``pour_started`` event): its first spill, the failure event the lead time is measured to, follows
within about 0.3 s. A detector that warns 1 s ahead must therefore read the outcome from the
approach. This measures, under the evaluation's grouped split (each player style held out in turn):

1. per failure kind, how long after the pour's start the failure event comes;
2. how well one frame at a time before or after the pour's start separates failed from ok pours: a
   random forest (300 trees) on the frame's 18 features and the elapsed time, one per offset, trained
   on that frame of the other styles' segments (ROC AUC, and false alarms / recall at p > 0.5);
3. a window detector: one forest of the served detectors' size trained on the failures' frames
   from 1 s before the pour's start to 0.25 s after it (up to the failure event) against every frame
   of the successes (the classes weighted equally), run over each held-out segment frame by frame as
   an online detector (the first frame whose failure probability exceeds the threshold). The
   predictor's onset window (``OutcomePredictor(onset_window=...)``) trains its detector kinds on such
   frames, weighted as a state's, and chooses its threshold in training; the packaged pour model's
   window runs on to 6 s after the start, so that it also learns the pours held too long;
4. with ``--detector``, the same for the online detector of eq. 10 with the HMM states' detectors and
   the options the packaged pour model had before it took the onset window's (``--frame-stride 2
   --selection auc --elapsed-time``), side by side: its score's AUC at each offset, and both
   detectors' recall and median lead at the threshold that alarms on 10 % of the held-out successes.
   That threshold is read off the held-out scores (a point of the pooled ROC curve), not chosen in
   training: it compares the detectors' curves, not a deployable rule.

Run: ``python benchmarks/pour_onset.py --dataset pour-large,pour-seed2,pour-seed3 [--detector]``
(about 5 minutes; ``--detector`` adds the predictor's grouped CV, about 20 minutes on 2 cores). The
store is ``--store`` or the one ``PANCAKE_DATA_DIR`` names.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np
from sklearn.ensemble import RandomForestClassifier
from sklearn.metrics import roc_auc_score

from predictor.detectors import DetectorParams, make_detector
from predictor.evaluation import outer_folds
from predictor.features import segment_features, with_elapsed_time
from predictor.segmentation import SegmentRecord, extract_segments
from predictor.training import OutcomePredictor, onset_membership
from server.settings import Settings
from server.store import Store
from server.training import stored_episodes

HMM_POUR_OPTIONS = {"frame_stride": 2, "selection": "auc", "elapsed_time": True}
"""The HMM states' detectors with the options the packaged pour model had before the onset window."""

WINDOW_S = (-1.0, 0.25)
"""The window detector's failure frames, s relative to the pour's start."""

FALSE_ALARMS = 0.10
"""The false-alarm rate at which recall and lead are compared (the issue's goal)."""


@dataclass
class Pour:
    """A pour segment that holds a pour start, with its frame features ``(n, 19)``."""

    segment: SegmentRecord
    features: np.ndarray

    @property
    def start(self) -> int:
        """The pour start's frame in the segment."""
        return self.segment.onset_frame

    @property
    def learn_until(self) -> int:
        """Frames a failure teaches: those before its failure event (all of a success's)."""
        s = self.segment
        return s.failure_frame if s.failed and s.failure_frame is not None else s.n_frames


def load_pours(store_url: str, datasets: list[str]) -> tuple[list[Pour], int]:
    """The datasets' pour segments that start pouring inside the segment, and how many do not."""
    store = Store.open(store_url, recover=False)
    try:
        episodes = [e for name in datasets for e in stored_episodes(store, name)]
    finally:
        store.close()
    defaults = OutcomePredictor()  # the frames are filtered as the predictor filters them
    pours, left_out = [], 0
    for seg in extract_segments(episodes, "pour", group_key="style", skip_short=True):
        if seg.onset_frame is None:  # the segment holds no pour start
            left_out += 1
            continue
        raw = segment_features(seg.pos, seg.euler, seg.rate_hz, defaults.window, defaults.polyorder)
        pours.append(Pour(seg, with_elapsed_time(raw, seg.rate_hz)))
    return pours, left_out


def balanced_weights(y: np.ndarray) -> np.ndarray:
    """Sample weights that give both classes the same total."""
    return np.where(y, (~y).sum() / max(y.sum(), 1), 1.0)


def frame_index(pour: Pour, offset_s: float) -> int:
    """The pour's frame at ``offset_s`` from its pour start, clipped to the segment."""
    i = pour.start + round(offset_s * pour.segment.rate_hz)
    return min(max(i, 0), pour.segment.n_frames - 1)


def single_frame_row(pours: list[Pour], folds, offset_s: float) -> str:
    """Grouped-CV AUC and operating point of a forest on the frame at ``offset_s``."""
    y = np.array([p.segment.failed for p in pours])
    X = np.array([p.features[frame_index(p, offset_s)] for p in pours])
    proba = np.zeros(len(pours))
    for train, test in folds:
        forest = RandomForestClassifier(300, min_samples_leaf=3, random_state=0, n_jobs=-1)
        proba[test] = forest.fit(X[train], y[train]).predict_proba(X[test])[:, 1]
    alarm = proba > 0.5
    return f"| {offset_s:+.2f} | {roc_auc_score(y, proba):.3f} | {alarm[~y].mean():.1%} | {alarm[y].mean():.1%} |"


def window_scores(pours: list[Pour], folds) -> list[np.ndarray]:
    """Per held-out pour, the window detector's failure probability at every frame."""
    scores: list[np.ndarray] = [np.empty(0)] * len(pours)
    for train, test in folds:
        xs, ys = [], []
        for p in (pours[i] for i in train):
            window = tuple(round(s * p.segment.rate_hz) for s in WINDOW_S)
            in_window = onset_membership(len(p.features), p.start, window)[: p.learn_until, 0] > 0
            frames = p.features[: p.learn_until][in_window] if p.segment.failed else p.features
            xs.append(frames)
            ys.append(np.full(len(frames), p.segment.failed))
        X, y = np.concatenate(xs), np.concatenate(ys)
        forest = make_detector("forest", DetectorParams()).fit(X, y, sample_weight=balanced_weights(y))
        for i in test:
            scores[i] = forest.predict_proba(pours[i].features)[:, 1]
    return scores


def detector_scores(pours: list[Pour], folds) -> list[np.ndarray]:
    """Per held-out pour, the eq. 10 score at every frame relative to its fold's threshold."""
    scores: list[np.ndarray] = [np.empty(0)] * len(pours)
    for k, (train, test) in enumerate(folds):
        print(f"  detector fold {k + 1}/{len(folds)}", flush=True)
        model = OutcomePredictor(**HMM_POUR_OPTIONS).fit([pours[i].segment for i in train])
        for i in test:
            scores[i] = model.score(pours[i].segment) / model.threshold_
    return scores


def operating_point(pours: list[Pour], scores: list[np.ndarray]) -> str:
    """AUC of the segment maxima; recall and median lead at the threshold with FALSE_ALARMS."""
    y = np.array([p.segment.failed for p in pours])
    peak = np.array([s.max() for s in scores])
    threshold = np.quantile(peak[~y], 1.0 - FALSE_ALARMS)
    leads = [
        (p.segment.failure_frame - int(np.flatnonzero(s > threshold)[0])) / p.segment.rate_hz
        for p, s in zip(pours, scores, strict=True)
        if p.segment.failed and p.segment.failure_frame is not None and s.max() > threshold
    ]
    return (
        f"{roc_auc_score(y, peak):.3f} | {(peak[~y] > threshold).mean():.1%} | "
        f"{(peak[y] > threshold).mean():.1%} | {np.median(leads):.2f} s"
    )


def print_failure_times(pours: list[Pour], kinds: np.ndarray) -> None:
    """Per failure kind, how long after the pour's start its failure event comes."""
    print("| failure | pours | failure event after the pour's start, s: 10 / 50 / 90 % |")
    print("|---|---:|---|")
    for kind in sorted(set(kinds) - {"ok"}):
        after = [
            (p.segment.failure_frame - p.start) / p.segment.rate_hz
            for p, k in zip(pours, kinds, strict=True)
            if k == kind and p.segment.failure_frame is not None
        ]
        q = np.quantile(after, [0.1, 0.5, 0.9]) if after else [np.nan] * 3
        print(f"| {kind} | {(kinds == kind).sum()} | {q[0]:.2f} / {q[1]:.2f} / {q[2]:.2f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dataset", required=True, help="comma-separated pour datasets, pooled")
    parser.add_argument("--store", help="store URL (default: the one PANCAKE_DATA_DIR names)")
    parser.add_argument(
        "--offsets", default="-1.5,-1,-0.75,-0.5,-0.25,0,0.25", help="s from the pour's start"
    )
    parser.add_argument("--detector", action="store_true", help="also the online detector of eq. 10")
    args = parser.parse_args()
    pours, left_out = load_pours(args.store or Settings().store_url(), args.dataset.split(","))
    folds = outer_folds([p.segment for p in pours], 5, "group")
    kinds = np.array([p.segment.failure.value if p.segment.failure else "ok" for p in pours])
    print(f"{len(pours)} pours ({(kinds != 'ok').sum()} failed), {left_out} without a pour start left out")
    print(f"{len(folds)} folds, one player style held out in each\n")

    print_failure_times(pours, kinds)

    offsets = [float(v) for v in args.offsets.split(",")]
    detector = detector_scores(pours, folds) if args.detector else None
    print(
        "\n| s from the pour's start | one-frame forest AUC | its false alarms | its recall |"
        + (" online detector's score AUC |" if detector else "")
    )
    print("|---:|---:|---:|---:|" + ("---:|" if detector else ""))
    y = np.array([p.segment.failed for p in pours])
    for offset in offsets:
        row = single_frame_row(pours, folds, offset)
        if detector:
            at = [s[frame_index(p, offset)] for p, s in zip(pours, detector, strict=True)]
            row += f" {roc_auc_score(y, at):.3f} |"
        print(row, flush=True)

    print("\n| online detector | AUC of segment maxima | false alarms | recall | median lead |")
    print("|---|---:|---:|---:|---:|")
    window = operating_point(pours, window_scores(pours, folds))
    print(f"| window forest ({WINDOW_S[0]:+g} .. {WINDOW_S[1]:+g} s) | {window} |")
    if detector:
        print(f"| eq. 10, HMM states, earlier packaged pour options | {operating_point(pours, detector)} |")


if __name__ == "__main__":
    main()

"""Evaluation by grouped cross-validation: Table I and the metrics beyond it.

The segments are split into folds by group (player style): every model — the scaler, the HMM, the
choice of states, the detectors and the online detector's sigma and threshold — is trained on the
other groups only, then run over each held-out segment. A segment is predicted failed when its
score exceeds the threshold at any frame; its *episode score* is the maximum score over the
segment (the ROC curve sweeps the threshold over it). Metrics (failure is the positive class):

* the confusion matrix ``[[ok->ok, ok->fail], [fail->ok, fail->fail]]`` (the paper's Table I),
  accuracy, balanced accuracy, failure precision / recall / F1, the false-alarm rate on successes;
* ROC AUC of the episode scores pooled over folds, each relative to its fold's threshold
  (:meth:`MethodResult.pooled_scores`): eq. 10's scores scale with each fold's sigma, so raw scores of
  different folds are not comparable, while a score's ratio to its fold's threshold is (the curve then
  sweeps one factor on every fold's threshold);
* lead time of the detected failures: ``(failure frame - detection frame) / rate`` s, positive when
  the alarm came before the failure event; earliness: the fraction of the segment elapsed at the alarm;
* per failure kind (spilled, fell off, ...): how many segments, the recall and the median lead time;
* per held-out group (player style): its successes' false-alarm rate and its failures' recall, which
  show whether the errors come from one style unlike those the fold's model learnt from.

The folds hold each group out whole (``split="group"``, the default, and the split the predictor's
goals are measured on). ``split="episode"`` is the comparison that says how much of the error
comes from the held-out style being new: as many folds, but dealt by episode and stratified by
style and outcome (:func:`outer_folds`), so every fold's model has seen every style; the per-group
table then reads each style's errors with the style in training. The inner choices of either split
stay grouped by style (:class:`predictor.training.OutcomePredictor` splits its training segments by
their group).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from sklearn.metrics import roc_auc_score

from predictor.baselines import OracleBaseline, PrefixLikelihoodBaseline
from predictor.detectors import DEFAULT_DETECTOR_KINDS, group_folds
from predictor.online import first_trigger
from predictor.segmentation import SegmentRecord
from predictor.training import OutcomePredictor

PAPER_TABLE_I = np.array([[20, 6], [7, 12]])
"""The paper's Table I (rows true success/fail, columns predicted success/fail): 71 % accuracy."""


@dataclass
class MethodResult:
    """Per-segment results of one method over all outer folds (arrays of shape ``(n_segments,)``).

    ``trigger_frame`` and ``failure_frame`` are -1 where there is none; ``failure_kind`` is the
    judged failure's name (``""`` for successes); ``group`` the segment's cross-validation group;
    ``scores`` keeps each segment's per-frame scores
    (None for methods without them). ``threshold_relation`` says how a score compares across folds:
    ``"ratio"`` (non-negative scores whose scale differs per fold: eq. 10), ``"offset"`` (scores in
    shared units with a per-fold threshold: nats per frame), ``"absolute"`` (probabilities, one
    threshold for all).
    """

    name: str
    episode_ids: list[str]
    y_true: np.ndarray
    y_pred: np.ndarray
    episode_score: np.ndarray
    trigger_frame: np.ndarray
    failure_frame: np.ndarray
    n_frames: np.ndarray
    rate_hz: float
    fold: np.ndarray
    failure_kind: np.ndarray | None = None
    group: np.ndarray | None = None
    scores: list[np.ndarray] | None = None
    thresholds: list[float] = field(default_factory=list)
    threshold_relation: str = "absolute"

    def pooled_scores(self) -> np.ndarray:
        """Episode scores ``(n_segments,)`` comparable across folds: each relative to its fold's
        threshold (``> 1`` or ``> 0`` alarms), or as they are for ``"absolute"`` ones."""
        scores = np.nan_to_num(self.episode_score, nan=0.0, posinf=1e300, neginf=-1e300)
        if self.threshold_relation == "absolute":
            return scores
        th = np.asarray(self.thresholds, dtype=np.float64)[self.fold]
        if self.threshold_relation == "ratio":
            return scores / np.maximum(th, 1e-300)
        return scores - th


def metrics(result: MethodResult) -> dict:
    """The metrics of the module docstring as a JSON-able dict."""
    y, p = result.y_true.astype(bool), result.y_pred.astype(bool)
    tn, fp = int((~y & ~p).sum()), int((~y & p).sum())
    fn, tp = int((y & ~p).sum()), int((y & p).sum())
    n_ok, n_fail = tn + fp, fn + tp
    recall = tp / n_fail if n_fail else float("nan")
    tnr = tn / n_ok if n_ok else float("nan")
    precision = tp / (tp + fp) if tp + fp else float("nan")
    f1 = 2 * precision * recall / (precision + recall) if tp else 0.0
    auc = float(roc_auc_score(y, result.pooled_scores())) if 0 < n_fail < len(y) else float("nan")
    detected = y & p & (result.trigger_frame >= 0)
    known = detected & (result.failure_frame >= 0)
    lead_of = (result.failure_frame - result.trigger_frame) / result.rate_hz  # meaningful where known
    lead = lead_of[known]
    earliness = result.trigger_frame[detected] / result.n_frames[detected]
    by_kind = {}
    if result.failure_kind is not None:
        for kind in sorted(set(result.failure_kind[y].tolist())):
            of_kind = y & (result.failure_kind == kind)
            kind_lead = lead_of[of_kind & known]
            by_kind[kind or "unknown"] = {
                "n": int(of_kind.sum()),
                "recall": float((of_kind & p).sum() / of_kind.sum()),
                "median_lead_time_s": float(np.median(kind_lead)) if kind_lead.size else float("nan"),
            }
    return {
        "confusion": [[tn, fp], [fn, tp]],
        "n_segments": len(y),
        "accuracy": (tn + tp) / len(y),
        "balanced_accuracy": 0.5 * (recall + tnr),
        "failure_precision": precision,
        "failure_recall": recall,
        "failure_f1": f1,
        "false_alarm_rate": fp / n_ok if n_ok else float("nan"),
        "roc_auc": auc,
        "lead_time_s": lead.tolist(),
        "median_lead_time_s": float(np.median(lead)) if lead.size else float("nan"),
        "detected_before_failure": float((lead > 0).mean()) if lead.size else float("nan"),
        "median_earliness": float(np.median(earliness)) if earliness.size else float("nan"),
        "by_failure_kind": by_kind,
        "by_group": {} if result.group is None else _by_group(result.group, y, p),
    }


def _by_group(group: np.ndarray, y: np.ndarray, p: np.ndarray) -> dict[str, dict]:
    """Per group: its successes and failures, the accuracy, the false-alarm rate on its successes
    and the recall of its failures (NaN where it has none of the class)."""
    out = {}
    for name in sorted(set(group.tolist())):
        g = group == name
        n_ok, n_fail = int((g & ~y).sum()), int((g & y).sum())
        out[str(name)] = {
            "n_ok": n_ok,
            "n_failed": n_fail,
            "accuracy": float((g & (y == p)).sum() / g.sum()),
            "false_alarm_rate": float((g & ~y & p).sum() / n_ok) if n_ok else float("nan"),
            "failure_recall": float((g & y & p).sum() / n_fail) if n_fail else float("nan"),
        }
    return out


NO_HMM_VOTE = "soft"
"""The no-HMM baseline's votes, whatever the main method's. Without the time prior its score is the
accuracy-weighted share of detectors voting failure at the frame, and with hard votes nearly every
segment reaches the full vote at some frame: on pour-large the baseline never alarmed (45.3 %
accuracy, AUC 0.50, ``pancake evaluate`` at 4091f21) and showed nothing. Its detectors'
probabilities give it a real score."""

THRESHOLD_RELATIONS = {
    "hmm_detector": "ratio",
    "weka_j48": "ratio",
    "no_time_prior": "ratio",
    "no_hmm": "ratio",
    "prefix_loglik": "offset",
}
"""How each method's scores compare across folds (:attr:`MethodResult.threshold_relation`); the
oracle's probabilities are absolute (its ROC needs no fold's threshold)."""


def with_weka_j48(detector_kinds: Sequence[str]) -> tuple[str, ...]:
    """The detector kinds of the ``weka_j48`` row: the main method's with Weka's J48 for its tree."""
    kinds = tuple(detector_kinds)
    if "tree" not in kinds:
        raise ValueError(f"the Weka J48 row replaces the tree detector, and detector_kinds {kinds} has none")
    return tuple("j48" if kind == "tree" else kind for kind in kinds)


SPLITS = ("group", "episode")
"""How the outer folds split the segments (see the module docstring)."""


def outer_folds(
    segments: Sequence[SegmentRecord], n_splits: int, split: str = "group"
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The outer folds ``(train_idx, test_idx)``: grouped folds (:func:`group_folds`, one per group
    up to ``n_splits``), or with ``split="episode"`` as many folds of whole episodes, stratified by
    group and outcome (:func:`_episode_fold_of`), so that every group with at least as many
    successes (or failures) as folds has some in every fold's test part and in its training part."""
    if split not in SPLITS:
        raise ValueError(f"split: must be one of {SPLITS}, got {split!r}")
    folds = group_folds(np.array([s.group for s in segments], dtype=object), n_splits)
    if split == "group":
        return folds
    k = len(folds)
    fold_of = _episode_fold_of(segments, k)
    sizes = np.bincount(fold_of, minlength=k)
    if (sizes == 0).any():
        raise ValueError(f"split by episode: {len(segments)} segments leave a fold of the {k} empty")
    return [(np.flatnonzero(fold_of != f), np.flatnonzero(fold_of == f)) for f in range(k)]


def _episode_fold_of(segments: Sequence[SegmentRecord], k: int) -> np.ndarray:
    """The fold (0..k-1) of each segment, shape (n,): its episode's. The episodes are ordered by
    stratum (group, failed) and within it by a hash of their id, and dealt round-robin, so each
    stratum is spread evenly over the folds and the fold sizes stay within one episode of each
    other. The order of ``segments`` changes nothing (an episode whose segments disagree on the
    stratum takes the smallest)."""
    stratum: dict[str, tuple[str, bool]] = {}
    for s in segments:
        key = (s.group, s.failed)
        stratum[s.episode_id] = min(stratum.get(s.episode_id, key), key)
    order = sorted(stratum, key=lambda e: (stratum[e], hashlib.sha256(e.encode()).digest()))
    fold_of_episode = {episode_id: i % k for i, episode_id in enumerate(order)}
    return np.array([fold_of_episode[s.episode_id] for s in segments], dtype=np.int64)


def _empty(name: str, segments: Sequence[SegmentRecord], folds) -> MethodResult:
    n = len(segments)
    fold = np.zeros(n, dtype=np.int64)
    for k, (_, test) in enumerate(folds):
        fold[test] = k
    return MethodResult(
        name=name,
        episode_ids=[s.episode_id for s in segments],
        y_true=np.array([s.failed for s in segments]),
        y_pred=np.zeros(n, dtype=bool),
        episode_score=np.zeros(n),
        trigger_frame=np.full(n, -1, dtype=np.int64),
        failure_frame=np.array([-1 if s.failure_frame is None else s.failure_frame for s in segments]),
        n_frames=np.array([s.n_frames for s in segments]),
        rate_hz=segments[0].rate_hz,
        fold=fold,
        failure_kind=np.array(["" if s.failure is None else s.failure.value for s in segments], dtype=object),
        group=np.array([s.group for s in segments], dtype=object),
        scores=[np.zeros(0)] * n,
        threshold_relation=THRESHOLD_RELATIONS.get(name, "absolute"),
    )


def _record_fold(result: MethodResult, model, test: np.ndarray, test_segs: Sequence[SegmentRecord]) -> None:
    """Run a method fitted on one outer fold's training part (anything with ``score(segment)`` and
    ``threshold_``) over the fold's held-out segments ``test_segs`` (indices ``test``)."""
    result.thresholds.append(model.threshold_)
    for i, seg in zip(test, test_segs, strict=True):
        scores = model.score(seg)
        trigger = first_trigger(scores, model.threshold_)
        result.scores[i] = scores
        result.episode_score[i] = scores.max()
        result.trigger_frame[i] = -1 if trigger is None else trigger
        result.y_pred[i] = trigger is not None


@dataclass
class Evaluation:
    """The outer cross-validation of the predictor and its baselines (``methods`` by name);
    ``split`` and ``train_on`` as :func:`cross_validate` was given them."""

    phase: str
    methods: dict[str, MethodResult]
    n_folds: int
    groups: list[str]
    notes: list[str] = field(default_factory=list)
    split: str = "group"
    train_on: tuple[str, ...] = ()

    def metrics(self) -> dict[str, dict]:
        return {name: metrics(result) for name, result in self.methods.items()}


def cross_validate(
    segments: Sequence[SegmentRecord],
    params: dict | None = None,
    n_splits: int = 5,
    baselines: bool = True,
    progress: Callable[[str], None] | None = None,
    weka_j48: bool = False,
    split: str = "group",
    train_on: Sequence[str] = (),
) -> Evaluation:
    """Grouped outer cross-validation of ``OutcomePredictor(**params)`` and (``baselines``) of the
    same predictor without the time prior, the no-HMM detectors, the prefix log-likelihood and the
    oracle on ``player_params``; ``weka_j48`` adds the same predictor with Weka's J48 as its tree
    (:func:`with_weka_j48`, the paper's toolkit; needs the ``weka`` extra). ``split`` chooses the
    outer folds (:func:`outer_folds`).

    ``train_on`` (dataset names; empty: all) trains every fold's methods on its training part's
    segments of those datasets only, while its test part keeps every dataset's: the folds and test
    segments are those of the run without it, so the two runs compare what the other datasets add
    (a learning curve), or how models trained on some datasets (generated ones) do on others (the
    players' contributions)."""
    params = dict(params or {})
    j48_params = (
        {**params, "detector_kinds": with_weka_j48(params.get("detector_kinds", DEFAULT_DETECTOR_KINDS))}
        if weka_j48
        else None
    )
    if len(segments) == 0:
        raise ValueError("no segments to evaluate")
    groups = np.array([s.group for s in segments], dtype=object)
    if len(set(groups.tolist())) < 3:
        raise ValueError(
            f"grouped evaluation needs >= 3 groups (player styles) so that each training fold keeps 2, "
            f"got {sorted(set(groups.tolist()))}"
        )
    folds = outer_folds(segments, n_splits, split)
    train_on = tuple(train_on)
    if train_on:
        datasets = np.array([s.dataset for s in segments], dtype=object)
        missing = sorted(set(train_on) - set(datasets.tolist()))
        if missing:
            raise ValueError(
                f"train_on: no segments of dataset(s) {missing}; the segments' are {sorted(set(datasets))}"
            )
        kept = np.isin(datasets, train_on)
        folds = [(train[kept[train]], test) for train, test in folds]
        for k, (train, _) in enumerate(folds):
            n_groups = len(set(groups[train].tolist()))
            if n_groups < 2:
                raise ValueError(
                    f"train_on {list(train_on)}: fold {k + 1}'s training part holds "
                    f"{n_groups} group(s) of those datasets; its inner choices need 2"
                )
    names = ["hmm_detector"] + (["weka_j48"] if weka_j48 else [])
    # a model that already votes without the time prior would be fitted twice, to the same row
    flat_row = ["no_time_prior"] if params.get("time_prior", True) else []
    names += [*flat_row, "no_hmm", "prefix_loglik", "oracle"] if baselines else []
    results = {name: _empty(name, segments, folds) for name in names}
    notes: list[str] = []
    for k, (train, test) in enumerate(folds):
        train_segs = [segments[i] for i in train]
        test_segs = [segments[i] for i in test]
        if progress:
            progress(f"fold {k + 1}/{len(folds)}: {len(train_segs)} training, {len(test_segs)} test segments")
        _record_fold(results["hmm_detector"], OutcomePredictor(**params).fit(train_segs), test, test_segs)
        if j48_params is not None:
            _record_fold(results["weka_j48"], OutcomePredictor(**j48_params).fit(train_segs), test, test_segs)
        if not baselines:
            continue
        if "no_time_prior" in results:
            flat = OutcomePredictor(**{**params, "time_prior": False}).fit(train_segs)
            _record_fold(results["no_time_prior"], flat, test, test_segs)
        # without the alignment there is no time prior, and the onset window needs the HMM's company
        plain_params = {**params, "use_hmm": False, "vote": NO_HMM_VOTE, "onset_window": None}
        plain = OutcomePredictor(**plain_params).fit(train_segs)
        _record_fold(results["no_hmm"], plain, test, test_segs)
        hmm_keys = (
            "n_states",
            "n_iter",
            "min_covar",
            "window",
            "polyorder",
            "cv_splits",
            "false_alarm_budget",
        )
        prefix = PrefixLikelihoodBaseline(**{key: params[key] for key in hmm_keys if key in params}).fit(
            train_segs
        )
        _record_fold(results["prefix_loglik"], prefix, test, test_segs)
        if "oracle" in results:
            try:
                oracle = OracleBaseline(
                    random_state=params.get("random_state", 0),
                    cv_splits=params.get("cv_splits", 5),
                    false_alarm_budget=params.get("false_alarm_budget"),
                ).fit(train_segs)
            except ValueError as exc:
                notes.append(f"oracle skipped: {exc}")
                del results["oracle"]
            else:
                proba = oracle.predict_proba_failure(test_segs)
                res = results["oracle"]
                res.thresholds.append(oracle.threshold_)
                res.episode_score[test] = proba
                res.y_pred[test] = proba > oracle.threshold_
                res.scores = None
    return Evaluation(
        phase=segments[0].phase.value,
        methods=results,
        n_folds=len(folds),
        groups=sorted(set(groups.tolist())),
        notes=sorted(set(notes)),
        split=split,
        train_on=train_on,
    )

"""Baselines for the evaluation report.

* The same detectors without HMM weighting or time prior: ``OutcomePredictor(use_hmm=False)``
  (:mod:`predictor.training`), with soft votes (``predictor.evaluation.NO_HMM_VOTE`` says why).
* :class:`PrefixLikelihoodBaseline`: the success HMM's per-frame negative log-likelihood of the
  prefix seen so far, ``-log p(x_1..t) / t``; a failure is signalled when it exceeds a threshold
  chosen by grouped cross-validation. Computable online by the forward algorithm.
* :class:`OracleBaseline`: a ceiling that reads the players' hidden parameters
  (``meta.player_params``, numeric values only) and predicts the outcome with a random forest;
  no trajectory can carry more information about the outcome than the parameters that made it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.ensemble import RandomForestClassifier
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from predictor.alignment import LeftRightHMM
from predictor.detectors import group_folds
from predictor.features import segment_features
from predictor.segmentation import SegmentRecord
from predictor.training import best_threshold, check_false_alarm_budget, check_training_segments


class PrefixLikelihoodBaseline(BaseEstimator):
    """Failure when the prefix is unlikely under the success HMM (see the module docstring).

    Fitted attributes: ``scaler_``, ``hmm_``, ``threshold_`` (nats per frame), ``skip_`` (frames at the
    start whose scores are ignored: the filter's warm-up).
    """

    def __init__(
        self,
        n_states: int = 5,
        n_iter: int = 25,
        min_covar: float = 1e-3,
        window: int = 9,
        polyorder: int = 2,
        cv_splits: int = 5,
        false_alarm_budget: float | None = None,
    ) -> None:
        self.n_states = n_states
        self.n_iter = n_iter
        self.min_covar = min_covar
        self.window = window
        self.polyorder = polyorder
        self.cv_splits = cv_splits
        self.false_alarm_budget = false_alarm_budget

    def _raw(self, segment: SegmentRecord) -> np.ndarray:
        return segment_features(segment.pos, segment.euler, segment.rate_hz, self.window, self.polyorder)

    def _fit_hmm(self, feats: list[np.ndarray], failed: np.ndarray) -> LeftRightHMM:
        ok = [f for f, bad in zip(feats, failed, strict=True) if not bad]
        return LeftRightHMM(self.n_states, self.n_iter, min_covar=self.min_covar).fit(
            np.concatenate(ok), np.array([f.shape[0] for f in ok])
        )

    def _scores(self, hmm: LeftRightHMM, X: np.ndarray) -> np.ndarray:
        t = np.arange(1, X.shape[0] + 1)
        out = -hmm.prefix_log_likelihood(X) / t
        out[: self.window - 1] = -np.inf
        return out

    def fit(self, segments: Sequence[SegmentRecord]) -> PrefixLikelihoodBaseline:
        check_training_segments(segments)
        check_false_alarm_budget(self.false_alarm_budget)
        failed = np.array([s.failed for s in segments])
        groups = np.array([s.group for s in segments], dtype=object)
        raw = [self._raw(s) for s in segments]
        self.scaler_ = StandardScaler().fit(np.concatenate(raw))
        feats = [self.scaler_.transform(r) for r in raw]
        maxima = np.zeros(len(segments))
        for train, test in group_folds(groups, self.cv_splits):
            if failed[train].all():
                maxima[test] = np.inf
                continue
            hmm = self._fit_hmm([feats[i] for i in train], failed[train])
            for i in test:
                maxima[i] = self._scores(hmm, feats[i]).max()
        self.threshold_, self.cv_balanced_accuracy_ = best_threshold(maxima, failed, self.false_alarm_budget)
        self.hmm_ = self._fit_hmm(feats, failed)
        self.skip_ = self.window - 1
        return self

    def score(self, segment: SegmentRecord) -> np.ndarray:
        """Per-frame scores ``(n,)``: ``-log p(x_1..t) / t`` (``-inf`` during the filter's warm-up)."""
        check_is_fitted(self, "hmm_")
        return self._scores(self.hmm_, self.scaler_.transform(self._raw(segment)))


def numeric_params(params: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    """The numeric (and boolean) leaves of nested player parameters, keyed by dotted path."""
    out: dict[str, float] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(numeric_params(value, f"{name}."))
        elif isinstance(value, (bool, int, float)) and np.isfinite(float(value)):
            out[name] = float(value)
    return out


class OracleBaseline(BaseEstimator):
    """Outcome from the hidden player parameters by a random forest (a ceiling, not a detector).

    Without a ``false_alarm_budget`` it predicts failure above 0.5, the class-balanced forest's own
    balanced operating point (estimating that point by grouped inner CV, as the detector must, only
    added the folds' noise: 81.2 % against 83.8 % accuracy on the pour set). With a budget its
    threshold is the detector's: :func:`best_threshold` on grouped inner-CV probabilities, so that
    both rows of the report stand at the same kind of operating point (at 0.5 the ceiling alarmed
    on 13.5 % of the pour set's successes beside a detector held to 10 %).

    Fitted attributes: ``param_names_`` (the numeric parameters used), ``model_``, ``threshold_``.
    """

    def __init__(
        self,
        n_estimators: int = 200,
        random_state: int = 0,
        cv_splits: int = 5,
        false_alarm_budget: float | None = None,
    ) -> None:
        self.n_estimators = n_estimators
        self.random_state = random_state
        self.cv_splits = cv_splits
        self.false_alarm_budget = false_alarm_budget

    def _matrix(self, segments: Sequence[SegmentRecord]) -> np.ndarray:
        rows = [numeric_params(s.player_params) for s in segments]
        return np.array(
            [[row.get(name, 0.0) for name in self.param_names_] for row in rows], dtype=np.float64
        )

    def _forest(self, X: np.ndarray, y: np.ndarray) -> RandomForestClassifier:
        return RandomForestClassifier(
            n_estimators=self.n_estimators, class_weight="balanced", random_state=self.random_state, n_jobs=1
        ).fit(X, y)

    def fit(self, segments: Sequence[SegmentRecord]) -> OracleBaseline:
        check_training_segments(segments)
        check_false_alarm_budget(self.false_alarm_budget)
        names = sorted(set().union(*(numeric_params(s.player_params) for s in segments)))
        if not names:
            raise ValueError("oracle: the episodes' player_params hold no numeric parameters")
        self.param_names_ = names
        X = self._matrix(segments)
        y = np.array([s.failed for s in segments], dtype=np.int64)
        self.threshold_ = 0.5 if self.false_alarm_budget is None else self._budget_threshold(segments, X, y)
        self.model_ = self._forest(X, y)
        return self

    def _budget_threshold(self, segments: Sequence[SegmentRecord], X: np.ndarray, y: np.ndarray) -> float:
        """:func:`best_threshold` under the budget on grouped inner-CV probabilities."""
        groups = np.array([s.group for s in segments], dtype=object)
        proba = np.zeros(len(segments))
        for train, test in group_folds(groups, self.cv_splits):
            if np.unique(y[train]).size < 2:  # a fold of one class: its forest knows one answer
                proba[test] = float(y[train][0])
                continue
            proba[test] = self._forest(X[train], y[train]).predict_proba(X[test])[:, 1]
        return best_threshold(proba, y.astype(bool), self.false_alarm_budget)[0]

    def predict_proba_failure(self, segments: Sequence[SegmentRecord]) -> np.ndarray:
        """Probability of failure ``(n_segments,)``."""
        check_is_fitted(self, "model_")
        return self.model_.predict_proba(self._matrix(segments))[:, 1]

    def predict_failure(self, segments: Sequence[SegmentRecord]) -> np.ndarray:
        """Failure predicted ``(n_segments,)`` bool: probability above ``threshold_``."""
        return self.predict_proba_failure(segments) > self.threshold_

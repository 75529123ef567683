"""Training the task outcome predictor of one segment kind (paper, section IV).

:class:`OutcomePredictor` chains the stages: causal features, standardisation, the left-to-right
HMM on the successes, Viterbi alignment and posteriors of every segment, per-state separability and
the choice of states, the weighted detectors per chosen state, and the online detector's free
parameters chosen by grouped cross-validation:

* ``acc_i``: each detector's weighted accuracy on held-out groups;
* the time anchor (``"end"`` is eq. 8), ``sigma`` (a multiple of the mean expected state duration)
  and the threshold: each segment gets out-of-fold votes (its group's detectors were trained on the
  other groups), eq. 10 turns them into scores, and the combination with the best balanced accuracy
  of "the score ever exceeds the threshold" over the training segments wins.

The scaler, the HMM, the chosen states and the tree's pruning strength are fitted once on the full
training set and shared by the inner folds (they use no held-out labels except the states' choice,
a mild optimism the outer evaluation does not share: :mod:`predictor.evaluation` refits everything
per outer fold).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from predictor.alignment import ANCHORS, LeftRightHMM
from predictor.detectors import (
    DETECTOR_KINDS,
    DetectorParams,
    group_folds,
    make_detector,
    select_ccp_alpha,
    state_training_set,
)
from predictor.fast_trees import fast_evaluator
from predictor.features import segment_features
from predictor.online import VOTES, DetectorSpec, eq10_scores
from predictor.segmentation import SegmentRecord
from predictor.separability import Separability, choose_states, state_separability


def check_training_segments(segments: Sequence[SegmentRecord]) -> None:
    """Raise ``ValueError`` unless ``segments`` hold both classes, one phase, one rate and >= 2 groups."""
    if len(segments) == 0:
        raise ValueError("no training segments: the dataset has no judged segment of this phase")
    n_fail = sum(s.failed for s in segments)
    if n_fail == 0:
        raise ValueError(
            f"no failures in the training data ({len(segments)} successful segments): the detectors "
            "are trained on failure samples; generate or select a dataset with failed episodes"
        )
    if n_fail == len(segments):
        raise ValueError(
            f"no successes in the training data ({n_fail} failed segments): the HMM needs successes"
        )
    phases = {s.phase for s in segments}
    if len(phases) != 1:
        raise ValueError(f"segments of one phase expected, got {sorted(p.value for p in phases)}")
    rates = {s.rate_hz for s in segments}
    if len(rates) != 1:
        raise ValueError(f"segments at one frame rate expected, got {sorted(rates)} Hz")
    groups = {s.group for s in segments}
    if len(groups) < 2:
        raise ValueError(f"grouped cross-validation needs >= 2 groups (player styles), got {sorted(groups)}")


def best_threshold(scores: np.ndarray, failed: np.ndarray) -> tuple[float, float]:
    """The threshold on per-segment maximum scores with the best balanced accuracy of
    ``score > threshold`` predicting failure, and that balanced accuracy.

    Candidates are midpoints between consecutive distinct scores (and just above the largest).
    """
    scores = np.asarray(scores, dtype=np.float64)
    failed = np.asarray(failed, dtype=bool)
    values = np.unique(scores)
    candidates = np.concatenate(
        [(values[:-1] + values[1:]) / 2.0, [values[-1] + max(abs(values[-1]), 1e-12)]]
    )
    pred = scores[None, :] > candidates[:, None]
    tpr = (pred & failed).sum(axis=1) / max(failed.sum(), 1)
    tnr = (~pred & ~failed).sum(axis=1) / max((~failed).sum(), 1)
    bal = 0.5 * (tpr + tnr)
    best = int(np.argmax(bal))
    return float(candidates[best]), float(bal[best])


class OutcomePredictor(BaseEstimator):
    """Task outcome predictor of one phase (see the module docstring).

    Parameters
    ----------
    n_states : HMM states (paper: 5). n_iter, min_covar : Baum-Welch iterations, variance floor.
    window, polyorder : causal Savitzky-Golay filter of the features (frames, degree).
    detector_kinds : detector kinds per chosen state (subset of ``("tree", "nb", "forest")``).
    max_states, min_separability : how many states get detectors, and the separability they need.
    gamma_floor : failure frames with a smaller posterior of the state are left out.
    use_hmm : False gives the baseline without alignment: detectors on all failure frames, no time prior.
    vote : ``"hard"`` (0/1, the paper's) or ``"soft"`` (failure probability) per detector.
    anchors, sigma_factors : the grid for the time prior (sigma = factor x mean state duration).
    cv_splits : grouped folds for every inner choice. frame_stride : keep every n-th training frame.
    tree_min_leaf_fraction, forest_n_estimators, forest_max_depth : detector sizes.
    random_state : seed of the forests.

    Fitted attributes end in ``_``: ``scaler_``, ``hmm_``, ``separability_``, ``states_``,
    ``detectors_`` (list of ``(state, kind, estimator)``), ``acc_``, ``anchor_``, ``sigma_`` (frames),
    ``mu_`` (frames), ``threshold_``, ``cv_grid_``, ``cv_balanced_accuracy_``, ``train_ids_``,
    ``phase_``, ``rate_hz_``.
    """

    def __init__(
        self,
        n_states: int = 5,
        n_iter: int = 25,
        min_covar: float = 1e-3,
        window: int = 9,
        polyorder: int = 2,
        detector_kinds: tuple[str, ...] = DETECTOR_KINDS,
        max_states: int = 3,
        min_separability: float = 0.3,
        gamma_floor: float = 1e-3,
        use_hmm: bool = True,
        vote: str = "hard",
        anchors: tuple[str, ...] = ANCHORS,
        sigma_factors: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0),
        cv_splits: int = 5,
        frame_stride: int = 1,
        tree_min_leaf_fraction: float = 0.002,
        forest_n_estimators: int = 12,
        forest_max_depth: int = 10,
        random_state: int = 0,
    ) -> None:
        self.n_states = n_states
        self.n_iter = n_iter
        self.min_covar = min_covar
        self.window = window
        self.polyorder = polyorder
        self.detector_kinds = detector_kinds
        self.max_states = max_states
        self.min_separability = min_separability
        self.gamma_floor = gamma_floor
        self.use_hmm = use_hmm
        self.vote = vote
        self.anchors = anchors
        self.sigma_factors = sigma_factors
        self.cv_splits = cv_splits
        self.frame_stride = frame_stride
        self.tree_min_leaf_fraction = tree_min_leaf_fraction
        self.forest_n_estimators = forest_n_estimators
        self.forest_max_depth = forest_max_depth
        self.random_state = random_state

    # --- validation -------------------------------------------------------------------------------

    def _check_params(self) -> None:
        kinds = tuple(self.detector_kinds)
        if not kinds or any(k not in DETECTOR_KINDS for k in kinds) or len(set(kinds)) != len(kinds):
            raise ValueError(
                f"detector_kinds: a non-empty subset of {DETECTOR_KINDS}, got {self.detector_kinds!r}"
            )
        if self.vote not in VOTES:
            raise ValueError(f"vote: must be one of {VOTES}, got {self.vote!r}")
        if not self.anchors or any(a not in ANCHORS for a in self.anchors):
            raise ValueError(f"anchors: a non-empty subset of {ANCHORS}, got {self.anchors!r}")
        if not self.sigma_factors or any(not f > 0 for f in self.sigma_factors):
            raise ValueError(f"sigma_factors: positive numbers expected, got {self.sigma_factors!r}")
        if self.cv_splits < 2:
            raise ValueError(f"cv_splits: must be >= 2, got {self.cv_splits!r}")
        if not 0.0 <= self.gamma_floor < 1.0:
            raise ValueError(f"gamma_floor: must be in [0, 1), got {self.gamma_floor!r}")

    # --- features ---------------------------------------------------------------------------------

    def _raw_features(self, segment: SegmentRecord) -> np.ndarray:
        if segment.n_frames < self.window:
            raise ValueError(
                f"episode {segment.episode_id}: its {segment.phase.value} segment has {segment.n_frames} "
                f"frames, fewer than the feature window ({self.window})"
            )
        return segment_features(segment.pos, segment.euler, segment.rate_hz, self.window, self.polyorder)

    def features(self, segment: SegmentRecord) -> np.ndarray:
        """Standardised features ``(n, 18)`` of one segment."""
        check_is_fitted(self, "scaler_")
        return self.scaler_.transform(self._raw_features(segment))

    # --- fit --------------------------------------------------------------------------------------

    def fit(self, segments: Sequence[SegmentRecord]) -> OutcomePredictor:
        """Train on labelled segments of one phase (see the module docstring)."""
        self._check_params()
        check_training_segments(segments)
        failed = np.array([s.failed for s in segments])
        groups = np.array([s.group for s in segments], dtype=object)
        raw = [self._raw_features(s) for s in segments]
        self.scaler_ = StandardScaler().fit(np.concatenate(raw))
        feats = [self.scaler_.transform(r) for r in raw]
        self.phase_ = segments[0].phase.value
        self.rate_hz_ = segments[0].rate_hz
        self.train_ids_ = [s.episode_id for s in segments]

        if self.use_hmm:
            ok = [f for f, bad in zip(feats, failed, strict=True) if not bad]
            self.hmm_ = LeftRightHMM(self.n_states, self.n_iter, min_covar=self.min_covar).fit(
                np.concatenate(ok), np.array([f.shape[0] for f in ok])
            )
            gammas = [self.hmm_.posteriors(f) for f in feats]
            paths = [self.hmm_.align(f) for f in feats]
            self.separability_: Separability | None = state_separability(feats, paths, failed, self.n_states)
            self.states_: tuple[int | None, ...] = choose_states(
                self.separability_.scores, self.max_states, self.min_separability
            )
        else:
            self.hmm_, self.separability_, gammas, self.states_ = None, None, None, (None,)

        params = DetectorParams(
            tree_min_leaf_fraction=self.tree_min_leaf_fraction,
            forest_n_estimators=self.forest_n_estimators,
            forest_max_depth=self.forest_max_depth,
            random_state=self.random_state,
        )
        seg_folds = group_folds(groups, self.cv_splits)
        units = []  # (state, kind, unfitted estimator, training set)
        for state in self.states_:
            data = state_training_set(
                feats, gammas, failed, groups, state, self.gamma_floor, self.frame_stride
            )
            frame_folds = [
                (np.flatnonzero(np.isin(data.segment, tr)), np.flatnonzero(np.isin(data.segment, te)))
                for tr, te in seg_folds
            ]
            for kind in self.detector_kinds:
                alpha = select_ccp_alpha(data, params, frame_folds) if kind == "tree" else 0.0
                units.append((state, kind, make_detector(kind, params, alpha), data, frame_folds))

        n_det = len(units)
        oof_votes = [np.zeros((f.shape[0], n_det)) for f in feats]
        right, total = np.zeros(n_det), np.zeros(n_det)
        for fold, (_, test_segs) in enumerate(seg_folds):
            for j, (_, _, est, data, frame_folds) in enumerate(units):
                train_idx, test_idx = frame_folds[fold]
                if len(np.unique(data.y[train_idx])) < 2:
                    continue
                fitted = clone(est).fit(data.X[train_idx], data.y[train_idx], sample_weight=data.w[train_idx])
                pred = fitted.predict(data.X[test_idx])
                w = data.w[test_idx]
                right[j] += w[pred == data.y[test_idx]].sum()
                total[j] += w.sum()
                for i in test_segs:
                    oof_votes[i][:, j] = self._votes_of(fitted, feats[i])
        with np.errstate(invalid="ignore"):
            acc = np.where(total > 0, right / np.maximum(total, 1e-300), 0.5)
        self.acc_ = np.maximum(acc, 1e-3)
        self.detectors_ = [
            (state, kind, clone(est).fit(data.X, data.y, sample_weight=data.w))
            for state, kind, est, data, _ in units
        ]
        self._choose_time_prior(oof_votes, failed)
        return self

    def _votes_of(self, estimator, X: np.ndarray) -> np.ndarray:
        if self.vote == "hard":
            return estimator.predict(X).astype(np.float64)
        return estimator.predict_proba(X)[:, 1]

    def _choose_time_prior(self, oof_votes: list[np.ndarray], failed: np.ndarray) -> None:
        grid = []
        if self.hmm_ is None:
            candidates = [(None, 1.0)]
        else:
            durations = self.hmm_.expected_durations_[:-1]
            base = float(np.mean(durations))
            candidates = [(a, f * base) for a in self.anchors for f in self.sigma_factors]
        best = None
        for anchor, sigma in candidates:
            mu = self._mu_for(anchor)
            maxima = np.array(
                [eq10_scores(v, self.acc_, mu, sigma, self.hmm_ is not None).max() for v in oof_votes]
            )
            th, bal = best_threshold(maxima, failed)
            grid.append({"anchor": anchor, "sigma": sigma, "threshold": th, "balanced_accuracy": bal})
            if best is None or bal > best[3]:
                best = (anchor, sigma, th, bal)
        self.cv_grid_ = grid
        self.anchor_, self.sigma_, self.threshold_, self.cv_balanced_accuracy_ = best
        self.mu_ = self._mu_for(self.anchor_)

    def _mu_for(self, anchor: str | None) -> np.ndarray:
        if self.hmm_ is None or anchor is None:
            return np.zeros(len(self.detector_kinds))
        times = self.hmm_.anchors(anchor)
        return np.array([times[state] for state in self.states_ for _ in self.detector_kinds])

    # --- prediction -------------------------------------------------------------------------------

    def frame_votes(self, X: np.ndarray) -> np.ndarray:
        """Votes ``c_i(t)`` ``(n, N)`` of every detector on standardised features ``X`` (n, 18), by sklearn."""
        check_is_fitted(self, "detectors_")
        return np.column_stack([self._votes_of(est, X) for _, _, est in self.detectors_])

    def score(self, segment: SegmentRecord) -> np.ndarray:
        """Eq. 10's scores ``(n,)`` of a whole segment, computed offline (equal to the online detector's)."""
        votes = self.frame_votes(self.features(segment))
        return eq10_scores(votes, self.acc_, self.mu_, self.sigma_, self.hmm_ is not None)

    def to_spec(self, card: dict | None = None) -> DetectorSpec:
        """The servable detector: fast evaluators of the fitted detectors and the eq. 10 parameters."""
        check_is_fitted(self, "detectors_")
        return DetectorSpec(
            phase=self.phase_,
            rate_hz=self.rate_hz_,
            window=self.window,
            polyorder=self.polyorder,
            mean=self.scaler_.mean_.copy(),
            scale=self.scaler_.scale_.copy(),
            evaluators=[fast_evaluator(est) for _, _, est in self.detectors_],
            kinds=[kind for _, kind, _ in self.detectors_],
            states=[-1 if state is None else int(state) for state, _, _ in self.detectors_],
            acc=self.acc_.copy(),
            mu=self.mu_.copy(),
            sigma=float(self.sigma_),
            threshold=float(self.threshold_),
            vote=self.vote,
            time_prior=self.hmm_ is not None,
            card=dict(card or {}),
        )

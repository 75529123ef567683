"""Training the task outcome predictor of one segment kind (paper, section IV).

:class:`OutcomePredictor` chains the stages: causal features, standardisation, the left-to-right
HMM on the successes, Viterbi alignment and posteriors of every segment, per-state separability,
weighted detectors per candidate state, and the online detector's free parameters chosen by grouped
cross-validation:

* ``acc_i``: each detector's class-balanced weighted accuracy on held-out groups;
* the states, the time anchor (``"end"`` is eq. 8), ``sigma`` (a multiple of the mean expected state
  duration) and the threshold: each segment gets out-of-fold votes (its group's detectors were
  trained on the other groups), eq. 10 turns them into scores, and each combination is scored on
  the segments' maximum scores (``selection``): by default by the balanced accuracy of "the score
  ever exceeds the threshold" at its best threshold, or (``"auc"``) by their ROC AUC, failure
  against success. The best combination wins, with its best threshold. The candidate states are
  the non-absorbing ones whose separability reaches ``min_separability`` (the automatic Fig. 4
  look); the paper then picks "early states with high scattering" by eye, here every set of at
  most ``max_states`` candidates is scored by what the detector is for.

  Why the AUC is offered: the balanced accuracy at each combination's own best threshold is a
  maximum over thresholds fitted to the same few hundred segments, so among a grid of some hundred
  combinations it favours the luckiest one (at times one narrow state with a small sigma), and
  which one wins changes with the forests' seed. The AUC scores the whole ranking, without a
  threshold, and varies less with the seed; on the flip it did not do better, so it is an option.

With ``onset_window`` the candidates get one more, the *onset window*: the frames around each
segment's onset event (:data:`predictor.segmentation.ONSET_EVENTS`, the pour's start), a hard window
standing for a state's posterior. Its detectors learn the failures' frames in the window against all
success frames, weighted as a state's are, and vote in eq. 10 at the mean time of the training
segments' windows. The HMM's states are where the left-to-right model puts its boundaries, not
where the outcome is decided: a pour's spill follows the pour's start within a fraction of a second,
wherever the start falls in the state that holds it (``benchmarks/pour_onset.py``).

Failed segments teach the separability and the detectors only their frames before the failure event
(``learn_until_failure``), so the detectors learn what precedes a failure rather than what it looks
like once it happened. The scaler, the HMM, the candidate states and the tree's pruning strength are
fitted once on the full training set and shared by the inner folds (a mild optimism the outer
evaluation does not share: :mod:`predictor.evaluation` refits everything per outer fold).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.metrics import roc_auc_score
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from predictor.alignment import ANCHORS, LeftRightHMM
from predictor.detectors import (
    DEFAULT_DETECTOR_KINDS,
    DetectorParams,
    check_detector_kinds,
    group_folds,
    make_detector,
    select_ccp_alpha,
    state_training_set,
)
from predictor.fast_trees import fast_evaluator
from predictor.features import segment_features, with_elapsed_time
from predictor.online import NO_STATE, ONSET_STATE, VOTES, DetectorSpec, eq10_scores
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


ONSET = "onset"
"""The onset window's name among the chosen states (``states_``, ``cv_grid_``, the model card)."""

State = int | str | None
"""A detector's state: an HMM state (0-based), :data:`ONSET`, or None (the no-alignment baseline)."""


def state_name(state: State) -> str:
    """How reports print a state: 1-based like the paper, ``onset``, or ``-`` for none."""
    if state is None:
        return "-"
    return ONSET if state == ONSET else str(int(state) + 1)


def state_key(state: State) -> int | str | None:
    """A state as JSON data: the 0-based HMM state, ``"onset"`` or None."""
    return state if state is None or state == ONSET else int(state)


def spec_state(state: State) -> int:
    """A state as the served detector's integer (:class:`predictor.online.DetectorSpec`)."""
    if state is None:
        return NO_STATE
    return ONSET_STATE if state == ONSET else int(state)


def onset_membership(n_frames: int, onset_frame: int | None, window: tuple[int, int]) -> np.ndarray:
    """The onset window as a state's posterior ``(n_frames, 1)``: 1 on the frames ``onset_frame +
    window[0] .. onset_frame + window[1]`` (inclusive, clipped to the segment), 0 elsewhere and
    everywhere when the segment has no onset."""
    member = np.zeros((n_frames, 1))
    if onset_frame is not None:
        member[max(0, onset_frame + window[0]) : max(0, onset_frame + window[1] + 1), 0] = 1.0
    return member


SELECTIONS = ("balanced_accuracy", "auc")
"""How the inner CV ranks the combinations of states, anchor and sigma (see the module docstring)."""


def check_false_alarm_budget(budget: float | None) -> None:
    """A ``false_alarm_budget`` is None or a rate in [0, 1]."""
    if budget is not None and not 0.0 <= budget <= 1.0:
        raise ValueError(f"false_alarm_budget: a rate in [0, 1] or None, got {budget!r}")


def best_threshold(
    scores: np.ndarray, failed: np.ndarray, false_alarm_budget: float | None = None
) -> tuple[float, float]:
    """The threshold on per-segment maximum scores for ``score > threshold`` predicting failure,
    and its balanced accuracy.

    Without a budget: the threshold with the best balanced accuracy. With ``false_alarm_budget`` (a
    rate in [0, 1]): the Neyman-Pearson operating point, the threshold that catches the most
    failures among those that alarm on at most that fraction of the successes (of those, the one
    with the fewest false alarms): the budget a game can afford is spent on catching failures, as a
    live alert on a flip that is going well costs the player more than a missed one.
    Candidates are midpoints between consecutive distinct scores (and just above the largest,
    which never alarms and so always meets the budget).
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
    if false_alarm_budget is None:
        best = int(np.argmax(bal))
    else:
        caught = np.where(1.0 - tnr <= false_alarm_budget + 1e-12, tpr, -1.0)
        most = np.flatnonzero(caught == caught.max())
        best = int(most[np.argmax(tnr[most])])
    return float(candidates[best]), float(bal[best])


class OutcomePredictor(BaseEstimator):
    """Task outcome predictor of one phase (see the module docstring).

    Parameters
    ----------
    n_states : HMM states (paper: 5). n_iter, min_covar : Baum-Welch iterations, variance floor.
    window, polyorder : causal Savitzky-Golay filter of the features (frames, degree).
    detector_kinds : detector kinds per chosen state, a subset of
        :data:`~predictor.detectors.DETECTOR_KINDS` (default ``("tree", "nb", "forest")``; ``"j48"``
        is Weka's J48 and needs Java to train).
    max_states, min_separability : at most how many HMM states get detectors, and the separability a
        state needs to be a candidate (the set is chosen by inner grouped CV). The onset window
        comes on top; ``max_states=0`` with an ``onset_window`` leaves it alone.
    gamma_floor : failure frames with a smaller posterior of the state are left out.
    use_hmm : False gives the baseline without alignment: detectors on all failure frames, no time prior.
    selection : how the inner CV ranks the combinations of states, anchor and sigma:
        ``"balanced_accuracy"`` (at each combination's best threshold) or ``"auc"`` (the ROC AUC of
        the segments' maximum scores); see the module docstring. Either way the threshold is the
        chosen combination's best balanced accuracy's.
    elapsed_time : a 19th feature, the seconds since the segment's first frame
        (:func:`predictor.features.with_elapsed_time`), for the HMM and the detectors alike.
    false_alarm_budget : the states, anchor and sigma are chosen as without a bound; the threshold is
        then the one that catches the most failures in inner CV among those that alarm on at most
        this fraction of the successes (:func:`best_threshold`; None: no bound, the best balanced
        accuracy). Choosing the structure under the bound would favour models that merely score the
        successes low, not those that rank failures above them.
    onset_window : ``(start, end)`` s relative to the onset event, or None: the onset window becomes
        one more candidate state (see the module docstring). Needs the HMM; segments without an
        onset event teach it only their success frames.
    vote : ``"hard"`` (0/1, the paper's) or ``"soft"`` (failure probability) per detector.
    time_prior : eq. 9's Gaussian time weight around each state's expected time (the paper's). False
        replaces it by 1, the limit of a wide sigma: the chosen states' detectors then vote with their
        accuracy weights at every frame, while the HMM still aligns the training segments and weights
        each state's training frames by gamma. The evaluation's ``no_time_prior`` row measures what
        the prior adds (:func:`predictor.evaluation.cross_validate`).
    anchors, sigma_factors : the grid for the time prior (sigma = factor x mean state duration).
    cv_splits : grouped folds for every inner choice. frame_stride : keep every n-th training frame.
    tree_min_leaf_fraction, forest_n_estimators, forest_max_depth : detector sizes.
    random_state : seed of the forests.
    learn_until_failure : failed segments teach the separability and the detectors only their frames
        before the failure event (``SegmentRecord.failure_frame``: the pancake leaving the griddle).
        The frames after it show the failure's consequence, not its cause: detectors trained on them
        fire once the failure is visible, after the fact, and the states after the event look
        separable for the same reason. Successes always contribute every frame.

    Fitted attributes end in ``_``: ``scaler_``, ``hmm_``, ``separability_``, ``states_`` (chosen:
    0-based HMM states, :data:`ONSET`, or None without the HMM), ``onset_time_`` (frames, the onset
    window's mean time ``t``; NaN without ``onset_window``), ``detectors_`` (list of ``(state, kind,
    estimator)``), ``acc_``, ``anchor_``, ``sigma_`` (frames),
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
        detector_kinds: tuple[str, ...] = DEFAULT_DETECTOR_KINDS,
        max_states: int = 3,
        min_separability: float = 0.1,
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
        learn_until_failure: bool = True,
        false_alarm_budget: float | None = None,
        selection: str = "balanced_accuracy",
        elapsed_time: bool = False,
        time_prior: bool = True,
        onset_window: tuple[float, float] | None = None,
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
        self.learn_until_failure = learn_until_failure
        self.false_alarm_budget = false_alarm_budget
        self.selection = selection
        self.elapsed_time = elapsed_time
        self.time_prior = time_prior
        self.onset_window = onset_window

    # --- validation -------------------------------------------------------------------------------

    def _check_params(self) -> None:
        check_detector_kinds(self.detector_kinds)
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
        check_false_alarm_budget(self.false_alarm_budget)
        if self.selection not in SELECTIONS:
            raise ValueError(f"selection: must be one of {SELECTIONS}, got {self.selection!r}")
        if not isinstance(self.max_states, int) or self.max_states < int(
            self.use_hmm and self.onset_window is None
        ):
            raise ValueError(
                f"max_states: an integer >= 1 (>= 0 with an onset_window), got {self.max_states!r}"
            )
        if self.onset_window is not None:
            window = tuple(self.onset_window)
            if len(window) != 2 or not all(np.isfinite(window)) or window[0] > window[1]:
                raise ValueError(f"onset_window: (start, end) s with start <= end, got {self.onset_window!r}")
            if not self.use_hmm:
                raise ValueError("onset_window: a candidate beside the HMM's states; needs use_hmm")

    # --- features ---------------------------------------------------------------------------------

    def _raw_features(self, segment: SegmentRecord) -> np.ndarray:
        if segment.n_frames < self.window:
            raise ValueError(
                f"episode {segment.episode_id}: its {segment.phase.value} segment has {segment.n_frames} "
                f"frames, fewer than the feature window ({self.window})"
            )
        raw = segment_features(segment.pos, segment.euler, segment.rate_hz, self.window, self.polyorder)
        return with_elapsed_time(raw, segment.rate_hz) if self.elapsed_time else raw

    def _learning_frames(self, segment: SegmentRecord) -> int:
        """How many of the segment's first frames the separability and the detectors learn from."""
        if self.learn_until_failure and segment.failed and segment.failure_frame is not None:
            return max(0, min(segment.n_frames, segment.failure_frame))
        return segment.n_frames

    def features(self, segment: SegmentRecord) -> np.ndarray:
        """Standardised features ``(n, 18)`` of one segment (``(n, 19)`` with ``elapsed_time``)."""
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
        cut = [self._learning_frames(s) for s in segments]
        learn = [f[:c] for f, c in zip(feats, cut, strict=True)]

        if self.use_hmm:
            ok = [f for f, bad in zip(feats, failed, strict=True) if not bad]
            self.hmm_ = LeftRightHMM(self.n_states, self.n_iter, min_covar=self.min_covar).fit(
                np.concatenate(ok), np.array([f.shape[0] for f in ok])
            )
            # Alignment and posteriors see the whole segment; learning sees only its causal part.
            gammas = [g[:c] for g, c in zip((self.hmm_.posteriors(f) for f in feats), cut, strict=True)]
            paths = [p[:c] for p, c in zip((self.hmm_.align(f) for f in feats), cut, strict=True)]
            self.separability_: Separability | None = state_separability(learn, paths, failed, self.n_states)
            candidates: tuple[int | None, ...] = choose_states(
                self.separability_.scores, self.n_states - 1, self.min_separability
            )
        else:
            self.hmm_, self.separability_, gammas, candidates = None, None, None, (None,)

        self.onset_time_ = float("nan")
        sources: list[tuple[State, list[np.ndarray] | None, int | None, float]] = [
            (state, gammas, state, self.gamma_floor)
            for state in candidates
            if self.max_states > 0 or self.hmm_ is None  # no HMM: its one candidate, no state
        ]  # (state, its posteriors per segment, their column, the floor of a failure frame's weight)
        if self.onset_window is not None:
            window = (
                round(self.onset_window[0] * self.rate_hz_),
                round(self.onset_window[1] * self.rate_hz_),
            )
            members = [
                onset_membership(s.n_frames, s.onset_frame, window)[:c]
                for s, c in zip(segments, cut, strict=True)
            ]
            onsets = [s.onset_frame for s in segments if s.onset_frame is not None]
            if not onsets:
                raise ValueError("onset_window: no training segment holds its phase's onset event")
            # t counts frames from 1 (eq. 10): the window's mean time over the training segments
            self.onset_time_ = float(np.mean(onsets)) + 1.0 + 0.5 * (window[0] + window[1])
            sources.append((ONSET, members, 0, 0.5))

        params = DetectorParams(
            tree_min_leaf_fraction=self.tree_min_leaf_fraction,
            forest_n_estimators=self.forest_n_estimators,
            forest_max_depth=self.forest_max_depth,
            random_state=self.random_state,
        )
        seg_folds = group_folds(groups, self.cv_splits)
        units = []  # (state, kind, unfitted estimator, training set, frame folds)
        for state, weights, column, floor in sources:
            try:
                data = state_training_set(learn, weights, failed, groups, column, floor, self.frame_stride)
            except ValueError as err:
                if state != ONSET:
                    raise
                raise ValueError(f"onset_window {self.onset_window!r} s: {err}") from None
            frame_folds = [
                (np.flatnonzero(np.isin(data.segment, tr)), np.flatnonzero(np.isin(data.segment, te)))
                for tr, te in seg_folds
            ]
            for kind in self.detector_kinds:
                alpha = select_ccp_alpha(data, params, frame_folds) if kind == "tree" else 0.0
                units.append((state, kind, make_detector(kind, params, alpha), data, frame_folds))

        n_det = len(units)
        oof_votes = [np.zeros((f.shape[0], n_det)) for f in feats]
        right, total = np.zeros((n_det, 2)), np.zeros((n_det, 2))
        for fold, (_, test_segs) in enumerate(seg_folds):
            for j, (_, _, est, data, frame_folds) in enumerate(units):
                train_idx, test_idx = frame_folds[fold]
                if len(np.unique(data.y[train_idx])) < 2:
                    continue
                fitted = clone(est).fit(data.X[train_idx], data.y[train_idx], sample_weight=data.w[train_idx])
                hit = fitted.predict(data.X[test_idx]) == data.y[test_idx]
                w, y = data.w[test_idx], data.y[test_idx]
                for label in (0, 1):
                    right[j, label] += w[hit & (y == label)].sum()
                    total[j, label] += w[y == label].sum()
                for i in test_segs:
                    oof_votes[i][:, j] = self._votes_of(fitted, feats[i])
        # acc_i: the detector's class-balanced accuracy on held-out groups (a class no held-out
        # group showed counts as chance), so the many success frames do not hide missed failures.
        with np.errstate(invalid="ignore", divide="ignore"):
            per_class = np.where(total > 0, right / np.maximum(total, 1e-300), 0.5)
        acc = np.maximum(per_class.mean(axis=1), 1e-3)
        chosen = self._choose_time_prior(oof_votes, failed, [u[0] for u in units], acc)
        self.states_ = tuple(dict.fromkeys(units[j][0] for j in chosen))
        self.acc_ = acc[chosen]
        self.detectors_ = [
            (state, kind, clone(est).fit(data.X, data.y, sample_weight=data.w))
            for state, kind, est, data, _ in (units[j] for j in chosen)
        ]
        self.mu_ = self._mu_for(self.anchor_)
        return self

    def _votes_of(self, estimator, X: np.ndarray) -> np.ndarray:
        if self.vote == "hard":
            return estimator.predict(X).astype(np.float64)
        return estimator.predict_proba(X)[:, 1]

    def _state_subsets(self, unit_states: list[State]) -> list[tuple[State, ...]]:
        """The candidate state sets: every set of at most ``max_states`` candidate HMM states, each
        also with the onset window when it is a candidate; non-empty. Those without it come first,
        so that ties go to the paper's detectors."""
        states = list(dict.fromkeys(unit_states))
        if self.hmm_ is None:
            return [tuple(states)]
        hmm_states = [s for s in states if s != ONSET]
        combos = [
            combo
            for size in range(min(self.max_states, len(hmm_states)) + 1)
            for combo in itertools.combinations(hmm_states, size)
        ]
        with_onset = [(*combo, ONSET) for combo in combos] if ONSET in states else []
        return [combo for combo in combos if combo] + with_onset

    def _choose_time_prior(
        self,
        oof_votes: list[np.ndarray],
        failed: np.ndarray,
        unit_states: list[State],
        acc: np.ndarray,
    ) -> np.ndarray:
        """Choose the states, anchor and sigma with the best inner-CV ``selection`` score of eq. 10
        on the out-of-fold votes, and the chosen one's threshold; returns the indices of the chosen
        detectors (units).

        The first best wins: smaller state sets and the grid's earlier entries on ties. A
        ``false_alarm_budget`` bounds only the chosen configuration's threshold (see the class)."""
        grid = []
        if not self.weighs_time():
            priors = [(None, 1.0)]
        else:
            base = float(np.mean(self.hmm_.expected_durations_[:-1]))
            priors = [(a, f * base) for a in self.anchors for f in self.sigma_factors]
        best = None
        for subset in self._state_subsets(unit_states):
            cols = np.array([j for j, s in enumerate(unit_states) if s in subset])
            for anchor, sigma in priors:
                mu = self._anchor_times(anchor, [unit_states[j] for j in cols])
                maxima = np.array(
                    [
                        eq10_scores(v[:, cols], acc[cols], mu, sigma, self.weighs_time()).max()
                        for v in oof_votes
                    ]
                )
                th, bal = best_threshold(maxima, failed)
                auc = float(roc_auc_score(failed, maxima))
                grid.append(
                    {
                        "states": [state_key(s) for s in subset],
                        "anchor": anchor,
                        "sigma": sigma,
                        "threshold": th,
                        "balanced_accuracy": bal,
                        "roc_auc": auc,
                    }
                )
                rank = auc if self.selection == "auc" else bal
                if best is None or rank > best[6]:
                    best = (cols, anchor, sigma, th, bal, maxima, rank)
        self.cv_grid_ = grid
        cols, self.anchor_, self.sigma_, self.threshold_, self.cv_balanced_accuracy_, maxima, _ = best
        if self.false_alarm_budget is not None:
            self.threshold_, self.cv_balanced_accuracy_ = best_threshold(
                maxima, failed, self.false_alarm_budget
            )
        return cols

    def weighs_time(self) -> bool:
        """Whether eq. 10 weighs the votes by the time prior: only with the HMM and ``time_prior``."""
        return self.hmm_ is not None and bool(self.time_prior)

    def _anchor_times(self, anchor: str | None, states: Sequence[State]) -> np.ndarray:
        """Each state's mean time ``t`` (frames) under ``anchor``; the onset window's has one time."""
        if self.hmm_ is None or anchor is None:
            return np.zeros(len(states))
        times = self.hmm_.anchors(anchor)
        return np.array([self.onset_time_ if state == ONSET else times[state] for state in states])

    def _mu_for(self, anchor: str | None) -> np.ndarray:
        return self._anchor_times(anchor, [state for state, _, _ in self.detectors_])

    # --- prediction -------------------------------------------------------------------------------

    def frame_votes(self, X: np.ndarray) -> np.ndarray:
        """Votes ``c_i(t)`` ``(n, N)`` of every detector on standardised features ``X`` (n, 18), by sklearn."""
        check_is_fitted(self, "detectors_")
        return np.column_stack([self._votes_of(est, X) for _, _, est in self.detectors_])

    def score(self, segment: SegmentRecord) -> np.ndarray:
        """Eq. 10's scores ``(n,)`` of a whole segment, computed offline (equal to the online detector's)."""
        votes = self.frame_votes(self.features(segment))
        return eq10_scores(votes, self.acc_, self.mu_, self.sigma_, self.weighs_time())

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
            states=[spec_state(state) for state, _, _ in self.detectors_],
            acc=self.acc_.copy(),
            mu=self.mu_.copy(),
            sigma=float(self.sigma_),
            threshold=float(self.threshold_),
            vote=self.vote,
            time_prior=self.weighs_time(),
            elapsed_time=bool(self.elapsed_time),
            card=dict(card or {}),
        )

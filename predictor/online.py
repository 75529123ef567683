"""The online failure detector of eq. 7-10 (paper, section IV-B).

Given detectors ``c_1 .. c_N`` trained on states ``s_1 .. s_N`` with grouped-CV accuracies
``acc_i``, the score at frame count ``t`` (``t = 1`` at the segment's first frame) is eq. 10::

    score(t) = sum_i acc_i * c_i(t) * N(t | mu_i, sigma^2) / sum_i acc_i

with ``N`` the normal density (per frame, so the score is in 1/frames like the paper's threshold),
``mu_i`` the expected time of state ``s_i`` (:meth:`predictor.alignment.LeftRightHMM.anchors`;
eq. 8's ``E_upto(s_i)`` is the ``"end"`` anchor, the expected frame count at which state ``s_i``
is left) and ``sigma`` in frames. ``c_i(t)`` is the detector's vote: 1 if it classifies the frame as
failure (``p > 0.5``, sklearn's ``predict``), else 0 (``vote="hard"``, the paper's) or its failure
probability (``vote="soft"``). A failure is signalled at the first frame whose score exceeds the
threshold. Without the time prior (a baseline) the normal density is replaced by 1.

:class:`DetectorSpec` is the immutable, shareable trained detector (plain arrays and fast
evaluators); :class:`OnlineDetector` is one live segment's state: one frame in, one score out,
derivatives computed on the fly by :class:`predictor.features.CausalFeatureFilter`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from predictor.fast_trees import FastForest, FastGaussianNB, GaussianNBGroup
from predictor.features import N_FEATURES, CausalFeatureFilter

VOTES = ("hard", "soft")

NO_STATE = -1
"""A served detector's state when it has none (the no-alignment baseline)."""
ONSET_STATE = -2
"""A served detector's state when it was trained on the onset window
(:class:`predictor.training.OutcomePredictor`'s ``onset_window``)."""


def time_weights(
    n_frames: int, mu: np.ndarray, sigma: float, acc: np.ndarray, time_prior: bool = True
) -> np.ndarray:
    """Per-frame weights ``acc_i N(t | mu_i, sigma^2) / sum_i acc_i`` for ``t = 1 .. n_frames``.

    Shape ``(n_frames, N)``; with ``time_prior=False`` the density is replaced by 1.
    """
    acc = np.asarray(acc, dtype=np.float64)
    mu = np.asarray(mu, dtype=np.float64)
    norm = acc / acc.sum()
    if not time_prior:
        return np.tile(norm, (n_frames, 1))
    t = np.arange(1, n_frames + 1, dtype=np.float64)[:, None]
    density = np.exp(-0.5 * ((t - mu[None, :]) / sigma) ** 2) / (sigma * math.sqrt(2.0 * math.pi))
    return density * norm[None, :]


def eq10_scores(
    votes: np.ndarray, acc: np.ndarray, mu: np.ndarray, sigma: float, time_prior: bool = True
) -> np.ndarray:
    """Eq. 10's score ``(n_frames,)`` from the votes ``c_i(t)`` ``(n_frames, N)`` of a whole segment."""
    votes = np.asarray(votes, dtype=np.float64)
    return (votes * time_weights(votes.shape[0], mu, sigma, acc, time_prior)).sum(axis=1)


def first_trigger(scores: np.ndarray, threshold: float) -> int | None:
    """Index of the first frame with ``score > threshold``, or None."""
    above = np.flatnonzero(np.asarray(scores) > threshold)
    return int(above[0]) if above.size else None


def _check_spec(spec: DetectorSpec) -> None:
    n = len(spec.evaluators)
    if n < 1:
        raise ValueError("a detector needs at least one frame classifier")
    for name in ("acc", "mu"):
        arr = np.asarray(getattr(spec, name))
        if arr.shape != (n,):
            raise ValueError(f"{name}: expected one value per classifier, shape ({n},), got {arr.shape}")
    if not (np.asarray(spec.acc) > 0).all():
        raise ValueError(f"acc: accuracies must be > 0, got {np.asarray(spec.acc).tolist()}")
    if spec.time_prior and not np.isfinite(spec.mu).all():
        raise ValueError(f"mu: expected finite state times (frames), got {np.asarray(spec.mu).tolist()}")
    if not (spec.sigma > 0 and math.isfinite(spec.sigma)):
        raise ValueError(f"sigma: must be a positive number of frames, got {spec.sigma!r}")
    if spec.vote not in VOTES:
        raise ValueError(f"vote: must be one of {VOTES}, got {spec.vote!r}")
    n_features = N_FEATURES + int(spec.elapsed_time)
    for name in ("mean", "scale"):
        if np.asarray(getattr(spec, name)).shape != (n_features,):
            raise ValueError(f"{name}: expected shape ({n_features},)")


@dataclass(frozen=True)
class DetectorSpec:
    """A trained detector, ready to serve: what :mod:`predictor.persistence` saves and loads.

    ``mean``/``scale`` ``(18,)`` standardise the features (``(19,)`` with ``elapsed_time``: the
    seconds since the segment's first frame appended, :func:`predictor.features.with_elapsed_time`);
    ``evaluators`` are the frame classifiers with their ``kinds`` and ``states`` (0-based HMM
    states, :data:`ONSET_STATE` or :data:`NO_STATE`: for reports, the score does not read them);
    ``acc`` ``(N,)`` their accuracies; ``mu`` ``(N,)`` frames and ``sigma`` frames the time prior;
    ``threshold`` in the score's units (1/frames with the prior).
    """

    phase: str
    rate_hz: float
    window: int
    polyorder: int
    mean: np.ndarray
    scale: np.ndarray
    evaluators: Sequence[FastForest | FastGaussianNB]
    kinds: Sequence[str]
    states: Sequence[int]
    acc: np.ndarray
    mu: np.ndarray
    sigma: float
    threshold: float
    vote: str = "hard"
    time_prior: bool = True
    card: dict = field(default_factory=dict)
    elapsed_time: bool = False

    def __post_init__(self) -> None:
        _check_spec(self)

    def new_session(self) -> OnlineDetector:
        """A fresh online detector for one live segment."""
        return OnlineDetector(self)

    def score_segment(self, pos: np.ndarray, euler: np.ndarray) -> np.ndarray:
        """Scores ``(n,)`` of a whole segment, frame by frame through :class:`OnlineDetector`."""
        detector = self.new_session()
        return np.array(
            [detector.push(p, e) for p, e in zip(np.asarray(pos), np.asarray(euler), strict=True)]
        )


class OnlineDetector:
    """The detector's state over one segment (not thread-safe; one per live session).

    Call :meth:`reset` when the segment starts (the grasp event), then :meth:`push` once per frame.
    ``score`` is the latest score, ``triggered``/``trigger_frame`` (0-based frame of the segment)
    say whether and when the score first exceeded the threshold.
    """

    def __init__(self, spec: DetectorSpec) -> None:
        self.spec = spec
        self._filter = CausalFeatureFilter(spec.rate_hz, spec.window, spec.polyorder)
        self._mean = np.asarray(spec.mean, dtype=np.float64)
        self._scale = np.asarray(spec.scale, dtype=np.float64)
        self._hard = spec.vote == "hard"
        # Trees and forests are walked one by one on the float32-rounded row; the naive Bayes
        # detectors are evaluated together (GaussianNBGroup) and looked up by their place in it.
        naive_bayes: list[FastGaussianNB] = []
        self._plan: list[tuple[Callable[[list[float]], float] | None, int]] = []
        for ev in spec.evaluators:
            if isinstance(ev, FastGaussianNB):
                self._plan.append((None, len(naive_bayes)))
                naive_bayes.append(ev)
            else:
                self._plan.append((ev.proba_one, -1))
        self._nb_group = GaussianNBGroup(naive_bayes) if naive_bayes else None
        # the feature row with the elapsed time appended, reused frame after frame
        self._row = np.empty(N_FEATURES + 1) if spec.elapsed_time else None
        acc = np.asarray(spec.acc, dtype=np.float64)
        self._norm = (acc / acc.sum()).tolist()
        self._mu = np.asarray(spec.mu, dtype=np.float64).tolist()
        self._sigma = float(spec.sigma)
        horizon = math.ceil(max(self._mu) + 12.0 * self._sigma) + 1 if spec.time_prior else 1
        table = time_weights(horizon, spec.mu, spec.sigma, acc, spec.time_prior)
        self._table = [row.tolist() for row in table]
        self.reset()

    def reset(self) -> None:
        """Start a new segment."""
        self._filter.reset()
        self.t = 0
        self.score = 0.0
        self.max_score = 0.0
        self.triggered = False
        self.trigger_frame: int | None = None

    def _weights(self, t: int) -> list[float]:
        if not self.spec.time_prior:
            return self._table[0]
        if t <= len(self._table):
            return self._table[t - 1]
        c = 1.0 / (self._sigma * math.sqrt(2.0 * math.pi))
        return [
            n * c * math.exp(-0.5 * ((t - m) / self._sigma) ** 2)
            for n, m in zip(self._norm, self._mu, strict=True)
        ]

    def _naive_bayes_votes(self, z: np.ndarray) -> list[bool] | list[float]:
        """The naive Bayes detectors' votes on the standardised frame ``z``, in group order.

        A hard vote is 1 where the log-odds are positive (sklearn's ``predict``: ties go to success).
        """
        if self._nb_group is None:
            return []
        if self._hard:
            return self._nb_group.votes_one(z)
        return self._nb_group.proba_one(z)

    def push(self, pos: Sequence[float], euler: Sequence[float]) -> float:
        """Feed one frame (hand position (3,) m, Euler angles (3,) rad); returns its score."""
        row = self._filter.push(pos, euler)
        if self._row is not None:
            self._row[:N_FEATURES] = row
            self._row[N_FEATURES] = self.t / self.spec.rate_hz
            row = self._row
        z = (row - self._mean) / self._scale
        x32 = z.astype(np.float32).tolist()
        nb = self._naive_bayes_votes(z)
        self.t += 1
        score = 0.0
        for w, (proba, j) in zip(self._weights(self.t), self._plan, strict=True):
            if w == 0.0:
                continue
            # a naive Bayes entry is its probability, or with hard votes already its vote (bool)
            p = nb[j] if proba is None else proba(x32)
            if self._hard:
                if p > 0.5:
                    score += w
            else:
                score += w * p
        self.score = score
        if score > self.max_score:
            self.max_score = score
        if not self.triggered and score > self.spec.threshold:
            self.triggered = True
            self.trigger_frame = self.t - 1
        return score

"""Alignment: a left-to-right Gaussian HMM over standardised feature frames (paper, section IV-A).

The model is hmmlearn's ``GaussianHMM`` with diagonal covariances, fitted by Baum-Welch with
``init_params=''`` on parameters set here, so k-means never scrambles the state order:

* ``startprob_ = (1, 0, ..., 0)``: every segment starts in state 0;
* ``transmat_`` banded: a state stays (``a_ii``) or moves to its successor (``1 - a_ii``); the last
  state is absorbing. Baum-Welch re-estimates transitions from expected counts, so the zeros off the
  band stay zero and the left-to-right structure survives training;
* ``a_ii = 1 - n_states / mean_length`` (each state initially lasts ``mean_length / n_states``
  frames on average), means and variances from a uniform split of each sequence into
  ``n_states`` consecutive chunks.

Guards: every sequence must have at least ``n_states`` frames; after every M step a state that
received no posterior mass keeps its previous mean and variance (instead of 0/0 = NaN) and every
variance is floored at ``min_covar`` (hmmlearn uses ``min_covar`` only at initialisation).
Time is counted in frames.
"""

from __future__ import annotations

import numpy as np
from hmmlearn.hmm import GaussianHMM
from scipy.special import logsumexp
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

ANCHORS = ("end", "arrival", "middle")
"""Where in a state the online detector centres its time weight (see :meth:`LeftRightHMM.anchors`)."""


class _GuardedGaussianHMM(GaussianHMM):
    """``GaussianHMM`` whose M step cannot produce NaN states or collapsed variances."""

    def _do_mstep(self, stats: dict) -> None:
        old_means = self.means_.copy()
        old_covars = self._covars_.copy()
        super()._do_mstep(stats)
        empty = stats["post"] < 1e-10
        if empty.any():
            self.means_[empty] = old_means[empty]
            self._covars_[empty] = old_covars[empty]
        self._covars_ = np.maximum(self._covars_, self.min_covar)


def _check_sequences(
    X: np.ndarray, lengths: np.ndarray | None, name: str = "X"
) -> tuple[np.ndarray, np.ndarray]:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"{name}: expected a 2-d array (n_frames, n_features), got shape {X.shape}")
    lengths = np.array([X.shape[0]] if lengths is None else lengths, dtype=np.int64)
    if lengths.ndim != 1 or lengths.sum() != X.shape[0] or (lengths < 1).any():
        raise ValueError(f"lengths: must be positive and sum to {X.shape[0]} frames, got {lengths.tolist()}")
    if not np.isfinite(X).all():
        frame = int(np.argwhere(~np.isfinite(X))[0][0])
        raise ValueError(f"{name}: non-finite value at frame {frame}")
    return X, lengths


class LeftRightHMM(BaseEstimator):
    """Left-to-right Gaussian HMM with diagonal covariances, aligned by Viterbi.

    Parameters
    ----------
    n_states : number of states (the paper uses 5).
    n_iter, tol : Baum-Welch iterations and log-likelihood tolerance.
    min_covar : floor of every state variance (in squared feature units; standardised features).
    random_state : passed to hmmlearn (sampling only; fitting is deterministic).

    Fitted attributes: ``startprob_`` (n_states,), ``transmat_`` (n_states, n_states), ``means_`` and
    ``covars_`` (n_states, n_features), ``n_features_in_``, ``expected_durations_`` (n_states,) frames
    (eq. 7: ``1 / (1 - a_ii)``, inf for the absorbing last state), ``converged_``, ``n_iter_``.
    """

    def __init__(
        self,
        n_states: int = 5,
        n_iter: int = 25,
        tol: float = 1e-3,
        min_covar: float = 1e-3,
        random_state=None,
    ) -> None:
        self.n_states = n_states
        self.n_iter = n_iter
        self.tol = tol
        self.min_covar = min_covar
        self.random_state = random_state

    def fit(self, X: np.ndarray, lengths: np.ndarray | None = None) -> LeftRightHMM:
        """Fit by Baum-Welch on concatenated sequences ``X`` (n_frames, n_features) of ``lengths``."""
        if (
            isinstance(self.n_states, bool)
            or not isinstance(self.n_states, (int, np.integer))
            or self.n_states < 2
        ):
            raise ValueError(f"n_states: must be an integer >= 2, got {self.n_states!r}")
        if not self.min_covar > 0:
            raise ValueError(f"min_covar: must be > 0, got {self.min_covar!r}")
        X, lengths = _check_sequences(X, lengths)
        short = lengths[lengths < self.n_states]
        if short.size:
            raise ValueError(
                f"lengths: every sequence needs at least n_states={self.n_states} frames, got {short.tolist()}"
            )
        n = self.n_states
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        chunks: list[list[np.ndarray]] = [[] for _ in range(n)]
        for start, length in zip(starts, lengths, strict=True):
            for s, part in enumerate(np.array_split(X[start : start + length], n)):
                chunks[s].append(part)
        means = np.stack([np.concatenate(c).mean(axis=0) for c in chunks])
        covars = np.stack([np.concatenate(c).var(axis=0) for c in chunks]) + self.min_covar
        stay = 1.0 - n / max(float(lengths.mean()), n + 1.0)
        transmat = np.zeros((n, n))
        for s in range(n - 1):
            transmat[s, s], transmat[s, s + 1] = stay, 1.0 - stay
        transmat[-1, -1] = 1.0
        startprob = np.zeros(n)
        startprob[0] = 1.0
        model = _GuardedGaussianHMM(
            n_components=n,
            covariance_type="diag",
            min_covar=self.min_covar,
            n_iter=self.n_iter,
            tol=self.tol,
            params="stmc",
            init_params="",
            random_state=self.random_state,
            implementation="log",
        )
        model.startprob_, model.transmat_, model.means_, model.covars_ = startprob, transmat, means, covars
        model.fit(X, lengths)
        if not (np.isfinite(model.means_).all() and np.isfinite(model._covars_).all()):
            raise ValueError(
                "Baum-Welch produced non-finite state parameters; check the features for outliers"
            )
        self.model_ = model
        self.startprob_ = model.startprob_.copy()
        self.transmat_ = model.transmat_.copy()
        self.means_ = model.means_.copy()
        self.covars_ = model._covars_.copy()
        self.n_features_in_ = X.shape[1]
        self.converged_ = bool(model.monitor_.converged)
        self.n_iter_ = int(model.monitor_.iter)
        leave = 1.0 - np.diag(self.transmat_)
        with np.errstate(divide="ignore"):
            self.expected_durations_ = np.where(leave > 0, 1.0 / np.maximum(leave, 1e-300), np.inf)
        return self

    def _checked(self, X: np.ndarray, lengths: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        check_is_fitted(self, "model_")
        X, lengths = _check_sequences(X, lengths)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"X: expected {self.n_features_in_} features, got {X.shape[1]}")
        return X, lengths

    def align(self, X: np.ndarray, lengths: np.ndarray | None = None) -> np.ndarray:
        """Viterbi state sequence ``(n_frames,)`` (ints in ``[0, n_states)``, non-decreasing per sequence)."""
        X, lengths = self._checked(X, lengths)
        return self.model_.predict(X, lengths).astype(np.int64)

    def posteriors(self, X: np.ndarray, lengths: np.ndarray | None = None) -> np.ndarray:
        """State posteriors gamma ``(n_frames, n_states)`` by forward-backward (rows sum to 1)."""
        X, lengths = self._checked(X, lengths)
        return self.model_.predict_proba(X, lengths)

    def log_frame_likelihood(self, X: np.ndarray) -> np.ndarray:
        """``log N(x_t | mu_s, diag(var_s))`` for every frame and state, shape ``(n_frames, n_states)``."""
        X, _ = self._checked(X, None)
        var = self.covars_
        const = -0.5 * (X.shape[1] * np.log(2.0 * np.pi) + np.log(var).sum(axis=1))
        diff = X[:, None, :] - self.means_[None, :, :]
        return const[None, :] - 0.5 * (diff**2 / var[None, :, :]).sum(axis=2)

    def prefix_log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """``log p(x_1 .. x_t)`` for every prefix of one sequence ``X`` (n_frames, n_features), by the
        forward algorithm in the log domain; shape ``(n_frames,)``."""
        log_b = self.log_frame_likelihood(X)
        with np.errstate(divide="ignore"):
            log_a = np.log(self.transmat_)
            alpha = np.log(self.startprob_) + log_b[0]
        out = np.empty(X.shape[0])
        out[0] = logsumexp(alpha)
        for t in range(1, X.shape[0]):
            alpha = logsumexp(alpha[:, None] + log_a, axis=0) + log_b[t]
            out[t] = logsumexp(alpha)
        return out

    def anchors(self, anchor: str = "end") -> np.ndarray:
        """Expected time, in frames counted from 1 at the segment's first frame, of a point in each state.

        With ``d_i = 1 / (1 - a_ii)`` (eq. 7) and the first frame emitted by state 0:

        * ``"end"`` (eq. 8, the paper's choice): ``E_upto(s) = sum_{i <= s} d_i``, the expected frame
          count at which the *last* frame of state ``s`` is seen (state ``s`` is then left);
        * ``"arrival"``: ``sum_{i < s} d_i + 1``, the expected frame count of the *first* frame of ``s``;
        * ``"middle"``: ``sum_{i < s} d_i + (d_s + 1) / 2``, halfway between the two.

        The absorbing last state has an infinite duration: its ``"end"`` and ``"middle"`` are inf, and
        no detector is placed in it. Shape ``(n_states,)``.
        """
        check_is_fitted(self, "model_")
        d = self.expected_durations_
        before = np.concatenate([[0.0], np.cumsum(d)[:-1]])
        if anchor == "end":
            return before + d
        if anchor == "arrival":
            return before + 1.0
        if anchor == "middle":
            return before + (d + 1.0) / 2.0
        raise ValueError(f"anchor: must be one of {ANCHORS}, got {anchor!r}")

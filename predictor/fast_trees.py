"""Serving fitted detectors without sklearn's per-call overhead.

sklearn's ``predict_proba`` on one row validates its input and dispatches through several layers
(0.1-10 ms a call). These evaluators hold the fitted parameters as plain arrays and lists and
compute the probability of the failure class (label 1) for one frame in microseconds:

* :class:`FastTree` / :class:`FastForest` walk ``tree_.children_left``, ``children_right``,
  ``feature`` and ``threshold``; a leaf's probability is its ``tree_.value`` (sklearn stores class fractions), a forest's
  the mean of its trees' (as sklearn does). sklearn compares ``float32(x) <= threshold``: inputs are
  rounded to float32 first, so decisions equal sklearn's exactly. Weka's J48 becomes one of them
  through :meth:`predictor.weka_j48.WekaJ48.tree_arrays` (J48 sees the same float32-rounded frames).
* :class:`FastGaussianNB` evaluates the Gaussian naive Bayes joint log-likelihood from ``theta_``,
  ``var_`` and ``class_prior_`` in float64. One frame goes through :class:`GaussianNBGroup`, which
  evaluates several naive Bayes detectors in one vectorised step: each alone would be a Python loop
  over the features, several microseconds a detector.

Each evaluator round-trips through :meth:`to_arrays` / ``from_arrays`` (plain numpy arrays, for
:mod:`predictor.persistence`) and has a vectorised ``proba(X)`` for whole segments.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.ensemble import RandomForestClassifier
from sklearn.naive_bayes import GaussianNB
from sklearn.tree import DecisionTreeClassifier

from predictor.weka_j48 import WekaJ48


def _check_binary(model, name: str) -> None:
    classes = list(getattr(model, "classes_", []))
    if classes != [0, 1]:
        raise ValueError(f"{name}: expected a fitted binary classifier with classes [0, 1], got {classes}")


class FastForest:
    """One or more decision trees flattened into shared arrays; probability = mean over trees.

    Arrays (all trees concatenated, child indices global, ``left == -1`` at leaves): ``left``,
    ``right``, ``feature`` (int64), ``threshold`` (float64), ``p_fail`` (float64, the node's failure
    fraction), and ``roots`` (int64, one per tree).
    """

    def __init__(
        self,
        left: np.ndarray,
        right: np.ndarray,
        feature: np.ndarray,
        threshold: np.ndarray,
        p_fail: np.ndarray,
        roots: np.ndarray,
    ) -> None:
        self.left = np.asarray(left, dtype=np.int64)
        self.right = np.asarray(right, dtype=np.int64)
        self.feature = np.asarray(feature, dtype=np.int64)
        self.threshold = np.asarray(threshold, dtype=np.float64)
        self.p_fail = np.asarray(p_fail, dtype=np.float64)
        self.roots = np.asarray(roots, dtype=np.int64)
        n = self.left.size
        if not (self.right.size == self.feature.size == self.threshold.size == self.p_fail.size == n):
            raise ValueError("tree arrays must all have one entry per node")
        if self.roots.size < 1 or (self.roots < 0).any() or (self.roots >= n).any():
            raise ValueError(f"roots: expected node indices in [0, {n}), got {self.roots.tolist()}")
        inner = self.left >= 0
        for name, arr in (("left", self.left), ("right", self.right)):
            if (arr[inner] >= n).any() or (arr[inner] < 0).any():
                raise ValueError(f"{name}: child index outside [0, {n})")
        # Python lists: indexing them is several times faster than indexing numpy arrays.
        self._left = self.left.tolist()
        self._right = self.right.tolist()
        self._feature = self.feature.tolist()
        self._threshold = self.threshold.tolist()
        self._p = self.p_fail.tolist()
        self._roots = self.roots.tolist()
        self._n = len(self._roots)

    @classmethod
    def from_sklearn(cls, model: DecisionTreeClassifier | RandomForestClassifier) -> FastForest:
        """Flatten a fitted binary ``DecisionTreeClassifier`` or ``RandomForestClassifier``."""
        _check_binary(model, type(model).__name__)
        trees = model.estimators_ if isinstance(model, RandomForestClassifier) else [model]
        parts, roots, offset = [], [], 0
        for tree in trees:
            t = tree.tree_
            p = t.value[:, 0, 1].copy()  # sklearn stores class fractions and returns them as they are
            if tree.n_classes_ != 2:
                raise ValueError(f"a tree of the forest saw {tree.n_classes_} classes, expected 2")
            leaf = t.children_left < 0
            parts.append(
                (
                    np.where(leaf, -1, t.children_left + offset),
                    np.where(leaf, -1, t.children_right + offset),
                    np.where(leaf, 0, t.feature),
                    t.threshold,
                    p,
                )
            )
            roots.append(offset)
            offset += t.node_count
        cols = [np.concatenate([part[i] for part in parts]) for i in range(5)]
        return cls(*cols, roots=np.asarray(roots))

    def proba_one(self, x: list[float]) -> float:
        """Failure probability of one frame ``x`` (a list of float32-rounded features)."""
        left, right, feature, threshold = self._left, self._right, self._feature, self._threshold
        total = 0.0
        for node in self._roots:
            child = left[node]
            while child >= 0:
                node = child if x[feature[node]] <= threshold[node] else right[node]
                child = left[node]
            total += self._p[node]
        return total / self._n  # sklearn divides the sum; its predict ties go to class 0

    def proba(self, X: np.ndarray) -> np.ndarray:
        """Failure probabilities ``(n,)`` of frames ``X`` (n, n_features), vectorised."""
        X32 = np.asarray(X, dtype=np.float32).astype(np.float64)
        rows = np.arange(X32.shape[0])
        total = np.zeros(X32.shape[0])
        for root in self._roots:
            node = np.full(X32.shape[0], root, dtype=np.int64)
            while True:
                child = self.left[node]
                active = child >= 0
                if not active.any():
                    break
                n_act = node[active]
                go_left = X32[rows[active], self.feature[n_act]] <= self.threshold[n_act]
                node[active] = np.where(go_left, child[active], self.right[n_act])
            total += self.p_fail[node]
        return total / self._n

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {
            "left": self.left,
            "right": self.right,
            "feature": self.feature,
            "threshold": self.threshold,
            "p_fail": self.p_fail,
            "roots": self.roots,
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> FastForest:
        return cls(**{k: arrays[k] for k in ("left", "right", "feature", "threshold", "p_fail", "roots")})


FastTree = FastForest
"""A single tree is a forest of one (``FastTree.from_sklearn(DecisionTreeClassifier)``)."""


class FastGaussianNB:
    """Gaussian naive Bayes from ``theta`` (2, n_features), ``var`` (2, n_features), ``class_prior`` (2,)."""

    def __init__(self, theta: np.ndarray, var: np.ndarray, class_prior: np.ndarray) -> None:
        self.theta = np.asarray(theta, dtype=np.float64)
        self.var = np.asarray(var, dtype=np.float64)
        self.class_prior = np.asarray(class_prior, dtype=np.float64)
        if self.theta.ndim != 2 or self.theta.shape[0] != 2 or self.var.shape != self.theta.shape:
            raise ValueError(
                f"theta and var must have shape (2, n_features), got {self.theta.shape}, {self.var.shape}"
            )
        if not (self.var > 0).all():
            raise ValueError("var: every variance must be > 0")
        if self.class_prior.shape != (2,) or not (self.class_prior > 0).all():
            raise ValueError(f"class_prior: expected 2 positive priors, got {self.class_prior.tolist()}")
        const = np.log(self.class_prior) - 0.5 * np.log(2.0 * np.pi * self.var).sum(axis=1)
        # the log-odds' terms that do not depend on x: log prior and normalisation, failure minus success
        self.const_diff = float(const[1] - const[0])
        # 1 / (2 var), the Gaussian exponent's factor, per class and feature
        self.half_precision = 0.5 / self.var

    @classmethod
    def from_sklearn(cls, model: GaussianNB) -> FastGaussianNB:
        _check_binary(model, "GaussianNB")
        return cls(model.theta_, model.var_, model.class_prior_)

    def log_odds(self, X: np.ndarray) -> np.ndarray:
        """``log P(fail | x) - log P(ok | x)`` ``(n,)`` of frames ``X`` (n, n_features), vectorised.

        Positive where sklearn's joint log-likelihoods make ``predict`` say failure (a tie, 0, is success).
        """
        X = np.asarray(X, dtype=np.float64)
        jll = -((X[:, None, :] - self.theta[None]) ** 2 * self.half_precision[None]).sum(axis=2)
        return self.const_diff + jll[:, 1] - jll[:, 0]

    def proba(self, X: np.ndarray) -> np.ndarray:
        """Failure probabilities ``(n,)`` of frames ``X`` (n, n_features), vectorised."""
        return _logistic(self.log_odds(X))

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"theta": self.theta, "var": self.var, "class_prior": self.class_prior}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> FastGaussianNB:
        return cls(arrays["theta"], arrays["var"], arrays["class_prior"])


class GaussianNBGroup:
    """Several :class:`FastGaussianNB` detectors over the same features, evaluated on one frame at once.

    The k members' class means are stacked into ``theta`` (2k, n_features): every member's success
    mean, then every member's failure mean. The log-odds' x-dependent part is a signed, weighted
    sum of the squared distances to those 2k means, which one matrix product gives for all members:
    ``block_weights`` (k, 2k * n_features) holds member i's ``1 / (2 var)`` of success (+) and of
    failure (-) in the blocks of its two means, zeros elsewhere. Every member must take the same
    number of features.
    """

    def __init__(self, members: Sequence[FastGaussianNB]) -> None:
        if not members:
            raise ValueError("a naive Bayes group needs at least one member")
        widths = {m.theta.shape[1] for m in members}
        if len(widths) != 1:
            raise ValueError(f"the members take different numbers of features: {sorted(widths)}")
        k, (width,) = len(members), widths
        self.theta = np.concatenate([[m.theta[0] for m in members], [m.theta[1] for m in members]])
        self.block_weights = np.zeros((k, 2 * k, width))
        for i, m in enumerate(members):
            self.block_weights[i, i] = m.half_precision[0]
            self.block_weights[i, k + i] = -m.half_precision[1]
        self.block_weights = self.block_weights.reshape(k, 2 * k * width)
        self._const_diff = np.array([m.const_diff for m in members])
        self._neg_const_diff = -self._const_diff

    def _weighted_distances(self, x: np.ndarray) -> np.ndarray:
        """The log-odds' x-dependent part ``(k,)`` on one frame ``x`` (n_features,) float64."""
        d = x - self.theta
        return self.block_weights @ (d * d).ravel()

    def log_odds_one(self, x: np.ndarray) -> np.ndarray:
        """The members' log-odds of failure ``(k,)`` on one frame ``x`` (n_features,) float64."""
        return self._const_diff + self._weighted_distances(x)

    def votes_one(self, x: np.ndarray) -> list[bool]:
        """The members' hard votes on one frame ``x``: True where the log-odds are positive.

        That is sklearn's ``predict`` (ties go to success). The constant is compared instead of
        added: one array operation fewer, on the served path.
        """
        return (self._weighted_distances(x) > self._neg_const_diff).tolist()

    def proba_one(self, x: np.ndarray) -> list[float]:
        """The members' failure probabilities ``(k,)`` on one frame ``x`` (n_features,) float64."""
        return _logistic(self.log_odds_one(x)).tolist()


def _logistic(d: np.ndarray) -> np.ndarray:
    """``1 / (1 + exp(-d))`` without overflow, through tanh."""
    return 0.5 * (1.0 + np.tanh(0.5 * d))


def fast_evaluator(model) -> FastForest | FastGaussianNB:
    """The fast evaluator of a fitted tree, forest, Weka J48 or Gaussian naive Bayes detector."""
    if isinstance(model, (DecisionTreeClassifier, RandomForestClassifier)):
        return FastForest.from_sklearn(model)
    if isinstance(model, WekaJ48):
        return FastForest.from_arrays(model.tree_arrays())
    if isinstance(model, GaussianNB):
        return FastGaussianNB.from_sklearn(model)
    raise ValueError(
        f"no fast evaluator for {type(model).__name__}; expected a tree, forest, WekaJ48 or GaussianNB"
    )

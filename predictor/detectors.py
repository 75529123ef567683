"""Frame-level failure detectors per HMM state (paper, section IV-A, last paragraphs).

For a chosen state ``s`` the training set holds the failure segments' frames weighted by
``gamma_s(t)`` (the posterior of state ``s`` under the success HMM; frames below ``gamma_floor``
dropped) against *all* frames of the success segments with weight 1, so the detector also learns
not to fire elsewhere in the segment. The failure class's weights are then scaled so that both
classes carry the same total weight (the paper's "we account for the under representation by
weighting the data set"). Labels: 1 = failure, 0 = success.

Four kinds (:data:`DETECTOR_KINDS`):

* ``"tree"``: a J48-like decision tree: entropy splits, a weighted minimum leaf
  (``min_weight_fraction_leaf``, J48's ``minNumObj``) and cost-complexity pruning whose ``ccp_alpha``
  is chosen by grouped cross-validation (:func:`select_ccp_alpha`), not sklearn's fully grown tree;
* ``"nb"``: Gaussian naive Bayes;
* ``"forest"``: a small random forest of entropy trees (small so that it is cheap to serve);
* ``"j48"``: Weka's own J48 (:mod:`predictor.weka_j48`, the paper's toolkit), pruned by its error
  estimate. Training needs the ``weka`` extra and Java; the served model holds it as tree arrays.

Accuracies are weighted (with the balanced weights above, i.e. a weighted balanced accuracy) and
measured by grouped cross-validation: whole groups (player styles) are held out, never frames.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.base import ClassifierMixin, clone
from sklearn.ensemble import RandomForestClassifier
from sklearn.model_selection import GroupKFold
from sklearn.naive_bayes import GaussianNB
from sklearn.tree import DecisionTreeClassifier

from predictor.weka_j48 import WekaJ48  # imports no Java: the JVM starts on the first fit

DETECTOR_KINDS = ("tree", "nb", "forest", "j48")
"""Every detector kind (the module docstring)."""
DEFAULT_DETECTOR_KINDS = ("tree", "nb", "forest")
"""The predictor's default kinds: the paper's three, none of which needs Java."""


def check_detector_kinds(kinds: Sequence[str]) -> None:
    """``kinds`` are distinct :data:`DETECTOR_KINDS`, at least one; raises ``ValueError`` otherwise."""
    kinds = tuple(kinds)
    if not kinds or any(k not in DETECTOR_KINDS for k in kinds) or len(set(kinds)) != len(kinds):
        raise ValueError(f"detector_kinds: a non-empty subset of {DETECTOR_KINDS}, got {kinds!r}")


@dataclass(frozen=True)
class DetectorParams:
    """Hyper-parameters of the three detector kinds (fractions are of the total sample weight)."""

    tree_min_leaf_fraction: float = 0.002
    tree_n_alphas: int = 8
    forest_n_estimators: int = 12
    forest_max_depth: int = 10
    forest_min_leaf_fraction: float = 0.002
    random_state: int = 0

    def __post_init__(self) -> None:
        for name in ("tree_min_leaf_fraction", "forest_min_leaf_fraction"):
            value = getattr(self, name)
            if not 0.0 <= value < 0.5:
                raise ValueError(f"{name}: must be in [0, 0.5), got {value!r}")
        for name in ("tree_n_alphas", "forest_n_estimators", "forest_max_depth"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")


@dataclass(frozen=True)
class StateTrainingSet:
    """Frames ``X`` (n, n_features), labels ``y`` (n,) (1 = failure), weights ``w`` (n,), groups (n,)
    and the index of each frame's segment ``segment`` (n,)."""

    X: np.ndarray
    y: np.ndarray
    w: np.ndarray
    groups: np.ndarray
    segment: np.ndarray


def state_training_set(
    features: Sequence[np.ndarray],
    gammas: Sequence[np.ndarray] | None,
    failed: Sequence[bool],
    groups: Sequence[str],
    state: int | None,
    gamma_floor: float = 1e-3,
    stride: int = 1,
) -> StateTrainingSet:
    """The weighted training set of ``state`` (see the module docstring).

    ``features``: per segment ``(n_i, n_features)``; ``gammas``: per segment posteriors ``(n_i,
    n_states)``. ``state=None`` (with ``gammas=None``) builds the no-alignment baseline: every failure
    frame with weight 1. ``stride`` keeps every ``stride``-th frame. Raises ``ValueError`` when a class
    is missing.
    """
    if stride < 1:
        raise ValueError(f"stride: must be >= 1, got {stride}")
    xs, ys, ws, gs, ss = [], [], [], [], []
    ok_gamma: list[np.ndarray] = []  # success frames' posteriors of the state
    for i, (f, bad, g) in enumerate(zip(features, failed, groups, strict=True)):
        f = f[::stride]
        if bad:
            w = np.ones(f.shape[0]) if state is None else gammas[i][::stride, state]
            keep = w >= gamma_floor
            f, w = f[keep], w[keep]
        else:
            w = np.ones(f.shape[0])
            if state is not None:
                ok_gamma.append(gammas[i][::stride, state])
        xs.append(f)
        ys.append(np.full(f.shape[0], int(bad), dtype=np.int64))
        ws.append(w)
        gs.append(np.full(f.shape[0], g, dtype=object))
        ss.append(np.full(f.shape[0], i, dtype=np.int64))
    X, y, w, grp = np.concatenate(xs), np.concatenate(ys), np.concatenate(ws), np.concatenate(gs)
    w_fail, w_ok = w[y == 1].sum(), w[y == 0].sum()
    w_ok_state = w_ok if state is None else sum(float(r.sum()) for r in ok_gamma)
    if w_fail <= 0 or w_ok <= 0 or w_ok_state <= 0:
        where = "anywhere" if state is None else f"in state {state}"
        raise ValueError(
            f"state training set: need failure and success frames {where}, got weights "
            f"failure={w_fail:.3g}, success={w_ok:.3g} (in the state: {w_ok_state:.3g})"
        )
    w = np.where(y == 1, w * (w_ok_state / w_fail), w)
    w = w * (w.size / w.sum())
    return StateTrainingSet(X, y, w, grp, np.concatenate(ss))


def make_detector(kind: str, params: DetectorParams, ccp_alpha: float = 0.0) -> ClassifierMixin:
    """An unfitted detector of ``kind`` (one of :data:`DETECTOR_KINDS`)."""
    if kind == "tree":
        return DecisionTreeClassifier(
            criterion="entropy",
            min_weight_fraction_leaf=params.tree_min_leaf_fraction,
            ccp_alpha=ccp_alpha,
            random_state=params.random_state,
        )
    if kind == "nb":
        return GaussianNB()
    if kind == "forest":
        return RandomForestClassifier(
            n_estimators=params.forest_n_estimators,
            criterion="entropy",
            max_depth=params.forest_max_depth,
            min_weight_fraction_leaf=params.forest_min_leaf_fraction,
            random_state=params.random_state,
            n_jobs=1,
        )
    if kind == "j48":
        return WekaJ48()
    raise ValueError(f"kind: must be one of {DETECTOR_KINDS}, got {kind!r}")


def group_folds(groups: np.ndarray, n_splits: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Grouped folds ``(train_idx, test_idx)``: each group in exactly one test fold.

    Uses ``min(n_splits, n_groups)`` folds; raises ``ValueError`` with fewer than 2 groups.
    """
    n_groups = len(set(groups.tolist()))
    if n_groups < 2:
        raise ValueError(
            f"grouped cross-validation needs at least 2 groups (player styles), got {n_groups}: "
            f"{sorted(set(groups.tolist()))}"
        )
    folds = GroupKFold(n_splits=min(n_splits, n_groups))
    return list(folds.split(np.zeros(len(groups)), groups=groups))


def _weighted_accuracy(
    model: ClassifierMixin, data: StateTrainingSet, idx: np.ndarray
) -> tuple[float, float]:
    pred = model.predict(data.X[idx])
    w = data.w[idx]
    return float(w[pred == data.y[idx]].sum()), float(w.sum())


def grouped_accuracy(
    model: ClassifierMixin, data: StateTrainingSet, folds: list[tuple[np.ndarray, np.ndarray]]
) -> float:
    """Weighted accuracy of ``model`` over grouped folds (held-out weight pooled over folds).

    A fold whose training part lacks a class is skipped; returns NaN if every fold is.
    """
    right = total = 0.0
    for train, test in folds:
        if len(np.unique(data.y[train])) < 2:
            continue
        fitted = clone(model).fit(data.X[train], data.y[train], sample_weight=data.w[train])
        r, t = _weighted_accuracy(fitted, data, test)
        right, total = right + r, total + t
    return right / total if total > 0 else float("nan")


def select_ccp_alpha(
    data: StateTrainingSet, params: DetectorParams, folds: list[tuple[np.ndarray, np.ndarray]]
) -> float:
    """The tree's cost-complexity ``ccp_alpha`` chosen by grouped CV.

    Candidates: ``tree_n_alphas`` quantiles of the pruning path of the full (min-leaf) tree, plus 0.
    The largest alpha (smallest tree) whose grouped accuracy is within 0.5 % of the best wins.
    """
    full = make_detector("tree", params)
    path = full.cost_complexity_pruning_path(data.X, data.y, sample_weight=data.w)
    alphas = np.unique(np.maximum(path.ccp_alphas[:-1], 0.0))  # the last alpha prunes to the root
    quantiles = np.quantile(alphas, np.linspace(0, 1, params.tree_n_alphas)) if alphas.size else []
    candidates = np.unique(np.concatenate([[0.0], quantiles]))
    scores = np.array([grouped_accuracy(make_detector("tree", params, a), data, folds) for a in candidates])
    if not np.isfinite(scores).any():
        return 0.0
    best = np.nanmax(scores)
    good = candidates[np.nan_to_num(scores, nan=-1.0) >= best - 0.005]
    return float(good.max())

"""Weka's J48 (C4.5, release 8) as a scikit-learn classifier: the paper's own frame detector.

The paper trains its frame-level trees with J48 in the Weka toolkit. :class:`WekaJ48` runs that
very implementation (``weka.classifiers.trees.J48`` of python-weka-wrapper3's bundled ``weka.jar``,
through JPype in this process) behind ``fit(X, y, sample_weight)`` / ``predict_proba`` /
``predict``, so that the HMM detector can swap it in for its J48-like scikit-learn tree
(``detector_kinds`` with ``"j48"``) and the evaluation can set the two side by side. J48 prunes by
its own error estimate (``confidence_factor``, Weka's ``-C``) and splits only where two branches
keep at least ``min_instances`` of weight (``-M``); the defaults are Weka's, 0.25 and 2. Instance weights are Weka's
instance weights (J48 is a weighted-instances handler), so gamma weighting means the same to both.

Training needs Java; serving does not. :meth:`WekaJ48.tree_arrays` reads the fitted tree out of the
JVM (its nodes' attributes, split points and the class shares J48's ``getProbs`` returns at each
leaf) as the flat arrays :class:`predictor.fast_trees.FastForest` walks, so a model file holds a J48
as plain arrays like any other tree. Features are rounded to float32 before J48 sees them, in
training and prediction alike, because the served detector walks float32-rounded frames (as
scikit-learn's trees do): the walk then takes J48's own branch at every split. The Java virtual
machine is started on first use and lives as long as the process (JPype cannot restart one).
Needs the ``weka`` extra (``pip install -e ".[weka]"``; Weka is GPL-3.0) and a Java runtime.
"""

from __future__ import annotations

import logging
import threading
from functools import cache

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

_JVM_LOCK = threading.Lock()


@cache
def _weka():
    """Start the JVM with Weka's classes once per process; returns the JPype module."""
    try:
        import jpype
        import weka.core.jvm as jvm
    except ImportError as exc:
        raise ImportError(
            "Weka's J48 needs the `weka` extra (python-weka-wrapper3): pip install -e '.[weka]'"
        ) from exc
    with _JVM_LOCK:
        if not jpype.isJVMStarted():
            try:
                # Weka's package manager off: no WEKA_HOME packages, nothing fetched.
                jvm.start(packages=False, logging_level=logging.WARNING)
            except jpype.JVMNotFoundException as exc:
                raise RuntimeError(
                    f"Weka's J48 needs a Java runtime (java on PATH or JAVA_HOME): {exc}"
                ) from exc
    return jpype


def _instances(X: np.ndarray, y: np.ndarray | None, weights: np.ndarray | None):
    """A ``weka.core.Instances`` of ``X`` (n, n_features) numeric attributes and a nominal class
    {"0", "1"} (``y`` in {0, 1}; missing when None), instance weights ``weights`` (default 1)."""
    jpype = _weka()
    ArrayList = jpype.JClass("java.util.ArrayList")
    Attribute = jpype.JClass("weka.core.Attribute")
    DenseInstance = jpype.JClass("weka.core.DenseInstance")
    n, n_features = X.shape
    attributes = ArrayList()
    for j in range(n_features):
        attributes.add(Attribute(f"f{j}"))
    labels = ArrayList()
    labels.add("0")
    labels.add("1")
    attributes.add(Attribute("failed", labels))
    data = jpype.JClass("weka.core.Instances")("frames", attributes, n)
    data.setClassIndex(n_features)
    label = np.full(n, np.nan) if y is None else y.astype(np.float64)  # NaN is Weka's missing value
    X32 = X.astype(np.float32).astype(np.float64)  # what the served walk compares (module docstring)
    rows = jpype.JArray(jpype.JDouble, 2)(np.column_stack([X32, label]))
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64)
    for i in range(n):
        data.add(DenseInstance(float(w[i]), rows[i]))
    return data


class WekaJ48(ClassifierMixin, BaseEstimator):
    """Weka's J48 on labels {0, 1} (see the module docstring).

    Parameters
    ----------
    confidence_factor : pruning confidence (Weka's ``-C``, in (0, 0.5]); smaller prunes more.
    min_instances : least total instance weight in at least two branches of a split (Weka's ``-M``).

    Fitted: ``classes_`` (``[0, 1]``), ``n_features_in_``, ``n_leaves_`` and the Java model.
    """

    def __init__(self, confidence_factor: float = 0.25, min_instances: int = 2) -> None:
        self.confidence_factor = confidence_factor
        self.min_instances = min_instances

    def fit(self, X: np.ndarray, y: np.ndarray, sample_weight: np.ndarray | None = None) -> WekaJ48:
        X = np.asarray(X, dtype=np.float64)
        y = np.asarray(y)
        if X.ndim != 2 or y.shape != (X.shape[0],):
            raise ValueError(f"X (n, n_features) and y (n,) expected, got {X.shape} and {y.shape}")
        if not np.isin(y, (0, 1)).all():
            raise ValueError(f"labels must be 0 (success) or 1 (failure), got {np.unique(y).tolist()}")
        if not np.isfinite(X).all():
            raise ValueError("X must be finite (Weka reads NaN as a missing value)")
        if not 0.0 < self.confidence_factor <= 0.5:
            raise ValueError(f"confidence_factor: must be in (0, 0.5], got {self.confidence_factor!r}")
        if (
            isinstance(self.min_instances, bool)
            or not isinstance(self.min_instances, int)
            or self.min_instances < 1
        ):
            raise ValueError(f"min_instances: an integer >= 1 expected, got {self.min_instances!r}")
        if sample_weight is not None and (
            np.shape(sample_weight) != y.shape or not (np.asarray(sample_weight) >= 0).all()
        ):
            raise ValueError("sample_weight: non-negative weights (n,) expected")
        jpype = _weka()
        model = jpype.JClass("weka.classifiers.trees.J48")()
        model.setConfidenceFactor(float(self.confidence_factor))
        model.setMinNumObj(self.min_instances)
        model.buildClassifier(_instances(X, y, sample_weight))
        self._model = model
        self.classes_ = np.array([0, 1])
        self.n_features_in_ = X.shape[1]
        self.n_leaves_ = int(model.measureNumLeaves())
        return self

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """Class probabilities ``(n, 2)``: J48's weighted class shares at each row's leaf."""
        check_is_fitted(self, "classes_")
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_features_in_:
            raise ValueError(f"X: (n, {self.n_features_in_}) expected, got {X.shape}")
        if X.shape[0] == 0:
            return np.zeros((0, 2))
        return np.asarray(self._model.distributionsForInstances(_instances(X, None, None)), dtype=np.float64)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Labels ``(n,)``: failure where its share exceeds 0.5, the rule of every served tree's vote.

        J48's own ``classifyInstance`` needs a margin of 1e-6 between the shares; the two differ
        only at leaves whose shares lie within 1e-6 of a half."""
        return (self.predict_proba(X)[:, 1] > 0.5).astype(np.int64)

    def tree_arrays(self) -> dict[str, np.ndarray]:
        """The fitted tree as :class:`predictor.fast_trees.FastForest` arrays of one tree.

        Node 0 is the root; ``left`` / ``right`` (-1 at leaves), ``feature``, ``threshold`` (a frame
        goes left where ``x[feature] <= threshold``, C4.5's numeric split), ``p_fail`` (at leaves:
        the failure share J48's ``getProbs`` returns there; an empty branch's leaf takes its
        parent split's share of that branch, as ``getProbs`` does) and ``roots`` (``[0]``).
        """
        check_is_fitted(self, "classes_")
        jpype = _weka()
        root_field = jpype.JClass("weka.classifiers.trees.J48").class_.getDeclaredField("m_root")
        root_field.setAccessible(True)
        empty_field = jpype.JClass("weka.classifiers.trees.j48.ClassifierTree").class_.getDeclaredField(
            "m_isEmpty"
        )
        empty_field.setAccessible(True)
        left: list[int] = []
        right: list[int] = []
        feature: list[int] = []
        threshold: list[float] = []
        p_fail: list[float] = []

        def new_node(p: float) -> int:
            for column, value in ((left, -1), (right, -1), (feature, 0), (threshold, 0.0), (p_fail, p)):
                column.append(value)
            return len(left) - 1

        stack = [(root_field.get(self._model), new_node(0.0))]  # (Java subtree, its node index)
        while stack:
            tree, node = stack.pop()
            if tree.isLeaf():  # its share: its own model's classProb, no subset given
                p_fail[node] = float(tree.getLocalModel().classProb(1, None, -1))
                continue
            split = tree.getLocalModel()
            if split.numSubsets() != 2:
                raise ValueError(f"J48 split with {split.numSubsets()} branches; numeric features split in 2")
            feature[node], threshold[node] = int(split.attIndex()), float(split.splitPoint())
            children = []
            for branch, son in enumerate(tree.getSons()):
                if bool(empty_field.get(son)):
                    children.append(new_node(float(split.classProb(1, None, branch))))
                else:
                    children.append(new_node(0.0))
                    stack.append((son, children[-1]))
            left[node], right[node] = children
        return {
            "left": np.array(left, dtype=np.int64),
            "right": np.array(right, dtype=np.int64),
            "feature": np.array(feature, dtype=np.int64),
            "threshold": np.array(threshold, dtype=np.float64),
            "p_fail": np.array(p_fail, dtype=np.float64),
            "roots": np.array([0], dtype=np.int64),
        }

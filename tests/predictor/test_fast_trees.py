"""Fast evaluators equal sklearn's predict_proba and predict, one row and batches."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier
from sklearn.naive_bayes import GaussianNB
from sklearn.tree import DecisionTreeClassifier

from predictor.fast_trees import FastForest, FastGaussianNB, fast_evaluator

SEED = 8


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(SEED)
    X = rng.normal(size=(600, 18))
    y = ((X[:, 0] + 0.5 * X[:, 3] ** 2 + rng.normal(0, 0.5, 600)) > 0.6).astype(int)
    w = rng.uniform(0.2, 2.0, 600)
    X_test = np.vstack([rng.normal(size=(300, 18)), X[:50]])  # includes training values: exact thresholds
    return X, y, w, X_test


@pytest.mark.parametrize(
    "model",
    [
        DecisionTreeClassifier(criterion="entropy", min_weight_fraction_leaf=0.01, random_state=0),
        DecisionTreeClassifier(random_state=0),
        RandomForestClassifier(n_estimators=7, max_depth=6, criterion="entropy", random_state=0),
        GaussianNB(),
    ],
    ids=["j48-like", "full-tree", "forest", "nb"],
)
def test_fast_evaluators_equal_sklearn(model, data):
    X, y, w, X_test = data
    model.fit(X, y, sample_weight=w)
    fast = fast_evaluator(model)
    expected = model.predict_proba(X_test)[:, 1]
    rows = X_test.astype(np.float32).tolist() if fast.float32 else X_test.tolist()
    one = np.array([fast.proba_one(r) for r in rows])
    if isinstance(model, GaussianNB):
        np.testing.assert_allclose(one, expected, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(fast.proba(X_test), expected, rtol=1e-10, atol=1e-12)
    else:
        np.testing.assert_array_equal(one, expected)
        np.testing.assert_array_equal(fast.proba(X_test), expected)
    np.testing.assert_array_equal((one > 0.5).astype(int), model.predict(X_test))
    again = type(fast).from_arrays(fast.to_arrays())
    np.testing.assert_array_equal([again.proba_one(r) for r in rows[:20]], one[:20])


def test_rejects_non_binary_and_malformed_arrays(data):
    X, _, _, _ = data
    three = DecisionTreeClassifier(max_depth=2).fit(X, np.arange(X.shape[0]) % 3)
    with pytest.raises(ValueError, match=r"classes \[0, 1\]"):
        FastForest.from_sklearn(three)
    with pytest.raises(ValueError, match="one entry per node"):
        FastForest([1, -1], [2, -1], [0], [0.0, 0.0], [0.5, 0.5], [0])
    with pytest.raises(ValueError, match="var"):
        FastGaussianNB(np.zeros((2, 3)), np.zeros((2, 3)), np.array([0.5, 0.5]))

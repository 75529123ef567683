"""Fast evaluators equal sklearn's predict_proba and predict, one row and batches."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier
from sklearn.naive_bayes import GaussianNB
from sklearn.tree import DecisionTreeClassifier

from predictor.fast_trees import FastForest, FastGaussianNB, GaussianNBGroup, fast_evaluator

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
    predicted = model.predict(X_test)
    again = type(fast).from_arrays(fast.to_arrays())
    if isinstance(model, GaussianNB):
        group = GaussianNBGroup([fast])
        one = np.array([group.proba_one(row)[0] for row in X_test])
        votes = np.array([group.votes_one(row)[0] for row in X_test])
        np.testing.assert_allclose(one, expected, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(fast.proba(X_test), expected, rtol=1e-10, atol=1e-12)
        np.testing.assert_array_equal(fast.log_odds(X_test) > 0, predicted.astype(bool))
        np.testing.assert_array_equal(again.proba(X_test), fast.proba(X_test))
    else:
        rows = X_test.astype(np.float32).tolist()  # as the online detector hands them over
        one = np.array([fast.proba_one(r) for r in rows])
        votes = one > 0.5
        np.testing.assert_array_equal(one, expected)
        np.testing.assert_array_equal(fast.proba(X_test), expected)
        np.testing.assert_array_equal([again.proba_one(r) for r in rows[:20]], one[:20])
    np.testing.assert_array_equal(votes.astype(int), predicted)


def test_a_naive_bayes_group_equals_its_members(data):
    X, y, w, X_test = data
    members = [
        GaussianNB().fit(X, y, sample_weight=w),
        GaussianNB().fit(X, 1 - y),
        GaussianNB(var_smoothing=1e-3).fit(X[:200], (X[:200, 5] > 0.3).astype(int)),
    ]
    group = GaussianNBGroup([FastGaussianNB.from_sklearn(m) for m in members])
    expected = np.column_stack([m.predict_proba(X_test)[:, 1] for m in members])
    predicted = np.column_stack([m.predict(X_test) for m in members]).astype(bool)
    np.testing.assert_allclose([group.proba_one(row) for row in X_test], expected, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal([group.votes_one(row) for row in X_test], predicted)
    np.testing.assert_array_equal([group.log_odds_one(row) > 0 for row in X_test], predicted)
    with pytest.raises(ValueError, match="at least one"):
        GaussianNBGroup([])
    narrow = FastGaussianNB.from_sklearn(GaussianNB().fit(X[:, :3], y))
    with pytest.raises(ValueError, match="different numbers of features"):
        GaussianNBGroup([FastGaussianNB.from_sklearn(members[0]), narrow])


def test_rejects_non_binary_and_malformed_arrays(data):
    X, _, _, _ = data
    three = DecisionTreeClassifier(max_depth=2).fit(X, np.arange(X.shape[0]) % 3)
    with pytest.raises(ValueError, match=r"classes \[0, 1\]"):
        FastForest.from_sklearn(three)
    with pytest.raises(ValueError, match="one entry per node"):
        FastForest([1, -1], [2, -1], [0], [0.0, 0.0], [0.5, 0.5], [0])
    with pytest.raises(ValueError, match="var"):
        FastGaussianNB(np.zeros((2, 3)), np.zeros((2, 3)), np.array([0.5, 0.5]))

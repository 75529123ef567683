"""Weka's J48 behind the scikit-learn interface, and the evaluation row that swaps it in for the tree.

They need the ``weka`` extra and a Java runtime: in CI (``CI`` set) a missing one fails them, elsewhere
they skip. The JVM they start stays up for the rest of the test process (JPype cannot restart one).
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from conftest import SMALL_PARAMS
from sklearn.exceptions import NotFittedError

from predictor.evaluation import cross_validate, with_weka_j48
from predictor.fast_trees import fast_evaluator
from predictor.persistence import load_detector, model_card, save_model
from predictor.report import write_report
from predictor.training import OutcomePredictor
from predictor.weka_j48 import WekaJ48, _instances, _weka

FAST = {**SMALL_PARAMS, "cv_splits": 2, "anchors": ("end",), "sigma_factors": (1.0,)}


@pytest.fixture(scope="module", autouse=True)
def weka_jvm() -> None:
    try:
        _weka()
    except (ImportError, RuntimeError) as exc:
        if os.environ.get("CI"):
            pytest.fail(f"{exc}; .ci/run must install it (default-jre-headless, pip install -e '.[test]')")
        pytest.skip(str(exc))


def _planted(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows (n, 4) failing exactly when x0 > 0.3 and x2 < 1."""
    X = np.random.default_rng(seed).normal(size=(n, 4))
    return X, ((X[:, 0] > 0.3) & (X[:, 2] < 1.0)).astype(np.int64)


def test_j48_learns_a_planted_rule():
    X, y = _planted(3000, 0)
    model = WekaJ48().fit(X, y)
    X_new, y_new = _planted(2000, 1)
    assert (model.predict(X_new) == y_new).mean() > 0.98
    proba = model.predict_proba(X_new)
    assert proba.shape == (2000, 2)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    assert 3 <= model.n_leaves_ <= 12  # a pruned tree, not one leaf per noisy corner


def test_j48_weights_are_weka_instance_weights():
    """A row of weight k counts as k copies of it, and the weights change the tree: where 30 % of
    the rows fail but carry three times the weight, the weighted tree predicts failure there."""
    rng = np.random.default_rng(2)
    X = rng.normal(size=(4000, 3))
    y = ((X[:, 1] > 0.0) & (rng.random(4000) < 0.3)).astype(np.int64)
    y[X[:, 1] <= 0.0] = (rng.random(int((X[:, 1] <= 0.0).sum())) < 0.1).astype(np.int64)
    w = np.where(y == 1, 3.0, 1.0)
    weighted = WekaJ48().fit(X, y, sample_weight=w)
    copies = WekaJ48().fit(np.repeat(X, 3 * y + (1 - y), axis=0), np.repeat(y, 3 * y + (1 - y)))
    plain = WekaJ48().fit(X, y)
    X_new = rng.normal(size=(3000, 3))
    np.testing.assert_array_equal(weighted.predict_proba(X_new), copies.predict_proba(X_new))
    right = X_new[:, 1] > 0.5
    assert weighted.predict(X_new[right]).mean() > 0.9
    assert plain.predict(X_new[right]).mean() < 0.1


def test_j48_predict_is_wekas_classify_instance():
    X, y = _planted(1500, 3)
    noisy = np.where(np.random.default_rng(4).random(y.size) < 0.15, 1 - y, y)
    model = WekaJ48(confidence_factor=0.5, min_instances=1).fit(X, noisy)
    X_new, _ = _planted(500, 5)
    data = _instances(X_new, None, None)
    java = np.array([model._model.classifyInstance(data.instance(i)) for i in range(500)])
    np.testing.assert_array_equal(model.predict(X_new), java.astype(np.int64))


def test_j48_rejects_bad_input():
    X, y = _planted(200, 6)
    with pytest.raises(NotFittedError):
        WekaJ48().predict(X)
    with pytest.raises(ValueError, match="labels must be 0"):
        WekaJ48().fit(X, y + 1)
    with pytest.raises(ValueError, match="finite"):
        WekaJ48().fit(np.where(X > 2, np.nan, X), y)
    with pytest.raises(ValueError, match="confidence_factor"):
        WekaJ48(confidence_factor=0.0).fit(X, y)
    with pytest.raises(ValueError, match="min_instances"):
        WekaJ48(min_instances=0).fit(X, y)
    with pytest.raises(ValueError, match="sample_weight"):
        WekaJ48().fit(X, y, sample_weight=-np.ones(200))
    with pytest.raises(ValueError, match=r"\(n, 4\)"):
        WekaJ48().fit(X, y).predict_proba(X[:, :3])


def test_j48_tree_arrays_walk_to_wekas_probabilities():
    """The served walk of the tree read out of the JVM gives Weka's own probabilities, to the bit,
    on frames it was not trained on (float64 inputs: both sides round them to float32)."""
    rng = np.random.default_rng(7)
    X = rng.normal(size=(6000, 6))
    y = ((X[:, 0] + 0.5 * X[:, 1] ** 2 - X[:, 4] > 0.5) ^ (rng.random(6000) < 0.15)).astype(np.int64)
    model = WekaJ48().fit(X, y, sample_weight=rng.uniform(0.2, 3.0, 6000))
    served = fast_evaluator(model)
    assert served.left.size == 2 * model.n_leaves_ - 1 > 50  # a binary tree of J48's leaves
    X_new = 1.3 * rng.normal(size=(5000, 6))
    weka = model.predict_proba(X_new)[:, 1]
    np.testing.assert_array_equal(served.proba(X_new), weka)
    one = [served.proba_one(np.float32(row).tolist()) for row in X_new[:500]]
    np.testing.assert_array_equal(one, weka[:500])


def test_a_predictor_with_j48_is_served_without_java(flip_segments, tmp_path):
    """Trained with J48, saved and loaded: the online detector walks the J48 arrays and scores each
    frame as the offline eq. 10 on Weka's votes does."""
    model = OutcomePredictor(**{**FAST, "detector_kinds": ("j48", "nb")}).fit(flip_segments)
    assert any(isinstance(est, WekaJ48) for _, _, est in model.detectors_)
    path = save_model(model, tmp_path / "flip.npz", model_card(model, "synthetic"))
    spec = load_detector(path)
    assert "j48" in spec.kinds and spec.card["software"]["python-weka-wrapper3"] != "unknown"
    for seg in flip_segments[:: max(1, len(flip_segments) // 6)]:
        session = spec.new_session()
        online = np.array([session.push(p, e) for p, e in zip(seg.pos, seg.euler, strict=True)])
        np.testing.assert_allclose(online, model.score(seg), rtol=1e-9, atol=1e-15)


def test_the_weka_row_replaces_the_tree(flip_segments, tmp_path):
    assert with_weka_j48(("tree", "nb", "forest")) == ("j48", "nb", "forest")
    with pytest.raises(ValueError, match="has none"):
        with_weka_j48(("nb", "forest"))
    params = {**FAST, "detector_kinds": ("tree", "nb")}
    ev = cross_validate(flip_segments, params, n_splits=3, baselines=False, weka_j48=True)
    assert list(ev.methods) == ["hmm_detector", "weka_j48"]
    j48 = ev.methods["weka_j48"]
    np.testing.assert_array_equal(j48.fold, ev.methods["hmm_detector"].fold)
    assert len(j48.thresholds) == 3
    assert ev.metrics()["weka_j48"]["balanced_accuracy"] > 0.7
    full = OutcomePredictor(**params).fit(flip_segments)
    text = write_report(ev, flip_segments, full, tmp_path / "report", "synthetic").read_text()
    assert "| HMM-aligned detectors with Weka's J48 as the tree, eq. 10 (the paper's toolkit) |" in text
    assert "| HMM-aligned detectors | HMM-aligned detectors with Weka's J48 as the tree |" in text


def test_cli_trains_with_j48_and_evaluates_the_weka_row(flip_episodes, tmp_path, capsys):
    import json

    from server.cli import main
    from server.store import Store, StoredEpisode

    url = f"sqlite:///{tmp_path / 'store.sqlite3'}"
    store = Store.open(url)
    store.save_episodes([StoredEpisode(e.meta, e.frames, e.events) for e in flip_episodes])
    store.close()
    common = ["--dataset", "synthetic", "--store", url, "--phase", "flip", "--cv-splits", "2"]
    out = tmp_path / "flip.npz"
    assert main(["train", *common, "--detectors", "j48,nb", "--out", str(out)]) == 0
    assert sorted(set(load_detector(out).kinds)) == ["j48", "nb"]
    with pytest.raises(SystemExit):
        main(["train", *common, "--detectors", "j48,svm", "--out", str(out)])
    assert "distinct kinds of tree, nb, forest, j48, got 'j48,svm'" in capsys.readouterr().err
    report = tmp_path / "rep"
    assert (
        main(["evaluate", *common, "--out", str(report), "--folds", "3", "--no-baselines", "--weka-j48"]) == 0
    )
    assert list(json.loads((report / "metrics.json").read_text())) == ["hmm_detector", "weka_j48"]

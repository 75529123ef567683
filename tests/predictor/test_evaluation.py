"""Grouped cross-validation, metrics on known results, the report with Table I, and the CLI."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import SMALL_PARAMS

from predictor.baselines import OracleBaseline
from predictor.evaluation import PAPER_TABLE_I, MethodResult, cross_validate, metrics, outer_folds
from predictor.report import table_i, write_report
from predictor.segmentation import SegmentRecord
from predictor.training import OutcomePredictor
from sim.episode import Phase

FAST = {
    **SMALL_PARAMS,
    "cv_splits": 2,
    "detector_kinds": ("tree", "nb"),
    "anchors": ("end",),
    "sigma_factors": (1.0,),
}


def test_metrics_on_a_known_result():
    res = MethodResult(
        name="m",
        episode_ids=list("abcdef"),
        y_true=np.array([0, 0, 0, 1, 1, 1], bool),
        y_pred=np.array([0, 1, 0, 1, 1, 0], bool),
        episode_score=np.array([0.1, 0.7, 0.2, 0.9, 0.8, 0.3]),
        trigger_frame=np.array([-1, 10, -1, 30, 60, -1]),
        failure_frame=np.array([-1, -1, -1, 90, 60, 50]),
        n_frames=np.array([100] * 6),
        rate_hz=60.0,
        fold=np.zeros(6, int),
        failure_kind=np.array(["", "", "", "fell_off", "fell_off", "pushed_off"], dtype=object),
        group=np.array(list("xxyxyy"), dtype=object),
    )
    m = metrics(res)
    assert m["confusion"] == [[2, 1], [1, 2]]
    assert m["accuracy"] == pytest.approx(4 / 6)
    assert m["balanced_accuracy"] == pytest.approx(2 / 3)
    assert m["failure_precision"] == pytest.approx(2 / 3) and m["failure_recall"] == pytest.approx(2 / 3)
    assert m["false_alarm_rate"] == pytest.approx(1 / 3)
    assert m["roc_auc"] == pytest.approx(8 / 9)
    assert m["lead_time_s"] == pytest.approx([1.0, 0.0])
    assert m["median_earliness"] == pytest.approx(0.45)
    assert m["by_failure_kind"]["fell_off"] == {"n": 2, "recall": 1.0, "median_lead_time_s": 0.5}
    assert m["by_failure_kind"]["pushed_off"]["recall"] == 0.0
    assert np.isnan(m["by_failure_kind"]["pushed_off"]["median_lead_time_s"])
    # group x: a false alarm on one of its two successes, its one failure caught
    assert m["by_group"]["x"] == {
        "n_ok": 2,
        "n_failed": 1,
        "accuracy": pytest.approx(2 / 3),
        "false_alarm_rate": 0.5,
        "failure_recall": 1.0,
    }
    assert m["by_group"]["y"]["false_alarm_rate"] == 0.0 and m["by_group"]["y"]["failure_recall"] == 0.5


def test_roc_auc_pools_the_folds_relative_to_their_thresholds():
    """Eq. 10's scores of a fold with a ten times narrower sigma are ten times larger: pooled raw,
    they would rank that fold's successes above the other fold's failures."""
    res = MethodResult(
        name="m",
        episode_ids=list("abcd"),
        y_true=np.array([0, 1, 0, 1], bool),
        y_pred=np.array([0, 1, 0, 1], bool),
        episode_score=np.array([0.5, 2.0, 5.0, 20.0]),
        trigger_frame=np.array([-1, 10, -1, 10]),
        failure_frame=np.array([-1, 20, -1, 20]),
        n_frames=np.array([100] * 4),
        rate_hz=60.0,
        fold=np.array([0, 0, 1, 1]),
        thresholds=[1.0, 10.0],
    )
    assert metrics(res)["roc_auc"] == pytest.approx(0.75)  # "absolute": raw scores
    res.threshold_relation = "ratio"
    np.testing.assert_allclose(res.pooled_scores(), [0.5, 2.0, 0.5, 2.0])
    assert metrics(res)["roc_auc"] == 1.0
    res.threshold_relation = "offset"
    np.testing.assert_allclose(res.pooled_scores(), [-0.5, 1.0, -5.0, 10.0])


def test_table_i_prints_ours_next_to_the_papers():
    text = table_i([[20, 6], [7, 12]])
    assert "| success | 20 | 6 | 20 | 6 |" in text and "| fail | 7 | 12 | 7 | 12 |" in text
    assert text.count("71.1 %") == 2
    assert PAPER_TABLE_I.sum() == 45


def _parameter_segments(q: np.ndarray, failed: np.ndarray) -> list[SegmentRecord]:
    """Segments that carry only what the oracle reads: a hidden parameter q and the outcome."""
    one = np.zeros((1, 3))
    return [
        SegmentRecord(
            f"e{i}", f"g{i % 4}", Phase.POUR, bool(bad), None, one, one, 60.0, 0, None, {"q": float(qi)}
        )
        for i, (qi, bad) in enumerate(zip(q, failed, strict=True))
    ]


def test_the_oracle_holds_to_a_false_alarm_budget_as_the_detector_does():
    """Failure when q > 0.5 plus noise: without a budget the balanced forest's 0.5 (new segments far
    from q = 0.5 come out right); with one, the threshold of best_threshold on inner-CV probabilities,
    which a tighter budget raises, never lowers."""
    rng = np.random.default_rng(3)
    q = rng.uniform(0.0, 1.0, 400)
    train = _parameter_segments(q, q + rng.normal(0.0, 0.1, q.size) > 0.5)
    oracle = OracleBaseline(n_estimators=50).fit(train)
    probe = _parameter_segments(np.array([0.1, 0.2, 0.8, 0.9]), np.array([False, False, True, True]))
    assert oracle.predict_failure(probe).tolist() == [False, False, True, True]
    budgets = (None, 0.3, 0.1, 0.0)
    thresholds = [
        OracleBaseline(n_estimators=50, false_alarm_budget=b).fit(train).threshold_ for b in budgets
    ]
    assert thresholds[0] == 0.5
    assert thresholds[1] <= thresholds[2] <= thresholds[3]
    assert thresholds[3] > thresholds[0]


def test_cross_validation_and_report(flip_segments, tmp_path):
    ev = cross_validate(flip_segments, FAST, n_splits=3)
    assert set(ev.methods) == {"hmm_detector", "no_time_prior", "no_hmm", "prefix_loglik", "oracle"}
    all_m = ev.metrics()
    for name, m in all_m.items():
        assert np.sum(m["confusion"]) == len(flip_segments), name
    main = ev.methods["hmm_detector"]
    assert sorted(set(main.fold.tolist())) == [0, 1, 2]
    groups = np.array([s.group for s in flip_segments])
    for k in range(3):
        assert len(set(groups[main.fold == k])) == 1  # each test fold is exactly one style here
    assert all_m["hmm_detector"]["balanced_accuracy"] > 0.7
    assert all_m["oracle"]["accuracy"] > 0.9
    # the no-HMM baseline's scores tell segments apart (hard votes gave every segment the full vote)
    assert len(np.unique(ev.methods["no_hmm"].episode_score)) > len(flip_segments) // 2
    # without the time prior: the same folds, a different weighting of the votes
    flat = ev.methods["no_time_prior"]
    np.testing.assert_array_equal(flat.fold, main.fold)
    assert not np.array_equal(flat.episode_score, main.episode_score)
    full = OutcomePredictor(**FAST).fit(flip_segments)
    path = write_report(ev, flip_segments, full, tmp_path / "report", "synthetic")
    text = path.read_text()
    assert "| HMM-aligned detectors without the time prior, eq. 10 with N = 1 |" in text
    assert "- time prior (states, anchor and sigma by inner-CV balanced accuracy): anchor `end`" in text
    flat_full = OutcomePredictor(**FAST, time_prior=False).fit(flip_segments)
    flat_text = write_report(ev, flip_segments, flat_full, tmp_path / "flat", "synthetic").read_text()
    assert "- no time prior (states by inner-CV balanced accuracy): threshold" in flat_text
    assert "| success |" in text and "| 20 | 6 |" in text and "71.1 %" in text
    assert "## By failure kind" in text
    # one row per held-out style; its cells add up to the confusion matrix's false alarms
    by_group = all_m["hmm_detector"]["by_group"]
    assert sorted(by_group) == sorted(set(groups.tolist()))
    false_alarms = sum(round(g["false_alarm_rate"] * g["n_ok"]) for g in by_group.values() if g["n_ok"])
    assert false_alarms == all_m["hmm_detector"]["confusion"][0][1]
    for group, g in by_group.items():
        assert f"| {group} | {g['n_ok']} | {g['n_failed']} |" in text
    for name in ("confusion.png", "roc.png", "lead_time.png", "fig4_states.png", "fig5_trajectory.png"):
        assert (tmp_path / "report" / name).stat().st_size > 1000, name


def test_an_onset_window_reaches_the_detector_rows_and_the_report_not_the_no_hmm_baseline(
    flip_segments, tmp_path
):
    """The onset window alone is the detector rows' candidate; the no-alignment baseline, which
    cannot hold it, is the same as without it; the report's rows say what they hold."""
    onset = {**FAST, "onset_window": (-0.5, 0.1), "max_states": 0}
    ev = cross_validate(flip_segments, onset, n_splits=3)
    flat = cross_validate(flip_segments, {**onset, "time_prior": False}, n_splits=3)
    plain = cross_validate(flip_segments, FAST, n_splits=3)
    np.testing.assert_array_equal(ev.methods["no_hmm"].episode_score, plain.methods["no_hmm"].episode_score)
    assert not np.array_equal(
        ev.methods["hmm_detector"].episode_score, plain.methods["hmm_detector"].episode_score
    )
    full = OutcomePredictor(**onset).fit(flip_segments)
    text = write_report(ev, flip_segments, full, tmp_path / "report", "synthetic").read_text()
    assert "chosen states onset\n" in text  # "1-based" is for the HMM's states
    assert "- detectors (state, kind, grouped-CV accuracy): onset tree" in text
    assert "| onset-window detectors, eq. 10 |" in text and "paper's method" not in text
    assert "| onset-window detectors without the time prior, eq. 10 with N = 1 |" in text
    header = "| failure | segments | onset-window detectors | onset-window detectors without the time prior |"
    assert header in text
    # a model without the time prior is not fitted again for a row that would repeat it
    assert set(flat.methods) == {"hmm_detector", "no_hmm", "prefix_loglik", "oracle"}
    flat_full = OutcomePredictor(**onset, time_prior=False).fit(flip_segments)
    flat_text = write_report(flat, flip_segments, flat_full, tmp_path / "flat", "synthetic").read_text()
    assert "without the time prior, eq. 10 with N = 1" not in flat_text
    assert "no row repeats them without it" in flat_text


def test_the_episode_split_puts_every_style_in_training(flip_segments, tmp_path):
    folds = outer_folds(flip_segments, 3, "episode")
    assert len(folds) == len(outer_folds(flip_segments, 3)) == 3
    groups = np.array([s.group for s in flip_segments])
    ids = np.array([s.episode_id for s in flip_segments])
    for train, test in folds:
        assert sorted(np.concatenate([train, test]).tolist()) == list(range(len(flip_segments)))
        assert not set(ids[train]) & set(ids[test])
        assert set(groups[test]) == set(groups[train]) == set(groups.tolist())
    # stratified by style and outcome, whatever the episode ids: each stratum's episodes are spread
    # evenly (within one) over the folds
    for trial in range(20):
        renamed = [dataclasses.replace(s, episode_id=f"{trial}-{s.episode_id}") for s in flip_segments]
        test_of = np.zeros(len(renamed), dtype=np.int64)
        for k, (_, test) in enumerate(outer_folds(renamed, 3, "episode")):
            test_of[test] = k
        for key in {(s.group, s.failed) for s in renamed}:
            in_stratum = [i for i, s in enumerate(renamed) if (s.group, s.failed) == key]
            counts = np.bincount(test_of[in_stratum], minlength=3)
            assert counts.max() - counts.min() <= 1, (trial, key, counts)
    # dealt by episode id: the same episodes share a fold whatever the order of the segments
    backwards = outer_folds(flip_segments[::-1], 3, "episode")
    assert sorted(sorted(ids[test]) for _, test in folds) == sorted(
        sorted(ids[::-1][test]) for _, test in backwards
    )
    with pytest.raises(ValueError, match="split: must be one of"):
        outer_folds(flip_segments, 3, "frame")
    # three groups, two episodes: a fold of the three gets none
    few = [dataclasses.replace(flip_segments[i // 2], group=g) for i, g in enumerate("abc")]
    with pytest.raises(ValueError, match="3 segments leave a fold of the 3 empty"):
        outer_folds(few, 3, "episode")

    ev = cross_validate(flip_segments, FAST, n_splits=3, baselines=False, split="episode")
    main = ev.methods["hmm_detector"]
    for k, (_, test) in enumerate(folds):
        assert (main.fold[test] == k).all()
    by_group = ev.metrics()["hmm_detector"]["by_group"]
    assert sorted(by_group) == sorted(set(groups.tolist()))
    full = OutcomePredictor(**FAST).fit(flip_segments)
    text = write_report(ev, flip_segments, full, tmp_path / "report", "synthetic").read_text()
    assert "3-fold cross-validation split by episode" in text
    assert "## By group (every group in training)" in text and "By held-out group" not in text


def test_train_on_keeps_the_test_folds_and_trains_on_the_named_datasets(flip_segments, tmp_path):
    # every other episode relabelled "more": the same styles, another dataset
    pooled = [dataclasses.replace(s, dataset="more") if i % 2 else s for i, s in enumerate(flip_segments)]
    assert {s.dataset for s in flip_segments} == {"synthetic"}
    ev = cross_validate(pooled, FAST, n_splits=3, baselines=False, train_on=("synthetic",))
    assert ev.train_on == ("synthetic",)
    main = ev.methods["hmm_detector"]
    for k, (train, test) in enumerate(outer_folds(pooled, 3)):
        assert (main.fold[test] == k).all()
        # the fold's model: its training part's "synthetic" segments only; it scores "more" too
        model = OutcomePredictor(**FAST).fit([pooled[i] for i in train if pooled[i].dataset == "synthetic"])
        assert model.threshold_ == main.thresholds[k]
        for i in test[:4]:
            np.testing.assert_array_equal(main.scores[i], model.score(pooled[i]))
    assert {pooled[i].dataset for i in range(len(pooled)) if main.scores[i].size} == {"synthetic", "more"}
    full = OutcomePredictor(**FAST).fit([s for s in pooled if s.dataset == "synthetic"])
    text = write_report(ev, pooled, full, tmp_path / "report", "synthetic,more").read_text()
    assert "trained on its training part's segments of `synthetic` only" in text
    assert "## The model trained on all segments of `synthetic`" in text

    with pytest.raises(ValueError, match=r"no segments of dataset\(s\) \['other'\]"):
        cross_validate(pooled, FAST, n_splits=3, baselines=False, train_on=("other",))
    # a dataset of one style cannot train the inner choices of any fold
    one_style = [dataclasses.replace(s, dataset="one") if s.group == "style0" else s for s in pooled]
    with pytest.raises(ValueError, match=r"fold 1's training part holds [01] group"):
        cross_validate(one_style, FAST, n_splits=3, baselines=False, train_on=("one",))


def test_evaluation_needs_three_groups(flip_segments):
    two = [s for s in flip_segments if s.group != "style0"]
    with pytest.raises(ValueError, match=">= 3 groups"):
        cross_validate(two, FAST)


def test_cli_train_and_evaluate_on_a_store(flip_episodes, tmp_path, capsys):
    from predictor.persistence import load_model_card
    from server.cli import main
    from server.store import Store, StoredEpisode

    url = f"sqlite:///{tmp_path / 'store.sqlite3'}"
    store = Store.open(url)
    store.save_episodes([StoredEpisode(e.meta, e.frames, e.events) for e in flip_episodes])
    store.close()
    model = tmp_path / "flip.npz"
    common = ["--dataset", "synthetic", "--store", url, "--phase", "flip", "--cv-splits", "2"]
    assert main(["train", *common, "--out", str(model)]) == 0
    assert model.is_file()
    assert main(["train", *common, "--onset-window=-0.5,0.1", "--out", str(tmp_path / "onset.npz")]) == 0
    assert load_model_card(tmp_path / "onset.npz")["params"]["onset_window"] == [-0.5, 0.1]
    assert main(["train", *common, "--onset-window=-0.5,0.1", "--max-states", "0", "--out", str(model)]) == 0
    assert "wrote " in capsys.readouterr().out and load_model_card(model)["states"] == ["onset"]
    assert main(["train", *common, "--max-states", "0", "--out", str(model)]) == 1
    assert "max_states: an integer >= 1 (>= 0 with an onset_window), got 0" in capsys.readouterr().err
    for bad in ("0.1,-0.5", "0.1", "a,b"):
        with pytest.raises(SystemExit):
            main(["train", *common, f"--onset-window={bad}"])
        assert "--onset-window: START,END in seconds" in capsys.readouterr().err
    report = tmp_path / "rep"
    assert main(["evaluate", *common, "--out", str(report), "--folds", "3", "--no-baselines"]) == 0
    out = capsys.readouterr().out
    assert "paper [[20, 6], [7, 12]]" in out and (report / "report.md").is_file()
    with pytest.raises(SystemExit):
        main(["evaluate", *common, "--split", "frame"])
    assert "invalid choice: 'frame'" in capsys.readouterr().err
    assert main(["train", "--dataset", "nothing", "--store", url, "--out", str(model)]) == 1
    assert "no complete episodes" in capsys.readouterr().err
    assert main(["evaluate", *common, "--train-on", "other", "--out", str(report)]) == 1
    assert "--train-on: ['other'] not among the --dataset names ['synthetic']" in capsys.readouterr().err


def test_cli_pools_the_episodes_of_several_datasets(flip_episodes, tmp_path, capsys):
    from predictor.persistence import load_model_card
    from server.cli import main
    from server.export import export_parquet
    from server.store import Store, StoredEpisode

    url = f"sqlite:///{tmp_path / 'store.sqlite3'}"
    store = Store.open(url)
    halves = {"first": flip_episodes[::2], "second": flip_episodes[1::2]}
    store.save_episodes(
        [
            StoredEpisode(dataclasses.replace(e.meta, dataset=name), e.frames, e.events)
            for name, episodes in halves.items()
            for e in episodes
        ]
    )
    ids = sorted(e.meta.episode_id for e in flip_episodes)
    bundle = tmp_path / "episodes.parquet"
    export_parquet(store, ids, bundle)
    store.close()
    model = tmp_path / "flip.npz"
    for source, missing in (
        (["--store", url], "no complete episodes"),
        (["--parquet", str(bundle)], "no episodes"),
    ):
        common = [*source, "--phase", "flip", "--cv-splits", "2", "--out", str(model)]
        assert main(["train", "--dataset", "first,second", *common]) == 0
        card = load_model_card(model)
        assert card["dataset"] == "first,second" and sorted(card["training_episode_ids"]) == ids
        assert main(["train", "--dataset", "first,nothing", *common]) == 1
        assert f"{missing} of dataset 'nothing'" in capsys.readouterr().err
        model.unlink()
    for bad in ("first,first", "first,", ","):
        with pytest.raises(SystemExit):
            main(["train", "--dataset", bad, "--store", url, "--out", str(model)])
        assert "distinct ones, comma-separated" in capsys.readouterr().err

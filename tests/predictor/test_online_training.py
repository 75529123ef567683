"""Training and the online detector: eq. 10 online equals offline, persistence round trip, guards."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import SMALL_PARAMS
from scipy.stats import norm
from sklearn.base import clone

from predictor.detectors import state_training_set
from predictor.online import ONSET_STATE, DetectorSpec, first_trigger
from predictor.persistence import load_detector, model_card, save_model
from predictor.training import ONSET, OutcomePredictor, best_threshold, onset_membership


def _offline_eq10(model: OutcomePredictor, segment) -> np.ndarray:
    """Eq. 10 written out independently: sklearn predictions, scipy's normal density."""
    X = model.features(segment)
    t = np.arange(1, X.shape[0] + 1)
    num = np.zeros(X.shape[0])
    for (_, _, est), acc, mu in zip(model.detectors_, model.acc_, model.mu_, strict=True):
        num += acc * est.predict(X) * norm.pdf(t, loc=mu, scale=model.sigma_)
    return num / model.acc_.sum()


def test_online_score_equals_offline_eq10(fitted, flip_segments):
    spec = fitted.to_spec()
    for seg in flip_segments[:: max(1, len(flip_segments) // 8)]:
        detector = spec.new_session()
        online = np.array([detector.push(p, e) for p, e in zip(seg.pos, seg.euler, strict=True)])
        offline = _offline_eq10(fitted, seg)
        np.testing.assert_allclose(online, offline, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(fitted.score(seg), offline, rtol=1e-9, atol=1e-15)
        trigger = first_trigger(offline, fitted.threshold_)
        assert detector.triggered == (trigger is not None)
        assert detector.trigger_frame == trigger
        assert detector.max_score == pytest.approx(offline.max(), rel=1e-9)


def test_soft_votes_online_equal_offline_failure_probabilities(flip_segments):
    """``vote="soft"``: c_i(t) is each detector's failure probability, sklearn's ``predict_proba``.
    Online, the forests' walked trees and the naive Bayes group give the same scores. The spec
    serves two models' detectors (one trained on whole failed segments, so its naive Bayes differs)
    so that the group holds several different members."""
    soft = OutcomePredictor(**SMALL_PARAMS, vote="soft").fit(flip_segments)
    whole = OutcomePredictor(**SMALL_PARAMS, vote="soft", learn_until_failure=False).fit(flip_segments)
    np.testing.assert_array_equal(soft.scaler_.mean_, whole.scaler_.mean_)  # the same features
    first, second = soft.to_spec(), whole.to_spec()
    acc = np.concatenate([soft.acc_, whole.acc_])
    mu = np.concatenate([soft.mu_, whole.mu_ + 20.0])
    spec = dataclasses.replace(
        first,
        evaluators=[*first.evaluators, *second.evaluators],
        kinds=[*first.kinds, *second.kinds],
        states=[*first.states, *second.states],
        acc=acc,
        mu=mu,
    )
    estimators = [est for _, _, est in soft.detectors_ + whole.detectors_]
    bayes = [est for est in estimators if type(est).__name__ == "GaussianNB"]
    assert len(bayes) >= 2 and not np.allclose(bayes[0].theta_, bayes[1].theta_)
    for seg in flip_segments[:: max(1, len(flip_segments) // 6)]:
        X = soft.features(seg)
        t = np.arange(1, X.shape[0] + 1)
        offline = (
            sum(
                a * est.predict_proba(X)[:, 1] * norm.pdf(t, loc=m, scale=soft.sigma_)
                for est, a, m in zip(estimators, acc, mu, strict=True)
            )
            / acc.sum()
        )
        np.testing.assert_allclose(spec.score_segment(seg.pos, seg.euler), offline, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(
            first.score_segment(seg.pos, seg.euler), soft.score(seg), rtol=1e-9, atol=1e-15
        )


def test_states_and_detectors_are_where_the_failures_deviate(fitted, flip_segments):
    n = fitted.n_states
    assert n - 1 not in fitted.states_, "the absorbing last state carries no detector"
    assert len(fitted.detectors_) == len(fitted.states_) * len(SMALL_PARAMS["detector_kinds"])
    assert fitted.separability_.scores[list(fitted.states_)].min() >= fitted.min_separability
    assert np.all((fitted.acc_ > 0) & (fitted.acc_ <= 1))
    assert np.all(np.isfinite(fitted.mu_)) and fitted.sigma_ > 0
    predicted = np.array(
        [first_trigger(fitted.score(s), fitted.threshold_) is not None for s in flip_segments]
    )
    truth = np.array([s.failed for s in flip_segments])
    assert (predicted == truth).mean() > 0.85


def test_state_training_set_balances_gamma_weighted_failures(fitted, flip_segments):
    feats = [fitted.features(s) for s in flip_segments]
    gammas = [fitted.hmm_.posteriors(f) for f in feats]
    failed = [s.failed for s in flip_segments]
    state = fitted.states_[0]
    data = state_training_set(feats, gammas, failed, [s.group for s in flip_segments], state)
    # the failures weigh as much as the success frames *of the state*: where the two classes overlap
    # in the state, neither wins by the other's frames elsewhere in the segment
    ok_mass = sum(g[:, state].sum() for g, bad in zip(gammas, failed, strict=True) if not bad)
    n_ok_frames = sum(f.shape[0] for f, bad in zip(feats, failed, strict=True) if not bad)
    assert (data.y == 0).sum() == n_ok_frames
    ok_weight = data.w[data.y == 0].sum()
    assert data.w[data.y == 1].sum() / ok_weight == pytest.approx(ok_mass / n_ok_frames)
    np.testing.assert_allclose(data.w[data.y == 0], ok_weight / n_ok_frames)
    with pytest.raises(ValueError, match="need failure and success frames"):
        state_training_set(feats[:1], gammas[:1], [False], ["a"], 0)


def test_persistence_round_trip_scores_equal(fitted, flip_segments, tmp_path):
    card = model_card(fitted, dataset="synthetic", metrics={"note": 1.0})
    path = save_model(fitted, tmp_path / "flip.npz", card)
    spec = load_detector(path)
    assert spec.card["training_episode_ids"] == [s.episode_id for s in flip_segments]
    assert spec.card["software"]["hmmlearn"]
    with np.load(path, allow_pickle=False) as data:
        assert "hmm.transmat" in data.files
    for seg in flip_segments[:4]:
        np.testing.assert_allclose(
            spec.score_segment(seg.pos, seg.euler), fitted.score(seg), rtol=1e-9, atol=1e-15
        )
    (tmp_path / "other.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a model file"):
        load_detector(tmp_path / "other.npz")
    with pytest.raises(FileNotFoundError, match="pancake train"):
        load_detector(tmp_path / "missing.npz")


def test_spec_validation_quotes_bad_values(fitted):
    spec = fitted.to_spec()
    with pytest.raises(ValueError, match="sigma"):
        dataclasses.replace(spec, sigma=-1.0)
    with pytest.raises(ValueError, match="acc"):
        dataclasses.replace(spec, acc=np.zeros(len(spec.evaluators)))
    assert isinstance(spec, DetectorSpec)


def test_no_failures_or_one_group_raise(flip_segments):
    ok = [s for s in flip_segments if not s.failed]
    with pytest.raises(ValueError, match="no failures in the training data"):
        OutcomePredictor().fit(ok)
    one_group = [dataclasses.replace(s, group="g") for s in flip_segments]
    with pytest.raises(ValueError, match="needs >= 2 groups"):
        OutcomePredictor().fit(one_group)
    with pytest.raises(ValueError, match="detector_kinds"):
        OutcomePredictor(detector_kinds=("svm",)).fit(flip_segments)
    short = [dataclasses.replace(s, pos=s.pos[:5], euler=s.euler[:5]) for s in flip_segments]
    with pytest.raises(ValueError, match="fewer than the feature window"):
        OutcomePredictor().fit(short)


def test_no_hmm_baseline_has_no_time_prior(flip_segments):
    params = {**SMALL_PARAMS, "detector_kinds": ("tree", "nb"), "use_hmm": False}
    model = OutcomePredictor(**params).fit(flip_segments)
    assert model.hmm_ is None and model.states_ == (None,)
    seg = flip_segments[0]
    votes = model.frame_votes(model.features(seg))
    np.testing.assert_allclose(model.score(seg), votes @ model.acc_ / model.acc_.sum())
    spec = model.to_spec()
    np.testing.assert_allclose(spec.score_segment(seg.pos, seg.euler), model.score(seg), rtol=1e-12)


def test_without_the_time_prior_the_state_detectors_vote_by_accuracy_alone(fitted, flip_segments, tmp_path):
    """``time_prior=False``: eq. 10 with the normal density replaced by 1, on detectors of HMM states
    (trained on gamma-weighted frames), served online as offline after a save and load."""
    flat = OutcomePredictor(**SMALL_PARAMS, time_prior=False).fit(flip_segments)
    assert flat.hmm_ is not None and None not in flat.states_
    assert flat.anchor_ is None and not flat.weighs_time()
    assert {(g["anchor"], g["sigma"]) for g in flat.cv_grid_} == {(None, 1.0)}
    # the alignment, and with it the candidate states, is the one the time prior's predictor has
    np.testing.assert_array_equal(flat.separability_.scores, fitted.separability_.scores)
    path = save_model(flat, tmp_path / "flat.npz", model_card(flat, dataset="synthetic"))
    spec = load_detector(path)
    assert not spec.time_prior
    for seg in flip_segments[:: max(1, len(flip_segments) // 6)]:
        votes = np.column_stack([est.predict(flat.features(seg)) for _, _, est in flat.detectors_])
        offline = votes @ flat.acc_ / flat.acc_.sum()
        np.testing.assert_allclose(flat.score(seg), offline, rtol=1e-12)
        np.testing.assert_allclose(spec.score_segment(seg.pos, seg.euler), offline, rtol=1e-9, atol=1e-15)
    predicted = np.array([first_trigger(flat.score(s), flat.threshold_) is not None for s in flip_segments])
    assert (predicted == np.array([s.failed for s in flip_segments])).mean() > 0.85


def test_best_threshold_maximises_balanced_accuracy():
    th, bal = best_threshold(np.array([0.1, 0.2, 0.9, 0.8, 0.15]), np.array([0, 0, 1, 1, 0], bool))
    assert 0.2 < th < 0.8 and bal == 1.0
    th, bal = best_threshold(np.array([0.0, 0.0, 0.0]), np.array([0, 1, 0], bool))
    assert bal == 0.5


def test_a_false_alarm_budget_trades_recall_for_fewer_alarms_on_successes():
    scores = np.array([0.1, 0.2, 0.3, 0.4, 0.65, 0.35, 0.5, 0.6, 0.7, 0.8])
    failed = np.array([0, 0, 0, 0, 0, 1, 1, 1, 1, 1], bool)

    def alarms(th):
        return int(((scores > th) & ~failed).sum()), int(((scores > th) & failed).sum())

    free, bal = best_threshold(scores, failed)
    assert alarms(free) == (2, 5) and bal == pytest.approx(0.8)  # every failure, 2 of 5 successes
    bounded, bal = best_threshold(scores, failed, false_alarm_budget=0.2)
    assert alarms(bounded) == (1, 4) and bal == pytest.approx(0.8)
    never, bal = best_threshold(scores, failed, false_alarm_budget=0.0)
    assert alarms(never) == (0, 2) and bal == pytest.approx(0.7)
    # The budget is spent on catching failures (Neyman-Pearson): the best balanced accuracy, 0.9,
    # alarms on no success but misses the failure at 0.5; two false alarms allowed, it is caught.
    scores[:] = [0.1, 0.2, 0.3, 0.55, 0.6, 0.5, 0.7, 0.8, 0.9, 0.95]
    free, bal = best_threshold(scores, failed)
    assert alarms(free) == (0, 4) and bal == pytest.approx(0.9)
    spent, bal = best_threshold(scores, failed, false_alarm_budget=0.4)
    assert alarms(spent) == (2, 5) and bal == pytest.approx(0.8)
    with pytest.raises(ValueError, match="false_alarm_budget"):
        OutcomePredictor(false_alarm_budget=1.5).fit([])


def test_a_false_alarm_budget_moves_only_the_threshold(fitted, flip_segments):
    """The budget bounds the chosen model's threshold; the states, anchor, sigma and detectors are
    the ones chosen without it, so the scores (and their ranking) stay the same."""
    bounded = OutcomePredictor(**SMALL_PARAMS, false_alarm_budget=0.0).fit(flip_segments)
    assert (bounded.states_, bounded.anchor_, bounded.sigma_) == (
        fitted.states_,
        fitted.anchor_,
        fitted.sigma_,
    )
    np.testing.assert_array_equal(bounded.acc_, fitted.acc_)
    seg = flip_segments[0]
    np.testing.assert_array_equal(bounded.score(seg), fitted.score(seg))
    assert bounded.threshold_ >= fitted.threshold_
    assert bounded.cv_balanced_accuracy_ <= fitted.cv_balanced_accuracy_


def test_failures_teach_only_their_frames_before_the_failure_event(fitted, flip_segments):
    """The fitted model's separability counts a failed segment in a state only when Viterbi put one
    of its frames before the failure event there; learning from every frame counts more."""
    feats = [fitted.features(s) for s in flip_segments]
    paths = [fitted.hmm_.align(f) for f in feats]
    failed = [s for s, f in zip(flip_segments, paths, strict=True) if s.failed]
    before = [
        sum(
            int((p[: s.failure_frame] == state).any())
            for s, p in zip(flip_segments, paths, strict=True)
            if s.failed
        )
        for state in range(fitted.n_states)
    ]
    anywhere = [
        sum(int((p == state).any()) for s, p in zip(flip_segments, paths, strict=True) if s.failed)
        for state in range(fitted.n_states)
    ]
    assert failed and all(0 < s.failure_frame < s.n_frames for s in failed)
    assert fitted.separability_.n_failed_segments.tolist() == before
    assert sum(before) < sum(anywhere), "the synthetic failures must visit states after their failure"


def _assert_chosen_by(model, key):
    """The model's states, anchor, sigma and threshold are the first grid entry with the best ``key``."""
    grid = model.cv_grid_
    top = max(g[key] for g in grid)
    chosen = next(g for g in grid if g[key] == top)
    assert tuple(chosen["states"]) == model.states_
    assert (chosen["anchor"], chosen["sigma"], chosen["threshold"]) == (
        model.anchor_,
        model.sigma_,
        model.threshold_,
    )
    assert model.cv_balanced_accuracy_ == chosen["balanced_accuracy"]


def test_states_anchor_sigma_and_threshold_are_the_inner_cv_best(fitted):
    assert fitted.selection == "balanced_accuracy"
    _assert_chosen_by(fitted, "balanced_accuracy")
    assert {len(g["states"]) for g in fitted.cv_grid_} <= set(range(1, fitted.max_states + 1))
    assert len(fitted.acc_) == len(fitted.detectors_) == len(fitted.mu_)


def test_selection_by_auc_picks_the_best_auc_and_then_its_best_threshold(fitted, flip_segments):
    by_auc = OutcomePredictor(**SMALL_PARAMS, selection="auc").fit(flip_segments)
    _assert_chosen_by(by_auc, "roc_auc")
    assert all(0.0 <= g["roc_auc"] <= 1.0 for g in by_auc.cv_grid_)
    assert by_auc.cv_balanced_accuracy_ <= fitted.cv_balanced_accuracy_
    assert max(g["roc_auc"] for g in by_auc.cv_grid_) >= next(
        g["roc_auc"]
        for g in fitted.cv_grid_
        if tuple(g["states"]) == fitted.states_
        and g["sigma"] == fitted.sigma_
        and g["anchor"] == fitted.anchor_
    )
    with pytest.raises(ValueError, match="selection"):
        OutcomePredictor(**SMALL_PARAMS, selection="f1").fit(flip_segments)


def test_elapsed_time_is_a_19th_feature_served_online_as_offline(flip_segments, tmp_path):
    timed = OutcomePredictor(**SMALL_PARAMS, elapsed_time=True).fit(flip_segments)
    seg = flip_segments[0]
    X = timed.scaler_.inverse_transform(timed.features(seg))
    assert X.shape == (seg.n_frames, 19)
    np.testing.assert_allclose(X[:, -1], np.arange(seg.n_frames) / seg.rate_hz, atol=1e-9)
    path = save_model(timed, tmp_path / "timed.npz", model_card(timed, dataset="synthetic"))
    spec = load_detector(path)
    assert spec.elapsed_time and spec.mean.shape == (19,)
    for seg in flip_segments[:: max(1, len(flip_segments) // 6)]:
        np.testing.assert_allclose(
            spec.score_segment(seg.pos, seg.euler), timed.score(seg), rtol=1e-9, atol=1e-15
        )
    with pytest.raises(ValueError, match="mean"):
        dataclasses.replace(spec, elapsed_time=False)


ONSET_WINDOW = (-0.5, 0.1)
"""s around the flip's onset (the blade under the pancake): the synthetic failures deviate just before."""


@pytest.fixture(scope="module")
def onset_model(flip_segments):
    return OutcomePredictor(**SMALL_PARAMS, onset_window=ONSET_WINDOW).fit(flip_segments)


@pytest.fixture(scope="module")
def onset_alone(flip_segments):
    return OutcomePredictor(**SMALL_PARAMS, onset_window=ONSET_WINDOW, max_states=0).fit(flip_segments)


def test_onset_membership_is_the_clipped_window_around_the_onset():
    member = onset_membership(10, 3, (-5, 2))
    assert member.shape == (10, 1)
    assert member[:, 0].tolist() == [1.0] * 6 + [0.0] * 4
    assert onset_membership(10, 8, (1, 4))[:, 0].tolist() == [0.0] * 9 + [1.0]
    assert not onset_membership(10, None, (-5, 2)).any()


def test_the_onset_window_is_one_more_candidate_state(onset_model, onset_alone, fitted, flip_segments):
    """Beside the HMM's candidate sets (the same HMM, so the same sets), the onset window alone and
    with each of them, at the training windows' mean time; with ``max_states=0``, alone."""
    np.testing.assert_array_equal(onset_model.hmm_.transmat_, fitted.hmm_.transmat_)
    hmm_sets = {tuple(g["states"]) for g in fitted.cv_grid_}
    onset_sets = {tuple(g["states"]) for g in onset_model.cv_grid_}
    assert onset_sets == hmm_sets | {(ONSET,)} | {(*s, ONSET) for s in hmm_sets}
    rate = flip_segments[0].rate_hz
    lo, hi = round(ONSET_WINDOW[0] * rate), round(ONSET_WINDOW[1] * rate)
    expected = np.mean([s.onset_frame for s in flip_segments]) + 1 + (lo + hi) / 2
    assert onset_model.onset_time_ == pytest.approx(expected)
    assert np.isnan(fitted.onset_time_)
    assert onset_alone.states_ == (ONSET,) and {tuple(g["states"]) for g in onset_alone.cv_grid_} == {
        (ONSET,)
    }
    assert [k for _, k, _ in onset_alone.detectors_] == list(SMALL_PARAMS["detector_kinds"])
    np.testing.assert_allclose(onset_alone.mu_, expected)


def test_the_onset_detectors_learn_the_failures_frames_in_the_window(onset_alone, flip_segments):
    """Their training set is a state's, with the window's indicator for the posterior: the failures'
    frames in the window (before the failure event), every success frame, the classes balanced
    as a state's are (the failures weigh what the successes' frames in their windows weigh)."""
    rate = flip_segments[0].rate_hz
    window = (round(ONSET_WINDOW[0] * rate), round(ONSET_WINDOW[1] * rate))
    feats = [onset_alone.features(s) for s in flip_segments]
    learn = [f[: onset_alone._learning_frames(s)] for f, s in zip(feats, flip_segments, strict=True)]
    members = [
        onset_membership(len(f), s.onset_frame, window) for f, s in zip(learn, flip_segments, strict=True)
    ]
    failed = [s.failed for s in flip_segments]
    data = state_training_set(learn, members, failed, [s.group for s in flip_segments], 0, 0.5)
    in_window = sum(int(m.sum()) for m, bad in zip(members, failed, strict=True) if bad)
    assert (data.y == 1).sum() == in_window > 0
    assert (data.y == 0).sum() == sum(len(f) for f, bad in zip(learn, failed, strict=True) if not bad)
    _, _, forest = onset_alone.detectors_[-1]
    refit = clone(forest).fit(data.X, data.y, sample_weight=data.w)
    np.testing.assert_array_equal(refit.predict_proba(feats[0]), forest.predict_proba(feats[0]))


def test_an_onset_model_serves_online_as_offline(onset_alone, flip_segments, tmp_path):
    card = model_card(onset_alone, dataset="synthetic")
    assert card["states"] == [ONSET] and card["params"]["onset_window"] == list(ONSET_WINDOW)
    spec = load_detector(save_model(onset_alone, tmp_path / "onset.npz", card))
    assert set(spec.states) == {ONSET_STATE}
    for seg in flip_segments[:: max(1, len(flip_segments) // 6)]:
        offline = _offline_eq10(onset_alone, seg)
        np.testing.assert_allclose(spec.score_segment(seg.pos, seg.euler), offline, rtol=1e-9, atol=1e-15)


def test_onset_window_guards(flip_segments):
    for window, match in (((0.2, -0.2), "start <= end"), ((0.0, float("nan")), "start <= end")):
        with pytest.raises(ValueError, match=match):
            OutcomePredictor(**SMALL_PARAMS, onset_window=window).fit(flip_segments)
    with pytest.raises(ValueError, match=r"max_states: an integer >= 1 \(>= 0 with an onset_window\), got 0"):
        OutcomePredictor(**SMALL_PARAMS, max_states=0).fit(flip_segments)
    with pytest.raises(ValueError, match="needs use_hmm"):
        OutcomePredictor(**SMALL_PARAMS, onset_window=ONSET_WINDOW, use_hmm=False).fit(flip_segments)
    no_onset = [dataclasses.replace(s, onset_frame=None) for s in flip_segments]
    with pytest.raises(ValueError, match="no training segment holds"):
        OutcomePredictor(**SMALL_PARAMS, onset_window=ONSET_WINDOW).fit(no_onset)
    # a window after every failure event: the failures teach no frame there
    with pytest.raises(ValueError, match=r"onset_window \(1\.0, 2\.0\) s: state training set"):
        OutcomePredictor(**SMALL_PARAMS, onset_window=(1.0, 2.0)).fit(flip_segments)

import math

import numpy as np
import pytest
from evaluation_synthetic import frames_from_last_samples, synthetic_frames
from scipy.special import expit

from cpt_predictor.data.splits import split_pairs_holdout
from cpt_predictor.evaluation.baselines import (
    KINEMATIC_FEATURES,
    LogisticModel,
    TtcRuleModel,
    kinematic_features,
)
from cpt_predictor.evaluation.metrics import success_rate
from cpt_predictor.evaluation.pairs import frames_of_pairs, pair_codes
from cpt_predictor.model.decision import TTC_MAX_S


def test_ttc_rule_matches_a_hand_computation():
    # T: 20 m at 10 m/s -> 2 s; I: 30 m at 10 m/s -> 3 s  => Pr(pass) = 1 / (1 + exp(2 - 3))
    # second frame: T stopped -> TTC capped at 60 s; I: 12 m at 4 m/s -> 3 s
    fs = frames_from_last_samples([-20.0, -5.0], [10.0, 0.0], [-30.0, -12.0], [10.0, 4.0], [True, False])
    p = TtcRuleModel().fit(fs).predict_proba(fs)
    assert p[0] == pytest.approx(1.0 / (1.0 + math.exp(2.0 - 3.0)))
    assert p[1] == pytest.approx(1.0 / (1.0 + math.exp(TTC_MAX_S - 3.0)))


def test_ttc_rule_uses_only_the_last_sample_of_the_window():
    fs = frames_from_last_samples([-20.0], [10.0], [-30.0], [10.0], [True])
    fs.s_T[0, :-1] = -100.0  # the past does not matter
    fs.v_I[0, :-1] = 0.0
    assert TtcRuleModel().predict_proba(fs)[0] == pytest.approx(expit(1.0))


def test_kinematic_features_columns():
    fs = frames_from_last_samples([-20.0], [10.0], [-30.0], [5.0], [True])
    x = kinematic_features(fs)
    assert x.shape == (1, len(KINEMATIC_FEATURES))
    assert x[0].tolist() == pytest.approx([2.0, 6.0, 20.0, 30.0, 10.0, 5.0])


def _split(frames, seed=0):
    codes = pair_codes(frames)
    train_pairs, test_pairs = split_pairs_holdout(int(codes.max()) + 1, 0.3, seed)
    return frames.subset(frames_of_pairs(codes, train_pairs)), frames.subset(frames_of_pairs(codes, test_pairs))


def test_logistic_reaches_high_accuracy_on_separable_data():
    frames = synthetic_frames(n_pairs=40, seed=1, label_noise_s=0.0)
    train, test = _split(frames)
    model = LogisticModel(l2=0.1).fit(train)
    assert success_rate(test.label_pass, model.predict_proba(test)) >= 0.9
    coef = dict(zip(KINEMATIC_FEATURES, model.coef_, strict=True))
    assert coef["ttc_target"] < 0 < coef["ttc_interacting"]  # later arrival of T -> less likely to pass


def test_logistic_fit_is_a_stationary_point_of_the_penalised_loss():
    frames = synthetic_frames(n_pairs=20, seed=2, label_noise_s=1.0)
    model = LogisticModel(l2=2.0).fit(frames)
    x = (kinematic_features(frames) - model.mean_) / model.scale_
    y = frames.label_pass.astype(float)
    resid = model.predict_proba(frames) - y
    assert abs(resid.sum()) < 1e-3  # unpenalised intercept
    np.testing.assert_allclose(x.T @ resid + 2.0 * model.coef_, 0.0, atol=1e-3)
    assert np.allclose(model.mean_, kinematic_features(frames).mean(axis=0))


def test_logistic_with_one_class_predicts_the_smoothed_base_rate():
    fs = frames_from_last_samples([-20.0, -10.0, -5.0], [10.0, 5.0, 2.0], [-30.0] * 3, [10.0] * 3, [True] * 3)
    p = LogisticModel().fit(fs).predict_proba(fs)
    np.testing.assert_allclose(p, 3.5 / 4.0)


def test_logistic_errors():
    fs = frames_from_last_samples([-20.0], [10.0], [-30.0], [10.0], [True])
    with pytest.raises(RuntimeError, match="before fit"):
        LogisticModel().predict_proba(fs)
    with pytest.raises(ValueError, match="l2"):
        LogisticModel(l2=-1.0)
    fs.v_T[0, -1] = np.nan
    with pytest.raises(ValueError, match="'v_T'"):
        LogisticModel().fit(fs)

"""Footprint skill scores (solver.skill) against tables worked by hand, chance, and scipy's Mann-Whitney U."""

import math

import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from solver.skill import auroc, confusion, scores

# observed            predicted
#  1 1 0 0             1 1 1 0
#  1 1 0 0             1 0 0 0
#  0 0 0 0             0 0 1 0
#  0 0 0 1             0 0 0 0
OBS = np.array([[1, 1, 0, 0], [1, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]], dtype=bool)
PRED = np.array([[1, 1, 1, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 0]], dtype=bool)
# tp: (0,0) (0,1) (1,0) = 3;  fp: (0,2) (2,2) = 2;  fn: (1,1) (3,3) = 2;  tn: 16 - 7 = 9
# csi = 3/7;  hss = 2 (3*9 - 2*2) / ((3+2)(2+9) + (3+2)(2+9)) = 46/110;  tpr = 3/5;  fpr = 2/11
ROW_WEIGHT = np.array([1.0, 2.0, 3.0, 4.0])[:, None] * np.ones((1, 4))
# weighted by row (1, 2, 3, 4): tp 1+1+2 = 4;  fp 1+3 = 4;  fn 2+4 = 6;  tn 40 - 14 = 26
NOT_LAST_ROW = np.arange(4)[:, None] * np.ones((1, 4), dtype=int) < 3
# without the last row: tp 3, fp 2, fn 1 (3,3 is gone), tn 12 - 6 = 6; weighted by row as well: 4, 4, 2, 24 - 10 = 14


def test_the_4x4_confusion_table_worked_by_hand():
    assert confusion(PRED, OBS) == dict(tp=3, fp=2, fn=2, tn=9)
    assert confusion(PRED, OBS, weights=ROW_WEIGHT) == dict(tp=4.0, fp=4.0, fn=6.0, tn=26.0)
    assert confusion(PRED, OBS, valid=NOT_LAST_ROW) == dict(tp=3, fp=2, fn=1, tn=6)
    assert confusion(PRED, OBS, weights=ROW_WEIGHT, valid=NOT_LAST_ROW) == dict(tp=4.0, fp=4.0, fn=2.0, tn=14.0)
    assert confusion(PRED, OBS, weights=25.0) == dict(tp=75.0, fp=50.0, fn=50.0, tn=225.0)   # a cell area


def test_the_4x4_scores_worked_by_hand():
    s = scores(PRED, OBS)
    assert s["csi"] == pytest.approx(3 / 7) and s["hss"] == pytest.approx(46 / 110)
    assert s["tpr"] == pytest.approx(3 / 5) and s["fpr"] == pytest.approx(2 / 11)
    assert (s["tp"], s["fp"], s["fn"], s["tn"]) == (3, 2, 2, 9)
    w = scores(PRED, OBS, weights=ROW_WEIGHT)
    # 2 (4*26 - 4*6) / ((4+6)(6+26) + (4+4)(4+26)) = 160 / 560
    assert w["csi"] == pytest.approx(4 / 14) and w["hss"] == pytest.approx(160 / 560)
    assert w["tpr"] == pytest.approx(4 / 10) and w["fpr"] == pytest.approx(4 / 30)


def test_a_perfect_prediction_scores_one_and_raises_no_false_alarm():
    s = scores(OBS, OBS)
    assert (s["csi"], s["hss"], s["tpr"], s["fpr"]) == (1.0, 1.0, 1.0, 0.0)
    everything = np.ones((3, 3), dtype=bool)
    s = scores(everything, everything)                          # no negative cell: hss and fpr are undefined
    assert s["csi"] == 1.0 and math.isnan(s["hss"]) and math.isnan(s["fpr"])
    s = scores(~everything, ~everything)                        # nothing observed, nothing predicted
    assert math.isnan(s["csi"]) and math.isnan(s["tpr"]) and s["fpr"] == 0.0


def test_a_prediction_independent_of_the_observation_has_no_skill():
    rng = np.random.default_rng(7)
    obs = rng.random((1000, 1000)) < 0.2
    pred = rng.random((1000, 1000)) < 0.35
    s = scores(pred, obs)
    assert abs(s["hss"]) < 0.02
    assert s["tpr"] == pytest.approx(0.35, abs=0.01) and s["fpr"] == pytest.approx(0.35, abs=0.01)
    # the complement is worse than chance: tp = tn = 0, fp = N, fn = P, so hss = -2 N P / (P^2 + N^2)
    n_pos, n_neg = float(obs.sum()), float((~obs).sum())
    assert scores(~obs, obs)["hss"] == pytest.approx(-2 * n_neg * n_pos / (n_pos ** 2 + n_neg ** 2))


@pytest.mark.parametrize("kw, match", [(dict(predicted=PRED.astype(float)), "predicted must be a boolean mask"),
                                       (dict(observed=OBS[:3]), r"predicted must have shape \(3, 4\)"),
                                       (dict(valid=np.ones((4, 4))), "valid must be a boolean"),
                                       (dict(weights=-ROW_WEIGHT), "weights must be finite and >= 0")])
def test_bad_masks_and_weights_are_refused(kw, match):
    args = dict(predicted=PRED, observed=OBS)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        scores(**args)


def test_auroc_is_the_mann_whitney_statistic_with_ties():
    rng = np.random.default_rng(11)
    obs = rng.random((60, 70)) < 0.3
    score = rng.integers(0, 8, obs.shape) + obs * rng.integers(0, 3, obs.shape)   # ties, some skill
    pos, neg = score[obs], score[~obs]
    u = mannwhitneyu(pos, neg).statistic
    assert auroc(score, obs) == pytest.approx(u / (pos.size * neg.size), rel=1e-12)
    valid = rng.random(obs.shape) < 0.6
    pos, neg = score[obs & valid], score[~obs & valid]
    assert auroc(score, obs, valid=valid) == pytest.approx(mannwhitneyu(pos, neg).statistic / (pos.size * neg.size),
                                                           rel=1e-12)


def test_weighted_auroc_equals_the_auroc_of_cells_repeated_weight_times():
    rng = np.random.default_rng(12)
    obs = rng.random(500) < 0.4
    score = (rng.integers(0, 6, 500) + obs * rng.integers(0, 2, 500)).astype(float)    # ties across classes
    w = rng.integers(0, 4, 500)
    rep_score, rep_obs = np.repeat(score, w), np.repeat(obs, w)
    expected = auroc(rep_score, rep_obs)
    assert auroc(score, obs, weights=w) == pytest.approx(expected, rel=1e-12)
    u = mannwhitneyu(rep_score[rep_obs], rep_score[~rep_obs]).statistic
    assert expected == pytest.approx(u / (rep_obs.sum() * (~rep_obs).sum()), rel=1e-12)


def test_a_separating_score_gives_one_and_its_negation_zero():
    rng = np.random.default_rng(13)
    obs = rng.random((40, 40)) < 0.25
    score = np.where(obs, 1.0 + rng.random(obs.shape), rng.random(obs.shape))
    assert auroc(score, obs) == 1.0 and auroc(-score, obs) == 0.0
    assert auroc(np.zeros(obs.shape), obs) == 0.5                # a constant score: every pair a tie
    assert math.isnan(auroc(score, np.zeros(obs.shape, dtype=bool)))
    assert math.isnan(auroc(score, obs, weights=np.where(obs, 0.0, 1.0)))   # no positive weight


def test_auroc_refuses_nan_scores_inside_the_domain():
    score = np.array([[0.1, np.nan], [0.7, 0.4]])
    obs = np.array([[False, False], [True, False]])
    with pytest.raises(ValueError, match="score has NaN"):
        auroc(score, obs)
    assert auroc(score, obs, valid=np.isfinite(score)) == 1.0

"""Gauge-record summaries (solver.hydrograph) on records whose answers are known by construction, and the
categorical snout criterion in a study."""

import math

import numpy as np
import pytest

from ensemble.study import Study
from ensemble.task import parameter_attrs
from solver.hydrograph import run_summary, summarize


def _two_surges(t, gap):
    return 0.3 * np.exp(-((t - 2.0) / 0.3) ** 2) + 0.2 * np.exp(-((t - 2.0 - gap) / 0.3) ** 2)


def test_surges_are_counted_by_prominence_and_noise_is_not():
    t = np.arange(0.0, 10.0, 0.01)
    rng = np.random.default_rng(0)
    noise = 0.01 * rng.standard_normal(t.size)          # the records' depth noise, about 1 cm
    assert summarize(t, _two_surges(t, 3.0) + noise).surges == 2
    assert summarize(t, _two_surges(t, 0.2)).surges == 1  # merged into one wave
    assert summarize(t, 0.3 * np.exp(-((t - 2.0) / 0.3) ** 2) + noise).surges == 1


def test_arrival_peak_and_duration_of_a_trapezoid():
    t = np.arange(0.0, 10.0, 0.01)
    h = np.interp(t, [0.0, 1.0, 2.0, 4.0, 5.0, 10.0], [0.0, 0.0, 0.2, 0.2, 0.0, 0.0])
    g = summarize(t, h)
    assert g.arrival == pytest.approx(1.05, abs=0.011)    # h = 1 cm at 1 + 0.01 / 0.2 s
    assert g.peak_depth == pytest.approx(0.2)
    # above 5 cm from 1.25 s to 4.75 s
    assert g.time_above == pytest.approx(3.5, abs=0.02)
    assert g.surges == 1 and math.isnan(g.lambda_front)


def test_front_and_body_lambda_are_ratios_of_sums_and_uneven_clocks_do_not_bias_them():
    # a run's gauges come at every step: an uneven clock, resampled before summing
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.001, 0.005, size=3000))
    h = np.where((t > 1.0) & (t < 6.0), 0.2, 0.0)
    lam = np.where(t < 1.2, 0.1, 0.8)                     # a drained front 0.2 s long, a fluidised body
    g = run_summary(t, h, lam)
    # the steps at 1 s and 1.2 s are blurred over one input interval (< 5 ms) by the resampling
    assert g.lambda_front == pytest.approx(0.1, abs=0.03)
    assert g.lambda_body == pytest.approx(0.8, abs=1e-9)
    # measured form: p and sigma in kPa, the ratio of their sums
    sigma = 20.0 * h
    same = summarize(t, h, sigma, lam * sigma)
    assert same.lambda_body == pytest.approx(g.lambda_body) and same.lambda_front == pytest.approx(g.lambda_front)


def test_a_record_that_never_arrives():
    t = np.linspace(0.0, 5.0, 501)
    g = summarize(t, np.full(t.size, 0.005), np.zeros(t.size), np.zeros(t.size))
    assert math.isnan(g.arrival) and g.surges == 0 and g.time_above == 0.0 and math.isnan(g.lambda_body)
    with pytest.raises(ValueError, match="same length"):
        summarize(t, t[:-1])


def _study(spec):
    return Study.model_validate(dict(name="s", scene=dict(experiment="usgs_flume_unconfined"),
                                     parameters=dict(snout_criterion=spec), design=dict(kind="grid")))


def test_the_snout_criterion_is_a_categorical_parameter_of_a_study():
    s = _study({"values": ["gradient", "none", "step"]})
    assert s.parameters["snout_criterion"].values == [0.0, 2.0, 1.0]
    assert [s.member_pore_pressure({"snout_criterion": c}).snout_criterion for c in (0.0, 1.0, 2.0)] == \
        ["gradient", "step", "none"]
    attrs = parameter_attrs("snout_criterion")
    assert attrs["flag_values"] == [0, 1, 2] and attrs["flag_meanings"] == "gradient step none"
    for bad in ("steep", 3, 0.5):
        with pytest.raises(ValueError, match=r"snout_criterion.*gradient \(0\), step \(1\), none \(2\)"):
            _study({"values": [bad]})

"""CUSUM health decision: false-alarm control verified by simulation, detection delay."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.errors import InputError
from validation.estimators.loss_distributions import thesis_azimuth_loss
from validation.estimators.measurement_model import noise_std_from_snr, simulate
from validation.estimators.sequential import (
    CusumMonitor,
    _llr_streams,
    calibrate_threshold,
    cusum_statistic,
    detection_delay,
    first_alarm,
    threshold_for_rate,
)

LOSS = thesis_azimuth_loss(np.deg2rad(3.0))
S = noise_std_from_snr(20.0)
Q0, Q1 = 1.0, 0.9  # healthy, alarm level


def test_lorden_threshold_bounds_the_false_alarm_rate():
    """h = log(1/r), r = 0.01: on healthy streams (Q = 1) the false alarms per target, counted
    with a restart after each alarm over 200 streams × 1000 targets, stay below r + 4 SE
    (Poisson SE of the count). The bound is conservative, so the rate is typically well below r."""
    rng = np.random.default_rng(0)
    h = threshold_for_rate(0.01)
    lam = _llr_streams(rng, LOSS, S, Q0, Q0, Q1, 1, 100, 1000)
    alarms = 0
    for row in lam:
        w = 0.0
        for x in row:
            w = max(0.0, w + x)
            if w >= h:
                alarms, w = alarms + 1, 0.0
    rate = alarms / lam.size
    assert rate < 0.01 + 4 * np.sqrt(0.01 / lam.size)


@pytest.mark.slow  # 13 s on a 2-vCPU VM (2 × 2000 simulated streams): not in ./run.sh quick
def test_calibrated_threshold_gives_the_chosen_false_alarm_probability():
    """h calibrated for P(alarm within 50 targets | healthy) = 0.05 on 2000 streams; on 2000
    independent streams the observed probability is 0.05 within 4 SE (binomial SE of both the
    calibration and the check, combined)."""
    h = calibrate_threshold(
        np.random.default_rng(1), LOSS, S, Q0, Q1, alpha=0.05, horizon=50, n_sim=2000
    )
    lam = _llr_streams(np.random.default_rng(2), LOSS, S, Q0, Q0, Q1, 1, 2000, 50)
    p = np.mean(first_alarm(lam, h) > 0)
    assert abs(p - 0.05) < 4 * np.sqrt(2 * 0.05 * 0.95 / 2000)


def test_detection_delay_shrinks_with_the_degradation():
    """Mean delay (targets) for Q_true = 0.9, 0.8, 0.7 with h = log(1000), 300 streams each:
    strictly decreasing, each step larger than 4 SE of the difference, no stream without alarm."""
    rng = np.random.default_rng(3)
    h = threshold_for_rate(1e-3)
    ds = detection_delay(
        rng, LOSS, S, Q0, Q1, h, [0.9, 0.8, 0.7], n_sim=300, max_targets=2000, seed=3
    )
    assert np.all(ds.miss_fraction.values == 0)
    d, se = ds.mean_delay.values, ds.mean_delay_se.values
    for i in range(2):
        assert d[i] - d[i + 1] > 4 * np.hypot(se[i], se[i + 1])
    assert ds.attrs["seed"] == "3" and ds.mean_delay.attrs["units"] == "targets"


def test_online_monitor_matches_batch_cusum():
    """CusumMonitor fed one target at a time reproduces the batch statistic and alarm index."""
    rng = np.random.default_rng(5)
    y = simulate(rng, 0.85, LOSS, S, 200, 3)
    mon = CusumMonitor(LOSS, S, Q0, Q1, threshold_for_rate(1e-3))
    stats_online = []
    for row in y:
        mon.update(row)
        stats_online.append(mon.statistic)
    from validation.estimators.sequential import per_target_llr

    lam = per_target_llr(y.mean(1), 3, LOSS, S, Q0, Q1)
    np.testing.assert_allclose(stats_online, cusum_statistic(lam), rtol=1e-12)
    assert mon.alarm_at == first_alarm(lam, mon.threshold)


def test_bad_monitor_settings():
    with pytest.raises(InputError):
        CusumMonitor(LOSS, S, 1.0, 1.2, 5.0)
    with pytest.raises(InputError):
        threshold_for_rate(0.0)

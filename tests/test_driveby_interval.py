"""Q̂'s interval with the loss model's uncertainty (validation/driveby/health.py): the
combination against a direct computation, and its coverage in a simulated two-stage world."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from validation.driveby import health


def test_unit_mean_standard_error_is_the_two_stage_formula():
    # four units with pose draws whose unit means are exactly 0.95, 0.96, 0.97, 0.98 (each
    # unit's draws symmetric about its mean): s1 = sd of those four, se = s1/2
    offsets = np.array([-0.004, -0.001, 0.001, 0.004])
    means = np.array([0.95, 0.96, 0.97, 0.98])
    samples = (means[:, None] + offsets[None, :]).ravel()
    members = np.repeat(np.arange(4), offsets.size)
    rel, dof = health.loss_mean_uncertainty(samples, members, 4)
    s1 = math.sqrt(sum((m - 0.965) ** 2 for m in means) / 3)  # written out: ddof = 1
    assert rel == pytest.approx(s1 / 2 / 0.965, rel=1e-12) and dof == 3
    # unlabelled draws: sd of all draws over sqrt(K)
    rel_all, dof_all = health.loss_mean_uncertainty(samples, None, 4)
    assert rel_all == pytest.approx(np.std(samples, ddof=1) / 2 / 0.965, rel=1e-12)
    assert dof_all == 3
    # one unit: the spread between units is not identifiable
    assert health.loss_mean_uncertainty(samples[:4], members[:4], 1)[0] == math.inf


def test_combination_against_a_direct_computation():
    q, lo, hi, conf = 0.9, 0.88, 0.925, 0.95
    z = stats.norm.ppf(0.975)
    # noise-dominated limit (dof = inf): relative variances add, side by side, in ln Q
    r = 0.01
    got = health.interval_with_loss_model(q, (lo, hi), r, conf)
    u_lo = math.log(q / lo) / z
    u_hi = math.log(hi / q) / z
    assert got[0] == pytest.approx(q * math.exp(-z * math.sqrt(u_lo**2 + r**2)), rel=1e-12)
    assert got[1] == pytest.approx(q * math.exp(z * math.sqrt(u_hi**2 + r**2)), rel=1e-12)
    # with K = 8 units (7 dof): Student's t at the Welch–Satterthwaite dof, written out
    nu = (u_lo**2 + r**2) ** 2 / (r**4 / 7)
    k = stats.t.ppf(0.975, nu)
    got7 = health.interval_with_loss_model(q, (lo, hi), r, conf, 7.0)
    assert got7[0] == pytest.approx(q * math.exp(-k * math.sqrt(u_lo**2 + r**2)), rel=1e-12)
    assert got7[0] < got[0] and got7[1] > got[1]
    # no loss-model uncertainty: the noise interval itself; unknown: [0, inf)
    assert health.interval_with_loss_model(q, (lo, hi), 0.0, conf, 7.0) == \
        pytest.approx((lo, hi), rel=1e-12)
    assert health.interval_with_loss_model(q, (lo, hi), math.inf, conf) == (0.0, math.inf)


def test_combined_interval_covers_q_when_the_loss_model_comes_from_few_units():
    """A two-stage world: units' mean losses m ~ N(0.96, 0.013²), poses add N(0, 0.007²) (the
    class-m spreads of docs/driveby.md). Each trial: K = 4 calibration units × 400 draws make
    p(L); a road of 40 fresh units (own poses) measured with noise sd 0.01; Q = 0.9. The loss
    model's mean error (0.68 % relative) dominates the noise part (≈ 0.3 %), so the noise-only
    interval must under-cover and the combined one must cover at its level.

    Tolerance: 4 binomial SE of a coverage over n trials, √(0.95 · 0.05/n) (the combination is
    first order in small relative errors, ~1 %, so its own error is second order, ~1e-4).
    Noise-only: 2Φ(z u_n/√(u_n² + u_L²)) − 1 ≈ 0.5 from the same numbers; asserted only to lie
    4 SE below 0.95.
    """
    rng = np.random.default_rng(20261215)
    q_true, mu, sb, sw, k_units, n_draws, n_t, noise = 0.9, 0.96, 0.013, 0.007, 4, 400, 40, 0.01
    n_trials = 400
    cover = cover_noise = 0
    for _ in range(n_trials):
        units = rng.normal(mu, sb, k_units)
        members = rng.integers(0, k_units, n_draws)
        cal = units[members] + rng.normal(0, sw, n_draws)
        loss = health.loss_for("extended", cal)
        l_road = rng.normal(mu, sb, n_t) + rng.normal(0, sw, n_t)
        ybar = q_true * l_road + rng.normal(0, noise, n_t)
        e = health.estimate_q(ybar, np.full(n_t, noise**2), loss, 0.95)
        rel, dof = health.loss_mean_uncertainty(cal, members, k_units)
        lo, hi = health.interval_with_loss_model(e.Q_hat, e.interval, rel, 0.95, dof)
        cover += lo <= q_true <= hi
        cover_noise += e.interval[0] <= q_true <= e.interval[1]
    se = math.sqrt(0.95 * 0.05 / n_trials)
    assert cover / n_trials == pytest.approx(0.95, abs=4 * se)
    assert cover_noise / n_trials < 0.95 - 4 * se

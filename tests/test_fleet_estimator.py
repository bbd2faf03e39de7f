"""The fleet's joint estimator (issue 20, items 1–2): q_i, r_j, w(t), alarms, attribution.

Every test draws its data from :func:`validation.fleet.synthetic.synthetic_passes` with a fixed
seed and checks a fact fixed before the run: the truth it simulated, a binomial interval, or a
closed form. Tolerances are stated with their reason beside each assertion.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from validation.fleet.estimator import estimate_store
from validation.fleet.model import (
    DB,
    IdentifiabilityError,
    fit_passes,
    loss_prior_db,
    q_to_db,
    single_car_fit,
)
from validation.fleet.sequential import FleetState, thresholds
from validation.fleet.synthetic import synthetic_passes


def binom_interval(n: int, p: float, level: float = 0.999) -> tuple[int, int]:
    """Central binomial interval of the count (two-sided, ``level``)."""
    lo, hi = stats.binom.interval(level, n, p)
    return int(lo), int(hi)


# -- identifiability ---------------------------------------------------------------------------

def _two_islands(seed=0):
    """Cars 0–9 drive reflectors 0–4 only, cars 10–19 reflectors 5–9 only."""
    ds = synthetic_passes(20, 10, 2, seed=seed)
    car, refl = ds.car.values, ds.reflector.values
    keep = ((car < 10) & (refl < 5)) | ((car >= 10) & (refl >= 5))
    return ds.isel({"pass": np.flatnonzero(keep)})


def test_disconnected_graph_is_an_identifiability_error():
    ds = _two_islands()
    with pytest.raises(IdentifiabilityError) as err:
        estimate_store(ds)
    assert err.value.sizes == [(10, 5), (10, 5)]
    out = estimate_store(ds, on_disconnected="per_component")
    assert out["components"] == [[10, 5], [10, 5]]
    comp = {c["id"]: c["component"] for c in out["cars"]}
    assert len({comp[i] for i in range(10)}) == 1 and comp[0] != comp[10]


def test_connected_graph_identifies_offsets_to_the_truth():
    """One day, no noise outliers: the joint fit recovers every car and reflector within
    5 of its own standard errors (a 5σ bound: P(any of 250 exceeds) < 1.5e-4 if the errors are
    N(0, se²)); the reflectors after removing the gauge's common shift (median of the truth −
    μ_r, which no data can tell)."""
    ds = synthetic_passes(200, 50, 1, seed=11, rain_days=1, outlier_prob=0.0, film_sd_db=0.0)
    z = ds.y_db.values.astype(float) - ds.model_db.values
    f = fit_passes(ds.car.values, ds.reflector.values, ds.weather_bin.values, z,
                   ds.sd_db.values.astype(float), 200, 50)
    assert f.converged and f.n_components == 1
    tq, tr = ds.true_q_db.values[0], ds.true_r_db.values[0]
    assert np.all(np.abs(f.m_q - tq) < 5 * np.sqrt(f.var_q))
    shift = np.median(tr) - (-0.5)
    assert np.all(np.abs(f.m_r - (tr - shift)) < 5 * np.sqrt(f.var_r))


# -- the done-when scenario ------------------------------------------------------------------

@pytest.mark.parametrize("seed", [3, 4, 5])
def test_done_when_car7_and_reflector12_found_and_attributed(seed):
    """200 cars × 50 reflectors × 30 days, car 7 at −3 dB, reflector 12 at −4 dB, 5 rain days:
    exactly car 7 and reflector 12 alarm, each attributed to itself; Q̂_7 within 0.05 of
    10^(−0.3) = 0.501 (the issue's tolerance) and within 4 of its standard errors of the truth."""
    ds = synthetic_passes(200, 50, 30, seed=seed, car_faults={7: (-3.0, 0)},
                          reflector_faults={12: (-4.0, 0)}, rain_days=5)
    out = estimate_store(ds)
    assert out["car_alarms"] == [7]
    assert out["reflector_alarms"] == [12]
    car7 = out["cars"][7]
    assert abs(car7["q_hat"] - 10 ** -0.3) < 0.05
    assert abs(car7["q_hat_db"] - (-3.0)) < 4 * car7["se_db"]
    lo, hi = car7["q_interval"]
    assert lo < car7["q_hat"] < hi < 0.8
    att = {(a["unit"], a["id"]): a for d in out["days"] for a in d["attribution"]}
    assert att[("car", 7)]["cause"] == "car"
    ev = att[("car", 7)]["evidence"]
    assert ev["n_low_here_fine_elsewhere"] > ev["n_reflectors"] / 2
    assert att[("reflector", 12)]["cause"] == "reflector"
    ev = att[("reflector", 12)]["evidence"]
    assert ev["n_cars_low"] > ev["n_cars"] / 2
    assert set(att) == {("car", 7), ("reflector", 12)}
    # the reflector's loss: the truth (base −0.5 ± 0.5 plus −4) inside 4 standard errors
    r12 = out["reflectors"][12]
    assert abs(r12["loss_db"] - float(ds.true_r_db.values[0, 12])) < 4 * r12["se_db"]


# -- false alarms ------------------------------------------------------------------------------

def test_no_fault_family_wise_false_alarm_rate_within_binomial_bound():
    """Healthy fleets (30 cars × 10 reflectors × 5 days, rain on 2 days, outliers) over 30 seeds
    at family_rate 0.2: the number of seeds with any alarm must not exceed the upper end of the
    99.9 % binomial interval at p = 0.2 (the bound is conservative — healthy units sit far above
    the thresholds — so the count is expected well below; the tiny fleet is the stated
    Bonferroni scaling, thresholds ln(2UD/α), at a rate large enough to see)."""
    seeds = range(100, 130)
    hits = 0
    for s in seeds:
        ds = synthetic_passes(30, 10, 5, seed=s, rain_days=2)
        out = estimate_store(ds, family_rate=0.2)
        hits += bool(out["car_alarms"] or out["reflector_alarms"])
    _, hi = binom_interval(len(seeds), 0.2)
    assert hits <= hi, hits


def test_thresholds_scale_as_stated():
    """z = Φ⁻¹(1 − α/(2UD)), h = ln(2UD/α); the defaults for 200 × 50 × 30."""
    th = thresholds(250, 30, 0.01)
    assert th["z_level"] == pytest.approx(stats.norm.isf(0.005 / 7500), rel=1e-12)
    assert th["h_cusum"] == pytest.approx(np.log(2 * 7500 / 0.01), rel=1e-12)
    assert 4.8 < th["z_level"] < 4.9 and 14.0 < th["h_cusum"] < 14.4
    big = thresholds(11000, 30, 0.01)
    assert big["h_cusum"] - th["h_cusum"] == pytest.approx(np.log(11000 / 250), rel=1e-12)


# -- coverage ----------------------------------------------------------------------------------

def test_car_intervals_cover_at_nominal_and_boundary_test_is_calibrated():
    """100 cars (30 of them exactly at the alarm level q_a = −0.97 dB, the rest healthy) ×
    20 reflectors × 5 days, 6 seeds: the 95 % intervals of q must cover the truth in a
    fraction inside the 99.9 % binomial interval of 0.95 over 600 intervals, and the one-sided
    5 % test 'q̂ + 1.645 se < q_a' must reject the boundary cars (H0 true, at its edge) in a
    fraction inside the 99.9 % binomial interval of 0.05 over 180. (The gauge's common noise
    correlates the cars of a seed weakly: its variance is (π/2)/N ≈ 1.6 % of a car's.)"""
    q_a = float(q_to_db(0.8))
    cover = reject = n_boundary = n = 0
    for s in range(6):
        base = np.zeros(100)
        base[70:] = q_a
        ds = synthetic_passes(100, 20, 5, seed=200 + s, healthy_q_db=base, rain_days=1)
        out = estimate_store(ds)
        for c in out["cars"]:
            lo, hi = (q_to_db(x) for x in c["q_interval"])
            truth = base[c["id"]]
            cover += lo <= truth <= hi
            n += 1
            if c["id"] >= 70:
                n_boundary += 1
                reject += c["q_hat_db"] + stats.norm.isf(0.05) * c["se_db"] < q_a
    lo, hi = binom_interval(n, 0.95)
    assert lo <= cover <= hi, cover / n
    lo, hi = binom_interval(n_boundary, 0.05)
    assert lo <= reject <= hi, reject / n_boundary


# -- rain ----------------------------------------------------------------------------------------

def test_rain_hours_raise_no_alarm_even_when_cars_drive_one_hour():
    """Every day rainy (showers to −6 dB), every car on one trip a day (its passes all in one
    hour bin: its health and the hour's weather meet only through the priors of earlier
    days), no fault: no car or reflector alarm at all."""
    ds = synthetic_passes(100, 20, 10, seed=7, rain_days=10, trips=(1, 1))
    out = estimate_store(ds)
    assert out["car_alarms"] == [] and out["reflector_alarms"] == []


def test_rain_hours_are_absorbed_by_the_weather_term():
    """Every day rainy, cars on 1–2 trips (hours linked through the cars that drive twice), no
    fault: no alarm, and each rain hour's ŵ within 0.1 dB + 5 × 0.15 dB of the truth (0.15 dB:
    the standard error of an hour's ŵ from ~10 cars × 7 passes of ~1 dB; 5σ for 250 hours;
    0.1 dB: the hour's mean film loss, which the truth w leaves out). Wet hours are screened
    (validation.fleet.estimator.screen_wet): their ŵ is the median residual of the hour."""
    ds = synthetic_passes(100, 20, 10, seed=7, rain_days=10)
    out = estimate_store(ds)
    assert out["car_alarms"] == [] and out["reflector_alarms"] == []
    tw = ds.true_w_db.values
    rain = np.flatnonzero(tw < 0)
    w = np.array([np.nan if x is None else x for x in out["weather_db"]])
    seen = rain[np.isfinite(w[rain])]
    assert seen.size > 20
    assert np.max(np.abs(w[seen] - tw[seen])) < 0.1 + 5 * 0.15


# -- the CUSUM ---------------------------------------------------------------------------------

def test_cusum_catches_a_step_within_two_days():
    """Car 3 steps to −2 dB on day 15 of 20. The cumulative level test cannot fire (its
    estimate stays above −2·6/21 = −0.57 dB > q_a); the CUSUM's daily increment
    (a − b)(2m − a − b)/(2V) with b ≈ 0, a = q_a = −0.97, m ≈ −2 is 1.47/V, and the car's
    daily variance V (≈ 10 passes of 0.6–1.4 dB, inflated by the day and design factors)
    stays below 0.2 dB², so each post-step day adds more than h/2 = ln(2UD/α)/2 = 6.5: the
    alarm must come on day 15 or 16, of kind 'cusum', attributed to the car."""
    ds = synthetic_passes(100, 20, 20, seed=21, car_faults={3: (-2.0, 15)}, rain_days=3)
    out = estimate_store(ds)
    assert out["car_alarms"] == [3] and out["reflector_alarms"] == []
    day = out["cars"][3]["alarm_day"]
    assert day in (15, 16)
    (att,) = out["days"][day]["attribution"]
    assert att["test"] == "cusum" and att["cause"] == "car"


def test_cusum_catches_a_reflector_drift_before_the_level_test_could():
    """Reflector 5 gets dirty from day 8: −0.5 dB a day, to −5 dB at day 17, of 20 days. The
    cumulative mean of its condition only crosses −3 dB when Σ_d fault_d / (d + 1) < −3 + its
    clean level: the CUSUM must alarm first, and before the fault itself reaches −3 dB
    below clean (day 13) plus 2 days."""
    ds = synthetic_passes(100, 20, 20, seed=31, reflector_faults={5: (-5.0, 8, 10)},
                          rain_days=2)
    out = estimate_store(ds)
    assert out["reflector_alarms"] == [5] and out["car_alarms"] == []
    truth = ds.true_r_db.values[:, 5]
    cum = np.cumsum(truth) / np.arange(1, truth.size + 1)
    level_day = int(np.argmax(cum < -3.0)) if np.any(cum < -3.0) else truth.size
    r5 = out["reflectors"][5]
    assert r5["alarm_day"] < level_day
    assert r5["alarm_day"] <= 8 + 5 + 2
    att = [a for d in out["days"] for a in d["attribution"]]
    assert att[0]["test"] == "cusum" and att[0]["cause"] == "reflector"


# -- memory ------------------------------------------------------------------------------------

def test_state_memory_is_linear_in_units_and_independent_of_passes():
    """The per-day state holds O(N + M + bins) numbers: the same bytes for 3× the passes, and
    for a fleet twice as large exactly the cost per unit times the units (its formula)."""
    sizes = {}
    for scale in (1, 3):
        ds = synthetic_passes(40, 10, 3, seed=5, passes_scale=scale)
        out = estimate_store(ds, return_state=True)
        sizes[scale] = out["_state"].nbytes()
    assert sizes[1] == sizes[3]

    def expected(n, m, bins):
        per_unit = 3 * 8 + 4 + 1 + 4  # info, info_sum, W, alarm_day, alarm_kind, n_days_seen
        return per_unit * (n + m) + 2 * 8 * m + 2 * 8 * bins + 5 * (n + m)  # + labels, seen

    assert FleetState(40, 10, 72, -1.0, -3.0).nbytes() == expected(40, 10, 72)
    assert FleetState(80, 20, 144, -1.0, -3.0).nbytes() == expected(80, 20, 144)
    assert sizes[1] == expected(40, 10, 72)


# -- single car: the thesis's multi-target estimator -------------------------------------------

def test_single_car_reduces_to_the_thesis_multi_target_estimate():
    """One car, K = 40 reflectors, L_j ~ Beta(20, 2.5), 10 frames each at noise 0.05 (σ′
    units), Q = 0.7. The joint fit with the r prior as the only gauge equals its marginal
    closed form (1e-6 dB: the solver's tolerance), and its Q̂ agrees with eq. 4.29's exact MLE
    (:func:`validation.estimators.bayes.estimate`, beta prior on L) within 4 standard
    deviations of their difference. Both estimators are consistent; the MLE is efficient, so
    Var(difference) = Var(Q̂_dB) − Var(Q̂_MLE) (Hausman), Var(Q̂_MLE) from the Cramér–Rao bound
    (:func:`multi_target.crb`), floored at 5 % of Var(Q̂_dB) for the skew the Gaussian-in-dB
    approximation of log L ignores."""
    from validation.estimators.bayes import estimate
    from validation.estimators.loss_distributions import BetaLoss
    from validation.estimators.measurement_model import TargetData
    from validation.estimators.multi_target import crb

    loss = BetaLoss(20.0, 2.5)
    prior = loss_prior_db(loss)
    Q, K, n, s = 0.7, 40, 10, 0.05
    for seed in range(6):
        rng = np.random.default_rng(seed)
        y = Q * loss.rvs(K, rng)[:, None] + s * rng.standard_normal((K, n))
        mle = estimate(TargetData.from_matrix(y), loss, s, with_interval=False).Q_hat
        ybar = y.mean(axis=1)
        f = single_car_fit(10 * np.log10(ybar), DB * s / np.sqrt(n) / ybar, np.arange(K), prior)
        assert f["q_db"] == pytest.approx(f["q_closed_form_db"], abs=1e-6)
        var_db = (f["Q_hat"] / DB) ** 2 * f["var_db2"]
        sd_diff = np.sqrt(max(var_db - crb(loss, Q, s, K, n), 0.05 * var_db))
        assert abs(f["Q_hat"] - mle) < 4 * sd_diff, (seed, f["Q_hat"], mle)
        assert f["interval"][0] < Q < f["interval"][1] or abs(f["Q_hat"] - Q) < 4 * np.sqrt(var_db)


def test_progress_and_json_keys():
    """The command line's contract: the keys of the issue, progress called once per day."""
    ds = synthetic_passes(20, 8, 3, seed=1)
    calls = []
    out = estimate_store(ds, progress=lambda d, n: calls.append((d, n)))
    assert calls == [(1, 3), (2, 3), (3, 3)]
    assert {"cars", "reflectors", "car_alarms", "reflector_alarms", "days"} <= set(out)
    assert set(out["cars"][0]) >= {"id", "q_hat", "q_interval", "alarm"}
    assert set(out["reflectors"][0]) >= {"id", "loss_db", "loss_interval_db", "alarm"}
    assert set(out["days"][0]) >= {"day", "car_alarms", "reflector_alarms", "attribution"}
    import json

    json.dumps(out)

"""Fleet health (issue 20, item 6): the joint estimator of :mod:`validation.fleet` on simulated
fleets whose truth is known, each check against an expectation fixed before the run.

The fleets are the simulator's (:mod:`validation.fleet.simulate`: the drive-by physics through
the pass templates, routes, rain with wet radomes and water films, the pass noise at the true
level). The templates, the expensive part (~5 s), are built once, for the issue's road of 50
reflectors and seed 3 (:data:`PHYSICS_SEED`), and shared by every fleet of the suite: each
fleet keeps its own seed for its routes, speed classes, rain schedule and day streams, and a
fleet of M < 50 reflectors takes the first M of the road. The manufactured reflectors are thus
the same population in every fleet (what differs between seeds is everything a day brings);
for seed 3 the fleet is exactly ``cornercal fleet simulate --seed 3`` (the done-when run). The
passes are kept in memory in the store's layout (:func:`fleet_dataset`) and given to
:func:`validation.fleet.estimator.estimate_store` as a Dataset: no Zarr store is written.

Full profile (207 s wall on the shared 2-vCPU VM):

* **no faults, family-wise false-alarm rate**: 40 dry fleets of 40 cars × 12 reflectors × 6 days
  at ``family_rate = 0.2``; the number of fleets with any alarm must not exceed the 99 %
  quantile of Binomial(40, 0.2) (the stated rate is an upper bound: the Bonferroni and Ville
  bounds are conservative, so a count far below it is expected; the check can only fail if the
  rate exceeds 0.2). The thresholds are z = Φ⁻¹(1 − α/(2UD)), h = ln(2UD/α): the per-test levels
  depend on α/(UD) alone, so the small fleet at α = 0.2 (α/(2UD) = 3.2·10⁻⁴) tests the same
  construction as the default (α = 0.01 over 200 × 50 × 30: 6.7·10⁻⁷), further out in the
  tails of the same Gaussian statistics. Dry, because rain is its own check (below), and because
  in fleets this small an hour of rain is often read by one car alone (docs/fleet.md,
  "Limitations"). The issue's fleets of the next check add the default rate itself: fleets with
  any alarm besides the two faults must not exceed the 99 % quantile of Binomial(n, 0.01).
* **the done-when case over seeds**: n = 25 fleets of 200 cars × 50 reflectors × 30 days with
  ``car:7:-3`` and ``reflector:12:-4`` and 5 rain days (seeds 3 … 27). Success in a seed: the
  alarms are exactly car 7 and reflector 12, each attributed to itself, and |Q̂₇ − 10^(−0.3)| <
  0.05 (the issue's tolerance). The check is "no failure in 25 seeds": that proves a success
  probability ≥ 0.887 at 95 % confidence (Clopper–Pearson, one-sided: 0.05^(1/25)), not the
  issue's 99 % (which would need 299 seeds without a failure); docs/fleet.md says so. Car 7's
  95 % interval must cover the truth (−3 dB) in at least the 1 % quantile of Binomial(25, 0.95)
  seeds (21).
* **a rain day raises no car alarm**: in those 25 fleets (125 rain days) no car other than car 7
  may alarm on a rain day (at most the 99 % quantile of Binomial(25, 0.01) fleets: each fleet's
  family-wise probability is ≤ 0.01), and in 2 fleets of 200 × 50 × 10 raining every day, with
  no fault, no car may alarm (the same bound).
* **detection delay against fault size**: dry fleets of 100 × 30 × 20, 4 seeds; steps on day 8 —
  8 cars at −0.5 … −3 dB in one fleet, 7 reflectors at −1 … −6 dB in another. The CUSUM's
  expected delay (Wald/Lorden: E τ ≈ h / E λ, the drift per day of the log-likelihood ratio) is
  computed from the estimator's own thresholds and each unit's daily variance V (its
  state's days seen / information): E λ = (a − b)(2(b + δ) − a − b)/(2V), b the unit's level
  before the step, a = min(threshold, b − 0.5 dB) (the H1 of :mod:`validation.fleet.sequential`),
  delay ≥ 1 day. The check: every fault whose drift is at least h a day (theory: the first day)
  is found within 2 days of its start (the first day plus one day of overshoot), and attributed
  to itself — a car's step counted as δ(1 − 1/n), n the mean number of cars in its hour bin
  (~5 here): the bin's weather term, fitted from those cars, takes 1/n of one car's drop. The
  whole curve is a dataset (figure) beside the theory; attribution accuracy against fault size
  comes from the same fleets.
* **one car alone**: the joint fit (:func:`validation.fleet.model.single_car_fit`, gauge "prior")
  against the thesis's multi-target MLE of eq. 4.29 (:func:`validation.estimators.bayes.
  estimate`, what ``cornercal estimate --method multi-target`` runs) on the same data (1 car,
  40 reflectors with L ~ Beta(20, 2.5), 10 frames each, noise 0.05, Q = 0.7; 6 seeds): the
  largest |Q̂_joint − Q̂_MLE| / sd(difference) ≤ 4, sd from Hausman's Var(Q̂_dB) − Var(Q̂_MLE)
  (Cramér–Rao) floored at 5 % of Var(Q̂_dB); and, as a consistency record, the fit's q̂ against
  its own marginal closed form (1e-6 dB, the solver's tolerance).

Quick profile (~20 s): seed 3 of the done-when case (its checks for one seed), 5 dry small
fleets at α = 0.2, one all-rain fleet, one seed of each delay fleet, 2 single-car seeds; the
same datasets, so the report's fleet section has all its figures.

Datasets (the report's fleet section): the reflectors' conditions along the road with their
intervals, the cars' Q̂ with intervals (both from the seed-3 fleet), alarms and screened rain
hours per day (the same fleet), attribution accuracy and detection delay against fault size,
and the false-alarm tally (a table).
"""

from __future__ import annotations

import json
import math

import numpy as np
import xarray as xr
from scipy import stats

from validation.checks import SuiteResult, check_close, consistency, suite

#: The templates' seed (manufacturing pool and installation poses) and the issue's road.
PHYSICS_SEED = 3
DONE_WHEN = dict(n_cars=200, n_reflectors=50, n_days=30)
DONE_FAULTS = ("car:7:-3", "reflector:12:-4")
DONE_RAIN_DAYS = 5
#: The issue's tolerance on Q̂₇ (linear), around 10^(−0.3).
Q7_TOL = 0.05
#: Dry small fleets of the family-wise false-alarm check, at a rate a few seeds can see.
FA_FLEET = dict(n_cars=40, n_reflectors=12, n_days=6)
FA_RATE = 0.2
#: Delay fleets: the fault starts on DELAY_DAY0 of DELAY_FLEET's days.
DELAY_FLEET = dict(n_cars=100, n_reflectors=30, n_days=20)
DELAY_DAY0 = 8
CAR_SIZES_DB = (-0.5, -0.55, -0.6, -0.8, -1.0, -1.5, -2.0, -3.0)
CAR_IDS = tuple(10 + 10 * k for k in range(len(CAR_SIZES_DB)))
REFL_SIZES_DB = (-1.0, -1.6, -1.8, -2.0, -3.0, -4.0, -6.0)
REFL_IDS = tuple(2 + 4 * k for k in range(len(REFL_SIZES_DB)))
#: Binomial quantile of the count checks (one-sided, 1 %).
QUANTILE = 0.99

PROFILE = {
    "full": dict(fa_seeds=40, done_seeds=25, rain_seeds=2, delay_seeds=4, single_seeds=6),
    "quick": dict(fa_seeds=5, done_seeds=1, rain_seeds=1, delay_seeds=1, single_seeds=2),
}

SOURCE_SIM = ("validation.fleet.simulate (drive-by physics templates, seeded routes, rain and "
              "noise): the simulated truth, never read by the estimator")

_PHYSICS: dict = {}
#: FleetSetup fields the templates fill (validation.fleet.simulate.add_physics).
PHYSICS_FIELDS = ("n_lanes", "speeds_kmh", "spacing_m", "model_db", "var_a", "var_b",
                  "headroom_db", "sd_db", "film", "templates_info", "physics_info")


def physics():
    """The pass templates of the issue's road (50 reflectors, seed 3), built once."""
    if "setup" not in _PHYSICS:
        from validation.fleet import simulate

        base = simulate.plan(DONE_WHEN["n_cars"], DONE_WHEN["n_reflectors"],
                             DONE_WHEN["n_days"], PHYSICS_SEED)
        simulate.add_physics(base)
        _PHYSICS["setup"] = base
    return _PHYSICS["setup"]


def fleet_dataset(n_cars: int, n_reflectors: int, n_days: int, seed: int, faults=(),
                  rain_days: int = 0) -> xr.Dataset:
    """A simulated fleet in the store's layout, in memory, on the shared templates."""
    from validation.fleet import simulate
    from validation.fleet import store as fs

    base = physics()
    if n_reflectors > base.n_reflectors:
        raise ValueError(f"at most {base.n_reflectors} reflectors on the shared templates")
    setup = simulate.plan(n_cars, n_reflectors, n_days, seed, list(faults), rain_days)
    if setup.faults.tilt_set():
        raise ValueError("misalignment faults need their own templates")
    for name in PHYSICS_FIELDS:
        setattr(setup, name, getattr(base, name))
    setup.loss = base.loss[:, :n_reflectors]
    setup.base_db = 10.0 * np.log10(setup.loss.mean(axis=0))
    days = [simulate.simulate_day(setup, d)["values"] for d in range(n_days)]
    data = {name: (fs.PASS, np.concatenate([v[name] for v in days]), attrs)
            for name, (_, _, attrs) in fs.PASS_VARS.items()}
    for name, dims in fs.TRUTH_VARS.items():
        stack = np.stack if dims[0] == fs.DAYS else np.concatenate
        data[name] = (dims, stack([v[name] for v in days]), fs.TRUTH_ATTRS[name])
    attrs = {"n_cars": n_cars, "n_reflectors": n_reflectors, "n_days": n_days, "seed": seed,
             "q_nominal": 1.0, "passes_per_day": setup.passes_per_day,
             "faults": setup.faults.to_json(), "rain_days": json.dumps(sorted(setup.rain)),
             "spacing_m": setup.spacing_m,
             "r_prior_mean_db": float(np.mean(setup.base_db)),
             "r_prior_sd_db": float(max(np.std(setup.base_db), 0.1))}
    return xr.Dataset(data, attrs={"format": fs.FORMAT, **attrs})


def _estimate(ds, **kw) -> dict:
    from validation.fleet.estimator import estimate_store

    return estimate_store(ds, **kw)


def _first_attribution(out: dict) -> dict:
    return {(a["unit"], a["id"]): (d["day"], a) for d in out["days"] for a in d["attribution"]}


def binom_max(n: int, p: float) -> int:
    """The 99 % quantile of Binomial(n, p): a count above it rejects 'rate ≤ p' at 1 %."""
    return int(stats.binom.ppf(QUANTILE, n, p))


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Two-sided Clopper–Pearson interval of k successes in n."""
    ci = stats.binomtest(int(k), int(n)).proportion_ci(level, method="exact")
    return float(ci.low), float(ci.high)


# -- no faults: the family-wise false-alarm rate -----------------------------------------------

def false_alarm_checks(n_seeds: int):
    hits = []
    for seed in range(1000, 1000 + n_seeds):
        out = _estimate(fleet_dataset(**FA_FLEET, seed=seed), family_rate=FA_RATE)
        hits.append(bool(out["car_alarms"] or out["reflector_alarms"]))
    k = int(sum(hits))
    k_max = binom_max(n_seeds, FA_RATE)
    lo, hi = clopper_pearson(k, n_seeds)
    U, D = FA_FLEET["n_cars"] + FA_FLEET["n_reflectors"], FA_FLEET["n_days"]
    check = check_close(
        f"no faults, {n_seeds} dry fleets of {FA_FLEET['n_cars']} cars × "
        f"{FA_FLEET['n_reflectors']} reflectors × {D} days at family_rate {FA_RATE}: fleets "
        "with any alarm", k, 0.0, k_max, unit="fleets",
        source=f"Binomial({n_seeds}, {FA_RATE}): the stated family-wise rate is an upper bound "
               "(Bonferroni over U·D looks, Ville's inequality for the CUSUMs)",
        note=f"tolerance: the 99 % quantile of Binomial({n_seeds}, {FA_RATE}) — more fleets "
             f"with an alarm would reject 'rate ≤ {FA_RATE}' at 1 %; observed rate "
             f"{k}/{n_seeds}, 95 % Clopper–Pearson [{lo:.3f}, {hi:.3f}]. Per-test levels "
             f"α/(2UD) = {FA_RATE / (2 * U * D):.1e} here, {0.01 / (2 * 250 * 30):.1e} for the "
             "default (200 × 50 × 30 at 0.01): the same construction further out in the "
             "Gaussian tails")
    return check, (n_seeds, k, k_max, lo, hi)


# -- the done-when case over seeds -------------------------------------------------------------

def done_when_runs(n_seeds: int):
    """Per seed: the estimate and its summary (first seed 3: the done-when store itself)."""
    runs = []
    for seed in range(PHYSICS_SEED, PHYSICS_SEED + n_seeds):
        ds = fleet_dataset(**DONE_WHEN, seed=seed, faults=DONE_FAULTS,
                           rain_days=DONE_RAIN_DAYS)
        out = _estimate(ds)
        att = _first_attribution(out)
        car7 = out["cars"][7]
        rain = set(json.loads(ds.attrs["rain_days"]))
        rain_car_alarms = [i for i in out["car_alarms"] if i != 7
                           and out["cars"][i]["alarm_day"] in rain]
        ok = (out["car_alarms"] == [7] and out["reflector_alarms"] == [12]
              and att.get(("car", 7), (0, {}))[1].get("cause") == "car"
              and att.get(("reflector", 12), (0, {}))[1].get("cause") == "reflector"
              and abs(car7["q_hat"] - 10 ** -0.3) < Q7_TOL)
        lo, hi = car7["q_interval"]
        runs.append({"seed": seed, "ok": bool(ok), "q7": car7["q_hat"],
                     "covered": bool(lo <= 10 ** -0.3 <= hi),
                     "extra_alarms": bool(set(out["car_alarms"]) - {7}
                                          or set(out["reflector_alarms"]) - {12}),
                     "rain_car_alarms": rain_car_alarms, "out": out if not runs else None,
                     "ds": ds if not runs else None})
    return runs


def done_when_checks(runs):
    n = len(runs)
    failures = sum(not r["ok"] for r in runs)
    lower = 0.05 ** (1.0 / n) if failures == 0 else float(
        stats.binomtest(n - failures, n, alternative="greater").proportion_ci(0.95).low)
    covered = sum(r["covered"] for r in runs)
    c_min = int(stats.binom.ppf(1 - QUANTILE, n, 0.95))
    extra = sum(r["extra_alarms"] for r in runs)
    q7 = [r["q7"] for r in runs]
    seeds = f"seeds {runs[0]['seed']}–{runs[-1]['seed']}" if n > 1 else f"seed {runs[0]['seed']}"
    case = ("200 cars × 50 reflectors × 30 days, car:7:-3, reflector:12:-4, 5 rain days, "
            f"{seeds}")
    out = [
        check_close(
            f"{case}: seeds failing 'exactly car 7 and reflector 12 alarm, each attributed to "
            "itself, |Q̂₇ − 0.501| < 0.05'", failures, 0.0, 0.0, unit="seeds",
            source=SOURCE_SIM + "; the issue's done-when criterion per seed",
            note=f"no failure allowed: {n - failures}/{n} successes give a one-sided 95 % "
                 f"Clopper–Pearson lower bound of {lower:.3f} on the success probability "
                 "(the issue asks ≥ 0.99, which needs 299 seeds without a failure); Q̂₇ over "
                 f"the seeds {min(q7):.4f} … {max(q7):.4f}"),
        check_close(
            f"{case}: fleets with any alarm besides car 7 and reflector 12 (the default "
            "family_rate 0.01)", extra, 0.0, binom_max(n, 0.01), unit="fleets",
            source=f"Binomial({n}, 0.01): the default family-wise rate over 200 × 50 × 30",
            note=f"tolerance: the 99 % quantile of Binomial({n}, 0.01)")]
    if n >= 10:  # a coverage count of fewer seeds cannot fail
        out.append(check_close(
            f"{case}: seeds whose 95 % interval of Q₇ covers the truth 10^(−0.3)", covered,
            0.95 * n, 0.95 * n - c_min, unit="seeds",
            source=f"Binomial({n}, 0.95): nominal coverage of the reported interval",
            note=f"tolerance down to the 1 % quantile of Binomial({n}, 0.95), {c_min} seeds "
                 "(more coverage than nominal is within it: at most n)"))
    return out


# -- rain ----------------------------------------------------------------------------------------

def rain_checks(runs, n_rain: int):
    n = len(runs)
    rain_fleets = sum(bool(r["rain_car_alarms"]) for r in runs)
    checks = [check_close(
        f"{n} fleets of 200 × 50 × 30 with 5 rain days ({5 * n} rain days): fleets with a car "
        "alarm other than car 7 raised on a rain day", rain_fleets, 0.0, binom_max(n, 0.01),
        unit="fleets", source=SOURCE_SIM + "; the wet radome and water films of every rain hour",
        note=f"a rain day raises no car alarm beyond the family-wise rate 0.01 per fleet: "
             f"tolerance the 99 % quantile of Binomial({n}, 0.01)")]
    alarmed = 0
    wet_hours = 0
    for seed in range(500, 500 + n_rain):
        ds = fleet_dataset(200, 50, 10, seed, (), rain_days=10)
        out = _estimate(ds)
        alarmed += bool(out["car_alarms"])
        wet_hours += sum(len(d["wet_bins"]) for d in out["days"])
    checks.append(check_close(
        f"{n_rain} fleet(s) of 200 × 50 × 10 raining every day, no fault: fleets with a car "
        f"alarm ({wet_hours} rain hours screened)", alarmed, 0.0, binom_max(n_rain, 0.01),
        unit="fleets", source=SOURCE_SIM,
        note="every day has a shower of 2–6 hours (radome 1–3 dB, films 40–100 µm): the wet "
             "hours must go to the weather term, never to a car; tolerance the 99 % quantile "
             f"of Binomial({n_rain}, 0.01)"))
    return checks


# -- detection delay and attribution against fault size ----------------------------------------

def delay_runs(n_seeds: int):
    """Per (unit, size, seed): first alarm day, its cause, and the CUSUM theory's delay."""
    rows = []
    for seed in range(700, 700 + n_seeds):
        for unit, ids, sizes in (("car", CAR_IDS, CAR_SIZES_DB),
                                 ("reflector", REFL_IDS, REFL_SIZES_DB)):
            faults = [f"{unit}:{i}:{s:g}@{DELAY_DAY0}" for i, s in zip(ids, sizes, strict=True)]
            ds = fleet_dataset(**DELAY_FLEET, seed=seed, faults=faults)
            out = _estimate(ds, return_state=True)
            st = out.pop("_state")
            th = out["thresholds"]
            units = st.cars if unit == "car" else st.refl
            threshold = th["q_alarm_db"] if unit == "car" else th["reflector_alarm_db"]
            att = _first_attribution(out)
            pairs = np.unique(np.stack([ds["weather_bin"].values, ds["car"].values]), axis=1)
            _, inv, per_bin = np.unique(pairs[0], return_inverse=True, return_counts=True)
            n_bin = float(per_bin[inv].mean())  # cars sharing a car's hour bin, itself included
            for i, s in zip(ids, sizes, strict=True):
                b = 0.0 if unit == "car" else float(ds["true_r_db"].values[0, i])
                var_d = float(units.n_days_seen[i] / units.info[i])
                V = var_d * (1.0 + 1.0 / DELAY_DAY0)
                a = min(threshold, b - 0.5)
                drift = (a - b) * (2 * (b + s) - a - b) / (2 * V)
                # a car's drop is shared with its hour bin's weather term: 1/n_bin of it goes
                s_eff = s * (1.0 - 1.0 / n_bin) if unit == "car" else s
                drift_eff = (a - b) * (2 * (b + s_eff) - a - b) / (2 * V)
                day, rec = att.get((unit, i), (None, {}))
                rows.append({"unit": unit, "id": i, "size": s, "seed": seed, "day": day,
                             "cause": rec.get("cause"), "drift": drift,
                             "h": th["h_cusum"], "var_d": var_d, "drift_eff": drift_eff,
                             "n_bin": n_bin,
                             "theory": theory_delay(drift, th["h_cusum"]),
                             "a": a, "b": b, "V": V})
    return rows


def theory_delay(drift: float, h: float) -> float:
    """Wald/Lorden: E τ ≈ h / E λ days, at least the first day; ∞ without a positive drift."""
    return max(1.0, h / drift) if drift > 0 else math.inf


def _delay(row):
    d = row["day"]
    return None if d is None or d < DELAY_DAY0 else d - DELAY_DAY0 + 1


def delay_checks(rows):
    strong = [r for r in rows if r["drift_eff"] >= r["h"]]
    n_bin = float(np.mean([r["n_bin"] for r in rows]))
    late = [r for r in strong if not (_delay(r) is not None and _delay(r) <= 2
                                      and r["cause"] == r["unit"])]
    sizes = sorted({(r["unit"], r["size"]) for r in strong})
    return [check_close(
        f"dry fleets of 100 × 30 × 20, steps on day {DELAY_DAY0}: faults with a CUSUM drift "
        f"≥ h a day ({len(strong)} cases: {', '.join(f'{u} {s:g} dB' for u, s in sizes)}) not "
        "found within 2 days or not attributed to themselves", len(late), 0.0, 0.0,
        unit="cases", source="Wald's identity for the CUSUM (Lorden): E τ ≈ h / E λ, "
                             "E λ = (a − b)(2(b + δ) − a − b)/(2V) from the estimator's "
                             "thresholds and each unit's daily variance",
        note="theory: such a fault crosses h on its first day; a car's step counts as "
             f"δ(1 − 1/n), n = {n_bin:.1f} the mean number of cars in a car's hour bin (the "
             "bin's weather term, fitted from those cars, takes 1/n of one car's drop); one "
             "more day allowed for the overshoot of a discrete sum. " + (
                 "Late: " + ", ".join(f"{r['unit']} {r['size']:g} dB seed {r['seed']} "
                                      f"(day {r['day']}, {r['cause']})" for r in late)
                 if late else "None late."))]


def delay_datasets(rows):
    units = ["car", "reflector"]
    sizes = sorted({r["size"] for r in rows}, reverse=True)
    shape = (len(units), len(sizes))
    measured = np.full(shape, np.nan)
    theory = np.full(shape, np.nan)
    accuracy = np.full(shape, np.nan)
    for u, unit in enumerate(units):
        for k, s in enumerate(sizes):
            sel = [r for r in rows if r["unit"] == unit and r["size"] == s]
            if not sel:
                continue
            found = [_delay(r) for r in sel if _delay(r) is not None]
            if found:
                measured[u, k] = float(np.mean(found))
            finite = [r["theory"] for r in sel if math.isfinite(r["theory"])]
            if len(finite) == len(sel):
                theory[u, k] = float(np.mean(finite))
            accuracy[u, k] = float(np.mean([_delay(r) is not None and r["cause"] == unit
                                            for r in sel]))
    n_seeds = len({r["seed"] for r in rows})
    h = rows[0]["h"]
    fine = {}
    for unit in units:  # the theory on a fine grid of sizes, at the unit type's median V
        sel = [r for r in rows if r["unit"] == unit]
        V = float(np.median([r["V"] for r in sel]))
        a, b = float(np.median([r["a"] for r in sel])), float(np.median([r["b"] for r in sel]))
        mid = b + (a - b) / 2  # the drift is positive for steps beyond the midpoint
        grid = np.unique(np.concatenate([np.linspace(-6.0, mid - 0.2, 40),
                                         mid - np.geomspace(0.2, 1e-4, 30)]))
        days = np.array([theory_delay((a - b) * (2 * (b + d) - a - b) / (2 * V), h)
                         for d in grid])
        days[days > DELAY_FLEET["n_days"] - DELAY_DAY0] = np.nan  # beyond the fleet's days
        fine[unit] = (grid, days, V)
    coords = {"unit": ("unit", units, {"long_name": "faulty unit"}),
              "fault_db": ("fault_db", sizes, {"units": "dB",
                                               "long_name": "fault size (step)"})}
    delay = xr.Dataset(
        {"delay_days": (("unit", "fault_db"), measured,
                        {"units": "d", "long_name": "detection delay",
                         "label": f"measured (mean of {n_seeds} seed(s), found ones)",
                         "role": "samples"}),
         "delay_theory_days": (("unit", "fault_db"), theory,
                               {"units": "d", "long_name": "detection delay",
                                "label": "CUSUM theory at each unit's own V",
                                "role": "samples"}),
         **{f"theory_{u}_days": (f"fault_{u}", fine[u][1],
                                 {"units": "d", "long_name": "detection delay",
                                  "label": f"CUSUM theory max(1, h / E λ), {u}s "
                                           f"(V = {fine[u][2]:.1e} dB²)",
                                  "role": "reference"}) for u in units}},
        coords={**coords, **{f"fault_{u}": (f"fault_{u}", fine[u][0],
                                            {"units": "dB", "axis": "fault_db",
                                             "long_name": "fault size (step)"})
                             for u in units}},
        attrs={"figure_kind": "line", "figure_x": "fault_db", "figure_series": "unit",
               "figure_ylabel": "detection delay [days of data after the step]",
               "figure_yscale": "log",
               "figure_title": f"Detection delay against fault size, 100 cars × 30 reflectors, "
                               f"step on day {DELAY_DAY0}",
               "caption": f"Days of data after a step until the first alarm (1 = the step's "
                          f"own day), dry fleets of 100 cars × 30 reflectors × 20 days, "
                          f"{n_seeds} seed(s), beside the CUSUM's expected delay "
                          f"(Wald/Lorden: h / E λ, h = {h:.1f}, E λ the log-likelihood "
                          "ratio's drift per day from each unit's daily variance; dashed). "
                          "Cars alarm below Q = 0.8 (−0.97 dB), reflectors below −3 dB; a "
                          "step smaller than half the distance to the threshold has a negative "
                          "drift and is not looked for (no point). Small car steps come later "
                          "than the theory: a car's daily estimate shares its hour bin's "
                          "weather term with the few cars that drove in that hour, which "
                          "absorbs part of the drop.",
               "h_cusum": h, "step_day": DELAY_DAY0})
    attribution = xr.Dataset(
        {"found_and_attributed": (("unit", "fault_db"), accuracy,
                                  {"units": "1", "long_name": "share of seeds found and "
                                   "attributed to the faulty unit",
                                   "label": "found after the step, cause right",
                                   "role": "samples"})},
        coords=coords,
        attrs={"figure_kind": "line", "figure_x": "fault_db", "figure_series": "unit",
               "figure_ylim": "-0.05,1.05",
               "figure_title": "Attribution accuracy against fault size, 100 cars × 30 "
                               "reflectors",
               "caption": f"Share of {n_seeds} seed(s) in which a step fault (cars and "
                          "reflectors in separate fleets, several sizes each) raised an alarm "
                          "on or after its day, attributed to the faulty unit (car: most of "
                          "its reflectors low for it and fine for the other cars; reflector: "
                          "most of its cars saw it low). Reflector steps of −1 dB stay above "
                          "the −3 dB maintenance threshold and are not to be found.",
               "step_day": DELAY_DAY0})
    return {"delay": delay, "attribution": attribution}


# -- one car alone -----------------------------------------------------------------------------

def single_car_checks(n_seeds: int):
    from validation.estimators.bayes import estimate
    from validation.estimators.loss_distributions import BetaLoss
    from validation.estimators.measurement_model import TargetData
    from validation.estimators.multi_target import crb
    from validation.fleet.model import DB, loss_prior_db, single_car_fit

    loss = BetaLoss(20.0, 2.5)
    prior = loss_prior_db(loss)
    Q, K, n, s = 0.7, 40, 10, 0.05
    ratios, closed = [], []
    for seed in range(n_seeds):
        rng = np.random.default_rng(seed)
        y = Q * loss.rvs(K, rng)[:, None] + s * rng.standard_normal((K, n))
        mle = estimate(TargetData.from_matrix(y), loss, s, None, 0.95, "multi-target",
                       with_interval=False).Q_hat
        ybar = y.mean(axis=1)
        f = single_car_fit(10 * np.log10(ybar), DB * s / np.sqrt(n) / ybar, np.arange(K), prior)
        closed.append(abs(f["q_db"] - f["q_closed_form_db"]))
        var_db = (f["Q_hat"] / DB) ** 2 * f["var_db2"]
        sd_diff = math.sqrt(max(var_db - crb(loss, Q, s, K, n), 0.05 * var_db))
        ratios.append(abs(f["Q_hat"] - mle) / sd_diff)
    case = (f"one car, {K} reflectors L ~ Beta(20, 2.5), {n} frames each, noise {s}, Q = {Q}, "
            f"{n_seeds} seeds")
    return [
        check_close(
            f"{case}: largest |Q̂ joint fit − Q̂ thesis multi-target MLE (eq. 4.29, cornercal "
            "estimate)| in standard deviations of their difference", max(ratios), 0.0, 4.0,
            source="validation.estimators.bayes.estimate (the exact MLE of eq. 4.29 with the "
                   "beta loss distribution), same data",
            note="both consistent, the MLE efficient: Var(difference) = Var(Q̂_dB) − CRB "
                 "(Hausman), floored at 5 % of Var(Q̂_dB) for the skew of log L the Gaussian "
                 "in dB ignores; 4 SD"),
        consistency(
            f"{case}: largest |q̂ of the joint fit (gauge 'prior') − its marginal closed form|",
            max(closed), 0.0, 1e-6, unit="dB",
            source="validation.fleet.model.single_car_fit: Σ(z̄ − μ_r)/(v + s_r²) / Σ 1/(v + s_r²)",
            note="the same Gaussian model profiled by another route; 1e-6 dB the fit's "
                 "stopping tolerance"),
    ]


# -- the seed-3 fleet's figures ----------------------------------------------------------------

def map_datasets(out: dict, ds: xr.Dataset) -> dict:
    spacing_km = float(ds.attrs["spacing_m"]) / 1000.0
    M = int(ds.attrs["n_reflectors"])
    N = int(ds.attrs["n_cars"])
    D = int(ds.attrs["n_days"])
    th = out["thresholds"]
    refl = out["reflectors"]
    true_r = ds["true_r_db"].values[-1]
    pos = np.arange(M) * spacing_km
    reflectors = xr.Dataset(
        {"loss_db": ("position", [r["loss_db"] for r in refl],
                     {"units": "dB", "long_name": "reflector condition r_j",
                      "label": "estimate r̂_j", "role": "samples"}),
         "loss_lo_db": ("position", [r["loss_interval_db"][0] for r in refl],
                        {"units": "dB", "label": f"{th['coverage']:.0%} interval"}),
         "loss_hi_db": ("position", [r["loss_interval_db"][1] for r in refl],
                        {"units": "dB", "label": "upper end of the interval"}),
         "true_r_db": ("position", true_r,
                       {"units": "dB", "label": "simulated truth", "role": "reference"}),
         "threshold_db": ("position", np.full(M, th["reflector_alarm_db"]),
                          {"units": "dB", "label": "maintenance threshold",
                           "role": "reference"})},
        coords={"position": ("position", pos, {"units": "km",
                                               "long_name": "position along the road"}),
                "reflector": ("position", np.arange(M), {"long_name": "reflector ID"})},
        attrs={"figure_kind": "line", "figure_x": "position",
               "figure_band": "loss_lo_db,loss_hi_db",
               "figure_ylabel": "reflector condition r_j [dB]",
               "figure_title": f"Reflectors along the road: {N} cars × {M} reflectors × "
                               f"{D} days, seed {ds.attrs['seed']}",
               "caption": f"Every reflector's estimated condition r̂_j (dB, 0 = the nominal "
                          f"reflector) after {D} days, with its {th['coverage']:.0%} interval "
                          f"(shaded), against its position ({spacing_km * 1000:.1f} m "
                          "spacing), beside the simulated truth (dashed) and the maintenance "
                          "threshold. Reflector 12 lost 4 dB from day 0 "
                          f"(alarms: {out['reflector_alarms']}).",
               "alarms": json.dumps(out["reflector_alarms"])})
    cars = out["cars"]
    true_q = 10.0 ** (ds["true_q_db"].values[-1] / 10.0)
    cars_ds = xr.Dataset(
        {"q_hat": ("car", [c["q_hat"] for c in cars],
                   {"units": "1", "long_name": "radar health Q", "label": "estimate Q̂_i",
                    "role": "samples"}),
         "q_lo": ("car", [c["q_interval"][0] for c in cars],
                  {"units": "1", "label": f"{th['coverage']:.0%} interval"}),
         "q_hi": ("car", [c["q_interval"][1] for c in cars],
                  {"units": "1", "label": "upper end of the interval"}),
         "q_true": ("car", true_q, {"units": "1", "label": "simulated truth",
                                    "role": "reference"}),
         "q_alarm": ("car", np.full(N, th["q_alarm"]),
                     {"units": "1", "label": "alarm level Q = 0.8", "role": "reference"})},
        coords={"car": ("car", np.arange(N), {"long_name": "car ID"})},
        attrs={"figure_kind": "line", "figure_x": "car", "figure_band": "q_lo,q_hi",
               "figure_ylabel": "radar health Q [1]",
               "figure_title": f"Cars' radar health: {N} cars × {M} reflectors × {D} days, "
                               f"seed {ds.attrs['seed']}",
               "caption": f"Every car's Q̂ (linear, 1 = healthy) after {D} days with its "
                          f"{th['coverage']:.0%} interval (shaded, mostly narrower than the "
                          "markers), beside the truth (dashed) and the alarm level. Car 7 runs "
                          f"at −3 dB (Q = 0.501): Q̂₇ = {cars[7]['q_hat']:.4f} "
                          f"(alarms: {out['car_alarms']}).",
               "alarms": json.dumps(out["car_alarms"])})
    days = np.arange(D)
    car_new = np.zeros(D)
    refl_new = np.zeros(D)
    wet = np.zeros(D)
    for d in out["days"]:
        car_new[d["day"]] = len(d["car_alarms"])
        refl_new[d["day"]] = len(d["reflector_alarms"])
        wet[d["day"]] = len(d["wet_bins"])
    rain = json.loads(ds.attrs["rain_days"])
    alarms = xr.Dataset(
        {"car_alarms": ("day", car_new, {"units": "alarms", "long_name": "alarms first raised",
                                         "label": "car alarms raised"}),
         "reflector_alarms": ("day", refl_new, {"units": "alarms",
                                                "long_name": "alarms first raised",
                                                "label": "reflector alarms raised"}),
         "wet_hours": ("day", wet, {"units": "h", "long_name": "rain hours screened",
                                    "label": "hours screened as wet (to the weather term)"})},
        coords={"day": ("day", days, {"units": "d", "long_name": "day of the simulation"})},
        attrs={"figure_kind": "line", "figure_x": "day",
               "figure_title": f"Alarms over time: {N} cars × {M} reflectors × {D} days, "
                               f"seed {ds.attrs['seed']}",
               "caption": "Alarms first raised per day (top) and the hours the estimator "
                          "screened as wet (bottom: everyone low in that hour, set aside for "
                          f"the weather term). Rain fell on days {rain}: they raise no alarm; "
                          "car 7 and reflector 12, faulty from day 0, alarm on their first "
                          "days of data."})
    return {"reflectors": reflectors, "cars": cars_ds, "alarms": alarms}


def false_alarm_table(fa, runs) -> xr.Dataset:
    n, k, k_max, lo, hi = fa
    m = len(runs)
    extra = sum(r["extra_alarms"] for r in runs)
    elo, ehi = clopper_pearson(extra, m)
    cases = [f"{FA_FLEET['n_cars']} × {FA_FLEET['n_reflectors']} × {FA_FLEET['n_days']}, dry, "
             f"family_rate {FA_RATE}", "200 × 50 × 30, 5 rain days, 2 faults, family_rate 0.01"]
    return xr.Dataset(
        {"fleets": ("case", [n, m], {"long_name": "fleets simulated"}),
         "with_false_alarm": ("case", [k, extra], {"long_name": "fleets with a false alarm"}),
         "cp_low": ("case", [lo, elo], {"long_name": "95 % Clopper–Pearson, lower"}),
         "cp_high": ("case", [hi, ehi], {"long_name": "95 % Clopper–Pearson, upper"}),
         "stated_rate": ("case", [FA_RATE, 0.01], {"long_name": "stated family-wise rate"})},
        coords={"case": ("case", cases, {"long_name": "fleet"})},
        attrs={"figure_kind": "table",
               "caption": "False alarms over seeds: fleets with any alarm that no fault "
                          "explains, with the 95 % Clopper–Pearson interval of the rate, beside "
                          "the stated family-wise rate (an upper bound)."})


@suite("fleet", "Fleet health (issue 20): radar health and reflector condition jointly, alarms "
       "and attribution on simulated fleets", profiles=("quick", "full"))
def run(profile: str) -> SuiteResult:
    p = PROFILE[profile]
    checks: list = []
    fa_check, fa = false_alarm_checks(p["fa_seeds"])
    runs = done_when_runs(p["done_seeds"])
    checks += done_when_checks(runs)
    checks.append(fa_check)
    checks += rain_checks(runs, p["rain_seeds"])
    rows = delay_runs(p["delay_seeds"])
    checks += delay_checks(rows)
    checks += single_car_checks(p["single_seeds"])
    datasets = map_datasets(runs[0]["out"], runs[0]["ds"])
    datasets.update(delay_datasets(rows))
    datasets["false_alarms"] = false_alarm_table(fa, runs)
    return SuiteResult(checks, datasets)

"""The fleet estimator the command line calls: :func:`estimate_store` (issue 20, item 2).

It streams a fleet store (:mod:`validation.fleet.store`'s layout; any xarray Dataset with the
per-pass variables ``day``, ``car``, ``reflector``, ``weather_bin``, ``y_db``, ``model_db``,
``sd_db``, day-sorted) one day at a time: ``ds.isel(pass=slice(start, stop))`` of the day's
range, loaded alone (the Dataset may be dask-backed; nothing else is read, the truth variables
never). Each day:

1. the joint robust fit of q, r, w (:func:`validation.fleet.model.fit_passes`) with the state
   of the days before as prior (:meth:`validation.fleet.sequential.FleetState.priors`);
2. the state update: cumulative estimates, level tests, CUSUMs
   (:mod:`validation.fleet.sequential`: the thresholds keep the family-wise false-alarm
   probability ≤ ``family_rate`` over all units and days);
3. attribution of the alarms first raised that day (:mod:`validation.fleet.attribution`).

Memory: the day's passes plus O(N + M + bins) of state; time linear in passes (a fixed number
of O(passes) sweeps per day). The union car–reflector graph must be connected
(``on_disconnected="error"``, :class:`~validation.fleet.model.IdentifiabilityError`), or with
``"per_component"`` every component keeps its own median gauges and its units report their
``component``.

JSON (``estimate_store``'s return value): ``cars``: ``{"id", "q_hat", "q_interval", "alarm"}``
(Q linear, ``q_nominal`` · 10^(q̂/10); interval at ``coverage``), ``reflectors``:
``{"id", "loss_db", "loss_interval_db", "alarm"}``, ``car_alarms``, ``reflector_alarms`` (IDs),
``days``: ``{"day", "car_alarms", "reflector_alarms", "attribution"}`` per day, plus
``thresholds``, ``gauge``, ``family_rate``, ``n_passes``, ``n_passes_used``, ``seed``, …
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from geometry.errors import InputError
from validation.fleet.attribution import attribute_car, attribute_reflector
from validation.fleet.model import (
    R_PRIOR_DB,
    WEATHER_PRIOR_SD_DB,
    IdentifiabilityError,
    db_to_q,
    fit_passes,
    q_to_db,
)
from validation.fleet.sequential import CHI2_1_MEDIAN, FleetState, thresholds

__all__ = ["GAUGE", "day_ranges", "estimate_store", "open_input"]

PASS_VARIABLES = ("day", "car", "reflector", "weather_bin", "y_db", "model_db", "sd_db")
GAUGE = ("typical car healthy (biweight/shorth centre of the cars' cumulative q = 0 dB re "
         "q_nominal; median within a day's fit) and median reflector as manufactured "
         "(median r = mu_r), per connected component")
KIND = {1: "level", 2: "cusum"}
#: A weather bin is wet when the median residual of its passes, against the cars' and
#: reflectors' estimates so far, lies this far (dB) below the dry level: "everyone sees
#: everything low for an hour". Half the smallest drop a CUSUM looks for (MIN_SHIFT_DB 0.5),
#: and ~5 standard errors of a bin median of ~100 passes at the passes' noise (< 0.1 dB).
WET_DB = 0.25
#: ... significantly so: the drop exceeds this many standard errors of the bin's median
#: (1.2533 · 1.4826 MAD / √n of its residuals), so that chance does not make a dry hour wet
#: (about one bin in 10⁴ at 3.7σ over a day's ~24 bins and a month: < 1 % of fleets) ...
WET_Z = 3.7
#: ... read by at least this many cars (two cars low together in one hour, each fine the days
#: before, is weather far more likely than two radars failing in the same hour) and this many
#: reflectors, ...
WET_MIN_CARS = 2
WET_MIN_REFLECTORS = 3
#: ... and with at least this share of its cars low (each car's own median residual below
#: −WET_DB): everyone, not one faulty radar that pulls the bin's median down.
WET_CAR_SHARE = 0.75


def screen_wet(car, refl, wbin, z, state) -> tuple[np.ndarray, dict]:
    """(wet pass mask, {bin: median residual}) of one day's passes.

    The residual u = z − q̂_car − r̂_refl uses the estimates of the days before (0 and the
    prior for units never seen); its median over a bin's passes, less the dry level (the median
    of the earlier bins' ŵ, or of today's bin medians on the first day), is the bin's common
    drop. A bin read by at least :data:`WET_MIN_CARS` cars and :data:`WET_MIN_REFLECTORS`
    reflectors whose drop exceeds :data:`WET_DB` and :data:`WET_Z` standard errors, for the
    bin, and :data:`WET_DB` for at least :data:`WET_CAR_SHARE` of its cars each, is wet: its
    passes inform ŵ only (its median), not the cars' or reflectors' estimates, so a shower is
    never read as a radar or a reflector failing (issue 20: a rain day raises no car alarm).
    The film on each reflector and the radome of each car differ within a shower (not in the
    additive model), which is why the wet passes are set aside rather than fitted."""
    q, _ = state.cars.estimate(with_prior=False)
    q = np.where(np.isfinite(q), q, 0.0)
    r, _ = state.refl.estimate(with_prior=True)
    u = z - q[car] - r[refl]
    ok = np.isfinite(u)
    bins = np.unique(wbin[ok])
    med, wet_bins = {}, {}
    for b in bins:
        sel = ok & (wbin == b)
        mad = 1.482602218505602 * float(np.median(np.abs(u[sel] - np.median(u[sel]))))
        med[int(b)] = (float(np.median(u[sel])), len(np.unique(car[sel])),
                       len(np.unique(refl[sel])), 1.2533 * mad / np.sqrt(sel.sum()))
    earlier = state.w[np.isfinite(state.w)]
    dry = float(np.median(earlier)) if earlier.size else \
        float(np.median([v[0] for v in med.values()])) if med else 0.0
    for b, (m, n_c, n_r, se) in sorted(med.items()):
        if (m - dry < -max(WET_DB, WET_Z * se) and n_c >= WET_MIN_CARS
                and n_r >= WET_MIN_REFLECTORS):
            sel = ok & (wbin == b)
            _, inv = np.unique(car[sel], return_inverse=True)
            order = np.argsort(inv, kind="stable")
            groups = np.split(u[sel][order], np.cumsum(np.bincount(inv))[:-1])
            low = np.mean([np.median(g) - dry < -WET_DB for g in groups])
            if low >= WET_CAR_SHARE:
                wet_bins[b] = m
    # a shower lasts: an hour next to a wet one, read by too few cars or reflectors to be tested
    # on its own (one car alone is its own median), is wet when its drop exceeds WET_DB and
    # WET_Z standard errors too; repeated until no more hours join (a shower's rim)
    grown = True
    while grown:
        grown = False
        for b, (m, _, _, se) in sorted(med.items()):
            if b in wet_bins or not (b - 1 in wet_bins or b + 1 in wet_bins):
                continue
            if m - dry < -max(WET_DB, WET_Z * se):
                wet_bins[b] = m
                grown = True
    wet = np.isin(wbin, list(wet_bins)) if wet_bins else np.zeros(len(wbin), bool)
    return wet, wet_bins


def open_input(ds_or_path):
    """A Dataset as is, or a store path opened lazily (``xr.open_zarr``, dask-backed)."""
    if isinstance(ds_or_path, (str, Path)):
        try:
            from validation.fleet.store import open_fleet
        except ImportError:  # pragma: no cover - the store module not there yet
            import xarray as xr

            return xr.open_zarr(ds_or_path)
        return open_fleet(ds_or_path)
    return ds_or_path


def day_ranges(ds) -> list[tuple[int, int, int]]:
    """(day, start, stop) of each day's contiguous pass range, sorted by day, reading only
    ``day`` block by block (dask blocks when chunked, else the array). Entries with day < 0
    (unwritten parts of an incomplete store) are skipped."""
    var = ds["day"].data
    blocks = var.blocks if hasattr(var, "blocks") else [var]
    span: dict[int, list[int]] = {}
    offset = 0
    for blk in blocks:
        a = np.asarray(blk.compute() if hasattr(blk, "compute") else blk).astype(np.int64)
        u, first, count = np.unique(a, return_index=True, return_counts=True)
        last = a.size - 1 - np.unique(a[::-1], return_index=True)[1]
        for d, f, l_, c in zip(u.tolist(), first.tolist(), last.tolist(), count.tolist(),
                                  strict=True):
            if d < 0:
                continue
            s0, s1, n0 = span.get(d, [offset + f, offset + l_ + 1, 0])
            span[d] = [min(s0, offset + f), max(s1, offset + l_ + 1), n0 + c]
        offset += a.size
    out = []
    for d in sorted(span):
        s0, s1, c = span[d]
        if s1 - s0 != c:
            raise InputError("day", "each day's passes contiguous", f"day {d} is split")
        out.append((int(d), int(s0), int(s1)))
    return out


def _day_passes(ds, start, stop):
    sub = ds[list(PASS_VARIABLES)].isel({"pass": slice(start, stop)})
    sub = sub.compute() if hasattr(sub, "compute") else sub
    a = {k: np.asarray(sub[k].values) for k in PASS_VARIABLES}
    z = a["y_db"].astype(float) - a["model_db"].astype(float)
    return a["car"], a["reflector"], a["weather_bin"], z, a["sd_db"].astype(float)


def estimate_store(ds_or_path, q_alarm: float = 0.8, reflector_alarm_db: float = -3.0,
                   coverage: float = 0.95, family_rate: float = 0.01, progress=None, *,
                   r_prior_db=None, weather_prior_sd_db: float = WEATHER_PRIOR_SD_DB,
                   on_disconnected: str = "error", robust: bool = True, n_boot: int = 4,
                   return_state: bool = False) -> dict:
    """Joint sequential estimate of every car's Q and every reflector's loss, with alarms.

    ``q_alarm``: the car alarm level (linear Q, thesis's Q alarm; H0 Q_i ≥ q_alarm);
    ``reflector_alarm_db``: the maintenance threshold of r_j (dB; H0 r_j ≥ it); ``coverage``:
    level of the reported intervals; ``family_rate``: family-wise false-alarm probability over
    all cars, reflectors and days; ``progress(days_done, days_total)``: optional callback.
    ``r_prior_db``: (μ_r, s_r) of the manufacturing prior in dB (default: the store's
    ``r_prior_mean_db`` / ``r_prior_sd_db`` attributes, else :data:`model.R_PRIOR_DB`).
    ``n_boot``: bootstrap refits per day for the variances' design factor
    (:func:`model.fit_passes`), seeded by ``SeedSequence([seed, day])`` (the store's seed).
    """
    if on_disconnected not in ("error", "per_component"):
        raise InputError("on_disconnected", "'error' or 'per_component'", on_disconnected)
    ds = open_input(ds_or_path)
    attrs = dict(ds.attrs)
    q_nominal = float(attrs.get("q_nominal", 1.0))
    if not (0 < q_alarm < q_nominal):
        raise InputError("--q-alarm", f"must be in (0, q_nominal = {q_nominal})", q_alarm)
    if r_prior_db is None:
        r_prior_db = (float(attrs.get("r_prior_mean_db", R_PRIOR_DB[0])),
                      float(attrs.get("r_prior_sd_db", R_PRIOR_DB[1])))
    ranges = day_ranges(ds)
    n_cars = int(attrs.get("n_cars", 0)) or int(ds["car"].max()) + 1
    n_refl = int(attrs.get("n_reflectors", 0)) or int(ds["reflector"].max()) + 1
    n_days = int(attrs.get("n_days", 0)) or (max(d for d, _, _ in ranges) + 1 if ranges else 1)
    th = thresholds(n_cars + n_refl, n_days, family_rate, coverage)
    q_a = float(q_to_db(q_alarm, q_nominal))
    state = FleetState(n_cars, n_refl, 24 * n_days, q_a, reflector_alarm_db, r_prior_db)
    days, n_pass, n_used, n_skipped = [], 0, 0, 0
    for k, (day, start, stop) in enumerate(ranges):
        car, refl, wbin, z, sd = _day_passes(ds, start, stop)
        n_pass += stop - start
        wet, wet_bins = screen_wet(car, refl, wbin, z, state)
        if wet.all():  # a day of rain from end to end: nothing to learn about the units
            for b, m in wet_bins.items():
                state.w[b] = m
            days.append({"day": int(day), "car_alarms": [], "reflector_alarms": [],
                         "attribution": [], "n_passes": int(stop - start), "n_passes_used": 0,
                         "wet_bins": sorted(wet_bins), "wet_passes": int(wet.sum())})
            if progress is not None:
                progress(k + 1, len(ranges))
            continue
        car, refl, wbin, z, sd = (a[~wet] for a in (car, refl, wbin, z, sd))
        q_prior, r_prior = state.priors()
        fit = fit_passes(car, refl, wbin, z, sd, n_cars, n_refl, r_prior_db=r_prior_db,
                         q_prior=q_prior, r_prior=r_prior,
                         weather_prior_sd_db=weather_prior_sd_db, robust=robust,
                         n_boot=n_boot, rng=np.random.default_rng(
                             np.random.SeedSequence([int(attrs.get("seed", 0) or 0), int(day)])))
        n_used += fit.n_used
        n_skipped += fit.n_skipped
        new = state.update(day, fit, th)
        for b, m in wet_bins.items():
            state.w[b] = m
        alarmed_cars = set(np.flatnonzero(state.cars.alarm_day >= 0).tolist())
        attribution = [attribute_car(fit, int(i), q_a, reflector_alarm_db,
                                     KIND[int(state.cars.alarm_kind[i])]) for i in new["cars"]]
        attribution += [attribute_reflector(fit, int(j), reflector_alarm_db, alarmed_cars,
                                            KIND[int(state.refl.alarm_kind[j])], r_prior_db[0])
                        for j in new["reflectors"]]
        days.append({"day": int(day), "car_alarms": [int(i) for i in new["cars"]],
                     "reflector_alarms": [int(j) for j in new["reflectors"]],
                     "attribution": attribution, "n_passes": int(stop - start),
                     "n_passes_used": int(fit.n_used), "robust_scale": fit.scale,
                     "phi_car": new["phi_car"], "phi_reflector": new["phi_refl"],
                     "design_factor_car": fit.F_car, "design_factor_reflector": fit.F_refl,
                     "sweeps": int(fit.sweeps), "converged": bool(fit.converged),
                     "wet_bins": sorted(wet_bins), "wet_passes": int(wet.sum())})
        del fit, car, refl, wbin, z, sd
        if progress is not None:
            progress(k + 1, len(ranges))

    sizes, comp_ids = state.union_components()
    if len(sizes) > 1 and on_disconnected == "error":
        raise IdentifiabilityError(sizes)
    comp_of = {c: n for n, c in enumerate(comp_ids)}
    label = state.labels
    zc = th["z_interval"]
    qh, vq = state.cars.estimate()
    # The cumulative variances sum the days as if independent, but each day's fit starts
    # from the days before (priors) and cars on one stretch share their reflectors' errors (a
    # slow mode along the road): measured on the issue's fleet, healthy cars' q̂ scatter 3-4 ×
    # their reported se. Under the gauge's premise (the typical car is healthy, q = 0) the
    # median of q̂²/var over the cars is 0.4549 (the χ²₁ median) when the variances are right;
    # its excess is the factor that every car's variance is widened by (never narrowed). Real
    # healthy cars that differ a little make it conservative.
    # The cars far outside the healthy mode (faulty ones: beyond 4 of its robust scales) are
    # left out of that median, re-estimated until it settles, so a fleet with many sick cars
    # is not widened by them.
    seen_q = np.isfinite(qh) & np.isfinite(vq) & (vq > 0)
    interval_factor = 1.0
    if seen_q.sum() >= 10:
        t2 = qh[seen_q] ** 2 / vq[seen_q]
        factor = float(np.median(t2)) / CHI2_1_MEDIAN
        for _ in range(20):  # trim at 4 robust scales and re-estimate, until it settles
            kept = t2[t2 < 16.0 * factor]
            new = float(np.median(kept)) / CHI2_1_MEDIAN if kept.size >= 10 else factor
            if abs(new - factor) <= 1e-3 * factor:
                break
            factor = new
        interval_factor = max(1.0, factor)
    vq = vq * interval_factor
    cars = []
    for i in range(n_cars):
        ok = np.isfinite(qh[i])
        rec = {"id": i,
               "q_hat": float(db_to_q(qh[i], q_nominal)) if ok else None,
               "q_interval": [float(db_to_q(qh[i] - zc * np.sqrt(vq[i]), q_nominal)),
                              float(db_to_q(qh[i] + zc * np.sqrt(vq[i]), q_nominal))]
               if ok else None,
               "alarm": bool(state.cars.alarm_day[i] >= 0),
               "q_hat_db": float(qh[i]) if ok else None,
               "se_db": float(np.sqrt(vq[i])) if ok else None,
               "alarm_day": int(state.cars.alarm_day[i]) if state.cars.alarm_day[i] >= 0 else None,
               "n_days": int(state.cars.n_days_seen[i])}
        if on_disconnected == "per_component" and state.seen_node[i]:
            rec["component"] = comp_of.get(int(label[i]))
        cars.append(rec)
    rh, vr = state.refl.estimate()
    vr = vr + state.gauge_var_r()
    refls = []
    for j in range(n_refl):
        node = n_cars + j
        rec = {"id": j, "loss_db": float(rh[j]),
               "loss_interval_db": [float(rh[j] - zc * np.sqrt(vr[j])),
                                    float(rh[j] + zc * np.sqrt(vr[j]))],
               "alarm": bool(state.refl.alarm_day[j] >= 0),
               "se_db": float(np.sqrt(vr[j])),
               "alarm_day": int(state.refl.alarm_day[j]) if state.refl.alarm_day[j] >= 0
               else None,
               "n_days": int(state.refl.n_days_seen[j])}
        if on_disconnected == "per_component" and state.seen_node[node]:
            rec["component"] = comp_of.get(int(label[node]))
        refls.append(rec)
    out = {
        "cars": cars,
        "reflectors": refls,
        "car_alarms": [int(i) for i in np.flatnonzero(state.cars.alarm_day >= 0)],
        "reflector_alarms": [int(j) for j in np.flatnonzero(state.refl.alarm_day >= 0)],
        "days": days,
        "gauge": GAUGE,
        "components": [list(s) for s in sizes],
        "family_rate": family_rate,
        "thresholds": {**th, "q_alarm": q_alarm, "q_alarm_db": q_a,
                       "reflector_alarm_db": reflector_alarm_db},
        "r_prior_db": list(r_prior_db),
        "car_interval_factor": interval_factor,
        "weather_prior_sd_db": weather_prior_sd_db,
        "q_nominal": q_nominal,
        "n_passes": int(n_pass),
        "n_passes_used": int(n_used),
        "n_passes_skipped": int(n_skipped),
        "n_days": len(ranges),
        "seed": attrs.get("seed"),
        "weather_db": [None if not np.isfinite(x) else float(x) for x in state.w],
    }
    if return_state:
        out["_state"] = state
    return out

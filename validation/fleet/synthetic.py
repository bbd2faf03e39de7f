"""A small synthetic fleet in the store's layout, for the estimator's tests (not the physics).

:func:`synthetic_passes` draws, from one seeded ``numpy.random.Generator``:

- routes: car i drives a random subset of ``route_fraction``·M reflectors, always including
  reflectors i mod M and (i + 1) mod M (so the car–reflector graph is connected when N ≥ M);
- trips: each day each car drives its route 1 or 2 times, each trip inside one random hour
  6 … 21 (all its passes in that hour's weather bin);
- truth (dB): healthy q = 0; clean r_j ~ N(μ_r, s_r²) (the manufacturing prior); faults as
  steps or linear ramps from a start day; ``rain_days`` days with a shower of 2 … 6 hours, each
  rain hour w ~ −U(1, 6) dB common to all, plus a per-(reflector, rain hour) film noise
  N(0, ``film_sd_db``²) that no common term absorbs;
- the pass: z = q + r + w (+ film) + e, e = sd · 10^(−Δ/20) · N(0, 1) with Δ = q + r + w the
  level drop (the noise in dB grows as 1/√level, as in the simulator's store), sd ~ U(0.6, 1.4)
  dB; with probability ``outlier_prob`` the noise is 5× wider (heavy tails); with probability
  ``miss_prob`` y_db is NaN (not detected). model_db ~ U(−10, 10) dB is an arbitrary
  prediction (it cancels).

Returns an ``xarray.Dataset`` with dimension ``pass`` (day-sorted) and the truth variables and
attributes of :mod:`validation.fleet.store`'s layout.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

__all__ = ["synthetic_passes"]


def _fault_db(spec, day):
    db, start = spec[0], spec[1]
    ramp = spec[2] if len(spec) > 2 else 0
    if day < start:
        return 0.0
    if ramp <= 0:
        return float(db)
    return float(db) * min(1.0, (day - start + 1) / ramp)


def synthetic_passes(n_cars: int = 200, n_reflectors: int = 50, n_days: int = 30, seed: int = 0,
                     car_faults: dict | None = None, reflector_faults: dict | None = None,
                     rain_days: int = 0, route_fraction: float = 1 / 3,
                     r_prior_db=(-0.5, 0.5), film_sd_db: float = 0.3,
                     outlier_prob: float = 0.02, miss_prob: float = 0.01,
                     trips=(1, 2), sd_range=(0.6, 1.4), healthy_q_db=None,
                     passes_scale: int = 1) -> xr.Dataset:
    """Synthetic fleet passes (see the module docstring).

    ``car_faults`` / ``reflector_faults``: {id: (dB, start_day[, ramp_days])}; negative dB =
    worse. ``healthy_q_db``: optional per-car baseline q (array of N, dB) instead of 0.
    ``passes_scale``: each trip passes each route reflector that many times (for the memory
    test: more passes, the same units).
    """
    rng = np.random.default_rng(seed)
    N, M, D = int(n_cars), int(n_reflectors), int(n_days)
    car_faults = car_faults or {}
    reflector_faults = reflector_faults or {}
    k = max(2, int(round(route_fraction * M)))
    routes = []
    for i in range(N):
        base = {i % M, (i + 1) % M}
        extra = rng.choice(M, size=min(M, k), replace=False)
        routes.append(np.array(sorted(base | set(extra.tolist()))))
    r_base = rng.normal(r_prior_db[0], r_prior_db[1], M)
    q_base = np.zeros(N) if healthy_q_db is None else np.asarray(healthy_q_db, float)
    rainy = rng.choice(D, size=min(rain_days, D), replace=False) if rain_days else []
    true_w = np.zeros(D * 24)
    rain_hours = {}
    for d in rainy:
        length = int(rng.integers(2, 7))
        start = int(rng.integers(6, 19))
        hours = [h for h in range(start, start + length) if h < 24]
        rain_hours[int(d)] = hours
        true_w[d * 24 + np.array(hours)] = -rng.uniform(1.0, 6.0, len(hours))
    true_q = np.empty((D, N), np.float32)
    true_r = np.empty((D, M), np.float32)
    cols = {k_: [] for k_ in ("day", "time_h", "car", "reflector", "weather_bin", "y_db",
                              "model_db", "sd_db")}
    for d in range(D):
        qd = q_base.copy()
        for i, spec in car_faults.items():
            qd[i] += _fault_db(spec, d)
        rd = r_base.copy()
        for j, spec in reflector_faults.items():
            rd[j] += _fault_db(spec, d)
        true_q[d], true_r[d] = qd, rd
        film = rng.normal(0.0, film_sd_db, (24, M))
        cars, refls, hours = [], [], []
        for i in range(N):
            for _ in range(int(rng.integers(trips[0], trips[1] + 1))):
                h = int(rng.integers(6, 22))
                rr = np.repeat(routes[i], passes_scale)
                cars.append(np.full(rr.size, i))
                refls.append(rr)
                hours.append(np.full(rr.size, h))
        c = np.concatenate(cars)
        j = np.concatenate(refls)
        h = np.concatenate(hours)
        t = h + rng.uniform(0.0, 0.999, c.size)
        wb = d * 24 + h
        wet = true_w[wb] < 0
        level = qd[c] + rd[j] + true_w[wb]
        sd = rng.uniform(sd_range[0], sd_range[1], c.size)
        wide = np.where(rng.random(c.size) < outlier_prob, 5.0, 1.0)
        e = sd * 10.0 ** (-level / 20.0) * wide * rng.standard_normal(c.size)
        model = rng.uniform(-10.0, 10.0, c.size)
        y = model + level + np.where(wet, film[h, j], 0.0) + e
        y[rng.random(c.size) < miss_prob] = np.nan
        for name, val in (("day", np.full(c.size, d)), ("time_h", t), ("car", c),
                          ("reflector", j), ("weather_bin", wb), ("y_db", y),
                          ("model_db", model), ("sd_db", sd)):
            cols[name].append(val)
    dtypes = {"day": np.int16, "time_h": np.float32, "car": np.int32, "reflector": np.int32,
              "weather_bin": np.int32, "y_db": np.float32, "model_db": np.float32,
              "sd_db": np.float32}
    data = {name: ("pass", np.concatenate(v).astype(dtypes[name])) for name, v in cols.items()}
    data["true_q_db"] = (("days", "cars"), true_q)
    data["true_r_db"] = (("days", "reflectors"), true_r)
    data["true_w_db"] = (("weather_bins",), true_w.astype(np.float32))
    import json

    return xr.Dataset(data, attrs={
        "n_cars": N, "n_reflectors": M, "n_days": D, "seed": int(seed), "q_nominal": 1.0,
        "rain_days": json.dumps(sorted(int(x) for x in rainy)),
        "rain_hours": json.dumps(rain_hours), "synthetic": 1})

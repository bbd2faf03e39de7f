"""The deployment designer: leg × spacing × tolerance class → how fast a degraded radar is
caught, how often a healthy one is falsely alarmed, how well Q is known after 1 km.

For each design, a road of ``max_km`` with its installed reflectors (one seeded realization
each, :mod:`simulate`) is driven by ``n_cars`` independent cars (noise only differs: every car
passes the same reflectors), healthy (Q = q_nominal) and degraded (Q = q_degraded, from the
first reflector on: Lorden's worst case, the CUSUM starts at W = 0). Each car starts at a random
reflector and goes round the road (circular), so the cars sample different reflectors.

The estimators' loss model p(L) comes from the **calibration population**:
``calibration_patterns`` manufactured reflectors drawn (and solved) independently of the road's
pool — what the operator has is the manufacturer's distribution, not the installed units
(:func:`simulate.prepare`). Classes sharing a seed draw the same uniform numbers (common random
numbers), so classes f and m — which share ISO 2768-1's angular limits — get the same dihedral
errors and differ only in the legs.

- CUSUM threshold: Lorden's h = log(1/r), r = false alarms per target allowed
  (:func:`health.threshold_per_target`): ARL₀ ≥ e^h targets, a guaranteed bound.
- ``false_alarms_per_1e6_km``: the rate reached, 10⁶ km × (reflectors per km) / ARL₀ with ARL₀
  from the Brook–Evans Markov chain on the healthy cars' per-target log-likelihood ratios
  (i.i.d. across targets). Lorden's bound holds when the LLR is the true one; when the road's
  reflectors deviate from the population the estimator assumes (they always do a little), the
  rate reached can exceed the request: ``false_alarm_target_met`` says whether it did.
- ``detection_km_mean`` / ``_p95``: distance from the degradation to the alarm (alarm target
  × spacing); cars without an alarm within ``max_km`` count as beyond (``miss_fraction``;
  p95 is null when more than 5 % miss).
- ``q_se_after_1km``: root-mean-square error about the true Q of the extended multi-target MLE
  (eq. 4.29) from the reflectors of a healthy car's first kilometre, over the cars
  (``q_bias_after_1km`` and ``q_sd_over_cars_after_1km`` are its two parts; the bias is this
  road's: its few manufactured reflectors against the population the estimator assumes).
- ``angular_tolerance_deg`` / ``linear_tolerance_mm``: the ISO 2768-1 limits the class gives
  this leg (null for class none); ``rays_per_wavelength``: the solver density of its patterns
  (the preset's ``"auto"``: spacing ∝ leg, :func:`reflectors.auto_rays_per_wavelength`; used
  only when ``method`` is rays); ``method``: the patterns' engine (beams by default).

On a Dask campaign engine (``deploy --workers N`` / ``--scheduler``) the table's distinct
patterns, then its designs, run as tasks (:func:`design_table`); in-process by default.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from validation.driveby import health, reflectors, simulate
from validation.estimators.sequential import per_target_llr


def _detection_range_m(cfg) -> float:
    if cfg["radar"]["detection_range"] is not None:
        return float(cfg["radar"]["detection_range"])
    from validation.radar.config import load

    return float(load(cfg.radar_preset_path).view.detection_range_m)


def _cfg_for(cfg, leg_m, spacing_m, tolerance_class, max_km, q_alarm, fa, n_patterns,
             calibration_patterns=None):
    over = {("reflectors", "leg"): leg_m, ("reflectors", "spacing"): spacing_m,
            ("reflectors", "tolerance_class"): tolerance_class,
            ("road", "length"): max_km * 1e3, ("radar", "health"): "constant",
            ("estimation", "q_alarm"): q_alarm, ("estimation", "false_alarms_per_1e6_km"): fa,
            ("car", "start"): -_detection_range_m(cfg) - 10.0}
    if n_patterns is not None:
        over[("reflectors", "n_patterns")] = n_patterns
    if calibration_patterns is not None:
        over[("estimation", "calibration_patterns")] = calibration_patterns
    return cfg.with_overrides(over)


def _arrays(echoes) -> dict:
    return {"reflector_index": echoes.refl, "sigma_nominal": echoes.sigma_nominal,
            "F4_predicted": echoes.f4_predicted, "atmosphere": echoes.atm,
            "snr_per_m2": echoes.snr1, "sigma_ideal_m2": echoes.sigma_ideal_m2,
            "detection_threshold": echoes.threshold,
            "estimation": echoes.cfg["estimation"]}


def evaluate_design(cfg, leg_m, spacing_m, tolerance_class, *, q_alarm, q_degraded,
                    false_alarms_per_1e6_km, seed, n_cars=200, max_km=20.0, n_patterns=None,
                    calibration_patterns=None, progress=None) -> dict:
    """One row of the design table (see the module docstring)."""
    c = _cfg_for(cfg, leg_m, spacing_m, tolerance_class, max_km, q_alarm,
                 false_alarms_per_1e6_km, n_patterns, calibration_patterns)
    est = c["estimation"]
    echoes = simulate.prepare(c, seed, progress, measure_interpolation=False)
    rng_h, rng_d, rng_c, rng_s = (np.random.default_rng(s)
                                  for s in np.random.SeedSequence([seed, 2]).spawn(4))
    cal = simulate.calibration_samples(echoes, rng_c, int(est["calibration_samples"]))
    loss = health.loss_for("extended", cal["extended"])
    arrays = _arrays(echoes)
    q_nom = est["q_nominal"]

    def llr_for(q_true, rng):
        det, sig = simulate.observe(echoes, rng, n_cars,
                                    q_frame=np.full(echoes.scene.n_frames, q_true))
        _, yb, var = health.target_statistics(arrays, sig, det, "extended")
        ok = np.isfinite(yb).all(axis=0)
        return yb[:, ok], var[:, ok], per_target_llr(yb[:, ok], 1.0 / var[:, ok], loss, 1.0,
                                                     q_nom, q_alarm)

    yb_h, var_h, lam_h = llr_for(q_nom, rng_h)
    _, _, lam_d = llr_for(q_degraded, rng_d)
    n_t = lam_h.shape[1]
    if n_t == 0:
        from geometry.errors import InputError

        raise InputError("--spacing-m", "a design whose reflectors give usable echoes",
                         f"leg {leg_m} m, spacing {spacing_m} m: no reflector above the SNR margin")
    h = health.threshold_per_target(false_alarms_per_1e6_km, spacing_m)
    per_km = 1e3 / spacing_m
    arl0 = health.brook_evans_arl(lam_h.ravel(), h)
    # degraded cars: random start, circular road, CUSUM until the alarm
    start = rng_s.integers(0, n_t, n_cars)
    w = np.zeros(n_cars)
    alarm = np.zeros(n_cars, int)
    for j in range(n_t):
        w = np.maximum(0.0, w + lam_d[np.arange(n_cars), (start + j) % n_t])
        new = (alarm == 0) & (w >= h)
        alarm[new] = j + 1
    dist_km = np.where(alarm > 0, alarm * spacing_m / 1e3, np.inf)
    miss = float(np.mean(alarm == 0))
    # Q̂ after 1 km of healthy driving
    n1 = max(1, int(math.floor(per_km + 1e-9)))
    n_se = min(n_cars, 100)
    q1 = []
    for r in range(n_se):
        idx = (start[r] + np.arange(n1)) % n_t
        q1.append(health.estimate_q(yb_h[r, idx], var_h[r, idx], loss,
                                    with_interval=False).Q_hat)
    finite = dist_km[np.isfinite(dist_km)]
    q1 = np.array(q1)
    if tolerance_class == "none":
        ang_deg = lin_mm = None
    else:
        ang, lin = reflectors.iso2768_tolerances(leg_m, tolerance_class)
        ang_deg, lin_mm = math.degrees(ang), lin * 1e3
    return {
        "leg_m": float(leg_m),
        "spacing_m": float(spacing_m),
        "tolerance_class": tolerance_class,
        "reflectors_per_km": per_km,
        "detection_km_mean": float(finite.mean()) if miss == 0 else None,
        "detection_km_p95": float(np.quantile(dist_km, 0.95)) if miss <= 0.05 else None,
        "false_alarms_per_1e6_km": 1e6 * per_km / arl0,
        "false_alarm_target_met": bool(1e6 * per_km / arl0 <= false_alarms_per_1e6_km),
        "q_se_after_1km": float(np.sqrt(np.mean((q1 - q_nom) ** 2))),
        "q_bias_after_1km": float(q1.mean() - q_nom),
        "q_sd_over_cars_after_1km": float(np.std(q1, ddof=1)) if q1.size > 1 else None,
        "angular_tolerance_deg": ang_deg,
        "linear_tolerance_mm": lin_mm,
        "miss_fraction": miss,
        "threshold_h": h,
        "false_alarms_per_1e6_km_bound": 1e6 * per_km * math.exp(-h),
        "detection_km_mean_of_alarmed": float(finite.mean()) if finite.size else None,
        "n_cars": int(n_cars),
        "max_km": float(max_km),
        "q_degraded": float(q_degraded),
        "usable_reflectors": int(n_t),
        "rays_per_wavelength": float(echoes.info["rays_per_wavelength"]),
        "method": echoes.info.get("method", "rays"),
        "road_patterns": len(echoes.patterns),
        "calibration_patterns": len(echoes.calibration_patterns),
        "seed": int(seed),
    }


def _design_patterns(cfg, leg_m, spacing_m, tolerance_class, seed, kw) -> list:
    """The pattern requests of one design (:meth:`simulate.Populations.requests`): no solve."""
    from validation.driveby.road import build_scene
    from validation.radar.config import load as load_radar

    c = _cfg_for(cfg, leg_m, spacing_m, tolerance_class, kw["max_km"], kw["q_alarm"],
                 kw["false_alarms_per_1e6_km"], kw["n_patterns"], kw["calibration_patterns"])
    scene = build_scene(c, load_radar(c.radar_preset_path))
    return simulate.populations(c, scene, seed).requests(scene.freq_hz)


def design_task(cfg, leg_m, spacing_m, tolerance_class, kw: dict, patterns: list,
                ctx: dict | None = None) -> dict:
    """One design on an engine's worker: ``patterns`` = ``[(key, θ grid, φ grid, S, solve s)]``
    (solved once for the whole table, :func:`simulate.solve_patterns`) seed the worker's pattern
    cache, then :func:`evaluate_design` runs exactly as in one process."""
    from validation.compute import prepare_worker

    prepare_worker(ctx)
    for key, th, ph, s, seconds in patterns:
        if key not in simulate._PATTERN_CACHE:
            simulate._PATTERN_CACHE[key] = reflectors.Pattern(th, ph, s, seconds)
    return evaluate_design(cfg, leg_m, spacing_m, tolerance_class, **kw)


def design_table(cfg, legs_m, spacings_m, classes, *, q_alarm, false_alarms_per_1e6_km, seed,
                 q_degraded=None, n_cars=200, max_km=20.0, n_patterns=None,
                 calibration_patterns=None, progress=None, engine=None):
    """Every combination leg × spacing × class, in that nesting order.

    ``engine`` (default: the current campaign engine, :func:`validation.compute.current`):
    in-process, the designs run one after the other in this process (each pattern solved when
    first needed and reused across spacings). On a Dask engine (``deploy --workers
    N`` / ``--scheduler``) every distinct pattern of the table is one task (parameters only),
    then every design is one task carrying the solved patterns it needs; the rows come back in
    the same order and equal the in-process ones to the solver's float round-off (each design's
    draws come from its own seed, not from the order in which tasks run).
    """
    from validation import compute

    eng = compute.current() if engine is None else engine
    kw = {"q_alarm": q_alarm, "q_degraded": q_alarm if q_degraded is None else q_degraded,
          "false_alarms_per_1e6_km": false_alarms_per_1e6_km, "seed": seed, "n_cars": n_cars,
          "max_km": max_km, "n_patterns": n_patterns,
          "calibration_patterns": calibration_patterns}
    designs = [(leg, d, tc) for leg in legs_m for tc in classes for d in spacings_m]
    if not getattr(eng, "distributed", False):
        rows = []
        for leg, d, tc in designs:
            if progress:
                progress(f"design leg {leg:g} m, class {tc}, spacing {d:g} m")
            rows.append(evaluate_design(cfg, leg, d, tc, **kw, progress=progress))
        return rows
    needs = [_design_patterns(cfg, leg, d, tc, seed, kw) for leg, d, tc in designs]
    simulate.solve_patterns([r for reqs in needs for r in reqs], progress, eng)
    ctx = eng.worker_context()
    items = []
    for (leg, d, tc), reqs in zip(designs, needs, strict=True):
        pats = []
        for req in reqs:
            key = simulate.pattern_key(*req)
            p = simulate._PATTERN_CACHE[key]
            pats.append((key, p.theta_rad, p.phi_rad, p.s, p.solve_seconds))
        items.append((cfg, leg, d, tc, kw, pats, ctx))
    if progress:
        progress(f"{len(items)} designs on {eng.name}")
    rows: list = [None] * len(items)
    with warnings.catch_warnings():  # a design's patterns (~0.4 MB each) travel with its task
        warnings.filterwarnings("ignore", message=".*[Ll]arge graph.*")
        for done, (i, row) in enumerate(eng.map_unordered(design_task, items), start=1):
            rows[i] = row
            if progress:
                leg, d, tc = designs[i]
                progress(f"design leg {leg:g} m, class {tc}, spacing {d:g} m done ({done}/"
                         f"{len(items)})")
    return rows


def shared_angular_notes(rows: list[dict]) -> list[str]:
    """One sentence per leg where several classes of the table share the ISO 2768-1 angular
    tolerance (f and m always do: Table 3 has one column for both), so that they differ only
    through the linear (leg) tolerance, whose effect on σ is small (σ ∝ l⁴)."""
    notes = []
    for leg in sorted({r["leg_m"] for r in rows}):
        by_ang: dict[float, dict[str, float]] = {}
        for r in rows:
            if r["leg_m"] == leg and r["angular_tolerance_deg"] is not None:
                by_ang.setdefault(round(r["angular_tolerance_deg"], 9), {})[
                    r["tolerance_class"]] = r["linear_tolerance_mm"]
        for ang, cls in by_ang.items():
            if len(cls) > 1:
                names = sorted(cls)
                lin = ", ".join(f"{c} ±{cls[c]:g} mm" for c in names)
                notes.append(f"leg {leg:g} m: classes {' and '.join(names)} share the ISO 2768-1 "
                             f"angular tolerance ±{ang * 60:g}′ (Table 3, shorter leg "
                             f"{leg * 1e3:g} mm); they differ only in the linear tolerance ({lin})")
    return notes

"""The largest paint or powder-coat thickness within a loss budget (issue 24 §6).

``cornercal tolerance --defects coating --material powder`` asks: how thick may a uniform
finish be on all three plates of the nominal reflector before its boresight RCS loss, at any
frequency of the band and in either co-polar channel (VV, HH), exceeds the budget?

The answer is exact and deterministic (the coating is uniform: no Monte Carlo, no confidence):
the beam engine solves the coated trihedral at every thickness of a grid, all frequencies of
the band in each solve (:func:`validation.weather.losses.loss_grid`).

- **The loss is not monotonic in thickness.** A lossy layer on metal is a damped resonator:
  |Γ| falls to a minimum near a quarter of the wavelength in the layer (the absorption peaks
  where the standing wave puts its maximum inside the layer), then rises again, and so on with
  period λ_z/2. So a thicker finish can be within budget again after a thinner one failed. The
  limit reported is the **first crossing**: the smallest thickness at which the worst loss over
  the band exceeds the budget; every thickness below it is within budget. Thicker windows
  that pass again are not offered as limits (a painter cannot hold a resonance).
- **Grid.** Thicknesses d_i = i·h with h the layer's standing-wave period λ_z/2 at the top of
  the band and at normal incidence divided by 64 (:func:`validation.weather.losses.
  thickness_step_m`; 5.6° of round-trip phase between neighbours), marched from 0 up to the
  first grid point over budget, then the crossing is bisected between that point and the one
  before it to ``rtol`` of the step. Between neighbours the loss changes by a small fraction of
  a resonance; the record gives the largest change between neighbouring grid points
  (``grid_largest_step_db``) and the smallest margin to the budget on the grid below the
  limit (``grid_smallest_margin_db``), so a reader sees how far an unresolved excursion would
  have to go.
- **Frequencies.** The band is sampled uniformly at a step of 1/16 of the period in f of the
  fastest phase in the return: round trips through the thickest layer searched and the
  interference of the bounce orders across the reflector (delay ≤ (4 l + 2 n d_max)/c).

The limit holds for: uniform coatings of that material, from 0 up to the limit, on all three
plates of the perfect trihedral of that leg, at boresight, at every frequency of the band,
VV and HH, with the material's model at the given temperature (paint and powder are rough
values: see :mod:`geometry.materials`).
"""

from __future__ import annotations

import math
import time

import numpy as np

from geometry.errors import InputError
from validation.weather.losses import (
    BAND_HZ,
    C0_M_PER_S,
    DEFAULT_LEG_M,
    POINTS_PER_PERIOD,
    loss_grid,
    thickness_step_m,
)

#: Thickness-grid points solved per call of the march (progress granularity).
CHUNK = 16
#: Frequency points per period of the fastest phase in the return (see the module docs).
FREQ_POINTS_PER_PERIOD = 16
MIN_BAND_POINTS = 3


def band_frequencies(band_hz, leg_m: float, material: str, max_thickness_m: float,
                     temperature_c: float = 20.0) -> np.ndarray:
    """The band's frequency grid (Hz): edges included, step ≤ 1/(16 τ), τ = (4 l + 2 n d)/c
    the largest delay between two contributions of the return (n = max Re√(εμ) in the band)."""
    from geometry.materials import get_material

    lo, hi = (float(b) for b in band_hz)
    if not (0 < lo <= hi and math.isfinite(hi)):
        raise InputError("--band", "LO-HI with 0 < LO <= HI", band_hz)
    if hi == lo:
        return np.array([lo])
    eps, mu = get_material(material, "--material").evaluate(np.array([lo, hi]), temperature_c)
    n_re = max(float(np.max(np.sqrt(eps * mu).real)), 1.0)
    tau = (4.0 * leg_m + 2.0 * n_re * max_thickness_m) / C0_M_PER_S
    step = 1.0 / (FREQ_POINTS_PER_PERIOD * tau)
    k = max(MIN_BAND_POINTS, int(math.ceil((hi - lo) / step)) + 1)
    return np.linspace(lo, hi, k)


def finish_limit(material: str = "powder", loss_budget_db: float = 1.0, *,
                 band_hz=BAND_HZ, leg_m: float = DEFAULT_LEG_M, temperature_c: float = 20.0,
                 max_thickness_m: float | None = None,
                 points_per_period: int = POINTS_PER_PERIOD, rtol: float = 1e-3,
                 basis: str = "total", progress=None) -> dict:
    """The largest uniform thickness of ``material`` within ``loss_budget_db`` (> 0 dB).

    Returns a record in the style of the drawing-units tolerance rows
    (:mod:`validation.montecarlo.defect_tolerance`): ``defect`` "coating", ``limit`` (µm),
    ``unit`` "um", ``worst_loss_db`` (the worst L in dB at the limit, ≈ −budget),
    ``confidence`` 1 with ``confidence_kind`` "deterministic ...", ``at_limit`` (no crossing up
    to ``max_thickness_m``: the limit is then that thickness, "≥"), and the grid's
    justification (``grid_step_um``, ``points_per_period``, ``thickness_points``,
    ``freqs_ghz``, ``grid_largest_step_db``, ``grid_smallest_margin_db``, ``worst_freq_ghz``).
    ``basis``: "total" (every bounce order: what a radar sees; the default) or "triple" (the
    triple-bounce bucket alone, the retro-reflection of geometric optics: smooth in f, the
    quantity :mod:`validation.laws.coated_corner` predicts). ``progress(k)`` after each
    solve."""
    from geometry.materials import MAX_LAYER_THICKNESS_M, get_material

    t0 = time.perf_counter()
    if basis not in ("total", "triple"):
        raise InputError("basis", "total or triple", basis)
    triple = basis == "triple"
    budget = float(loss_budget_db)
    if not (math.isfinite(budget) and budget > 0):
        raise InputError("--loss-budget-db", "must be > 0 dB", loss_budget_db)
    name = get_material(material, "--material").name
    d_max = MAX_LAYER_THICKNESS_M if max_thickness_m is None else float(max_thickness_m)
    if not (0 < d_max <= MAX_LAYER_THICKNESS_M):
        raise InputError("max_thickness_m", "within (0, 10] mm", max_thickness_m)
    freqs = band_frequencies(band_hz, leg_m, name, d_max, temperature_c)
    step = thickness_step_m(name, freqs, temperature_c, points_per_period)
    n_steps = int(math.ceil(d_max / step))
    kw = dict(temperature_c=temperature_c, leg_m=leg_m, progress=progress)

    def worst(thicknesses):
        lg = loss_grid(name, thicknesses, freqs, **kw)
        return lg, lg.worst_db(triple)

    grid_d, grid_w = [0.0], [0.0]
    solves, crossed = 0, None
    i = 1
    while i <= n_steps and crossed is None:
        ds = np.minimum(step * np.arange(i, min(i + CHUNK, n_steps + 1)), d_max)
        _, w = worst(ds)
        solves += len(ds)
        for d, x in zip(ds, w, strict=True):
            grid_d.append(float(d))
            grid_w.append(float(x))
            if x < -budget:
                crossed = len(grid_d) - 1
                break
        i += len(ds)
    if crossed is None:
        limit, at_limit = d_max, True
        below = np.asarray(grid_w)
    else:
        lo, hi = grid_d[crossed - 1], grid_d[crossed]
        while hi - lo > rtol * step:
            mid = 0.5 * (lo + hi)
            _, w = worst([mid])
            solves += 1
            if w[0] < -budget:
                hi = mid
            else:
                lo = mid
        limit, at_limit = lo, False
        below = np.asarray(grid_w[:crossed])
    lg_at, w_at = worst([limit])
    solves += 1
    loss_at = float(w_at[0])
    flat = (lg_at.triple_loss_db if triple else lg_at.loss_db)[0].reshape(len(freqs), -1)
    worst_f = float(freqs[int(np.argmin(flat.min(axis=1)))])
    steps_db = np.abs(np.diff(np.asarray(grid_w[:len(below) + (0 if at_limit else 1)])))
    return {
        "leg_m": float(leg_m), "defect": "coating", "material": name,
        "material_description": get_material(name).description,
        "rough_value": bool(get_material(name).rough_value),
        "limit": limit * 1e6, "unit": "um",
        "statistic": f"uniform {name} thickness on all three plates, boresight, "
                     f"{'triple-bounce' if triple else 'total'} σ (first crossing of the "
                     "budget; the loss is not monotonic in thickness)",
        "worst_loss_db": loss_at, "worst_freq_ghz": worst_f / 1e9, "basis": basis,
        "total_worst_loss_db": float(lg_at.worst_db()[0]),
        "triple_worst_loss_db": float(lg_at.worst_db(True)[0]),
        "confidence": 1.0, "confidence_target": 1.0,
        "confidence_kind": "deterministic (uniform coating, exact beam solves)",
        "fraction_within": 1.0, "passes": 1, "realizations": 1, "required": 1,
        "at_limit": bool(at_limit), "seconds": time.perf_counter() - t0,
        "solved": int(solves), "method": "beams",
        "loss_budget_db": budget, "temperature_c": float(temperature_c),
        "band_ghz": [float(b) / 1e9 for b in band_hz],
        "freqs_ghz": [float(f) / 1e9 for f in freqs],
        "grid_step_um": step * 1e6, "points_per_period": int(points_per_period),
        "thickness_points": len(grid_d), "max_thickness_um": d_max * 1e6,
        "grid_largest_step_db": float(steps_db.max()) if steps_db.size else 0.0,
        "grid_smallest_margin_db": float(np.min(below + budget)) if below.size else budget,
        "holds_for": (f"uniform {name} coatings of 0 to {limit * 1e6:.4g} µm on all three "
                      f"plates of the perfect {leg_m:g} m trihedral at boresight, "
                      f"{band_hz[0] / 1e9:g}-{band_hz[1] / 1e9:g} GHz ({len(freqs)} "
                      f"frequencies), VV and HH, {temperature_c:g} °C; every grid thickness "
                      f"below it ({step * 1e6:.3g} µm apart: {points_per_period} points per "
                      "standing-wave period in the layer) within budget"),
    }


def finish_limits(materials=("paint", "powder"), loss_budget_db: float = 1.0, **kw) -> list:
    """:func:`finish_limit` of each material."""
    return [finish_limit(m, loss_budget_db, **kw) for m in materials]

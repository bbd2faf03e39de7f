"""Weather, dirt and finishes on the trihedral (issue 24 §6) against closed forms.

What runs here is what ``cornercal weather`` and ``cornercal tolerance --defects coating`` run
(:mod:`validation.weather`): the scenario tables (water film over thickness and temperature,
ice, wet snow, dust, paint and powder) and the search of the largest finish thickness within a
budget. Their values are checked against expectations that share no code with the solver:

* the triple-bounce loss at boresight against geometric optics: the six three-bounce paths of
  :mod:`validation.laws.coated_corner`, each bounce at cos θᵢ = 1/√3 with the per-bounce Γ_TE,
  Γ_TM of the characteristic matrices (:mod:`validation.laws.coating_optics`). At the boresight
  of a perfect trihedral the six apertures are equal and every path has one length, so
  S₃,coated/S₃,bare is the mean Jones ratio: exact, and the beam engine is exact PO in float64,
  so the tolerance is round-off (1e-4 dB, as in the materials suite). Because every bounce sees
  the same Γ pair, the GO ratio is a homogeneous cubic in (Γ_TE, Γ_TM); its four coefficients
  are read off coated_corner once (and the cubic is held to coated_corner at a random pair)
  so that thousands of (thickness, frequency) cells are evaluated at once;
* physics of a lossy layer: the water-film loss grows monotonically with thickness up to the
  first minimum of |Γ| (the first resonance, located on the closed form);
* low-loss ice: the largest loss over 0–5 mm and the thickness below which it stays within
  0.5 dB, both from the closed form;
* the finish limits (first crossing of the budget) of the triple bounce against the same search
  on the closed form, within the search's own resolution;
* at boresight the coated cross-polar return vanishes by the mirror symmetry of the corner
  about the plane φ = 45° (V → V, H → −H maps S_VH to −S_VH).

The total σ (every bounce order) differs from the triple bounce by the interference with the
plates' own single- and double-bounce PO returns (≈ 36 dB below at boresight); it is what the
tables and the tolerance print; the report's weather section (reports/report/sections.py) draws
both.
"""

from __future__ import annotations

import numpy as np

from validation.checks import SuiteResult, check_close, check_true, suite
from validation.weather.go_reference import go_first_crossing, go_triple_db

LEG_M = 0.1
ROUNDOFF_DB = 1e-4
GO_SOURCE = ("validation.laws.coated_corner (six GO triple-bounce paths) with Γ of "
             "validation.laws.coating_optics (characteristic matrices): no solver code")
GO_NOTE = ("at boresight the six apertures are equal and all paths one length: the GO ratio "
           "is exact; the beam engine is exact PO (float64): tolerance round-off")


def _max_dev(solver_db: np.ndarray, go_db: np.ndarray) -> float:
    return float(np.max(np.abs(solver_db - go_db)))


@suite("weather", "Weather, dirt and finishes (issue 24 §6): loss tables and finish limits vs "
                  "closed forms")
def run(profile: str) -> SuiteResult:
    from validation.weather import finish_limit, loss_grid, thickness_step_m, water_table

    checks = []
    freqs = [76e9, 77e9, 79e9, 81e9]

    # 1. the water-film table (as `cornercal weather` computes it) against GO
    films = [50e-6, 100e-6, 200e-6, 300e-6] if profile == "full" else [100e-6, 200e-6]
    temps = (0.0, 20.0, 40.0) if profile == "full" else (20.0,)
    grids = water_table(films, temps, freqs if profile == "full" else [77e9], leg_m=LEG_M)
    for t_c, lg in zip(temps, grids, strict=True):
        go = go_triple_db("water", films, lg.freq_hz, t_c)
        solver = lg.boresight_db(triple=True)
        if t_c == 20.0:
            k77 = int(np.argmin(np.abs(lg.freq_hz - 77e9)))
            for i, d in enumerate(films):
                checks.append(check_close(
                    f"water film {d * 1e6:g} µm, 20 °C, 77 GHz, l = {LEG_M} m: triple-bounce "
                    "loss at boresight vs GO", solver[i, k77, 0], go[i, k77, 0], ROUNDOFF_DB,
                    unit="dB", source=GO_SOURCE, note=GO_NOTE))
        checks.append(check_close(
            f"water-film table at {t_c:g} °C ({len(films)} films × {len(lg.freq_hz)} "
            "frequencies, VV and HH): largest |solver − GO| of the triple-bounce loss",
            _max_dev(solver, go), 0.0, ROUNDOFF_DB, unit="dB", source=GO_SOURCE, note=GO_NOTE))
    lg20 = grids[temps.index(20.0)]
    xpol = float(np.max(lg20.cross_pol_db))
    checks.append(check_true(
        "coated trihedral at boresight: cross-polar σ_VH at least 200 dB below the bare σ_VV",
        xpol < -200.0, source="mirror symmetry of the corner about φ = 45°: S_VH = −S_VH",
        note=f"largest σ_VH/σ_VV {xpol:.0f} dB (float64 round-off is about −300 dB)"))
    if profile != "full":
        return SuiteResult(checks, {})

    # 2. the other scenarios of the tables against GO
    scenarios = [("ice", [1e-3, 3e-3, 5e-3], -5.0), ("snow-wet(300,0.05)", [1e-3, 2e-3], 0.0),
                 ("snow-wet(500,0.2)", [1e-3], 0.0), ("dust", [0.5e-3, 2e-3], 20.0),
                 ("paint", [100e-6, 300e-6], 20.0), ("powder", [100e-6, 300e-6], 20.0)]
    for material, ds_m, t_c in scenarios:
        lg = loss_grid(material, ds_m, freqs, temperature_c=t_c, leg_m=LEG_M)
        checks.append(check_close(
            f"{material} at {', '.join(f'{d * 1e3:g}' for d in ds_m)} mm, {t_c:g} °C, 76-81 GHz: "
            "largest |solver − GO| of the triple-bounce loss", _max_dev(
                lg.boresight_db(True), go_triple_db(material, ds_m, freqs, t_c)), 0.0,
            ROUNDOFF_DB, unit="dB", source=GO_SOURCE, note=GO_NOTE))

    # 3. water: monotonic up to the first resonance (located on the closed form)
    fine = np.linspace(2e-6, 1.2e-3, 600)
    go_fine = go_triple_db("water", fine, [77e9], 20.0)[:, 0, 0]
    first_min = int(np.nonzero(np.diff(go_fine) > 0)[0][0])  # the loss's first turn
    d_res = float(fine[first_min])
    ramp = np.linspace(0.0, d_res, 24)
    lg = loss_grid("water", ramp, [77e9], temperature_c=20.0, leg_m=LEG_M)
    tri = lg.boresight_db(True)[:, 0, :]
    checks.append(check_true(
        f"water film 0-{d_res * 1e6:.0f} µm (up to the first resonance of the closed form), "
        "77 GHz, 20 °C: the solver's triple-bounce loss grows strictly with thickness",
        bool(np.all(np.diff(tri, axis=0) < 0)),
        source="a lossy layer on metal absorbs more as it thickens until the standing wave's "
               "first resonance (characteristic-matrix |Γ| at 54.7°, first minimum)",
        note=f"24 thicknesses; the first resonance of GO at {d_res * 1e6:.0f} µm where the loss "
             f"is {-go_fine[first_min]:.1f} dB"))

    # 4. ice: low loss, but resonances; the 0.5 dB extent from the closed form
    ice_d = np.linspace(0.0, 5e-3, 101)
    lg_ice = loss_grid("ice", ice_d, [77e9], temperature_c=-5.0, leg_m=LEG_M)
    ice_solver = lg_ice.boresight_db(True)[:, 0, 0]
    ice_go = go_triple_db("ice", ice_d, [77e9], -5.0)[:, 0, 0]
    checks.append(check_close(
        "ice 0-5 mm, −5 °C, 77 GHz: largest triple-bounce loss (solver) vs GO", ice_solver.min(),
        ice_go.min(), ROUNDOFF_DB, unit="dB", source=GO_SOURCE,
        note=GO_NOTE + "; the same 101 thicknesses (50 µm apart) on both sides"))
    step_ice = thickness_step_m("ice", [77e9], -5.0)
    d05 = go_first_crossing("ice", 0.5, [77e9], -5.0, step_ice)
    lg05 = loss_grid("ice", np.linspace(0.0, d05, 40), [77e9], temperature_c=-5.0, leg_m=LEG_M)
    checks.append(check_true(
        f"ice 0-{d05 * 1e3:.2f} mm (where GO first reaches 0.5 dB), −5 °C, 77 GHz: the "
        "solver's triple-bounce loss stays within 0.5 dB", bool(
            lg05.boresight_db(True).min() >= -0.5 - ROUNDOFF_DB),
        source=GO_SOURCE, note="40 thicknesses; ice's tan δ ≈ 2e-3 loses little per pass but "
                               "the layer's resonances (every 1.23 mm at 54.7°, 77 GHz) "
                               f"magnify it: GO {-ice_go.min():.2f} dB at "
                               f"{ice_d[int(np.argmin(ice_go))] * 1e3:.2f} mm"))

    # 5. the finish tolerance: the triple-bounce search vs the same search on GO; the total
    for material in ("paint", "powder"):
        rec = finish_limit(material, 1.0, leg_m=LEG_M, basis="triple")
        f_band = np.asarray(rec["freqs_ghz"]) * 1e9
        step = rec["grid_step_um"] * 1e-6
        d_go = go_first_crossing(material, 1.0, f_band, 20.0, step)
        # resolution: the search's bisection (1e-3 step), the closed form's (1e-4 step), and
        # the 1e-4 dB round-off of the loss turned into thickness by the slope at the limit
        eps_d = 1e-7
        slope = abs(go_triple_db(material, [d_go + eps_d], f_band, 20.0).min()
                    - go_triple_db(material, [d_go - eps_d], f_band, 20.0).min()) / (2 * eps_d)
        tol_m = 1.1e-3 * step + ROUNDOFF_DB / max(slope, 1e-30)
        checks.append(check_close(
            f"{material}, 1 dB at 76-81 GHz ({len(f_band)} frequencies), l = {LEG_M} m: largest "
            "thickness within budget, triple bounce (solver search) vs the same first crossing "
            "of GO", rec["limit"], d_go * 1e6, tol_m * 1e6, unit="µm", source=GO_SOURCE,
            note="first crossing on both sides; tolerance: the search's bisection (1e-3 of "
                 f"its {rec['grid_step_um']:.3g} µm step) plus 1e-4 dB of round-off over the "
                 "slope of the loss at the limit"))
        total = finish_limit(material, 1.0, leg_m=LEG_M)
        at = go_triple_db(material, [total["limit"] * 1e-6],
                          np.asarray(total["freqs_ghz"]) * 1e9, 20.0)
        checks.append(check_close(
            f"{material} at its 1 dB limit of the total σ ({total['limit']:.4g} µm): the "
            "solver's worst triple-bounce loss there vs GO", total["triple_worst_loss_db"],
            float(at.min()), ROUNDOFF_DB, unit="dB", source=GO_SOURCE, note=GO_NOTE))
    return SuiteResult(checks, {})

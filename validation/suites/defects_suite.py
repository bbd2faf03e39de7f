"""Plate defects (issue 13): seam gaps, bow and flatness, roughness — the solver against physics
computed without it.

- **Seam gaps**: the solver's triple bounce at boresight against the exact GO effective aperture
  with the gaps cut out (:func:`validation.laws.aperture.go_aperture_area_m2` of the seam-cut
  plates, polygon clipping as for eq. 2.2): σ₃ = 4π A²/λ² (at boresight the perfect reflector's
  exit phase is flat, so the cut aperture keeps it flat).
- **Bow and flatness**: the aperture-phase model (:func:`validation.laws.aperture.defect_loss`):
  the perfect reflector's triple-bounce rays, 2 w cos θᵢ of extra path at each hit, e^{−jkΔ}
  integrated over the apertures. The model is even in w (a phase screen); the solver's loss has
  in addition a part odd in w, the GO walk-off: the slopes of a bowed plate steer the rays, so
  rays near the rim of the triple-bounce aperture leave (inward bow) or join (outward bow) it, a
  first-order change of the effective area that a phase screen cannot hold. The check therefore
  compares the even part ½ (L(+w) + L(−w)) of the solver with the model, and the odd part is
  shown beside it (docs/defects.md).
- **Bow, both signs, up to 0.8 mm**: the solver's triple-bounce loss against
  :mod:`validation.laws.bowed_po`, GO rays on the analytic bowed surfaces and PO of the third
  hit (no solver or mesher code), odd part included.
- **Roughness**: the coherent loss |⟨S⟩|²/|S₀|² over seeded rough reflectors against Ruze's law
  exp(−(4π Rq/λ)²) (:mod:`validation.laws.ruze`), LC ≫ λ.

Tolerances: the ray-grid noise of a solver σ is ±0.3 % at 10 rays/λ (docs/validation.md §1), so a
loss (a ratio of two σ) or a mean of two losses is good to ±0.6 %; the bow against GO/PO allows
1.5 % of L (:data:`BOW_PO_REL_TOL`); the Ruze check adds the estimator's bias and three of its
standard deviations, from a pilot sample of another seed (:data:`RUZE_PILOT`), fixed before the
run.
"""

from __future__ import annotations

import json
import math

import numpy as np
import scipy.constants
import xarray as xr

from validation.checks import SuiteResult, check_close, check_true, suite
from validation.laws import aperture, ruze

FREQ_HZ = 77e9
LAM_M = scipy.constants.c / FREQ_HZ
GRID_NOISE_L = 6e-3
SEAM_RPW = 40.0
SRC_GO = ("validation.laws.aperture.go_aperture_area_m2: six bounce-order apertures of the "
          "seam-cut plates by polygon clipping, σ₃ = 4πA²/λ² (no solver code)")
SRC_PHASE = ("validation.laws.aperture.defect_loss: the perfect reflector's triple-bounce rays, "
             "2 w cos θᵢ of path per hit, Gauss quadrature over the apertures (no solver code)")
SRC_RUZE = "Ruze (1966) with cos θᵢ = 1/√3 at each bounce: exp(−(4π Rq/λ)²)"


def _boresight():
    from geometry.frame import BORESIGHT_PHI_RAD, BORESIGHT_THETA_RAD

    return BORESIGHT_THETA_RAD, BORESIGHT_PHI_RAD


def _solve_many(meshes, orders=(3,), rays_per_wavelength: float = 10.0) -> np.ndarray:
    """Complex S_VV of the triple bounce at boresight for each mesh (one solve each)."""
    from rcs_solver import solve

    th, ph = _boresight()
    out = []
    for m in meshes:
        ds = solve(m, [FREQ_HZ], [th], [ph], orders=list(orders),
                   rays_per_wavelength=rays_per_wavelength)
        out.append(complex(ds.S.values[0, 0, 0, 0, 0]))
    return np.array(out)


def _mirror(target, defects):
    """Vertices of the defect mesh and of its mirror image w -> −w (same faces)."""
    from geometry.defects import Defects, defect_arrays

    v, f, _ = defect_arrays(target, defects)
    v0, _, _ = defect_arrays(target, Defects(seam_gap_m=defects.seam_gap_m))
    return v, 2.0 * v0 - v, f


def seam_checks(gaps_m) -> tuple[list, xr.Dataset]:
    import trimesh

    from geometry.defects import Defects, defect_mesh, defect_plates
    from geometry.fast_mesh import trihedral_mesh
    from geometry.targets import Trihedral

    t = Trihedral()
    th, ph = _boresight()
    # 40 rays/λ: the seams add six edges inside the aperture that tubes straddle (footprints
    # are not clipped at facet edges), so the ray-grid noise of 10 rays/λ (±0.3 % of σ on the
    # perfect reflector) grows; a 4× finer grid cuts that mechanism 4× (docs/defects.md)
    s0 = _solve_many([trihedral_mesh()], rays_per_wavelength=SEAM_RPW)[0]
    meshes = [defect_mesh(t, Defects(seam_gap_m=g)) for g in gaps_m]
    s = _solve_many(meshes, rays_per_wavelength=SEAM_RPW)
    area0 = aperture.go_aperture_area_m2(t, th, ph)
    go, solver = [], []
    for g, sg in zip(gaps_m, s, strict=True):
        cut = aperture.PlateSet(defect_plates(t, Defects(seam_gap_m=g)))
        a = aperture.go_aperture_area_m2(cut, th, ph)
        go.append((a / area0) ** 2)
        solver.append(abs(sg) ** 2 / abs(s0) ** 2)
    assert all(isinstance(m, trimesh.Trimesh) for m in meshes)
    checks = [check_close(
        f"seam gap {g * 1e3:g} mm, l = 0.1 m, 77 GHz boresight: solver triple bounce σ₃/σ₃,perfect "
        "vs GO aperture with the gaps cut out", lo, ex, GRID_NOISE_L, unit="1", source=SRC_GO,
        note="ray-grid noise ±0.3 % of each σ at 10 rays/λ, a ratio of two: ±0.6 %; solved "
             "at 40 rays/λ since the seams add edges inside the aperture")
        for g, lo, ex in zip(gaps_m, solver, go, strict=True)]
    ds = xr.Dataset({
        "L_seam_solver_db": ("gap", 10 * np.log10(solver), {"units": "dB",
                                                            "label": "solver, triple bounce"}),
        "L_seam_go_db": ("gap", 10 * np.log10(go), {"units": "dB", "role": "reference",
                                                    "label": "GO aperture, gaps cut out"}),
    }, coords={"gap": ("gap", np.asarray(gaps_m), {"units": "m", "long_name": "seam gap G"})})
    ds.attrs.update(figure_kind="line", figure_x="gap",
                    figure_vars="L_seam_solver_db,L_seam_go_db",
                    figure_ylabel="boresight loss [dB]",
                    figure_title="Seam gaps G on all three seams, l = 0.1 m, 77 GHz boresight, "
                                 "triple bounce",
                    caption="Seam gaps, l = 0.1 m, 77 GHz: solver triple bounce vs the exact GO "
                            "aperture with the gaps cut out. Read the loss the gaps cost and "
                            "that the solver's markers lie on the GO curve (checked within "
                            f"±0.6 %); {len(gaps_m)} gaps from {min(gaps_m) * 1e3:g} to "
                            f"{max(gaps_m) * 1e3:g} mm"
                            + (" (the quick profile's two points; the full profile sweeps "
                               "0.5–10 mm)." if len(gaps_m) < 4 else "."))
    return checks, ds


def bow_checks(fractions, checked_up_to: float, flatness_fraction: float | None
               ) -> tuple[list, xr.Dataset]:
    """Bow H = fraction·λ on the three plates (and one flatness zone): solver even/odd parts vs
    the aperture-phase model."""
    import trimesh

    from geometry.defects import Defects
    from geometry.fast_mesh import trihedral_mesh
    from geometry.targets import Trihedral

    t = Trihedral()
    th, ph = _boresight()
    s0 = abs(_solve_many([trihedral_mesh()])[0]) ** 2
    cases = [("bow", f, Defects(bow_m=(f * LAM_M,) * 3)) for f in fractions]
    if flatness_fraction is not None:
        cases.append(("flatness", flatness_fraction,
                      Defects(flatness_m=flatness_fraction * LAM_M, seed=3)))
    checks, rows = [], []
    for kind, frac, d in cases:
        vp, vm, f = _mirror(t, d)
        sp, sm = _solve_many([trimesh.Trimesh(vp, f, process=False),
                              trimesh.Trimesh(vm, f, process=False)])
        lp, lm = abs(sp) ** 2 / s0, abs(sm) ** 2 / s0
        model = float(aperture.defect_loss(t, d, FREQ_HZ, th, ph)[0])
        even, odd = 0.5 * (lp + lm), 0.5 * (lp - lm)
        rows.append((kind, frac, lp, lm, even, odd, model))
        if frac <= checked_up_to + 1e-12:
            what = (f"bow H = λ/{1 / frac:.0f} on all plates" if kind == "bow"
                    else f"flatness zone T = λ/{1 / frac:.0f} (seed 3)")
            checks.append(check_close(
                f"{what}, l = 0.1 m, 77 GHz boresight: solver ½(L(+w) + L(−w)) vs "
                "aperture-phase model", even, model, GRID_NOISE_L, unit="1", source=SRC_PHASE,
                note="the phase model is even in w; the part odd in w is the GO walk-off of "
                     "rays steered by the slopes (shown, not checked); ±0.6 %: two σ ratios "
                     "of ±0.3 % ray-grid noise each, second-order path terms k s² l < 0.01 rad "
                     "up to λ/20"))
    db = lambda x: 10 * np.log10(np.asarray(x, float))  # noqa: E731
    bows = [r for r in rows if r[0] == "bow"]
    flat = [r for r in rows if r[0] == "flatness"]
    h_m = np.array([r[1] * LAM_M for r in bows])
    data = {name: ("bow", db([r[i] for r in bows]), {"units": "dB", "label": label})
            for name, i, label in (("L_plus_db", 2, "solver, +H (inward)"),
                                   ("L_minus_db", 3, "solver, −H (outward)"),
                                   ("L_even_db", 4, "solver even part ½(L(+H) + L(−H))"))}
    data["L_model_db"] = ("bow", db([r[6] for r in bows]),
                          {"units": "dB", "label": "aperture-phase model", "role": "reference"})
    data["L_odd_pct"] = ("bow", 100.0 * np.array([r[5] for r in bows]),
                         {"units": "%", "label": "solver odd part ½(L(+H) − L(−H)) (walk-off)",
                          "long_name": "odd part of L, % of σ perfect"})
    coords = {"bow": ("bow", h_m, {"units": "m", "long_name": "bow sagitta H"}),
              "fraction_of_lambda": ("bow", np.array([r[1] for r in bows]),
                                     {"units": "1", "long_name": "H / λ"})}
    if flat:  # the flatness zone T = fraction·λ: points on the same axis (its T in place of H)
        coords["flatness"] = ("flatness", np.array([r[1] * LAM_M for r in flat]),
                              {"units": "m", "long_name": "flatness zone T", "axis": "bow"})
        data["L_flatness_even_db"] = ("flatness", db([r[4] for r in flat]), {
            "units": "dB", "label": "flatness zone T (seed 3), solver even part",
            "role": "samples"})
        data["L_flatness_model_db"] = ("flatness", db([r[6] for r in flat]), {
            "units": "dB", "label": "flatness zone T (seed 3), aperture-phase model",
            "role": "samples"})
    ds = xr.Dataset(data, coords=coords)
    top = max(r[1] for r in bows)
    ds.attrs.update(
        figure_kind="line", figure_x="bow",
        figure_title=f"Bow H on all three plates, l = 0.1 m, 77 GHz boresight, H up to "
                     f"λ/{1 / top:.0f}",
        caption=f"Bow and flatness, l = 0.1 m, 77 GHz boresight ({len(bows)} bows H from "
                f"λ/{1 / min(r[1] for r in bows):.0f} to λ/{1 / max(r[1] for r in bows):.0f}, "
                f"λ = {LAM_M * 1e3:.2f} mm): read the solver's even part (top, dB) on the "
                f"aperture-phase model up to λ/{1 / checked_up_to:.0f}, where they are checked, "
                "and the odd part (bottom, % of the perfect σ), the GO walk-off of rays steered "
                "by the slopes that the phase model leaves out."
                + (" The flatness zone is drawn as points at its T." if flat else ""))
    return checks, ds


#: Relative tolerance of the solver's bow loss against :mod:`validation.laws.bowed_po`, fixed
#: from the two methods' precision: the solver's ray-grid noise, ±0.3 % of each σ at 10 rays/λ,
#: ±0.6 % on a ratio (docs/validation.md §1); its mesh, piecewise-flat facets at l/32 whose
#: loss moves by 0.3 % at H = ±0.6 mm from 32 to 64 subdivisions (a convergence study of the
#: solver alone, docs/validation.md §6): twice that, ±0.6 %; the reference's scalar PO (slopes²
#: ≤ 1e-3) and its grid (the perfect aperture to 1e-4 at λ/10): ±0.3 %. Sum 1.5 % of L. Three
#: times the reference's own offset-grid difference is added at run time.
BOW_PO_REL_TOL = 0.015
SRC_BOW_PO = ("validation.laws.bowed_po: GO rays on the analytic pillow surfaces 27 H b₀b₁b₂ "
              "(exact normals, Newton intersections), PO of the third hit summed on a λ/10 "
              "launch grid (numpy only, no solver or mesher code)")


def bow_po_checks(sagittas_m) -> tuple[list, xr.Dataset]:
    """Bow H (m, both signs) on the three plates: the solver's triple-bounce loss against the
    independent GO/PO computation on the analytic bowed surfaces (odd part included), with the
    aperture-phase model and the GO-amplitude variant shown beside them."""
    import trimesh

    from geometry.defects import Defects
    from geometry.fast_mesh import trihedral_mesh
    from geometry.targets import Trihedral
    from validation.laws import bowed_po

    t = Trihedral()
    th, ph = _boresight()
    s0 = abs(_solve_many([trihedral_mesh()])[0]) ** 2
    ref = bowed_po.bow_losses([(h,) * 3 for h in sagittas_m], t.legs_m[0], FREQ_HZ, th, ph)
    checks, rows = [], []
    for h, (l1, l2) in zip(sagittas_m, ref, strict=True):
        d = Defects(bow_m=(abs(h),) * 3)
        vp, vm, f = _mirror(t, d)
        v = vp if h > 0 else vm
        solver = abs(_solve_many([trimesh.Trimesh(v, f, process=False)])[0]) ** 2 / s0
        grid = abs(l1 - l2)
        tol = BOW_PO_REL_TOL * l1 + 3.0 * grid
        model = float(aperture.defect_loss(t, d, FREQ_HZ, th, ph)[0])
        rows.append((h, solver, l1, l2, model))
        side = "inward" if h > 0 else "outward"
        checks.append(check_close(
            f"bow H = {h * 1e3:+.2f} mm ({side}) on all plates, l = 0.1 m, 77 GHz boresight: "
            "solver triple-bounce loss vs GO/PO on the analytic bowed surfaces", solver, l1, tol,
            unit="1", source=SRC_BOW_PO,
            note=f"1.5 % of L (solver ray grid ±0.6 %, its l/32 facets ±0.6 %, scalar PO and "
                 f"grid of the reference ±0.3 %) + 3 × the reference's offset-grid difference "
                 f"({grid:.1e}); order 3 on both sides: orders 1-2 have no specular path at "
                 "boresight and the reference follows the triple bounce only"))
    arr = np.array(rows)
    db = lambda x: 10 * np.log10(x)  # noqa: E731
    ds = xr.Dataset({
        "L_solver_db": ("bow", db(arr[:, 1]), {"units": "dB", "label": "solver, triple bounce"}),
        "L_go_po_db": ("bow", db(arr[:, 2]), {"units": "dB", "role": "reference",
                                              "label": "GO/PO on the analytic surfaces"}),
        "L_go_po_offset_grid_db": ("bow", db(arr[:, 3]), {
            "units": "dB", "label": "GO/PO, grid offset by half a pitch"}),
        "L_aperture_phase_db": ("bow", db(arr[:, 4]), {
            "units": "dB", "label": "aperture-phase model (even in H)"}),
    }, coords={"bow": ("bow", arr[:, 0], {"units": "m",
                                          "long_name": "bow sagitta H (> 0 inward)"})})
    ds.attrs.update(figure_kind="line", figure_x="bow",
                    figure_vars="L_solver_db,L_go_po_db,L_aperture_phase_db",
                    figure_ylabel="boresight loss [dB]",
                    caption="Pillow bow of all three plates, l = 0.1 m, 77 GHz boresight, triple "
                            "bounce: solver vs GO/PO on the analytic bowed surfaces (both signs: "
                            "the odd part is the walk-off of steered rays) and the aperture-phase "
                            "model, which is even in H and misses the walk-off")
    return checks, ds


#: Pilot sample of the Ruze checks (seed 12; the checks draw seed 11): per (Rq, LC) in m, the
#: number of realizations and the sample standard deviations of r = S/S₀ along (s_I) and across
#: (s_Q) the direction of its mean, measured once by the solver and recorded here and in
#: docs/validation.md §6; they fix each check's tolerance before its own run
#: (validation.laws.ruze.coherent_estimate_tolerance).
RUZE_PILOT_SEED = 12
RUZE_PILOT = {
    (50e-6, 10e-3): (16, 0.00726, 0.03455),
    (20e-6, 10e-3): (16, 0.00262, 0.01377),
    (20e-6, 20e-3): (16, 0.00232, 0.04658),
    (50e-6, 20e-3): (16, 0.00907, 0.11552),
    (100e-6, 20e-3): (16, 0.03141, 0.22330),
}


def ruze_checks(points, realizations: int, seed: int = 11) -> tuple[list, xr.Dataset]:
    """(Rq, LC, checked) points: coherent and mean loss over seeded rough reflectors vs Ruze;
    a checked point's tolerance comes from :data:`RUZE_PILOT` (another seed), not from the
    sample it judges."""
    from geometry.defects import Defects, defect_mesh
    from geometry.fast_mesh import trihedral_mesh
    from geometry.targets import Trihedral

    t = Trihedral()
    s0 = _solve_many([trihedral_mesh()])[0]
    checks, rows = [], []
    for rq, lc, checked in points:
        law = float(ruze.ruze_loss(rq, FREQ_HZ))
        tol = None
        if checked:  # fixed before the sample is drawn
            n_pilot, s_i, s_q = RUZE_PILOT[(rq, lc)]
            tol = ruze.coherent_estimate_tolerance(law, s_i, s_q, realizations, n_pilot)
        ratio = _solve_many([defect_mesh(t, Defects(roughness_rq_m=rq, corr_m=lc, seed=seed,
                                                     realization=i))
                             for i in range(realizations)]) / s0
        mean = ratio.mean()
        coh = abs(mean) ** 2
        # the sample's own standard error of |mean|² (shown, not used by the check)
        inphase = np.real((ratio - mean) * np.conj(mean) / abs(mean))
        se = 2.0 * abs(mean) * float(inphase.std(ddof=1)) / math.sqrt(realizations)
        mean_l = float(np.mean(abs(ratio) ** 2))
        rows.append((rq, lc, coh, mean_l, law, se))
        if checked:
            checks.append(check_close(
                f"roughness Rq = {rq * 1e6:g} µm, LC = {lc * 1e3:g} mm = {lc / LAM_M:.1f} λ, "
                f"l = 0.1 m, 77 GHz boresight: coherent loss |⟨S⟩|²/|S₀|² over {realizations} "
                f"seeded plates (seed {seed}) vs Ruze", coh, law, tol + GRID_NOISE_L, unit="1",
                source=SRC_RUZE,
                note=f"fixed before the run from a pilot of {n_pilot} realizations (seed "
                     f"{RUZE_PILOT_SEED}: s_I = {s_i:.4f}, s_Q = {s_q:.4f}, raised to their 95 % "
                     f"upper bounds): 3 × 2|μ| s_I/√n + (s_I² + s_Q²)/n = {tol:.4f}, + ±0.6 % "
                     "ray-grid noise (docs/validation.md §6)"))
    ds = xr.Dataset({
        "L_coherent": ("point", [r[2] for r in rows],
                       {"units": "1", "label": "solver, coherent loss |⟨S⟩|²/|S₀|²"}),
        "L_mean": ("point", [r[3] for r in rows],
                   {"units": "1", "label": "solver, mean loss ⟨|S|²⟩/|S₀|²"}),
        "L_ruze": ("point", [r[4] for r in rows],
                   {"units": "1", "role": "reference", "label": "Ruze exp(−(4π Rq/λ)²)"}),
        "L_coherent_se": ("point", [r[5] for r in rows],
                          {"units": "1", "label": "standard error of the coherent loss"}),
    }, coords={"rq": ("point", [r[0] for r in rows], {"units": "m"}),
               "lc": ("point", [r[1] for r in rows], {"units": "m"}),
               "lc_over_lambda": ("point", [r[1] / LAM_M for r in rows], {"units": "1"})})
    ds.attrs.update(seed=seed, realizations=realizations, figure_kind="table",
                    caption="Rough plates vs Ruze's law, l = 0.1 m, 77 GHz boresight")
    return checks, ds


def _table(columns: dict, caption: str, **attrs) -> xr.Dataset:
    """A small 1-D dataset shown by the report as a table (figure_kind "table")."""
    n = len(next(iter(columns.values())))
    ds = xr.Dataset({k: ("row", list(v)) for k, v in columns.items()},
                    coords={"row": np.arange(n)})
    ds.attrs.update(figure_kind="table", caption=caption, **attrs)
    return ds


def tolerance_datasets(leg_m: float = 0.1, confidence: float = 0.95) -> dict[str, xr.Dataset]:
    """The drawing-units tolerance table as three report tables (limits per defect; all defects
    combined and the scaled-down set; ISO 2768 classes):
    :func:`validation.montecarlo.defect_tolerance.defect_tolerance_table` at l = ``leg_m``,
    76–77 GHz, 1 dB, ``confidence`` guaranteed by the one-sided Clopper–Pearson bound."""
    from validation.montecarlo.defect_tolerance import (
        DefectToleranceConfig,
        defect_tolerance_table,
    )

    table = defect_tolerance_table(DefectToleranceConfig(legs_m=(leg_m,), confidence=confidence,
                                                         classes=True))
    rows, settings = table["rows"], table["settings"]

    def also(r) -> str:
        if "limit_deg" in r:
            return f"{r['limit_deg']:.4f} deg"
        if "limit_ra_um" in r:
            return f"Ra {r['limit_ra_um']:.1f} um (LC {r['corr_mm']:g} mm)"
        return ""

    head = (f"l = {leg_m:g} m, 76–77 GHz, loss budget 1 dB (worst loss across the band), "
            f"confidence {confidence:g}")
    out = {"defects_tolerance": _table({
        "defect": [r["defect"] for r in rows],
        "statistic": [r["statistic"] for r in rows],
        "limit": [float(f"{r['limit']:.4g}") for r in rows],
        "unit": [r["unit"] for r in rows],
        "also": [also(r) for r in rows],
        "worst_loss_db": [round(r["worst_loss_db"], 3) for r in rows],
        "confidence_guaranteed": [round(r["confidence"], 4) for r in rows],
        "guarantee": [r["confidence_kind"] for r in rows],
        "realizations": [r["realizations"] for r in rows],
    }, f"Tolerance limits in a drawing's units, {head}: the largest spread of each defect, the "
       f"others at nominal; a limit holds when the one-sided {settings['cp_level']:g} "
       f"Clopper–Pearson lower bound of the fraction within budget reaches the confidence "
       f"({settings['realizations']} realizations, all within budget, are needed for that)",
       settings=json.dumps(settings))}
    if table["combined"]:
        c = table["combined"][0]
        names = list(c["defects"])
        out["defects_tolerance_combined"] = _table({
            "set": ["every defect at its table limit",
                    f"all limits × {c['scale']:.3g} (scaled down)"],
            "limits": ["; ".join(f"{d} {c['limits'][d]:.4g} {c['units'][d]}" for d in names),
                       "; ".join(f"{d} {c['scaled_limits'][d]:.4g} {c['units'][d]}"
                                 for d in names)],
            "loss_db_at_confidence": [round(c["loss_db_at_confidence"], 3),
                                      float("nan") if c["scaled_loss_db_at_confidence"] is None
                                      else round(c["scaled_loss_db_at_confidence"], 3)],
            "confidence_guaranteed": [round(c["confidence"], 4), round(c["scaled_confidence"], 4)],
        }, f"All defects at once, {head}: an independent Monte Carlo ({c['realizations']} "
           f"realizations, seed {c['seed']}); at the table values the loss quantile exceeds the "
           f"budget by {c['exceeds_budget_by_db']:.2f} dB, the scaled-down set meets it")
    if table["classes"]:
        k = table["classes"]
        out["defects_tolerance_classes"] = _table({
            "standard": [r["standard"] for r in k], "class": [r["class"] for r in k],
            "quantity": [r["quantity"] for r in k],
            "tolerance": [f"{r['value']:g} {r['unit']}" for r in k],
            "worst_loss_db": [round(r["worst_loss_db"], 3) for r in k],
            "meets_budget": ["yes" if r["meets_budget"] else "no" for r in k],
            "basis": [r["basis"] for r in k],
        }, f"ISO 2768 general-tolerance classes against the budget, {head} (the standards' "
           f"published values, coded in validation.montecarlo.defect_tolerance)")
    return out


@suite("defects", "Plate defects: seam gaps vs the GO aperture, bow and flatness vs the "
       "aperture-phase model, roughness vs Ruze")
def run(profile: str) -> SuiteResult:
    from geometry.defects import Defects, check_defects
    from geometry.errors import InputError
    from geometry.targets import Trihedral

    checks, datasets = [], {}
    if profile == "quick":
        c, ds = seam_checks([1e-3, 3e-3])
        checks += c
        datasets["defects_seam"] = ds
        c, ds = bow_checks([1 / 40, 1 / 20], 1 / 20, 1 / 20)
        checks += c
        datasets["defects_bow"] = ds
        c, ds = bow_po_checks([0.3e-3, 0.6e-3, -0.6e-3])
        checks += c
        datasets["defects_bow_go_po"] = ds
        c, ds = ruze_checks([(50e-6, 10e-3, True)], 24)
        checks += c
        datasets["defects_ruze"] = ds
    else:
        c, ds = seam_checks([0.5e-3, 1e-3, 2e-3, 3e-3, 5e-3, 10e-3])
        checks += c
        datasets["defects_seam"] = ds
        c, ds = bow_checks([1 / 100, 1 / 40, 1 / 20, 1 / 10, 1 / 5, 1 / 3], 1 / 20, 1 / 20)
        checks += c
        datasets["defects_bow"] = ds
        c, ds = bow_po_checks([h * 1e-3 for h in (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8,
                                                  -0.1, -0.2, -0.3, -0.45, -0.6, -0.8)])
        checks += c
        datasets["defects_bow_go_po"] = ds
        pts = [(rq, lc, lc >= 2.5 * LAM_M and math.sqrt(2) * rq / lc <= 0.01)
               for rq in (20e-6, 50e-6, 100e-6) for lc in (2e-3, 5e-3, 10e-3, 20e-3)]
        c, ds = ruze_checks(pts, 32)
        checks += c
        datasets["defects_ruze"] = ds
        datasets.update(tolerance_datasets())
    # bad input is refused before any work (the geometry's own contract)
    refused = []
    for d in (Defects(seam_gap_m=0.06), Defects(bow_m=(0.02, 0, 0)),
              Defects(roughness_rq_m=1e-3, corr_m=2e-3)):
        try:
            check_defects(Trihedral(), d)
            refused.append(False)
        except InputError:
            refused.append(True)
    checks.append(check_true("defects that leave no plate (seam 60 mm at l = 0.1 m), bend a plate "
                             "beyond 30° (bow 20 mm) or fold rough plates over (Rq 1 mm, LC 2 mm) "
                             "are refused as bad input", all(refused), source="geometry.defects",
                             note="seam gap < l/2; slopes < tan 30°; rms slope √2 Rq/LC ≤ 0.1"))
    return SuiteResult(checks, datasets)

"""Layered plates and covers (issue 24) against closed forms that share no code with the solver.

The solver reflects every hit on a coated plate with the stack's Γ from the transmission-line
recursion (:mod:`rcs_solver.layers`) and radiates PO currents of the total field
(:mod:`rcs_solver.layered_po`, :mod:`rcs_solver.ray_layers`). The expected values here come from
the characteristic-matrix and Airy forms of :mod:`validation.laws.coating_optics` and from the
geometric optics of :mod:`validation.laws.coated_corner`:

* a coated plate at normal incidence: σ = σ_PEC |Γ(0)|² (the PO of a plate lit head-on, P = −2Γ);
* the 90° dihedral's double bounce at θ = 90°: VV (E along the fold, TE at both bounces) loses
  |Γ_TE(45°)|⁴, HH |Γ_TM(45°)|⁴;
* a lossless quarter-wave layer: |Γ| = 1 with the phase of an open circuit (S reverses sign);
* a Salisbury screen (a η₀ sheet a quarter wave above the metal): Γ = 0;
* the cover at normal incidence: the reflector's return times |T|⁴ of the slab formula;
* a uniform coating at trihedral boresight: the product of the per-bounce coefficients along the
  six three-bounce paths (GO, the six apertures equal there);
* the issue's water-film table (a transmission-line computation at 20 °C, 77 GHz) from the
  solver's plate and dihedral, to half a unit of its last printed digit.

The beam engine is exact PO for flat plates (float64), so its checks carry round-off tolerances;
the ray engine's coated/bare ratio is held to the beam engine's as a consistency record (the
ray grid's error largely cancels in the ratio; both runs use the same grid).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from validation.checks import SuiteResult, check_close, consistency, suite

F_HZ = 77e9
C0 = 299_792_458.0
LEG_M = 0.1
#: Round-off of the beam engine and of the two Γ routes (float64): 1e-9 relative in σ.
ROUNDOFF_DB = 1e-6
SOURCE = "validation.laws.coating_optics (characteristic matrices / Airy sum, no solver code)"


def _db(x) -> float:
    return float(10.0 * np.log10(x))


def _mesh(target):
    from geometry.fast_mesh import plate_arrays
    from rcs_solver.scene import MeshArrays

    return MeshArrays(*plate_arrays(target.plates()))


def _solve(mesh, theta, phi, coating=None, method="beams", rpw=10.0):
    from rcs_solver.api import solve_method

    return solve_method(mesh, [F_HZ], [theta], [phi], method=method, coating=coating,
                        rays_per_wavelength=rpw).s_order[:, 0, 0, 0]  # (bucket, rx, tx)


def _coat(mesh, layers):
    from geometry.coating import coat_all

    return coat_all(mesh.faces, layers, 20.0, "check")


def _gamma_cm(layers, theta_rad):
    from geometry.materials import resolve_layers
    from validation.laws.coating_optics import stack_reflection_resolved

    te, tm = stack_reflection_resolved(resolve_layers(layers, [F_HZ], 20.0), F_HZ, theta_rad)
    return complex(np.squeeze(te)), complex(np.squeeze(tm))


@suite("materials", "Coated plates, dihedrals, trihedrals and covers (issue 24) vs closed forms")
def run(profile: str) -> SuiteResult:
    from geometry.materials import Layer, parse_coating
    from geometry.targets import Dihedral, FlatPlate, Trihedral

    checks: list = []
    lam = C0 / F_HZ
    water200 = parse_coating("water:200um")
    water100 = parse_coating("water:100um")

    # 1. plate at normal incidence, and the issue's normal-incidence water losses
    plate = _mesh(FlatPlate(size_m=(LEG_M, LEG_M)))
    bare = _solve(plate, 0.0, 0.0).sum(0)[0, 0]
    for layers, issue_db, label in ((water100, 0.44, "100 µm"), (water200, 3.5, "200 µm")):
        coated = _solve(plate, 0.0, 0.0, _coat(plate, layers)).sum(0)[0, 0]
        g0 = _gamma_cm(layers, 0.0)[0]
        ratio_db = _db(abs(coated / bare) ** 2)
        checks.append(check_close(
            f"plate {LEG_M} m at normal incidence, water {label} at 20 °C: σ/σ_PEC vs |Γ(0)|²",
            ratio_db, _db(abs(g0) ** 2), ROUNDOFF_DB, unit="dB", source=SOURCE,
            note="PO of a plate lit head-on is −2Γ p̂·ê over the area: σ = σ_PEC|Γ(0)|² "
                 "exactly; the beam engine and the two Γ routes are float64"))
        checks.append(check_close(
            f"water film {label} on metal, 20 °C, 77 GHz: loss at normal incidence (solver's "
            "plate) vs the issue's table", -ratio_db, issue_db,
            0.005 if label == "100 µm" else 0.05, unit="dB",
            source="issue 24's table (transmission-line computation, LHM91 water assumed)",
            note="tolerance: half a unit of the table's last printed digit"))

    # 2. dihedral double bounce: VV loses |Γ_TE(45°)|⁴, HH |Γ_TM(45°)|⁴
    dih = _mesh(Dihedral(size_m=(LEG_M, LEG_M)))
    d_bare = _solve(dih, math.pi / 2, math.pi / 4)[1]
    d_coat = _solve(dih, math.pi / 2, math.pi / 4, _coat(dih, water200))[1]
    g_te, g_tm = _gamma_cm(water200, math.pi / 4)
    for ch, name, g, issue in ((0, "VV", g_te, 2.4), (1, "HH", g_tm, 4.6)):
        ratio_db = _db(abs(d_coat[ch, ch] / d_bare[ch, ch]) ** 2)
        checks.append(check_close(
            f"90° dihedral, water 200 µm: double-bounce {name} loss vs "
            f"|Γ_{'TE' if ch == 0 else 'TM'}(45°)|⁴", ratio_db, _db(abs(g) ** 4), ROUNDOFF_DB,
            unit="dB", source=SOURCE,
            note="both bounces at 45°, E along the fold is TE, across it TM; the specular PO "
                 "of each footprint is the reflected wave, so the bounce carries Γ₁Γ₂"))
        checks.append(check_close(
            f"water film 200 µm, 45°: loss per bounce {'TE' if ch == 0 else 'TM'} (half the "
            "solver's dihedral loss) vs the issue's table", -ratio_db / 2.0, issue, 0.05,
            unit="dB", source="issue 24's table",
            note="tolerance: half a unit of the table's last printed digit"))

    # 3. lossless quarter-wave layer: |Γ| = 1, S reverses sign (open circuit at the surface)
    eps_q = 2.06
    quarter = (Layer(f"custom({eps_q},0)", lam / (4.0 * math.sqrt(eps_q))),)
    q_coat = _solve(plate, 0.0, 0.0, _coat(plate, quarter)).sum(0)[0, 0]
    ratio = q_coat / bare
    checks.append(check_close(
        "lossless quarter-wave layer (ε 2.06) on a plate: |S_coated/S_PEC|", abs(ratio), 1.0,
        1e-9, source="energy conservation (no loss, nothing transmitted into metal)",
        note="|Γ| = 1 for any lossless stack on metal"))
    checks.append(check_close(
        "lossless quarter-wave layer: phase of S_coated/S_PEC", math.degrees(
            abs(np.angle(ratio))), math.degrees(abs(np.angle(_gamma_cm(quarter, 0.0)[0] / -1.0))),
        1e-6, unit="deg", source=SOURCE,
        note="a quarter wave turns the short into an open: Γ = +1, S = −S_PEC (180°)"))

    # 4. Salisbury screen: a sheet of η₀ a quarter wave above the metal absorbs everything
    from rcs_solver.layers import ETA0_OHM

    screen = (Layer("sheet", 0.0, ETA0_OHM), Layer("air", lam / 4.0))
    s_coat = _solve(plate, 0.0, 0.0, _coat(plate, screen)).sum(0)[0, 0]
    checks.append(check_close(
        "Salisbury screen (η₀ sheet, λ/4 air spacer) on a plate: |S_coated/S_PEC|",
        abs(s_coat / bare), abs(_gamma_cm(screen, 0.0)[0]), 1e-9, source=SOURCE,
        note="the spacer turns the short into an open behind the sheet, which then matches "
             "the air: Γ = 0 (both routes to float64 round-off)"))

    # 5. cover at normal incidence: the reflector's return times |T|⁴
    from geometry.materials import resolve_layers
    from rcs_solver.cover import Cover, apply_cover
    from validation.laws.coating_optics import slab_reflection_transmission

    (eps_pc, mu_pc, t_pc, _), = resolve_layers(parse_coating("pc:3mm"), [F_HZ], 20.0)
    cover = Cover(eps_pc, mu_pc, t_pc, np.array([0.0, 0.0, 0.2]), np.array([0.0, 0.0, 1.0]),
                  0.3)
    r_hat, v, h = np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]), \
        np.array([[0.0, 1.0, 0.0]])
    s_plate = _solve(plate, 0.0, 0.0).sum(0)[None, None]          # (1, 1, 2, 2)
    through, _ = apply_cover(s_plate, cover, [F_HZ], r_hat, v, h)
    t_te = slab_reflection_transmission(eps_pc[0], 1.0, t_pc, F_HZ, 0.0)[2]
    checks.append(check_close(
        "plate behind a 3 mm polycarbonate cover, normal incidence: σ_through/σ vs |T|⁴",
        _db(abs(through[0, 0, 0, 0] / s_plate[0, 0, 0, 0]) ** 2), _db(abs(t_te) ** 4),
        ROUNDOFF_DB, unit="dB", source=SOURCE + ": slab transmission by the Airy sum",
        note="two passes through the slab at normal incidence, |T| the same each way"))

    # 6. uniform coating at trihedral boresight: product of per-bounce Γ along the six paths
    from geometry.materials import resolve_layers as _resolve
    from validation.laws.coated_corner import coated_over_bare_triple
    from validation.laws.coating_optics import stack_reflection_resolved

    tri = Trihedral(legs_m=(LEG_M,) * 3)
    th0, ph0 = tri.boresight_rad
    tri_mesh = _mesh(tri)
    t_bare = _solve(tri_mesh, th0, ph0)[2]
    rows = {}
    for spec in ("water:100um", "powder:80um,water:100um"):
        layers = parse_coating(spec)
        resolved = _resolve(layers, [F_HZ], 20.0)

        def gamma(cos, resolved=resolved):
            te, tm = stack_reflection_resolved(resolved, F_HZ, math.acos(min(1.0, cos)))
            return complex(np.squeeze(te)), complex(np.squeeze(tm))

        expected = coated_over_bare_triple(th0, ph0, gamma)
        coat = _coat(tri_mesh, layers)
        t_coat = _solve(tri_mesh, th0, ph0, coat)[2]
        for ch, name in ((0, "VV"), (1, "HH")):
            checks.append(check_close(
                f"trihedral boresight, {spec}: triple-bounce {name} σ_coated/σ_bare vs the "
                "six GO paths' per-bounce Γ", _db(abs(t_coat[ch, ch] / t_bare[ch, ch]) ** 2),
                _db(abs(expected[ch, ch]) ** 2), 1e-4, unit="dB",
                source="validation.laws.coated_corner (GO, six orders, Γ by characteristic "
                       "matrices)",
                note="at boresight the six apertures are equal and every path has one length, "
                     "so the ratio is the mean Jones ratio; PO of each last footprint in the "
                     "retro direction is its GO field (tolerance: the equal-aperture sum, "
                     "exact to round-off at the boresight)"))
        rows[spec] = float(_db(abs(t_coat[0, 0] / t_bare[0, 0]) ** 2))
        # the ray engine's coated/bare ratio against the beams' (consistency)
        rpw = 10.0
        r_bare = _solve(tri_mesh, th0, ph0, method="rays", rpw=rpw)[2]
        r_coat = _solve(tri_mesh, th0, ph0, coat, method="rays", rpw=rpw)[2]
        checks.append(consistency(
            f"trihedral boresight, {spec}: rays' coated/bare VV vs the beams'",
            _db(abs(r_coat[0, 0] / r_bare[0, 0]) ** 2), rows[spec], 0.01, unit="dB",
            source="rcs_solver.beams (exact PO polygons) with the same per-hit physics",
            note="the ray grid's staircase error is common to both ray solves and cancels in "
                 "the ratio; what remains is float32 rounding and the Γ table's "
                 "interpolation (< 1e-5 relative)"))

    ds = xr.Dataset({"triple_bounce_loss_db": ("coating", [-rows[k] for k in rows],
                                               {"units": "dB", "long_name": "triple-bounce "
                                                "loss at boresight (VV, beams)"})},
                    coords={"coating": list(rows)},
                    attrs={"freq_hz": F_HZ, "leg_m": LEG_M, "temperature_c": 20.0,
                           "figure_kind": "table",
                           "caption": "Loss of the 0.1 m trihedral's triple bounce at "
                                      "boresight, 77 GHz, 20 °C, every plate coated."})
    return SuiteResult(checks, {"coated_trihedral": ds})

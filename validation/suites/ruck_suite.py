"""Eq. (2.2) (Ruck's trihedral formula) against exact GO and the PO-SBR solver over the octant.

For each leg l and frequency the solver computes σ of the perfect triangular trihedral on a θ × φ
grid of the first octant (one call: all directions and frequencies together). Eq. (2.2) is
compared with (a) the exact GO aperture area(T ∩ −T) (validation.laws.ruck), to float64
precision, and (b) the solver's triple-bounce order and its total. Datasets: the octant maps of
σ and of the differences in dB, the hexagon mask and the 0.1 dB agreement masks.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from validation.checks import SuiteResult, check_close, finding, suite
from validation.laws import ruck

SRC = "eq. (2.2)/(2.10) vs exact GO area(T ∩ −T) (Eckhardt 1971)"


def _db(x):
    with np.errstate(divide="ignore", invalid="ignore"):
        return 10.0 * np.log10(x)


def _area_m2(sigma_m2, freq_hz):
    """GO aperture A from σ = 4π A²/λ², m²."""
    return np.sqrt(sigma_m2) * ruck.C0_M_PER_S / freq_hz / math.sqrt(4 * math.pi)


def beamwidth_checks(leg_m: float = 0.2, theta_rad: float = math.radians(30.0),
                     freq_hz: float = 77e9) -> list:
    """Fig. 2.4b: the 3-dB azimuth beamwidth at θ = 30°, l = 0.2 m.

    cornercal's value is the exact GO width (half-power azimuths of the piecewise closed form,
    found by root finding). Checked twice: against brute-force polygon clipping on a 0.005° grid
    (an independent algorithm), and against the solver, whose triple bounce at those two
    azimuths must be 3.01 dB below its value at φ = 45° within the staircase bound. The thesis's
    42.5° (eq. 2.2 evaluated) is a finding beside it.
    """
    from geometry.fast_mesh import trihedral_mesh
    from rcs_solver import solve

    lo, hi = ruck.go_half_power_phi_rad(leg_m, theta_rad)
    bw_go = math.degrees(hi - lo)
    step = math.radians(0.005)
    ph = np.arange(math.pi / 4 - 0.7, math.pi / 4 + 0.7, step)
    area = ruck.go_effective_area(leg_m, theta_rad, ph)
    half = area**2 >= 0.5 * float(ruck.go_effective_area(leg_m, theta_rad, math.pi / 4)) ** 2
    bw_clip = math.degrees(ph[half][-1] - ph[half][0])
    checks = [check_close(
        "3-dB azimuth beamwidth at θ = 30°, l = 0.2 m: exact GO closed form (root finding) vs "
        "polygon clipping on a 0.005° grid", bw_go, bw_clip, 2 * math.degrees(step), unit="deg",
        source="exact GO area(T ∩ −T), Sutherland–Hodgman clipping",
        note="the sampled width is short of the true one by less than one grid step per edge")]
    sol = solve(trihedral_mesh((leg_m,) * 3), freq_hz, [theta_rad], [lo, math.pi / 4, hi],
                orders=[3])
    spacing = float(sol.attrs["ray_spacing_m"])
    s3 = sol.sigma_m2.sel(rx="V", tx="V").values[0, 0]
    rel = []
    for p in (lo, math.pi / 4, hi):
        a = float(ruck.go_effective_area(leg_m, theta_rad, p))
        b = ruck.staircase_area_bound_m2(ruck.overlap_perimeter_m(leg_m, theta_rad, p), spacing)
        rel.append(-20 * math.log10(1 - b / a))
    tol = max(rel[0], rel[2]) + rel[1]
    worst = max(abs(10 * math.log10(s3[k] / s3[1]) - 10 * math.log10(0.5)) for k in (0, 2))
    checks.append(check_close(
        f"solver triple bounce at the exact-GO half-power azimuths φ = {math.degrees(lo):.2f}°, "
        f"{math.degrees(hi):.2f}° (θ = 30°, l = 0.2 m) relative to φ = 45°, vs −3.01 dB: max |Δ|",
        worst, 0.0, tol, unit="dB", source="exact GO; PO-SBR solver",
        note=f"staircase bound P·Δ/√2 + 6Δ² at both angles: {tol:.2f} dB; VV"))
    bw22 = math.degrees(ruck.beamwidth_3db_phi_rad(ruck.ruck_area_m2, leg_m, theta_rad))
    checks.append(finding(
        "3-dB azimuth beamwidth at θ = 30°, l = 0.2 m (Fig. 2.4b)", bw_go, 42.5, unit="deg",
        source="thesis sec. 2.5.2 (2·21.25°); cornercal: exact GO",
        note=f"the thesis evaluates eq. (2.2) (it gives {bw22:.2f}°), which at θ = 30° lies "
             "outside its hexagon region, where it falls short of exact GO: the true beam is "
             "wider"))
    return checks


def octant_dataset(leg_m: float, freq_hz, theta_rad, phi_rad, rays_per_wavelength=10.0):
    """Solver, eq. (2.2) and exact GO over the grid; dims (freq, theta, phi)."""
    from geometry.fast_mesh import trihedral_mesh
    from rcs_solver import solve

    freq = np.atleast_1d(np.asarray(freq_hz, float))
    sol = solve(trihedral_mesh((leg_m,) * 3), freq, theta_rad, phi_rad,
                rays_per_wavelength=rays_per_wavelength)
    tt, pp = np.meshgrid(theta_rad, phi_rad, indexing="ij")
    eq22 = np.stack([ruck.ruck_sigma_m2(leg_m, f, tt, pp) for f in freq])
    go = ruck.go_sigma_m2(leg_m, freq, tt, pp)
    s3 = sol.sigma_order_m2.sel(order="3", rx="V", tx="V").values
    s3h = sol.sigma_order_m2.sel(order="3", rx="H", tx="H").values
    tot = sol.sigma_m2.sel(rx="V", tx="V").values
    dims = ("freq", "theta", "phi")
    ds = xr.Dataset({
        "sigma_eq22_dbsm": (dims, _db(eq22), {"units": "dBsm", "long_name": "eq. (2.2)",
                                             "label": "eq. (2.2)"}),
        "sigma_go_dbsm": (dims, _db(go), {"units": "dBsm", "long_name": "exact GO triple bounce",
                                         "label": "exact GO triple bounce"}),
        "sigma_solver3_dbsm": (dims, _db(s3), {"units": "dBsm",
                                               "long_name": "solver, triple bounce, VV",
                                               "label": "solver, triple bounce, VV"}),
        "sigma_solver_dbsm": (dims, _db(tot), {"units": "dBsm", "long_name": "solver total, VV",
                                                         "label": "solver total, VV"}),
        "diff_solver3_eq22_db": (dims, _db(s3 / eq22), {
            "units": "dB", "label": "solver triple bounce − eq. (2.2), VV"}),
        "diff_solver3hh_eq22_db": (dims, _db(s3h / eq22), {
            "units": "dB", "label": "solver triple bounce − eq. (2.2), HH"}),
        "diff_solver_eq22_db": (dims, _db(tot / eq22), {"units": "dB",
                                                       "label": "solver total − eq. (2.2), VV"}),
        "diff_go_eq22_db": (dims, _db(go / eq22), {"units": "dB",
                                                 "label": "exact GO − eq. (2.2)"}),
        "in_hexagon": (("theta", "phi"), ruck.in_hexagon_region(tt, pp).astype(np.int8),
                       {"units": "1", "long_name": "T ∩ −T is a hexagon (eq. 2.2 exact in GO)",
                        "label": "hexagon region (eq. 2.2 exact in GO)"}),
        "area_fraction_of_peak": (("theta", "phi"),
                                  ruck.go_effective_area(leg_m, tt, pp) / (leg_m**2 / math.sqrt(3)),
                                  {"units": "1", "label": "GO aperture / boresight aperture"}),
    }, coords={"freq": freq, "theta": theta_rad, "phi": phi_rad})
    ds["freq"].attrs["units"] = "Hz"
    ds["theta"].attrs["units"] = "rad"
    ds["phi"].attrs["units"] = "rad"
    ds["agree_0p1db_solver3"] = (dims, (np.abs(ds.diff_solver3_eq22_db) <= 0.1).values
                                 .astype(np.int8), {
        "units": "1", "label": "solver triple bounce within 0.1 dB of eq. (2.2)"})
    ds["agree_0p1db_solver"] = (dims, (np.abs(ds.diff_solver_eq22_db) <= 0.1).values
                                .astype(np.int8), {"units": "1", "label":
                                                   "solver total within 0.1 dB of eq. (2.2)"})
    ds.attrs.update(leg_m=leg_m, rays_per_wavelength=rays_per_wavelength,
                    ray_spacing_m=float(sol.attrs["ray_spacing_m"]),
                    solver_seconds=sol.attrs["solve_seconds"])
    return ds


@suite("ruck", "Eq. (2.2) Ruck's trihedral formula vs exact GO and the solver (octant)")
def run(profile: str) -> SuiteResult:
    if profile == "quick":
        legs, freqs, step = (0.1,), (77e9,), 5.0
    else:
        legs, freqs, step = (0.1, 0.2, 0.3), (76e9, 77e9, 81e9), 2.0
    grid = np.radians(np.arange(step / 2, 90.0, step))
    checks, datasets = [], {}
    # Pure GO on a fine grid: eq. (2.2) equals the exact aperture iff hexagon.
    fine = np.radians(np.arange(0.25, 90.0, 0.5 if profile == "full" else 1.5))
    tt, pp = np.meshgrid(fine, fine, indexing="ij")
    a_go = ruck.go_effective_area(1.0, tt, pp)
    a_22 = ruck.ruck_area_m2(1.0, tt, pp)
    hexm = ruck.in_hexagon_region(tt, pp)
    checks.append(check_close("eq. (2.2) area = exact GO area where T ∩ −T is a hexagon "
                              "(max |Δ| / l²)", float(np.abs(a_22 - a_go)[hexm].max()), 0.0, 1e-9,
                              unit="1", source=SRC, note="float64 polygon clipping"))
    # Outside it eq. (2.2) falls short of exact GO by exactly l² m²/u, m = n_max − (sum of the
    # other two direction cosines) > 0 (expand u² − 2 − 4 n₁n₂ with |n| = 1): the error grows
    # quadratically with the distance from the boundary (derived here, checked against the
    # polygon clipping).
    n = np.sort(ruck.direction_cosines(tt, pp), axis=-1)
    margin = n[..., 2] - n[..., 0] - n[..., 1]
    shortfall = margin**2 / ruck.ruck_u(tt, pp)
    outside = ~hexm & (n[..., 0] > 0.0)
    checks.append(check_close("outside the hexagon region exact GO − eq. (2.2) = l² m²/u "
                              "(max |residual| / l²)",
                              float(np.abs(a_go - a_22 - shortfall)[outside].max()), 0.0, 1e-9,
                              unit="1", source=SRC,
                              note="m = n_max − (n_mid + n_min); float64 polygon clipping"))
    for leg in legs:
        ds = octant_dataset(leg, freqs, grid, grid)
        ds.attrs.update(figure_kind="octant", figure_vars="diff_solver3_eq22_db",
                        figure_boundary="in_hexagon",
                        caption=f"Solver triple bounce minus eq. (2.2) over the octant, l = "
                                f"{leg:g} m, dB; the line bounds the hexagon region where "
                                "eq. (2.2) is exact GO")
        datasets[f"ruck_octant_l{leg:.1f}"] = ds
        hexg = ds.in_hexagon.values.astype(bool)
        big = ds.area_fraction_of_peak.values >= 0.1
        spacing = ds.attrs["ray_spacing_m"]
        sel = hexg & big
        idx = np.argwhere(sel)
        bound = np.array([ruck.staircase_area_bound_m2(
            ruck.overlap_perimeter_m(leg, grid[i], grid[j]), spacing) for i, j in idx])
        a_22 = ruck.ruck_area_m2(leg, grid[idx[:, 0]], grid[idx[:, 1]])
        for k, f in enumerate(freqs):
            tag = f"l = {leg:.1f} m, {f / 1e9:g} GHz"
            d3 = ds.diff_solver3_eq22_db.values[k]
            a_sbr = _area_m2(10 ** (ds.sigma_solver3_dbsm.values[k][sel] / 10), f)
            checks.append(check_close(
                f"solver triple bounce vs eq. (2.2) in the hexagon region, A_eff ≥ 10 % of peak, "
                f"{tag}: max |ΔA| / staircase bound", float((np.abs(a_sbr - a_22) / bound).max()),
                0.0, 1.0, unit="1", source=SRC,
                note=f"bound P·Δ/√2 + 6Δ² of the tubes cut by T ∩ −T's boundary (Δ = "
                     f"{spacing * 1e3:.3f} mm, ruck.staircase_area_bound_m2); max |Δσ| "
                     f"{float(np.abs(d3[sel]).max()):.3f} dB; VV"))
            agree = np.abs(d3) <= 0.1
            ds.attrs[f"agree_fraction_solver3_{f / 1e9:g}GHz"] = float(agree.mean())
            outside = ~agree & np.isfinite(d3)
            ds.attrs[f"worst_outside_db_{f / 1e9:g}GHz"] = float(np.abs(d3[outside]).max()) \
                if outside.any() else 0.0
        lo45 = math.degrees(ruck.hexagon_region_theta_bounds_rad(math.pi / 4)[0])
        ds.attrs["note"] = ("eq. (2.2) is exact GO only in the hexagon region "
                            "max(n) ≤ sum of the other two direction cosines; at phi = 45° "
                            f"that is θ ≥ {lo45:.2f}°")
    datasets["ruck_boresight"] = boresight_dataset(legs, freqs)
    checks += beamwidth_checks()
    return SuiteResult(checks, datasets)


def boresight_dataset(legs, freqs, rays_per_wavelength=10.0) -> xr.Dataset:
    """The report's headline: the solver's σ at boresight (θ₀ = arccos(1/√3), φ = 45°) of each
    leg and frequency beside eq. (2.2), σ = 4π l⁴/(3λ²), with the ray grid's staircase bound as
    its uncertainty (no check of its own: the octant checks above hold it to that bound)."""
    from geometry.fast_mesh import trihedral_mesh
    from rcs_solver import solve

    th0, ph0 = math.acos(1 / math.sqrt(3)), math.pi / 4
    freq = np.asarray(freqs, float)
    solver, eq22, unc = [], [], []
    for leg in legs:
        sol = solve(trihedral_mesh((leg,) * 3), freq, [th0], [ph0],
                    rays_per_wavelength=rays_per_wavelength, orders=[3])
        s3 = sol.sigma_order_m2.sel(order="3", rx="V", tx="V").values.reshape(len(freq))
        a = ruck.ruck_area_m2(leg, th0, ph0)
        bound = ruck.staircase_area_bound_m2(ruck.overlap_perimeter_m(leg, th0, ph0),
                                             float(sol.attrs["ray_spacing_m"]))
        solver.append(_db(s3))
        eq22.append([_db(ruck.ruck_sigma_m2(leg, f, th0, ph0)) for f in freq])
        unc.append(np.full(len(freq), float(_db((1 + bound / a) ** 2))))  # σ ∝ A²
    dims = ("leg", "freq")
    ds = xr.Dataset({
        "sigma_solver3_dbsm": (dims, np.array(solver), {"units": "dBsm",
                                                        "label": "solver, triple bounce, VV"}),
        "sigma_eq22_dbsm": (dims, np.array(eq22), {"units": "dBsm", "label": "eq. (2.2)",
                                                   "role": "reference"}),
        "uncertainty_db": (dims, np.array(unc), {"units": "dB", "label": "± staircase bound"}),
    }, coords={"leg": ("leg", np.asarray(legs, float), {"units": "m", "long_name": "leg l"}),
               "freq": ("freq", freq, {"units": "Hz", "long_name": "frequency"})})
    ds.attrs.update(figure_kind="table", theta_rad=th0, phi_rad=ph0,
                    rays_per_wavelength=rays_per_wavelength,
                    caption="Boresight RCS (θ₀ = 54.74°, φ = 45°) of the perfect triangular "
                            "trihedral: the solver's triple bounce against eq. (2.2), "
                            "σ = 4π l⁴/(3λ²), with the ray grid's staircase bound as the "
                            "solver's uncertainty")
    return ds

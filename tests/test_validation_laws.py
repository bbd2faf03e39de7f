"""The thesis's laws (validation/laws/) against independent references, and the validate command.

Each test states the physical fact, its tolerance and why.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from geometry.frame import BORESIGHT_PHI_RAD as P0
from geometry.frame import BORESIGHT_THETA_RAD as T0
from validation.laws import dihedral_plate as dp
from validation.laws import non_orth, ruck, taylor

F_HZ = 77e9


def test_taylor_factors_match_finite_differences_of_exact_go():
    """N and K are the curvatures of the exact GO RCS (polygon clipping, not eq. 2.10): the
    Richardson second difference is accurate to ~1e-9 at h = 0.01 rad (checked: 4e-10)."""
    n_fd = taylor.second_difference_half_curvature(
        lambda th: ruck.go_effective_area(0.1, th, P0) ** 2, T0, 1e-2)
    k_fd = taylor.second_difference_half_curvature(
        lambda ph: ruck.go_effective_area(0.1, T0, ph) ** 2, P0, 1e-2)
    assert abs(taylor.n_factor() - 5.0) < 1e-12
    assert abs(taylor.k_factor() - 10.0 / 3.0) < 1e-12
    assert abs(n_fd - 5.0) < 1e-8
    assert abs(k_fd - 10.0 / 3.0) < 1e-8
    # The thesis's printed values are these rounded (5.0, 3.33); its θ₀ = 54.7° shifts K by 1e-3.
    assert round(taylor.k_factor(), 2) == taylor.K_THESIS
    assert abs(taylor.k_factor_thesis_form() - 10 / 3) < 2e-3


def test_eq22_is_exact_go_in_the_hexagon_region_and_wrong_outside():
    """Eq. (2.2)'s area l²(u − 2/u) equals area(T ∩ −T) to float64 rounding (1e-9 relative)
    where the overlap is a hexagon, and differs by more than 1e-9 everywhere else."""
    rng = np.random.default_rng(20240501)
    th = rng.uniform(0.01, math.pi / 2 - 0.01, 3000)
    ph = rng.uniform(0.01, math.pi / 2 - 0.01, 3000)
    exact = ruck.go_effective_area(1.0, th, ph)
    eq22 = ruck.ruck_area_m2(1.0, th, ph)
    hexm = ruck.in_hexagon_region(th, ph)
    assert 0.1 < hexm.mean() < 0.9
    assert np.all(np.abs(eq22 - exact)[hexm] <= 1e-9 * np.abs(exact[hexm]))
    assert np.all(np.abs(eq22 - exact)[~hexm] > 1e-9 * np.maximum(exact[~hexm], 1e-3))
    # the mask is the polygon's own shape: six vertices inside, four outside
    for i in range(0, 3000, 150):
        assert ruck.overlap_vertex_count(1.0, th[i], ph[i]) == (6 if hexm[i] else 4)
    # the piecewise closed form (parallelogram 4 l² n₁n₂/u outside) equals the clipping
    assert np.abs(ruck.closed_form_area_m2(1.0, th, ph) - exact).max() < 1e-12
    # at the axes eq. (2.2) gives 4πl⁴/λ² (3× the true peak) where GO gives nothing
    assert abs(ruck.ruck_area_m2(1.0, 1e-9, 0.3) ** 2 - 1.0) < 1e-6
    assert ruck.go_effective_area(1.0, 1e-9, 0.3) < 1e-6


def test_boresight_peak_and_hexagon_boundary_at_phi_45():
    """At boresight both give A = l²/√3; at φ = 45° the hexagon region starts at
    θ = atan(1/√2) = 35.26° (n_z = n_x + n_y)."""
    assert abs(ruck.ruck_area_m2(1.0, T0, P0) - 1 / math.sqrt(3)) < 1e-15
    lo, _ = ruck.hexagon_region_theta_bounds_rad(math.pi / 4)
    assert abs(math.degrees(lo) - 35.2643896828) < 1e-9
    assert ruck.in_hexagon_region(lo + 1e-6, math.pi / 4)
    assert not ruck.in_hexagon_region(lo - 1e-6, math.pi / 4)


def test_sinc4_first_null_matches_table_3_2():
    """δ₀ = πλ/(2.54 l) at 77 GHz: 0.0482, 0.0241, 0.0161 rad; Table 3.2 prints 3 decimals."""
    for leg, d0 in non_orth.TABLE_3_2_DELTA0_RAD.items():
        assert abs(non_orth.first_null_rad(leg, F_HZ) - d0) < 5e-4
        assert non_orth.sinc4_loss(non_orth.first_null_rad(leg, F_HZ), leg, F_HZ) < 1e-30


def test_dihedral_eq21_is_go_on_one_side_only():
    """Eq. (2.1) with b the full length equals the GO double bounce for φ ≤ 0 and exceeds it for
    φ > 0. Expected value: image theory + polygon clipping (independent of both closed forms);
    float64 rounding, 1e-12 relative."""
    phi = np.radians(np.linspace(-44, 44, 89))
    lam = dp.C0_M_PER_S / F_HZ
    clip = np.array([dp.dihedral_go_area_by_clipping_m2(0.1, 0.2, p + math.pi / 4) for p in phi])
    go_clip = 4 * math.pi * clip**2 / lam**2
    eq = dp.eq21_sigma_m2(0.1, 0.2, F_HZ, phi)
    assert np.allclose(eq[phi <= 0], go_clip[phi <= 0], rtol=1e-12)
    assert np.all(eq[phi > 1e-9] > go_clip[phi > 1e-9])
    # Knott's closed form is the same area; its peak 8πa²b²/λ² (A = √2 ab)
    assert np.allclose(dp.dihedral_go_sigma_m2(0.1, 0.2, F_HZ, phi + math.pi / 4), go_clip,
                       rtol=1e-12)
    assert abs(dp.dihedral_go_area_by_clipping_m2(0.1, 0.2, math.pi / 4)
               - math.sqrt(2) * 0.1 * 0.2) < 1e-15


def test_sphere_po_closed_form_matches_quadrature():
    """σ_PO = πa²|1 − (1 − e^{−j2ka})/(j2ka)|² against the PO integral 2πa² ∫₀¹ μ e^{j2kaμ} dμ
    done by adaptive quadrature (scipy.integrate.quad, error ~1e-12); its ripple about πa² is
    within the shadow-boundary term's 1/(ka) in amplitude."""
    from scipy.integrate import quad

    lam = dp.C0_M_PER_S / F_HZ
    for a in (0.025, 0.05, 0.1):
        beta = 2 * (2 * math.pi / lam) * a
        re = quad(lambda m, b=beta: m * math.cos(b * m), 0, 1, limit=4000)[0]
        im = quad(lambda m, b=beta: m * math.sin(b * m), 0, 1, limit=4000)[0]
        quad_sigma = 4 * math.pi * abs(2 * math.pi * a**2 * (re + 1j * im)) ** 2 / lam**2
        assert abs(dp.sphere_po_sigma_m2(a, F_HZ) / quad_sigma - 1) < 1e-9
        ka = beta / 2
        ratio = math.sqrt(dp.sphere_po_sigma_m2(a, F_HZ) / (math.pi * a**2))
        assert abs(ratio - 1) <= 1 / ka + 1e-12


def test_ross_reduces_to_po_within_its_neglected_terms():
    """At normal incidence Ross's eqs. (2.7)/(2.8) are PO (4π(ab/λ)²) up to the cos x term
    (σ × (1 + 1/(ka)²) for ⊥, 1.7e-4 dB) and the edge terms; the term-by-term bound holds at PO's
    lobe maxima, and is not vacuous (below 0.3 dB up to 14°)."""
    a, b = 0.1, 0.1
    ka = 2 * math.pi * F_HZ / dp.C0_M_PER_S * a
    po0 = 4 * math.pi * (a * b * F_HZ / dp.C0_M_PER_S) ** 2
    assert abs(dp.ross_perp_sigma_m2(a, b, F_HZ, 0.0) / po0 - (1 + 1 / ka**2)) < 1e-5
    th = np.array([0.0] + [math.asin((m + 0.5) * math.pi / ka) for m in range(1, 13)])
    po = dp.plate_po_sigma_m2(a, b, F_HZ, th) / np.cos(th) ** 2
    for fn, pol in ((dp.ross_perp_sigma_m2, "perp"), (dp.ross_par_sigma_m2, "par")):
        bound = dp.ross_vs_po_bound_db(a, F_HZ, th, pol)
        assert np.all(np.abs(10 * np.log10(fn(a, b, F_HZ, th) / po)) <= bound)
        assert bound.max() < 0.3


def test_eq22_falls_short_outside_the_hexagon_region():
    """Outside the hexagon region the signed area l²(u − 2/u) is below the exact GO area by
    l²m²/u > 0 (m = n_max − n_mid − n_min); squaring overshoots only where u − 2/u < 0
    (u < √2, near the octant's edges). Expected: polygon clipping."""
    rng = np.random.default_rng(7)
    th = rng.uniform(0.01, math.pi / 2 - 0.01, 2000)
    ph = rng.uniform(0.01, math.pi / 2 - 0.01, 2000)
    out = ~ruck.in_hexagon_region(th, ph)
    exact = ruck.go_effective_area(1.0, th, ph)
    signed = ruck.ruck_area_m2(1.0, th, ph)
    assert np.all(exact[out] - signed[out] > 0)
    over = signed**2 > exact**2 * (1 + 1e-9)
    assert over.any() and np.all(ruck.ruck_u(th, ph)[over] < math.sqrt(2))


def test_go_half_power_azimuths_at_theta_30():
    """The root-found half-power azimuths of the piecewise closed form at θ = 30°, l = 0.2 m:
    symmetric about 45° and at half the peak of the clipping area (1e-9 relative), 47.1° apart
    (wider than eq. 2.2's 42.5° of Fig. 2.4b)."""
    lo, hi = ruck.go_half_power_phi_rad(0.2, math.radians(30))
    assert abs((lo + hi) / 2 - math.pi / 4) < 1e-10
    peak = ruck.go_effective_area(0.2, math.radians(30), math.pi / 4)
    for p in (lo, hi):
        assert abs(ruck.go_effective_area(0.2, math.radians(30), p) ** 2 / peak**2 - 0.5) < 1e-9
    assert math.degrees(hi - lo) > 45.0


def test_reference_targets_quick_suite_passes_and_labels_its_data():
    """The quick reference_targets suite: every check passes, findings carry notes, every
    dataset variable has a legend label and every coordinate a unit; the plate cut carries the
    solver at PO's lobe maxima for the figure."""
    from validation.suites.reference_targets_suite import run

    res = run("quick")
    failed = [c.name for c in res.checks if c.failed]
    assert not failed, failed
    assert any(c.kind == "finding" for c in res.checks)
    for ds in res.datasets.values():
        for name in ds.data_vars:
            assert ds[name].attrs.get("label"), name
        for name in ds.coords:
            assert ds[name].attrs.get("units"), name
    plate = res.datasets["plate_cut"]
    for name in ("sigma_solver_hh_dbsm", "sigma_solver_vv_dbsm"):
        assert plate[name].dims == ("aspect_solver",)
        assert plate[name].attrs["units"] == "dBsm"
    assert plate["aspect_solver"].attrs["units"] == "rad"
    assert plate.aspect_solver.values[0] == 0.0


@pytest.fixture(scope="module")
def solver_losses():
    """Solver boresight loss, l = 0.1 m, 77 GHz, rays_per_wavelength 10 (the default)."""
    from validation.suites.non_orth_suite import PATTERNS, boresight_loss

    leg = 0.1
    q = np.array([0.25, 0.5, 0.75, 1.0, 1.25, 1.4])
    delta = q * non_orth.C0_M_PER_S / F_HZ / (non_orth.Q_COEFFICIENT * leg)
    pats = {k: PATTERNS[k] for k in ("equal_obtuse", "one_obtuse", "mixed")}
    return delta, boresight_loss(pats, delta, leg, [F_HZ])


def test_solver_non_orth_follows_sinc4_for_three_equal_errors(solver_losses):
    """L_non_orth at boresight of (δ, δ, δ) follows sinc⁴(2.54 δ l/λ) within 0.2 dB for q ≤ 1.4
    (the law's main lobe; staircase noise of the solver is ~0.03 dB at l = 0.1 m)."""
    delta, ds = solver_losses
    got = ds.L_non_orth_db.sel(pattern="equal_obtuse").values[:, 0, :]
    law = non_orth.sinc4_loss_db(delta, 0.1, F_HZ)
    assert np.abs(got - law[:, None]).max() < 0.2


def test_solver_non_orth_single_error_needs_rms_delta(solver_losses):
    """One dihedral angle off by δ: the law with δ itself is far off (> 1 dB at q = 1), with the
    rms δ/√3 it is within 0.3 dB (the quadratic form of the loss is nearly diagonal)."""
    delta, ds = solver_losses
    got = ds.L_non_orth_db.sel(pattern="one_obtuse").values[:, 0, 0]
    assert abs(got[3] - non_orth.sinc4_loss_db(delta[3], 0.1, F_HZ)) > 1.0
    rms = non_orth.sinc4_loss_db(delta / math.sqrt(3), 0.1, F_HZ)
    assert np.abs(got - rms).max() < 0.3


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "reports.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_validate_bad_profile_exit_2():
    out = _cli("validate", "--profile", "nope")
    assert out.returncode == 2
    assert "--profile" in out.stderr


def test_ruze_estimator_tolerance_covers_the_coherent_estimate():
    # The tolerance of the Ruze checks (validation.laws.ruze.coherent_estimate_tolerance), put
    # to a Monte Carlo of its own model: r = μ + ε_I + j ε_Q, Gaussian, the spreads of the
    # quick point's pilot (s_I 0.0073, s_Q 0.035), n = 24, pilots of 16 from the same law.
    # With z = 3 on the bias-corrected estimate and 95 % upper bounds on s, a miss needs a
    # 3-sigma excursion (0.27 %, two-sided) or a low pilot (5 %) and then a ~2.1-sigma one
    # (3.6 %): at most 0.0027 + 0.05 · 0.036 = 0.45 % of trials; 2000 trials (seeded) expect
    # <= 9 misses, and 25 (the 1e-5 tail of a binomial of mean 9) fails the test.
    from validation.laws import ruze

    rng = np.random.default_rng(20261221)
    mu, s_i, s_q, n, n_pilot = math.sqrt(0.9743), 0.0073, 0.035, 24, 16
    misses = 0
    for _ in range(2000):
        pilot = (rng.normal(0, s_i, n_pilot), rng.normal(0, s_q, n_pilot))
        tol = ruze.coherent_estimate_tolerance(mu**2, pilot[0].std(ddof=1),
                                               pilot[1].std(ddof=1), n, n_pilot)
        r = mu + rng.normal(0, s_i, n) + 1j * rng.normal(0, s_q, n)
        misses += abs(abs(r.mean()) ** 2 - mu**2) > tol
    assert misses < 25, misses
    # the tolerance shrinks as 1/sqrt(n) and grows with the in-phase spread
    t24 = ruze.coherent_estimate_tolerance(0.97, 0.01, 0.03, 24, 16)
    assert ruze.coherent_estimate_tolerance(0.97, 0.01, 0.03, 96, 16) < 0.55 * t24
    assert ruze.coherent_estimate_tolerance(0.97, 0.02, 0.03, 24, 16) > 1.9 * t24

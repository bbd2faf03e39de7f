"""The drive-by's auto ray density (``[reflectors].rays_per_wavelength = "auto"``): the rule in
closed form, the config key, and the solver at that density against exact PO on larger legs."""

from __future__ import annotations

import math

import pytest

from geometry.errors import InputError
from validation.driveby import config, reflectors

C0 = 299_792_458.0


def test_auto_density_keeps_spacing_over_leg_of_the_reference():
    # reference: l = 0.1 m at 10 rays/λ, 77 GHz -> Δ/l = λ(77 GHz)/(10 × 0.1 m), written out
    # here; float64 rounding only
    lam = C0 / 77e9
    for leg in (0.1, 0.15, 0.2, 0.3, 0.35):
        rpw = reflectors.auto_rays_per_wavelength(leg, 77e9)
        assert (lam / rpw) / leg == pytest.approx(lam / (10 * 0.1), rel=1e-12)
    assert reflectors.auto_rays_per_wavelength(0.1, 77e9) == pytest.approx(10.0, rel=1e-12)
    assert reflectors.auto_rays_per_wavelength(0.3, 77e9) == pytest.approx(10 / 3, rel=1e-12)
    # clamps: never finer than 10 rays/λ, never coarser than 2.5
    assert reflectors.auto_rays_per_wavelength(0.05, 77e9) == 10.0
    assert reflectors.auto_rays_per_wavelength(0.8, 77e9) == 2.5
    # at another frequency the spacing Δ, not the rays per λ, follows the leg
    rpw = reflectors.auto_rays_per_wavelength(0.2, 81e9)
    assert (C0 / 81e9 / rpw) / 0.2 == pytest.approx(lam / 1.0, rel=1e-12)


def test_preset_default_is_auto_and_the_key_takes_a_number_or_auto(tmp_path):
    cfg = config.load("appendix-a")
    assert cfg["reflectors"]["rays_per_wavelength"] is None  # "auto"
    rpw, rule = reflectors.rays_per_wavelength_for(
        {**cfg["reflectors"], "leg": 0.3}, 77e9)
    assert rpw == pytest.approx(10 / 3) and rule.startswith("auto")
    p = tmp_path / "r.toml"
    p.write_text("[reflectors]\nrays_per_wavelength = 6\n")
    assert config.load(str(p))["reflectors"]["rays_per_wavelength"] == 6
    assert reflectors.rays_per_wavelength_for(config.load(str(p))["reflectors"], 77e9) == \
        (6.0, "configured")
    for bad in ('"fine"', "1", "50"):
        p.write_text(f"[reflectors]\nrays_per_wavelength = {bad}\n")
        with pytest.raises(InputError, match=r"\[reflectors\].rays_per_wavelength.*auto"):
            config.load(str(p))


@pytest.mark.parametrize("leg_m", [0.3, 0.5])
def test_solver_at_the_auto_density_matches_exact_po_in_the_drive_window(leg_m):
    """Three class-m reflectors (ISO 2768-1 limits of this leg) and the perfect one, 3 × 3
    directions spread over the drive's angular window, triple bounce, VV and HH.

    Tolerance: the solver's tube integral is exact for the linear phase over a tube's
    footprint on a flat plate, so its ray-grid error comes from the tubes cut by plate edges
    and scales as the spacing over the leg, Δ/l. The non_orth suite's tolerance on a loss,
    6e-3 (±0.3 % ray-grid noise of each σ at 10 rays/λ on l = 0.1 m, a ratio of two), was set
    at Δ/l = λ/(10 × 0.1 m); the auto density keeps that Δ/l at 0.3 m (3.33 rays/λ) and a
    smaller one at 0.5 m (the 2.5 rays/λ floor), so the same relative grid noise — hence the
    same tolerances, 6e-3 on L and 3e-3 on the perfect reflector's σ — hold there.
    """
    from validation.suites.driveby_suite import auto_density_comparison
    from validation.suites.non_orth_suite import GRID_NOISE_L

    r = auto_density_comparison(leg_m)
    assert r["rays_per_wavelength"] == pytest.approx(max(2.5, (C0 / 77e9) / (leg_m / 256.845)),
                                                     rel=1e-4)
    assert r["comparisons"] == 54
    assert r["max_abs_dL"] <= GRID_NOISE_L
    assert r["perfect_rel_error"] <= 3e-3


def test_drive_records_how_the_density_was_chosen():
    from validation.driveby import simulate
    from validation.driveby.road import build_scene
    from validation.radar.config import load as load_radar

    cfg = config.load("appendix-a").with_overrides({("reflectors", "leg"): 0.2,
                                                    ("road", "length"): 500.0})
    scene = build_scene(cfg, load_radar(cfg.radar_preset_path))
    pop = simulate.populations(cfg, scene, 1)
    assert pop.rays_per_wavelength == pytest.approx(5.0, rel=1e-12)
    assert "leg / 256.8" in pop.rays_rule
    # every request carries that density; the grid step is λ/(4 l)
    assert {r[4] for r in pop.requests(scene.freq_hz)} == {pop.rays_per_wavelength}
    assert pop.step_rad == pytest.approx(C0 / scene.freq_hz / (4 * 0.2))
    assert math.isclose(pop.theta_grid[1] - pop.theta_grid[0], pop.step_rad, rel_tol=0.2)

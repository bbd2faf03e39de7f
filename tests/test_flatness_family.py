"""The flatness family, the any-surface bound and the smooth-shape limit (issue 19, item 1).

Every expected value here is computed without the code under test: the zone by an SVD plane
fit of the mesh's own vertices, the bound by hand from its formula, the losses at the limit by
standalone solves (:func:`rcs_solver.solve` on the mesh, and ``cornercal rcs --bow-mm``), not
by the slot scenes the search used.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from geometry.defects import (
    FLATNESS_FAMILY,
    ZONE_SHAPES,
    Defects,
    defect_arrays,
    family_member,
    member_name,
)
from geometry.targets import Trihedral


def _plate_pv(v, f, owner, k) -> float:
    """Peak to valley of plate k's mesh vertices about their own least-squares plane."""
    p = v[np.unique(f[owner == k])]
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    d = (p - c) @ vt[2]
    return float(d.max() - d.min())


@pytest.mark.parametrize("square", [False, True])
def test_every_family_shape_fills_the_zone_exactly(square):
    """Each member fills the zone T on every plate, measured on the mesh (96 subdivisions: the
    vertices are the zone grid's points). Tolerance 1e-4 relative: the shapes are scaled in the
    linear regime, and the best-fit plane of the displaced plate tilts by the slope, which
    changes the p-v at second order, (T/l)² ≈ 2e-5 at T = 0.4 mm, l = 0.1 m."""
    t = Trihedral((0.1,) * 3, square=square)
    zone = 4e-4
    assert len(FLATNESS_FAMILY) == 2 * (1 + len(ZONE_SHAPES))  # both signs of every shape
    for name, sign in FLATNESS_FAMILY:
        v, f, owner = defect_arrays(t, family_member(name, sign, zone), 96)
        for k in range(3):
            assert _plate_pv(v, f, owner, k) == pytest.approx(zone, rel=1e-4), \
                member_name(name, sign)


def test_family_shapes_keep_the_fold_lines_and_their_sign():
    """Every named shape vanishes on both fold lines (plates stay joined), and the sign flips
    the deformation (w(−) = −w(+), to rounding)."""
    t = Trihedral((0.1,) * 3)
    flat, _, _ = defect_arrays(t, Defects(), 32)
    for name in ZONE_SHAPES:
        vp, f, owner = defect_arrays(t, family_member(name, 1, 3e-4), 32)
        vm, _, _ = defect_arrays(t, family_member(name, -1, 3e-4), 32)
        assert np.allclose(vp - flat, -(vm - flat), atol=1e-12)
        n = len(vp) // 3
        for k, (a, b) in enumerate(((0, 1), (1, 2), (2, 0))):  # plate xy: fold lines x, y
            p = flat[k * n:(k + 1) * n]
            on_fold = (np.abs(p[:, a]) < 1e-12) | (np.abs(p[:, b]) < 1e-12)
            assert on_fold.sum() == 2 * 33 - 1
            assert np.abs((vp - flat)[k * n:(k + 1) * n][on_fold]).max() < 1e-15


def test_any_surface_bound_against_hand_values():
    """Hand-computed: at T = λ/20 the phase width is Δ = 2 (2π/λ)(λ/20) √3 = π√3/5 = 1.088280
    rad, cos(Δ/2) = cos(0.544140) = 0.855573, 20 log10 = −1.35486 dB (any frequency). For a
    1 dB budget at 77 GHz: λ = 299792458/77e9 = 3.893409 mm, k = 1613.801 rad/m,
    arccos(10^(−1/20)) = arccos(0.891251) = 0.470700 rad, T = 0.470700/(1613.801 · 1.732051)
    = 1.68397e-4 m. Tolerances: the last printed digit of the hand arithmetic."""
    from validation.laws.flatness_bound import any_surface_limit_m, any_surface_loss_db

    lam = 299792458.0 / 77e9
    assert any_surface_loss_db(lam / 20, 77e9) == pytest.approx(-1.35486, abs=2e-5)
    assert any_surface_limit_m(1.0, [76e9, 77e9]) == pytest.approx(1.68397e-4, rel=2e-5)
    assert any_surface_loss_db(lam / 4, 77e9) == -math.inf  # Δ = π√3 > π: no bound


def test_phasor_lemma_behind_the_bound():
    """The lemma itself, on random phasors (seeded): unit phasors with phases in an interval of
    width Δ < π keep at least cos(Δ/2) of their count; half at each end reaches it exactly."""
    rng = np.random.default_rng(19)
    for delta in (0.3, 1.0, 2.0, 3.0):
        for _ in range(200):
            phases = rng.uniform(0.0, delta, size=rng.integers(2, 50))
            assert abs(np.exp(1j * phases).sum()) >= len(phases) * math.cos(delta / 2) - 1e-9
        ends = np.array([0.0, delta] * 10)
        assert abs(np.exp(1j * ends).sum()) == pytest.approx(20 * math.cos(delta / 2))


def _standalone_loss_db(defects, leg, freq, rpw) -> float:
    """Worst loss (dB) of a defect mesh against the perfect reflector, standalone solves."""
    from rcs_solver.api import solve_arrays

    th, ph = math.acos(1 / math.sqrt(3)), math.pi / 4

    def sigma(d):
        from rcs_solver.scene import MeshArrays

        v, f, _ = defect_arrays(Trihedral((leg,) * 3), d, 32)
        r = solve_arrays(MeshArrays(v, f), [freq], [th], [ph], rays_per_wavelength=rpw)
        return float(np.abs(r.s_order[:, 0, 0, 0, 0, 0].sum()) ** 2)

    return 10 * math.log10(sigma(defects) / sigma(Defects()))


@pytest.mark.slow  # about 60 s on the shared 2-core machine
def test_smooth_limit_is_met_by_the_bow_of_both_signs(monkeypatch, capsys):
    """At the smooth-shape limit the pillow bow inward and outward stays within budget, solved
    standalone (another scene, another ray grid than the search's slots) and by the CLI
    ``rcs --bow-mm``. Tolerance 0.03 dB below the budget: the ray-grid noise of a loss at
    10 rays/λ (±0.3 %, two solves, 0.026 dB at 2σ)."""
    from validation.montecarlo.defect_tolerance import flatness_limits

    leg, freq, budget = 0.05, 77e9, 1.0
    fl = flatness_limits(leg, [freq], budget, 0.8, seed=3, rays_per_wavelength=10)
    assert fl["limit"] <= fl["limit_random"] and fl["limit"] > 0
    assert fl["limit_any_surface"] == pytest.approx(1.68397e-4, rel=1e-4)  # as hand value above
    assert fl["deciding_shape"] in {member_name(*m) for m in FLATNESS_FAMILY} | {"random"}
    assert fl["deciding_loss_db"] >= -budget
    for sign in (1, -1):
        loss = _standalone_loss_db(Defects(bow_m=(sign * fl["limit"],) * 3), leg, freq, 10)
        assert loss >= -budget - 0.03, (sign, loss)
    from reports.commands import rcs_cmd
    from tests.conftest import isolated_cli

    run = isolated_cli(monkeypatch, capsys, rcs_cmd, "rcs")
    db = {}
    for bow in (0.0, fl["limit"] * 1e3, -fl["limit"] * 1e3):
        # pinned to the rays (issue 21: auto runs the flat one by beams): the 0.03 dB is two
        # ray solves' noise, so the flat reference is solved by the same engine as the bows
        args = ["--target", "trihedral", "--leg", leg, "--freq", freq, "--json",
                "--method", "rays"]
        code, out, err = run(*args, *(["--bow-mm", f"{bow:.6f}"] if bow else []))
        assert code == 0, err
        data = json.loads(out)
        records = data if isinstance(data, list) else data["records"]
        db[bow] = records[0]["VV_dbsm"]
    for bow in (fl["limit"] * 1e3, -fl["limit"] * 1e3):
        assert db[bow] - db[0.0] >= -budget - 0.03, (bow, db)


@pytest.mark.slow  # a few minutes on the shared 2-core machine (the whole cheap table)
def test_no_iso_flatness_verdict_is_contradicted_by_a_family_member(monkeypatch, capsys):
    """The table's three flatness numbers, and its ISO 2768-2 verdicts: a class that meets has
    every family member within budget at the class's zone (solved standalone here, same 10
    rays/λ; tolerance 0.03 dB: the ray-grid noise of a loss, ±0.3 %, two solves, 2σ), and the
    verdict agrees with the smooth-shape limit."""
    from reports.commands import tolerance_cmd
    from tests.conftest import isolated_cli

    run = isolated_cli(monkeypatch, capsys, tolerance_cmd, "tolerance")
    code, out, err = run("--leg", "0.05", "--band", "77-77", "--band-points", "1",
                         "--confidence", "0.8", "--rays-per-wavelength", "10", "--no-progress",
                         "--seed", "3", "--defects", "flatness", "--classes", "--no-combined",
                         "--json")
    assert code == 0, err
    t = json.loads(out)
    (row,) = t["rows"]
    for key in ("limit", "limit_any_surface", "limit_random", "deciding_shape",
                "deciding_loss_db"):
        assert key in row
    assert row["unit"] == "mm" and row["limit"] <= row["limit_random"]
    assert row["limit_any_surface"] == pytest.approx(0.168397, rel=1e-4)  # hand value above
    flat = [c for c in t["classes"] if c["standard"] == "ISO 2768-2"]
    assert [c["class"] for c in flat] == ["H", "K", "L"]
    for c in flat:
        assert c["meets_budget"] == (c["within_smooth_limit"] and c["worst_shape_loss_db"] >= -1
                                     and c["confidence"] >= 0.8)
        if c["meets_budget"]:
            assert c["value"] <= row["limit"]
            for name, sign in FLATNESS_FAMILY:
                loss = _standalone_loss_db(family_member(name, sign, c["value"] * 1e-3), 0.05,
                                           77e9, 10)
                assert loss >= -1.0 - 0.03, (c["class"], member_name(name, sign), loss)

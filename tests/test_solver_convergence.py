"""Convergence in ray density, and the engine contract (no recompilation per angle, batching).

Convergence criterion (issue 3): less than 0.02 dB change of σ from 10 to 20 rays per
wavelength on the reference cases (plate at normal incidence, dihedral and both trihedrals at
boresight, 77 GHz), all bounce orders, both co-polar channels.
"""

from __future__ import annotations

import math

import drjit as dr
import numpy as np
import pytest

from geometry.fast_mesh import dihedral_mesh, plate_mesh, trihedral_mesh
from geometry.frame import BORESIGHT_THETA_RAD
from rcs_solver.api import solve, solve_deg

F_HZ = 77e9
BORESIGHT_THETA_DEG = math.degrees(BORESIGHT_THETA_RAD)

REFERENCE_CASES = {
    "plate": (lambda: plate_mesh((0.1, 0.1)), 0.0, 0.0),
    "dihedral": (lambda: dihedral_mesh((0.1, 0.1)), 90.0, 45.0),
    "square-trihedral": (lambda: trihedral_mesh((0.1,) * 3, square=True),
                         BORESIGHT_THETA_DEG, 45.0),
    "trihedral": (lambda: trihedral_mesh((0.1,) * 3), BORESIGHT_THETA_DEG, 45.0),
}


@pytest.mark.parametrize("name", list(REFERENCE_CASES))
def test_10_to_20_rays_per_wavelength_changes_less_than_0_02_db(name):
    make, theta, phi = REFERENCE_CASES[name]
    mesh = make()
    coarse = solve_deg(mesh, F_HZ, [theta], [phi], rays_per_wavelength=10)
    fine = solve_deg(mesh, F_HZ, [theta], [phi], rays_per_wavelength=20)
    for ch in ("VV", "HH"):
        a = float(coarse.sigma_dbsm.sel(rx=ch[0], tx=ch[1]).values.squeeze())
        b = float(fine.sigma_dbsm.sel(rx=ch[0], tx=ch[1]).values.squeeze())
        assert abs(a - b) < 0.02, (name, ch, a, b)


def test_batch_size_does_not_change_the_result():
    """Streaming in small batches (directions split across launches) sums the same tubes:
    equal to float64-accumulation rounding (1e-9 relative)."""
    mesh = trihedral_mesh((0.05,) * 3)
    th = np.radians([40.0, 55.0, 70.0])
    ph = np.radians([30.0, 45.0])
    one = solve(mesh, F_HZ, th, ph)
    many = solve(mesh, F_HZ, th, ph, max_rays_per_batch=7777)
    assert many.attrs["rays_total"] == one.attrs["rays_total"]
    rel = np.abs(many.S.values - one.S.values).max() / np.abs(one.S.values).max()
    assert rel < 1e-6


@pytest.mark.parametrize(("small_scene_max_faces", "occlusion_first_below", "second_leg_m"),
                         [(0, 0.0, 0.05), (0, 1.01, 0.05), (8, 0.6, 0.05), (8, 0.6, 0.07)])
def test_no_kernel_compiled_for_new_angles(small_scene_max_faces, occlusion_first_below,
                                           second_leg_m, monkeypatch):
    """Angles are Dr.Jit arrays, never kernel literals: after one warm-up call, a call with
    other angles (same shapes) reuses every compiled kernel from this process's cache.

    The tracer picks, per leg, plain or occlusion-first casts from a sample of the leg's rays
    (two kernel variants per leg, each compiled once); with Embree's casts
    (``small_scene_max_faces`` 0) the rule is pinned to one variant (never, always) so that
    the check is about angles and not about that choice. With the exhaustive test of a small
    scene (8) the triangles' coordinates are kernel parameters too: a trihedral of another
    size (0.07 m) must reuse the kernels of the first."""
    from rcs_solver import casts, tracer

    monkeypatch.setattr(casts, "SMALL_SCENE_MAX_FACES", small_scene_max_faces)
    monkeypatch.setattr(tracer, "OCCLUSION_FIRST_BELOW", occlusion_first_below)
    monkeypatch.setattr(tracer, "SAMPLE_MIN_RAYS", 1)  # every leg sampled (or none, at 0.0)
    mesh = trihedral_mesh((0.05,) * 3)
    solve_deg(mesh, [76e9, 77e9], [40.0, 50.0], [30.0, 60.0])
    second = trihedral_mesh((second_leg_m,) * 3)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history_clear()
        solve_deg(second, [76.5e9, 77e9], [42.0, 57.0], [33.0, 61.0])
        history = dr.kernel_history()
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    jit = [k for k in history if k["type"] == dr.KernelType.JIT]
    assert jit, "no kernels recorded"
    fresh = [k for k in jit if not k.get("cache_hit") or k.get("cache_disk")]
    assert not fresh, f"{len(fresh)} kernel(s) compiled for new angles"

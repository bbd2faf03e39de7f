"""The meshes users have: thick-plate STL files (non-manifold once read back), fine meshes.

Issue 9 §5. The solver treats every triangle as a two-sided PEC sheet, so it needs no edge
topology; and planning a pattern must not need memory that grows with the mesh.
"""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import scipy.constants
import trimesh

from geometry.frame import BORESIGHT_THETA_RAD
from geometry.io import read_model
from rcs_solver.api import solve_deg
from rcs_solver.grid import PLAN_BLOCK_ELEMENTS, plan_directions
from rcs_solver.scene import bounding_sphere, projection_points
from reports.commands import geometry_cmd
from tests.conftest import isolated_cli

F_HZ = 77e9
LAM = scipy.constants.c / F_HZ


def test_thick_plate_stl_solves_to_the_triangular_trihedral_closed_form(tmp_path, monkeypatch,
                                                                           capsys):
    """`cornercal geometry --thickness 0.002 --out t.stl`, read back with --unit m, is traced.

    Read back, the STL's merged vertices make three edges shared by four triangles (where the
    slabs meet): non-manifold, refused before issue 9. The slabs' inner faces are exactly the
    zero-thickness triangles of leg l, so the triple bounce sees the same hexagonal aperture
    l²/√3 and σ₃ = 4π l⁴ / (3 λ²) (Knott, Shaeffer & Tuley ch. 5; thesis sec. 2.5.2).

    What the 2 mm plate edges add: each plate's outer rim is a strip l√2 × t whose outward
    normal is 35° off boresight. A ray that hits it leaves the reflector (d' = (1, 1, -1)/√3
    for the z = 0 plate), and no triple-bounce ray crosses a rim (they stay in the open octant,
    the rims lie at a coordinate <= 0), so the rims add to the single bounce only. Their PO
    return: along each strip r̂·x is constant, across it the two-way phase runs over
    2k t/√3 = 3.7 rad, so |A| = (n̂·r̂) l√2 t |sinc(k t/√3)| = 1.2e-4 m² per rim, three in
    phase: 6.1 % of the triple-bounce aperture l²/√3; with the plates' own oblique PO (≤ 1.7 %,
    the 0.15 dB of the zero-thickness test) the total is within 20 log10(1.078) = 0.66 dB.
    """
    run = isolated_cli(monkeypatch, capsys, geometry_cmd, "geometry")
    stl = tmp_path / "t.stl"
    code, _, err = run("--target", "trihedral", "--leg", "0.1", "--thickness", "0.002",
                       "--out", stl)
    assert code == 0, err
    mesh = read_model(stl, "m")
    edges = np.sort(mesh.edges, axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() > 2  # really non-manifold: the case users hit
    leg = 0.1
    ds = solve_deg(mesh, F_HZ, [math.degrees(BORESIGHT_THETA_RAD)], [45.0])
    expected = 4 * math.pi * leg**4 / (3 * LAM**2)
    s3 = ds.sigma_order_m2.sel(order="3")
    for ch in ("VV", "HH"):
        got = float(s3.sel(rx=ch[0], tx=ch[1]).squeeze())
        # The hexagon (perimeter 6·√2 l/3 = 0.28 m) sampled by tubes of Δ = λ/10: ~920 cut
        # cells, each off by a fraction of Δ² spread over ±Δ²/2 -> rms 0.002 dB of σ; 0.01 dB
        # is 5 standard deviations (the zero-thickness test holds the same sampling to it).
        assert abs(10 * math.log10(got / expected)) < 0.01, ch
        total = float(ds.sigma_m2.sel(rx=ch[0], tx=ch[1]).squeeze())
        assert abs(10 * math.log10(total / expected)) < 0.01 + 0.66, ch
    # The triple bounce of orthogonal plates does not depolarize (GO reflection matrix -I).
    vh = float(s3.sel(rx="V", tx="H").squeeze())
    assert vh < 1e-9 * expected


def _sphere_91x91():
    mesh = trimesh.creation.icosphere(subdivisions=6, radius=0.05)
    center, _ = bounding_sphere(mesh.vertices)
    pts = projection_points(mesh.vertices - center)
    deg = np.linspace(0.0, 90.0, 91)
    th, ph = np.meshgrid(np.radians(deg), np.radians(deg), indexing="ij")
    return mesh, pts, th.ravel(), ph.ravel()


def test_planning_memory_does_not_grow_with_the_mesh():
    """Planning a 91 × 91 pattern of a 40,962-vertex sphere (icosphere subdivision 6).

    Every vertex of a sphere is on its convex hull, so the (directions × points) projections
    would be 8281 × 40962 float64 = 2.7 GB for u and as much for v. Planned in blocks of
    PLAN_BLOCK_ELEMENTS = 2^20 products, the peak is one block and its min/max (8 MiB + the
    (3, k) copy of the points, 1 MiB) plus the plan itself (8281 directions × 17 float64 and
    the basis temporaries, < 2 MiB): bound 32 MiB, 2 × that sum.
    """
    mesh, pts, th, ph = _sphere_91x91()
    assert len(mesh.vertices) == 40962 and len(pts) == 40962  # all on the hull
    spacing = LAM / 10
    tracemalloc.start()
    try:
        plan = plan_directions(th, ph, pts, spacing)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    bound = 2 * (8 * PLAN_BLOCK_ELEMENTS + 3 * 8 * len(pts) + 8281 * 40 * 8)
    assert bound <= 32 * 2**20
    assert peak < bound, f"{peak / 2**20:.1f} MiB"
    # Tight grids (no ray blow-up): along any axis the hull of vertices on a sphere of radius
    # R spans between 2R cos α and 2R, α the largest angle between a face's centre direction
    # and its vertices; the fitted grid is that span in whole cells of at most Δ.
    radius = 0.05
    tri = mesh.vertices[mesh.faces]
    centre_dir = tri.mean(axis=1)
    centre_dir /= np.linalg.norm(centre_dir, axis=1, keepdims=True)
    cos_alpha = float((np.einsum("fk,fvk->fv", centre_dir, tri) / radius).min())
    for n in (plan.n_u, plan.n_v):
        assert n.min() >= math.ceil(2 * radius * cos_alpha / spacing - 1e-9)
        assert n.max() <= math.ceil(2 * radius / spacing)


def test_blocked_planning_equals_planning_at_once():
    """The blocks change no number beyond rounding: one row per block, the default blocks and
    the direct (n, k) product give the same extents (BLAS may sum the three products of a dot
    in another order for another block shape: a few ulps of 0.05 m, 1e-17 m)."""
    from rcs_solver import grid

    _, pts, th, ph = _sphere_91x91()
    pick = np.random.default_rng(9).choice(len(th), size=64, replace=False)
    axis = grid.radar_basis(th[pick], ph[pick])[1]
    direct = axis @ pts.T
    for max_elements in (1, PLAN_BLOCK_ELEMENTS):
        lo, hi = grid.projection_extent(axis, pts, max_elements=max_elements)
        np.testing.assert_allclose(lo, direct.min(axis=1), rtol=0, atol=1e-16)
        np.testing.assert_allclose(hi, direct.max(axis=1), rtol=0, atol=1e-16)

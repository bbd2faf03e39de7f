"""The launch grid keeps every ray that can hit: columns of the outer polygon (rcs_solver.grid).

The solver launches, per direction, only the cells of the bounding rectangle whose centres lie
in a widened outer polygon of the target's projection. Two facts are checked against
references that do not use that polygon:

* brute force: every cell of the whole rectangle whose ray meets a triangle of the mesh (a
  numpy ray-triangle test, Möller–Trumbore) is among the launched cells;
* the scattering matrix equals that of a solve on the whole rectangle (the polygon widened
  until it holds the rectangle) to float64 summation round-off: the sums get the same terms
  in another grouping, 1e-12 relative of max |S| is ~10⁴ × the float64 epsilon times the
  number of terms' spread, far below any physical tolerance and far above round-off.
"""

from __future__ import annotations

import numpy as np
import pytest

from geometry.fast_mesh import plate_arrays
from geometry.targets import Dihedral, Trihedral
from rcs_solver import grid
from rcs_solver.api import solve_arrays
from rcs_solver.scene import MeshArrays


def _meshes():
    tri = MeshArrays(*plate_arrays(Trihedral((0.1, 0.08, 0.06)).plates()))
    dih = MeshArrays(*plate_arrays(Dihedral((0.08, 0.05)).plates()))
    rng = np.random.default_rng(3)
    blob = MeshArrays(rng.normal(0.0, 0.03, (12, 3)), rng.integers(0, 12, (10, 3)))
    return {"trihedral": tri, "dihedral": dih, "random_triangles": blob}


def _hits_any(origins, d, tri):
    """Möller–Trumbore: does the line x = o + t d (any t) meet any triangle? (numpy, float64)"""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)  # (T, 3)
    det = np.einsum("tk,tk->t", e1, p)
    ok = np.abs(det) > 1e-18
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origins[:, None, :] - a[None, :, :]  # (R, T, 3)
    u = np.einsum("rtk,tk->rt", s, p) * inv
    q = np.cross(s, e1[None, :, :])
    v = np.einsum("k,rtk->rt", d, q) * inv
    inside = ok & (u >= 0) & (v >= 0) & (u + v <= 1)
    return inside.any(axis=1)


@pytest.mark.parametrize("name", ["trihedral", "dihedral", "random_triangles"])
def test_no_ray_that_meets_the_target_is_left_out(name):
    mesh = _meshes()[name]
    vertices = np.asarray(mesh.vertices, float)
    centred = vertices - 0.5 * (vertices.min(0) + vertices.max(0))
    faces = np.asarray(mesh.faces)
    tri = centred[faces]
    rng = np.random.default_rng(11)
    theta = rng.uniform(0.0, np.pi, 40)
    phi = rng.uniform(0.0, 2 * np.pi, 40)
    spacing = 0.004  # coarse cells keep the brute force small; the rule is scale-free
    plan = grid.plan_directions(theta, phi, centred, spacing)
    cols = grid.direction_columns(plan, 0, plan.n_directions)
    for j in range(plan.n_directions):
        iu, iv = np.meshgrid(np.arange(plan.n_u[j]), np.arange(plan.n_v[j]), indexing="ij")
        u = plan.u0_m[j] + iu.ravel() * plan.du_m[j]
        v = plan.v0_m[j] + iv.ravel() * plan.dv_m[j]
        origins = u[:, None] * plan.theta_hat[j] + v[:, None] * plan.phi_hat[j]
        hit = _hits_any(origins, plan.r_hat[j], tri)
        launched = np.zeros((plan.n_u[j], plan.n_v[j]), dtype=bool)
        mine = cols.direction == j
        for c_iu, c_iv, n in zip(cols.iu[mine], cols.iv0[mine], cols.count[mine], strict=True):
            launched[c_iu, c_iv:c_iv + n] = True
        assert not (hit & ~launched.ravel()).any(), f"direction {j}: a hitting ray is dropped"
        assert launched.sum() == plan.n_rays[j]


def test_fewer_rays_than_the_rectangle_on_a_trihedral():
    """The projection of a triangular trihedral is a triangle or a hexagon inside its bounding
    rectangle, at most half of it for the triangle: the polygon grid launches well under the
    rectangle's rays (0.75 is half plus the margin and the 12-gon's corners with room)."""
    mesh = _meshes()["trihedral"]
    theta = np.radians(np.arange(0.0, 91.0, 5.0))
    phi = np.full(theta.shape, np.radians(45.0))
    plan = grid.plan_directions(theta, phi, np.asarray(mesh.vertices, float), 3.9e-4)
    assert plan.total_rays < 0.75 * float((plan.n_u * plan.n_v).sum())


@pytest.mark.parametrize("name", ["trihedral", "dihedral"])
def test_scattering_matrix_equals_the_whole_rectangle_solve(name, monkeypatch):
    mesh = _meshes()[name]
    theta = np.radians(np.arange(0.0, 91.0, 6.0))
    phi = np.radians([20.0, 45.0])
    tight = solve_arrays(mesh, 77e9, theta, phi, rays_per_wavelength=6)
    monkeypatch.setattr(grid, "HULL_MARGIN_CELLS", 1e9)  # the polygon then holds the rectangle
    whole = solve_arrays(mesh, 77e9, theta, phi, rays_per_wavelength=6)
    assert whole.n_rays.sum() > tight.n_rays.sum()
    scale = float(np.abs(whole.s_order).max())
    assert np.abs(tight.s_order - whole.s_order).max() <= 1e-12 * scale

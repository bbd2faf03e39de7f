"""Occlusion-first bounce casts find the same hits as closest-hit casts (rcs_solver.tracer).

Where most rays of a leg are expected to leave the target, the tracer first asks Embree's
any-hit query (``ray_test``) and makes the closest-hit cast only for the lanes that hit
(:data:`rcs_solver.tracer.OCCLUSION_FIRST_BELOW`). That is a speed choice: the hits, their
order and the scattering matrix must be those of plain closest-hit casts. Checked on a
trihedral (triple bounce, most rays leave after the third hit: the occlusion-first path is
taken, which the test asserts so that it cannot pass vacuously), a dihedral and random
triangles, against the same solve with the rule switched off. Tolerance: the two solves sum
the same terms in a thread-dependent order (float64 atomics per thread), 1e-12 of max |S|.
"""

from __future__ import annotations

import numpy as np
import pytest

from geometry.fast_mesh import plate_arrays
from geometry.targets import Dihedral, Trihedral
from rcs_solver import tracer
from rcs_solver.api import solve_arrays
from rcs_solver.scene import MeshArrays


def _mesh(name):
    if name == "trihedral":
        return MeshArrays(*plate_arrays(Trihedral((0.1, 0.08, 0.06)).plates()))
    if name == "dihedral":
        return MeshArrays(*plate_arrays(Dihedral((0.08, 0.05)).plates()))
    rng = np.random.default_rng(3)
    return MeshArrays(rng.normal(0.0, 0.03, (12, 3)), rng.integers(0, 12, (10, 3)))


def _solve(mesh, rule, monkeypatch):
    monkeypatch.setattr(tracer, "OCCLUSION_FIRST_BELOW", rule)
    monkeypatch.setattr(tracer, "SAMPLE_MIN_RAYS", 1)  # sample every leg, however small
    stats: dict = {}
    rng = np.random.default_rng(5)
    theta = np.concatenate([np.radians([54.7356]), rng.uniform(0.0, np.pi, 12)])
    phi = np.concatenate([np.radians([45.0]), rng.uniform(0.0, 2 * np.pi, 12)])
    sol = solve_arrays(mesh, 77e9, theta, phi, rays_per_wavelength=8.0, max_bounces=5,
                       stats=stats)
    return sol.s_order, stats


@pytest.mark.parametrize("name", ["trihedral", "dihedral", "random_triangles"])
def test_occlusion_first_finds_the_same_hits(name, monkeypatch):
    mesh = _mesh(name)
    s_plain, st_plain = _solve(mesh, 0.0, monkeypatch)  # never occlusion-first
    s_occ, st_occ = _solve(mesh, 1.01, monkeypatch)  # every bounce after the first
    assert st_plain["occlusion_first_casts"] == 0
    assert st_occ["occlusion_first_casts"] > 0
    assert st_occ["hits"] == st_plain["hits"]
    scale = np.abs(s_plain).max()
    assert np.abs(s_occ - s_plain).max() <= 1e-12 * scale


def test_trihedral_takes_the_occlusion_first_path_by_default():
    """With the default rule the triple bounce's last leg (rays leaving the corner) is cast
    occlusion-first: most of a trihedral's third-order rays leave."""
    stats: dict = {}
    mesh = MeshArrays(*plate_arrays(Trihedral((0.1, 0.1, 0.1)).plates()))
    solve_arrays(mesh, 77e9, np.radians([50.0, 54.7356, 60.0]), np.radians([45.0]),
                 stats=stats)
    assert stats["occlusion_first_casts"] > 0

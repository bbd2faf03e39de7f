"""The tracer's cast choices change its speed, never its hits (rcs_solver.tracer, rcs_solver.casts).

**Occlusion-first bounce casts** find the same hits as closest-hit casts.

Where most rays of a leg are expected to leave the target, the tracer first asks Embree's
any-hit query (``ray_test``) and makes the closest-hit cast only for the lanes that hit
(:data:`rcs_solver.tracer.OCCLUSION_FIRST_BELOW`). That is a speed choice: the hits, their
order and the scattering matrix must be those of plain closest-hit casts. Checked on a
trihedral (triple bounce, most rays leave after the third hit: the occlusion-first path is
taken, which the test asserts so that it cannot pass vacuously), a dihedral and random
triangles, against the same solve with the rule switched off. Tolerance: the two solves sum
the same terms in a thread-dependent order (float64 atomics per thread), 1e-12 of max |S|.
These run with Embree's casts (the exhaustive small-scene test switched off), where the
occlusion-first path exists.

**The exhaustive test of small scenes** (:class:`rcs_solver.casts.TriangleList`) answers as
Embree does: checked on single rays against hand-worked geometry, and on whole solves
against the same solve cast by Embree (see the tolerances at those tests).
"""

from __future__ import annotations

import numpy as np
import pytest

from geometry.fast_mesh import plate_arrays
from geometry.targets import Dihedral, Trihedral
from rcs_solver import casts, tracer
from rcs_solver.api import solve_arrays
from rcs_solver.bench import subdivided_trihedral
from rcs_solver.scene import MeshArrays, build_scene


def _mesh(name):
    if name == "trihedral":
        return MeshArrays(*plate_arrays(Trihedral((0.1, 0.08, 0.06)).plates()))
    if name == "dihedral":
        return MeshArrays(*plate_arrays(Dihedral((0.08, 0.05)).plates()))
    if name == "square_trihedral":  # 6 triangles: each square face split along a diagonal
        return MeshArrays(*plate_arrays(Trihedral((0.06,) * 3, square=True).plates()))
    rng = np.random.default_rng(3)
    return MeshArrays(rng.normal(0.0, 0.03, (12, 3)), rng.integers(0, 12, (10, 3)))


def _solve(mesh, rule, monkeypatch, small_scene_max_faces=0):
    monkeypatch.setattr(casts, "SMALL_SCENE_MAX_FACES", small_scene_max_faces)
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
    occlusion-first: most of a trihedral's third-order rays leave. (A trihedral of 27
    triangles: above the small-scene limit, so Embree casts it.)"""
    stats: dict = {}
    mesh = subdivided_trihedral(0.1, 3)
    assert len(mesh.faces) > casts.SMALL_SCENE_MAX_FACES
    solve_arrays(mesh, 77e9, np.radians([50.0, 54.7356, 60.0]), np.radians([45.0]),
                 stats=stats)
    assert stats["occlusion_first_casts"] > 0


# --- the exhaustive test of small scenes ----------------------------------------------------

def _rays(origins, directions):
    import drjit as dr
    import mitsuba as mi

    o = np.asarray(origins, dtype=np.float32)
    d = np.asarray(directions, dtype=np.float64)
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    ray = mi.Ray3f(mi.Point3f(*(mi.Float(o[:, i]) for i in range(3))),
                   mi.Vector3f(*(mi.Float(d[:, i]) for i in range(3))))
    dr.eval(ray)
    return ray


def test_triangle_list_answers_hand_worked_rays():
    """Two parallel unit right triangles, z = 0 (face 0) and z = 1 (face 1), both covering
    x, y ≥ 0, x + y ≤ 1. Rays and their answers worked by hand: a ray down -z from z = 3 at
    (0.25, 0.25) meets z = 1 first (t = 2, face 1); from z = 0.5 it meets z = 0 (t = 0.5,
    face 0); up +z from z = -1 it meets z = 0 (t = 1, face 0: two-sided); at (0.75, 0.75)
    (outside, x + y > 1) it misses; a ray along +x in the plane z = 0.5 (parallel to both)
    misses; a ray pointing away (+z from z = 3) misses (t > 0 only). Distances to float32
    rounding of 1 ulp of the coordinates (1e-6 m)."""
    import mitsuba as mi

    from rcs_solver.variant import select_variant

    select_variant(None)
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1]], float)
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    tl = casts.TriangleList(vertices, faces)
    ray = _rays([[0.25, 0.25, 3.0], [0.25, 0.25, 0.5], [0.25, 0.25, -1.0], [0.75, 0.75, 3.0],
                 [-1.0, 0.25, 0.5], [0.25, 0.25, 3.0]],
                [[0, 0, -1], [0, 0, -1], [0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 0, 1]])
    t, prim, hit = tl.closest(ray.o, ray.d)
    assert np.asarray(hit).tolist() == [True, True, True, False, False, False]
    np.testing.assert_allclose(np.asarray(t)[:3], [2.0, 0.5, 1.0], atol=1e-6)
    assert np.asarray(prim)[:3].tolist() == [1, 0, 0]
    assert np.asarray(tl.any(ray.o, ray.d)).tolist() == [True, True, True, False, False, False]
    active = mi.Bool(np.array([False, True, True, True, True, True]))
    assert not bool(np.asarray(tl.closest(ray.o, ray.d, active)[2])[0])
    assert not bool(np.asarray(tl.any(ray.o, ray.d, active))[0])


def test_small_scenes_take_the_exhaustive_test_on_the_cpu():
    """Up to SMALL_SCENE_MAX_FACES triangles the scene carries a TriangleList (CPU variants);
    one triangle more and Embree casts it."""
    from rcs_solver.variant import is_cuda, select_variant

    if is_cuda(select_variant(None)):
        pytest.skip("the exhaustive test is for the CPU variants only")
    limit = casts.SMALL_SCENE_MAX_FACES
    rng = np.random.default_rng(11)
    small = MeshArrays(rng.normal(0.0, 0.03, (3 * limit, 3)),
                       np.arange(3 * limit).reshape(limit, 3))
    large = MeshArrays(rng.normal(0.0, 0.03, (3 * limit + 3, 3)),
                       np.arange(3 * limit + 3).reshape(limit + 1, 3))
    assert build_scene(small).triangles is not None
    assert build_scene(large).triangles is None


@pytest.mark.parametrize("name", ["trihedral", "dihedral", "square_trihedral",
                                  "random_triangles"])
def test_exhaustive_casts_match_embree(name, monkeypatch):
    """The same solve cast by the exhaustive test and by Embree. The two compute the same
    float32 test in different arithmetic, so they may disagree only for rays within rounding
    (~1e-7 of the target's size) of a triangle's edge or of the line where two triangles
    cross (:func:`test_exhaustive_and_embree_differ_only_on_ambiguous_rays`): on these
    solves (8 rays/λ, 13 directions, 2-5 M hits) that is a few rays at most. So the hit
    counts agree to 8, and S, where each such ray moves a few tubes' terms (each ≤ 1e-4 of
    the strongest direction's |S|, which sums ≳ 1e4 tubes), to 1e-3 of max |S|. (Measured
    when written, AMD EPYC, trihedral, dihedral, square trihedral, random triangles: 1, 0, 0
    and 8 hits; 1.2e-4, 1.1e-5, 1.2e-5, 6.2e-4 of max |S|.)"""
    mesh = _mesh(name)
    s_bvh, st_bvh = _solve(mesh, 0.6, monkeypatch, small_scene_max_faces=0)
    s_ex, st_ex = _solve(mesh, 0.6, monkeypatch, small_scene_max_faces=16)  # (10 random too)
    assert st_ex["exhaustive_casts"] == st_ex["casts"] > 0  # the exhaustive path was taken
    assert st_bvh["exhaustive_casts"] == 0 and st_bvh["hits"] > 0
    assert abs(st_ex["hits"] - st_bvh["hits"]) <= 8
    scale = np.abs(s_bvh).max()
    assert np.abs(s_ex - s_bvh).max() <= 1e-3 * scale



@pytest.mark.parametrize("name", ["trihedral", "square_trihedral", "random_triangles"])
def test_exhaustive_and_embree_differ_only_on_ambiguous_rays(name, monkeypatch):
    """Ray by ray, on 200 000 random rays through the target: wherever the exhaustive test
    and Embree disagree (hit or not, facet, or t beyond 1e-6 of the target's size divided by
    |n̂·d̂|, the conditioning of a crossing's distance at incidence angle arccos |n̂·d̂|), the ray
    is ambiguous in float64: it passes within 1e-6 (barycentric) of the edge of a triangle
    it crosses, or two triangles' crossings lie within 1e-6 m of each other along it. These
    bounds are 10× the float32 rounding of the coordinates (~6e-8 m at 0.05 m). Elsewhere
    the answer is unique and both must give it; and ambiguous rays are rare (< 1 %), so the
    check is not vacuous."""
    import drjit as dr
    import mitsuba as mi

    from rcs_solver.variant import is_cuda, select_variant

    if is_cuda(select_variant(None)):
        pytest.skip("the exhaustive test is for the CPU variants only")
    monkeypatch.setattr(casts, "SMALL_SCENE_MAX_FACES", 16)  # the 10 random triangles too
    target = build_scene(_mesh(name))
    vertices = np.asarray(mi.traverse(target.scene)["target.vertex_positions"],
                          dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(mi.traverse(target.scene)["target.faces"]).reshape(-1, 3)
    rng = np.random.default_rng(17)
    n = 200_000
    o = rng.uniform(-1.0, 1.0, (n, 3)) * target.radius_m
    d = rng.normal(size=(n, 3))
    ray = _rays(o, d)
    o = np.stack([np.asarray(c, np.float64) for c in (ray.o.x, ray.o.y, ray.o.z)], axis=1)
    d = np.stack([np.asarray(c, np.float64) for c in (ray.d.x, ray.d.y, ray.d.z)], axis=1)

    t_ex, prim_ex, hit_ex = target.triangles.closest(ray.o, ray.d)
    pi = target.scene.ray_intersect_preliminary(ray, coherent=False)
    dr.eval(t_ex, prim_ex, hit_ex, pi.t, pi.prim_index)
    hit_ex, hit_bvh = np.asarray(hit_ex), np.asarray(pi.is_valid())
    t_ex, t_bvh = np.asarray(t_ex, np.float64), np.asarray(pi.t, np.float64)
    prim_ex, prim_bvh = np.asarray(prim_ex), np.asarray(pi.prim_index)

    # float64 crossings of every ray with every triangle (Möller-Trumbore)
    tri = vertices[faces]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    pv = np.cross(d[:, None, :], e2[None])
    det = np.einsum("tk,ntk->nt", e1, pv)
    with np.errstate(divide="ignore", invalid="ignore"):
        tv = o[:, None, :] - tri[None, :, 0]
        u = np.einsum("ntk,ntk->nt", tv, pv) / det
        qv = np.cross(tv, e1[None])
        v = np.einsum("nk,ntk->nt", d, qv) / det
        t = np.einsum("tk,ntk->nt", e2, qv) / det
    margin = np.minimum(np.minimum(u, v), 1.0 - u - v)
    crossing = np.isfinite(t) & (t > 0.0)
    near_edge = (crossing & (np.abs(margin) < 1e-6)).any(axis=1)
    inside_t = np.where(crossing & (margin >= 0.0), t, np.inf)
    two = np.sort(inside_t, axis=1)[:, :2]
    with np.errstate(invalid="ignore"):  # inf - inf where a ray crosses fewer than two
        near_tie = np.isfinite(two[:, 1]) & (two[:, 1] - two[:, 0] < 1e-6)
    near_origin = (crossing & (t < 1e-6)).any(axis=1)
    ambiguous = near_edge | near_tie | near_origin

    both = hit_ex & hit_bvh
    differ = hit_ex != hit_bvh
    # the crossing's distance is ill-conditioned by 1/|n̂·d̂| (grazing rays):
    # |det| = |n̂·d̂| |e₁ × e₂|
    area2 = np.linalg.norm(np.cross(e1, e2), axis=1)
    facet = np.where(hit_bvh, prim_bvh, 0)  # (prim_index is undefined where no hit)
    cos_inc = np.abs(det[np.arange(n), facet]) / area2[facet]
    differ[both] = (prim_ex[both] != prim_bvh[both]) | \
        (np.abs(t_ex[both] - t_bvh[both]) > 1e-6 * target.radius_m / cos_inc[both])
    assert hit_bvh.sum() > n // 20  # rays do meet the target
    assert ambiguous.mean() < 0.01
    assert not (differ & ~ambiguous).any(), np.flatnonzero(differ & ~ambiguous)[:10]

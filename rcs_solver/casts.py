"""Ray casts against the target: Mitsuba's (Embree, OptiX) or an exhaustive test of few triangles.

The tracer asks two questions of a ray (origin o, unit direction d, centred frame, float32):
the closest hit (distance t, facet index, whether it hit) and whether it hits anything at all
(shadow rays, occlusion-first casts). Mitsuba answers them with ``scene.ray_intersect_preliminary``
and ``scene.ray_test``, through Embree's BVH on the CPU and OptiX on a GPU.

For a target of a few triangles (the reference trihedral has 3, a plate 2, a dihedral 4) on the
CPU, a BVH traversal is mostly call overhead: Embree's closest-hit query costs 10–14 ns per
coherent ray on a 2-vCPU AMD EPYC for the 3-triangle trihedral (wall, 2 threads), the largest
single cost of a bounce. :class:`TriangleList` instead tests every triangle in Dr.Jit arithmetic,
inside the tracer's fused kernel (Möller & Trumbore, "Fast, minimum storage ray/triangle
intersection", J. Graphics Tools 2(1), 1997): about 0.6 ns per ray and triangle for one cast
measured on the same machine (4 M parallel rays: 16 ms for 3 triangles, 30 ms for 12, against
Embree's 43–60 ms). A solve makes two casts per bounce (the next hit and the shadow ray), so
the break-even is lower: on the 91-direction cut of the l = 0.1 m trihedral with hidden extra
triangles added, the exhaustive test took 0.28, 0.38, 0.44, 0.53 s for 3, 8, 12, 16 triangles
against Embree's 0.42–0.45 s, even near 11. It is used up to :data:`SMALL_SCENE_MAX_FACES`
triangles. The triangles' coordinates are opaque kernel parameters: every scene with the
same number of triangles reuses the same compiled kernels.

Semantics are Embree's: two-sided triangles, hits at t > 0 along the ray (no upper bound), the
nearest one wins (the first in face order on an exact tie), the facet index is the face's index
in the mesh; the barycentric test is u ≥ 0, v ≥ 0, u + v ≤ 1 in float32, as Embree's own.
``tests/test_solver_casts.py`` checks that both give the same hits and S on the reference
targets.
"""

from __future__ import annotations

import numpy as np

#: Scenes of at most this many triangles are cast by :class:`TriangleList` on the CPU: the
#: reference targets (plate 2, trihedral 3, dihedral 4, square trihedral 6 triangles). Whole
#: solves break even near 11 triangles (module docstring); 8 keeps a margin. 0 switches the
#: exhaustive test off.
SMALL_SCENE_MAX_FACES = 8


class TriangleList:
    """The triangles of a small scene, tested exhaustively (Möller–Trumbore, float32).

    ``vertices_m``: (n, 3) float32 vertex positions in the centred frame (the ones given to
    Embree); ``faces``: (m, 3) vertex indices. Each triangle is kept as its first vertex p₀
    and edges e₁ = p₁ - p₀, e₂ = p₂ - p₀, as opaque Dr.Jit scalars (kernel parameters, not
    literals).
    """

    def __init__(self, vertices_m: np.ndarray, faces: np.ndarray):
        import drjit as dr
        import mitsuba as mi

        v = np.asarray(vertices_m, dtype=np.float32).astype(np.float64)
        tri = v[np.asarray(faces, dtype=np.int64)]
        self.n_faces = int(len(tri))

        def vec(a):
            return mi.Vector3f(*(dr.opaque(mi.Float, float(x)) for x in a))

        self.triangles = [(vec(t[0]), vec(t[1] - t[0]), vec(t[2] - t[0])) for t in tri]

    def _crossings(self, o, d):
        """Per triangle: (t, inside) of the ray o + t d with the triangle's plane (float32)."""
        import drjit as dr

        for p0, e1, e2 in self.triangles:
            pv = dr.cross(d, e2)
            inv_det = dr.rcp(dr.dot(e1, pv))  # ±inf for a ray parallel to the plane: no hit
            tv = o - p0
            u = dr.dot(tv, pv) * inv_det
            qv = dr.cross(tv, e1)
            v = dr.dot(d, qv) * inv_det
            t = dr.dot(e2, qv) * inv_det
            yield t, (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t > 0.0)

    def closest(self, o, d, active=None):
        """(t, facet index, hit) of the nearest hit along each ray (inactive lanes: no hit)."""
        import drjit as dr
        import mitsuba as mi

        t_best = dr.full(mi.Float, dr.inf, dr.width(o))
        prim = dr.zeros(mi.UInt32, dr.width(o))
        for index, (t, inside) in enumerate(self._crossings(o, d)):
            nearer = inside & (t < t_best)
            t_best = dr.select(nearer, t, t_best)
            prim = dr.select(nearer, index, prim)
        hit = t_best < dr.inf
        if active is not None:
            hit = hit & active
        return t_best, prim, hit

    def any(self, o, d, active=None):
        """Whether each ray hits any triangle at t > 0 (inactive lanes: False)."""
        import mitsuba as mi

        hit = mi.Bool(False)
        for _, inside in self._crossings(o, d):
            hit = hit | inside
        return hit if active is None else hit & active


def small_scene_triangles(vertices_m: np.ndarray, faces: np.ndarray,
                          cuda: bool) -> TriangleList | None:
    """The :class:`TriangleList` of a scene that qualifies (CPU variant, at most
    :data:`SMALL_SCENE_MAX_FACES` triangles), else None (Mitsuba's casts). On a GPU OptiX's
    hardware traversal is kept (not measured against an exhaustive test)."""
    if cuda or len(faces) > SMALL_SCENE_MAX_FACES:
        return None
    return TriangleList(vertices_m, faces)


def closest_hit(target, ray, coherent: bool, active=None):
    """(t, facet index, hit) of the nearest hit of ``ray`` (a ``mi.Ray3f``) on ``target``."""
    if target.triangles is not None:
        return target.triangles.closest(ray.o, ray.d, active)
    if active is None:
        pi = target.scene.ray_intersect_preliminary(ray, coherent=coherent)
        return pi.t, pi.prim_index, pi.is_valid()
    pi = target.scene.ray_intersect_preliminary(ray, coherent=coherent, active=active)
    return pi.t, pi.prim_index, active & pi.is_valid()


def any_hit(target, ray, coherent: bool, active=None):
    """Whether ``ray`` hits ``target`` at all (Bool; inactive lanes False)."""
    if target.triangles is not None:
        return target.triangles.any(ray.o, ray.d, active)
    if active is None:
        return target.scene.ray_test(ray, coherent)
    return target.scene.ray_test(ray, coherent, active=active)


def any_hit_is_cheaper(target) -> bool:
    """Whether an any-hit query costs much less than a closest-hit one (Embree: a third, so
    occlusion-first casts pay; the exhaustive test: about the same, so they do not)."""
    return target.triangles is None

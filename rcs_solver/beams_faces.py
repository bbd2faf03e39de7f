"""Planar faces of a triangle mesh, as convex polygon parts, for the beam engine.

The beam engine (:mod:`rcs_solver.beams`) follows polygons, not rays, so it needs the mesh as
a handful of flat polygons. Triangles are merged into one *face* when they share an edge and
are coplanar: every vertex of one lies within ``rel_tol × size`` (default 1e-9 of the mesh's
bounding-box size) of the other's plane. Each face is then split into convex *parts*: the whole
face when its triangles tile their convex hull (area equal to 1e-9 relative), else a greedy
merge of its triangles into convex polygons (two convex pieces whose hull has the area of both
are one convex piece; triangles of a mesh do not overlap). Parts of one face share its plane,
so light never goes from one to another.

Every part is stored in its face's plane coordinates: origin ``o`` (m), orthonormal in-plane
basis ``E`` (3 × 2, columns e₁, e₂ with e₁ × e₂ = n̂), unit normal n̂ and offset h = n̂·o (the
plane n̂·x = h), and its polygon counter-clockwise in (e₁, e₂) coordinates with the unit inward
normals of its edges (α·y + γ ≥ 0 inside, γ in m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.errors import InputError
from rcs_solver.beams_clip import clip, signed_area

#: Coplanarity and vertex-merge tolerance, relative to the mesh's bounding-box size.
PLANE_REL_TOL = 1e-9
#: Relative area tolerance of "the triangles tile their convex hull".
HULL_AREA_REL_TOL = 1e-9


@dataclass(frozen=True)
class PlanarParts:
    """Convex parts of a mesh's planar faces (see the module docstring); P parts."""

    normal: np.ndarray      # (P, 3) unit normals n̂ (winding of the face's first triangle)
    offset_m: np.ndarray    # (P,) h = n̂·o
    origin_m: np.ndarray    # (P, 3) plane origin o (the face's area centroid)
    basis: np.ndarray       # (P, 3, 2) in-plane orthonormal basis E
    face: np.ndarray        # (P,) index of the planar face each part belongs to
    polygons: tuple         # P arrays (K_p, 2): CCW vertices, m, plane coordinates
    edge_alpha: tuple       # P arrays (K_p, 2): unit inward edge normals
    edge_gamma: tuple       # P arrays (K_p,): α·y + γ ≥ 0 inside (m)
    size_m: float           # bounding-box size of the mesh (largest extent)
    n_faces: int            # planar faces (a face may have several convex parts)

    @property
    def n_parts(self) -> int:
        return len(self.polygons)


def _hull(points: np.ndarray, tol: float) -> np.ndarray:
    """Convex hull (CCW, collinear points dropped) of 2-D points: Andrew's monotone chain."""
    pts = np.unique(points, axis=0)
    if len(pts) < 3:
        return pts
    order = np.lexsort((pts[:, 1], pts[:, 0]))
    pts = pts[order]

    def half(seq):
        out: list[np.ndarray] = []
        for p in seq:
            while len(out) >= 2:
                a, b = out[-2], out[-1]
                if (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) <= tol:
                    out.pop()
                else:
                    break
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def polygon_area(poly: np.ndarray) -> float:
    """Signed area (m², > 0 counter-clockwise) of a 2-D polygon (shoelace)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _convex_parts(tris: list[np.ndarray], size: float) -> list[np.ndarray]:
    """Convex polygons whose union is the union of the (non-overlapping, CCW) triangles."""
    cross_tol = (PLANE_REL_TOL * size) ** 2
    total = sum(polygon_area(t) for t in tris)
    hull = _hull(np.concatenate(tris), cross_tol)
    if len(hull) >= 3 and abs(polygon_area(hull) - total) <= HULL_AREA_REL_TOL * total:
        return [hull]
    pieces = [(t, polygon_area(t)) for t in tris]
    merged = True
    while merged:
        merged = False
        out: list[tuple[np.ndarray, float]] = []
        for poly, area in pieces:
            for i, (other, other_area) in enumerate(out):
                h = _hull(np.concatenate([poly, other]), cross_tol)
                both = area + other_area
                if len(h) >= 3 and abs(polygon_area(h) - both) <= HULL_AREA_REL_TOL * both:
                    out[i] = (h, both)
                    merged = True
                    break
            else:
                out.append((poly, area))
        pieces = out
    return [p for p, _ in pieces]


def _components(n: int, pairs: np.ndarray) -> np.ndarray:
    """Connected-component label of each of ``n`` nodes joined by ``pairs`` (union-find)."""
    parent = np.arange(n)

    def find(i):
        root = i
        while parent[root] != root:
            root = parent[root]
        while parent[i] != root:
            parent[i], i = root, parent[i]
        return root

    for a, b in pairs:
        ra, rb = find(int(a)), find(int(b))
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    return np.array([find(i) for i in range(n)])


def edge_neighbours(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (a, b) of triangles of ``faces`` (vertex indices) that share an edge."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]),
                    axis=1)
    owner = np.tile(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, owner = edges[order], owner[order]
    same = np.all(edges[1:] == edges[:-1], axis=1)
    return owner[:-1][same], owner[1:][same]


def planar_parts(vertices_m: np.ndarray, faces: np.ndarray,
                 rel_tol: float = PLANE_REL_TOL) -> PlanarParts:
    """Group a mesh's triangles into planar faces and convex parts (module docstring).

    ``vertices_m`` (n, 3) float64 in m and ``faces`` (m, 3) as checked by
    :func:`rcs_solver.scene.check_mesh` (no zero-area triangles).
    """
    v = np.asarray(vertices_m, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    size = float(np.ptp(v, axis=0).max())
    tol = rel_tol * size
    # merge coincident vertices (an STL repeats them per triangle) on a grid of tol
    keys = np.round(v / tol).astype(np.int64)
    _, vid = np.unique(keys, axis=0, return_inverse=True)
    vid = vid.ravel()
    tri_ids = vid[f]
    # drop triangles repeated with the same three vertices (a doubled facet is one surface)
    _, first = np.unique(np.sort(tri_ids, axis=1), axis=0, return_index=True)
    first = np.sort(first)
    f, tri_ids = f[first], tri_ids[first]
    tri = v[f]
    cr = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cr, axis=1)
    n_t = cr / area2[:, None]
    h_t = np.einsum("ij,ij->i", n_t, tri[:, 0])
    # edge adjacency: triangles that share an edge and are coplanar
    a, b = edge_neighbours(tri_ids)
    # coplanar: every vertex of b within tol of a's plane (and the reverse)
    dist_b = np.abs(np.einsum("ij,ikj->ik", n_t[a], tri[b]) - h_t[a][:, None]).max(axis=1)
    dist_a = np.abs(np.einsum("ij,ikj->ik", n_t[b], tri[a]) - h_t[b][:, None]).max(axis=1)
    pairs = np.stack([a, b], axis=1)[(dist_a <= tol) & (dist_b <= tol)]
    labels = _components(len(f), pairs)

    normals, offsets, origins, bases, face_of, polys, alphas, gammas = ([] for _ in range(8))
    for face_index, label in enumerate(np.unique(labels)):
        members = np.flatnonzero(labels == label)
        ref = n_t[members[0]]
        signs = np.where(n_t[members] @ ref < 0, -1.0, 1.0)
        n = (n_t[members] * (signs * area2[members])[:, None]).sum(axis=0)
        n /= np.linalg.norm(n)
        cent = tri[members].mean(axis=1)
        o = (cent * area2[members, None]).sum(axis=0) / area2[members].sum()
        e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        basis = np.stack([e1, e2], axis=1)
        tris2 = []
        for t in tri[members]:
            y = (t - o) @ basis
            tris2.append(y if polygon_area(y) > 0 else y[::-1])
        for poly in _convex_parts(tris2, size):
            edge = np.roll(poly, -1, axis=0) - poly
            length = np.linalg.norm(edge, axis=1)
            alpha = np.stack([-edge[:, 1], edge[:, 0]], axis=1) / length[:, None]
            normals.append(n)
            offsets.append(float(n @ o))
            origins.append(o)
            bases.append(basis)
            face_of.append(face_index)
            polys.append(poly)
            alphas.append(alpha)
            gammas.append(-np.einsum("ij,ij->i", alpha, poly))
    return PlanarParts(np.array(normals), np.array(offsets), np.array(origins), np.array(bases),
                       np.array(face_of), tuple(polys), tuple(alphas), tuple(gammas), size,
                       int(max(face_of) + 1))


#: A part crosses another part's plane when its vertices lie on both sides of it by more than
#: this × the mesh size.
CROSSING_REL_TOL = 1e-6


def crossing_pairs(parts: PlanarParts) -> list[tuple[int, int]]:
    """(a, b) pairs where part b passes through the plane of part a (not one plane): vertices
    of b on both sides of it by more than :data:`CROSSING_REL_TOL` × size.

    Plates that meet along edges (every zero-thickness trihedral) only touch each other's
    planes. A crossing comes from coplanar faces merged across another plate, e.g. the boxes
    of a thick trihedral whose inner face merges with a neighbouring box's end cap. The beam
    tracer takes such targets since 2026-12-21: the wrong triple bounce once found on them
    (14.4 dBsm against 23.96) was the sign of the PO current on a part stored with the other
    normal (:meth:`rcs_solver.beams._Tracer.radiate`), not the crossing. A geometric fact
    for tests and diagnostics; :func:`part_refusal` refuses only coplanar overlaps."""
    tol = CROSSING_REL_TOL * parts.size_m
    out = []
    for b, poly in enumerate(parts.polygons):
        pts = parts.origin_m[b] + poly @ parts.basis[b].T
        dist = pts @ parts.normal.T - parts.offset_m[None, :]          # (K_b, P)
        lo, hi = dist.min(axis=0), dist.max(axis=0)
        for a in np.flatnonzero((lo < -tol) & (hi > tol)):
            if parts.face[a] != parts.face[b]:
                out.append((int(a), b))
    return out


#: Two coplanar parts overlap when their intersection (each edge moved inward by
#: :data:`CROSSING_REL_TOL` × size, so parts that only touch along an edge do not) is larger
#: than this × size².
OVERLAP_AREA_REL_TOL = 1e-9


def coplanar(parts: PlanarParts, depth_tol_m: float, parallel_tol: float = 1e-12) -> np.ndarray:
    """(P, P) bool: the parts' planes are parallel to ``parallel_tol`` (1 − |cos| of the
    normals, either sense) and within ``depth_tol_m`` of each other."""
    cos = parts.normal @ parts.normal.T
    sign = np.where(cos < 0, -1.0, 1.0)
    return (np.abs(cos) > 1.0 - parallel_tol) & \
        (np.abs(parts.offset_m[:, None] - sign * parts.offset_m[None, :]) <= depth_tol_m)


def coplanar_overlaps(parts: PlanarParts) -> list[tuple[int, int]]:
    """(a, b) pairs of parts of different faces in one plane whose areas overlap, as the
    coincident outer faces of boxes that interpenetrate do (a floor box's bottom and the wall
    boxes' bottoms at the same depth). The beam tracer would radiate that area twice (no part
    shadows a coplanar one), so :func:`part_refusal` refuses it; rays hit one triangle.
    One plane to :data:`CROSSING_REL_TOL` × size (an STL's float32 vertices), the overlap
    clipped by :func:`rcs_solver.beams_clip.clip`."""
    tol = CROSSING_REL_TOL * parts.size_m
    area_tol = OVERLAP_AREA_REL_TOL * parts.size_m ** 2
    out = []
    for a, b in zip(*np.nonzero(np.triu(coplanar(parts, tol), 1)), strict=True):
        if parts.face[a] == parts.face[b]:
            continue  # the convex parts of one face are disjoint by construction
        # part a's edge half-planes in b's plane coordinates: y_a = R y_b + t
        r = parts.basis[a].T @ parts.basis[b]
        t = parts.basis[a].T @ (parts.origin_m[b] - parts.origin_m[a])
        common = parts.polygons[b][None]
        for alpha, gamma in zip(parts.edge_alpha[a] @ r,
                                parts.edge_alpha[a] @ t + parts.edge_gamma[a] - tol,
                                strict=True):
            common, _ = clip(common, alpha[None], np.array([gamma]), area_tol)
            if len(common) == 0:
                break
        if len(common) and abs(signed_area(common)[0]) > area_tol:
            out.append((int(a), int(b)))
    return out


def part_refusal(parts: PlanarParts, max_parts: int) -> str | None:
    """Why the beam engine does not take ``parts`` (a sentence completing "beams ..."), or
    None where it does: more convex planar parts than ``max_parts``, or coplanar parts of
    different faces that overlap (:func:`coplanar_overlaps`)."""
    if parts.n_parts > max_parts:
        return (f"takes at most {max_parts} flat convex plate parts and this target has "
                f"{parts.n_parts} (in {parts.n_faces} planar faces): a free-form surface has "
                "one per triangle")
    overlaps = coplanar_overlaps(parts)
    if overlaps:
        return (f"cannot take coplanar faces that overlap ({len(overlaps)} pair(s), e.g. "
                "solids that interpenetrate: the overlap would radiate twice)")
    return None


def check_part_count(parts: PlanarParts, max_parts: int) -> None:
    """Refuse (:class:`InputError` naming ``--method``) a mesh the beam engine is not meant
    for (:func:`part_refusal`)."""
    reason = part_refusal(parts, max_parts)
    if reason is not None:
        raise InputError("--method", f"beams {reason}: use rays", parts.n_parts)


def part_labels(parts: PlanarParts, vertices_m: np.ndarray, faces: np.ndarray,
                labels: np.ndarray) -> np.ndarray | None:
    """(P,) int: the label (e.g. the layer stack, :mod:`geometry.coating`) of the triangles
    each part is made of, or None when some part holds triangles of different labels (the
    beams cannot give one part two coatings: such a target goes to the rays).

    A triangle is in a part when its centroid lies in the part's plane (within
    :data:`PLANE_REL_TOL` of the size) and inside its polygon (the same tolerance)."""
    tri = np.asarray(vertices_m, float)[np.asarray(faces)]
    centroid = tri.mean(axis=1)
    labels = np.asarray(labels)
    tol = PLANE_REL_TOL * parts.size_m * 10.0
    out = np.zeros(parts.n_parts, dtype=labels.dtype)
    for p in range(parts.n_parts):
        rel = centroid - parts.origin_m[p]
        near = np.abs(rel @ parts.normal[p]) <= tol
        y = rel[near] @ parts.basis[p]
        inside = np.all(y @ parts.edge_alpha[p].T + parts.edge_gamma[p] >= -tol, axis=1)
        found = np.unique(labels[near][inside])
        if len(found) > 1:
            return None
        out[p] = found[0] if len(found) else 0
    return out

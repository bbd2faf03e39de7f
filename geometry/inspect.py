"""Measure a target back from its mesh alone, so a user can confirm a model before solving it.

For a trihedral the inspection finds the three plates (the three largest planes that face one
another), their common apex, the three edges, and from those the leg lengths, the three dihedral
angles, the plate areas and the boresight. Nothing is read from the generator's parameters.

Thick plates (0.5–5 mm solids: STEP, or STL/PLY/OBJ whose bodies share the vertices of their
joints, butt-jointed, overlapping or running past a neighbour) are measured on their inner
(reflecting) faces: the wound normals point out of the material, so the inner faces are the
three planes that face one another and meet on all three, and each is clipped to the front of
the other two (:func:`reflecting_surface`), which drops the strips that run on behind a
neighbouring plate and every back, side and end face. The plates' shape (triangular or
square, :func:`plate_shape`) tells which trihedral the part is.

Definitions used (CONVENTIONS.md):
- dihedral angle between plates P and Q with lit-side unit normals n_P, n_Q:
  D = π − arccos(n_P · n_Q) (90° for a perfect corner); its error is D − 90°;
- leg: distance from the apex to the farthest mesh vertex on that edge line;
- boresight: the direction of e_x + e_y + e_z (unit edge vectors), i.e. the symmetry axis
  (1, 1, 1)/√3 of a perfect trihedral.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from geometry.errors import InputError
from geometry.frame import spherical_angles

#: Points within this fraction of the model size of a plane or line lie on it (float32 STL).
ON_PLANE_REL = 1e-6


@dataclass
class PlanePatch:
    """Coplanar triangles of a mesh: unit normal (as wound), offset n·x = d, area, centroid."""

    normal: np.ndarray
    offset_m: float
    area_m2: float
    centroid_m: np.ndarray
    face_ids: np.ndarray


def plane_patches(mesh: trimesh.Trimesh, angle_tol_rad: float = 1e-5) -> list[PlanePatch]:
    """Group the faces of a mesh by the oriented plane they lie in, largest area first.

    Tolerances (1e-5 rad, 1e-6 of the model size) absorb the float32 rounding of STL files;
    distinct plates of a reflector differ by tens of degrees or by a plate thickness.
    """
    if len(mesh.faces) == 0:
        raise InputError("mesh", "must contain at least one triangle", "an empty mesh")
    normals = mesh.face_normals
    areas = mesh.area_faces
    centers = mesh.triangles_center
    tris = mesh.triangles
    scale = float(np.ptp(mesh.vertices, axis=0).max()) or 1.0
    dist_tol = ON_PLANE_REL * scale
    cos_tol = math.cos(angle_tol_rad)
    patches: list[list[int]] = []
    keys: list[tuple[np.ndarray, float]] = []
    for fid in np.argsort(-areas):
        if areas[fid] <= 0:
            continue
        n = normals[fid]
        d = float(n @ centers[fid])
        for k, (nk, dk) in enumerate(keys):
            # same plane: same normal and offset; or, for small and sliver triangles whose
            # normals float32 rounding tilts (a posed fine grid), same side and all three
            # vertices on the plane to 10 × the rounding tolerance (distinct plates differ
            # by tens of degrees or by a plate thickness of ≥ 0.1 mm)
            if (float(n @ nk) > cos_tol and abs(d - dk) < dist_tol) or (
                    float(n @ nk) > 0.9
                    and float(np.abs(tris[fid] @ nk - dk).max()) < 10 * dist_tol):
                patches[k].append(int(fid))
                break
        else:
            keys.append((n, d))
            patches.append([int(fid)])
    # Split each plane into edge-connected pieces: a sliver of a solid that happens to lie in
    # a plate's plane, but does not touch the plate, is not part of the plate.
    label = np.full(len(mesh.faces), -1)
    for k, ids in enumerate(patches):
        label[ids] = k
    adj = mesh.face_adjacency
    same = adj[label[adj[:, 0]] == label[adj[:, 1]]] if len(adj) else np.zeros((0, 2), int)
    n_faces = len(mesh.faces)
    graph = coo_matrix((np.ones(len(same)), (same[:, 0], same[:, 1])), shape=(n_faces, n_faces))
    _, component = connected_components(graph, directed=False)
    out = []
    for ids, (n, d) in zip(patches, keys, strict=True):
        ids_arr = np.asarray(ids)
        for c in np.unique(component[ids_arr]):
            piece = ids_arr[component[ids_arr] == c]
            a = areas[piece]
            out.append(PlanePatch(n, d, float(a.sum()),
                                  (centers[piece] * a[:, None]).sum(0) / a.sum(), piece))
    out.sort(key=lambda p: -p.area_m2)
    return out


def _facing_each_other(patches: list[PlanePatch], margin_m: float) -> bool:
    """True when each patch has the others' centroids in front of it (a concave corner)."""
    for p in patches:
        for q in patches:
            if q is not p and float(p.normal @ q.centroid_m) - p.offset_m <= margin_m:
                return False
    return True


def _meet_on_the_plates(mesh: trimesh.Trimesh, patches: list[PlanePatch]) -> bool:
    """True when three planes meet at a point on all three patches (a reflector's apex; the
    back faces of separate thick plates meet at a point in the air instead). The point need
    not be a mesh vertex: bodies that overlap at the corner cross there."""
    n = np.array([p.normal for p in patches])
    if abs(np.linalg.det(n)) < 1e-9:
        return False
    apex = np.linalg.solve(n, np.array([p.offset_m for p in patches]))
    scale = float(np.ptp(mesh.vertices, axis=0).max())
    for p in patches:
        tris = mesh.vertices[mesh.faces[p.face_ids]]
        foot = trimesh.triangles.closest_point(tris, np.repeat(apex[None], len(tris), 0))
        if float(np.linalg.norm(foot - apex, axis=1).min()) > 10 * ON_PLANE_REL * scale:
            return False
    return True


def _lit_side(patches: list[PlanePatch]) -> list[PlanePatch]:
    """Orient open-surface patches so each faces the others (zero-thickness meshes)."""
    out = []
    for p in patches:
        others = np.mean([q.centroid_m for q in patches if q is not p], axis=0)
        s = 1.0 if float(p.normal @ others) - p.offset_m > 0 else -1.0
        out.append(PlanePatch(s * p.normal, s * p.offset_m, p.area_m2, p.centroid_m, p.face_ids))
    return out


def _best_corner(mesh: trimesh.Trimesh, patches: list[PlanePatch], n_plates: int,
                 as_wound: bool) -> list[PlanePatch] | None:
    """The largest-area ``n_plates`` patches that face one another (three: and whose planes
    meet on all three, the apex), normals as wound or turned toward the others."""
    scale = float(np.ptp(mesh.vertices, axis=0).max())
    best, best_area = None, -1.0
    for combo in itertools.combinations(patches, n_plates):
        combo = list(combo) if as_wound else _lit_side(list(combo))
        area = sum(p.area_m2 for p in combo)
        if area > best_area and _facing_each_other(combo, 1e-6 * scale) and (
                n_plates != 3 or _meet_on_the_plates(mesh, combo)):
            best, best_area = combo, area
    return best


def find_corner_plates(mesh: trimesh.Trimesh, n_plates: int, candidates: int = 16
                       ) -> list[PlanePatch]:
    """The ``n_plates`` largest planes of the mesh that form a concave (reflecting) corner.

    The wound normals are tried first: a solid (thick plates, one or several closed bodies,
    from STEP, or from STL/PLY/OBJ where the bodies share the vertices of their joints and the
    mesh is no longer watertight) has them out of the material, so the inner faces of a thick
    reflector face one another while its outer and back faces do not. Only when no such set
    exists (an open surface wound either way) are the normals turned toward the other plates.
    Three plates must also meet at a point that lies on all three (the apex).
    """
    patches = plane_patches(mesh)[:candidates]
    if len(patches) < n_plates:
        raise InputError("mesh", f"must have at least {n_plates} planar plates to inspect as "
                         "this target", f"{len(patches)} plane(s)")
    best = _best_corner(mesh, patches, n_plates, as_wound=True)
    if best is None and not mesh.is_watertight:
        best = _best_corner(mesh, patches, n_plates, as_wound=False)
    if best is None:
        raise InputError("mesh", f"must contain {n_plates} plates that face one another "
                         "(a corner reflector)", "no such set of planes")
    return best


def reflecting_surface(mesh: trimesh.Trimesh, plates: list[PlanePatch]) -> trimesh.Trimesh:
    """The reflector's inside alone: each corner plate's faces clipped to the front of the
    other plates' planes, as one open surface wound toward the lit side.

    For zero-thickness meshes nothing is cut. For thick plates this drops what no ray from the
    open side can reach: the strip of an inner face that runs on behind a neighbouring plate
    (overlapping or butt-jointed bodies, or a box longer by the thickness), and every back,
    side and end face. Legs, dihedral angles and seams are then measured as on the STEP's
    inner faces (float rounding ~1e-6 of the model size).
    """
    scale = float(np.ptp(mesh.vertices, axis=0).max()) or 1.0
    tol = ON_PLANE_REL * scale
    triangles = []
    for p in plates:
        tris = mesh.vertices[mesh.faces[p.face_ids]]
        if float(np.mean(mesh.face_normals[p.face_ids] @ p.normal)) < 0:
            tris = tris[:, ::-1]
        for q in plates:
            if q is not p:
                tris = _clip_triangles(tris, q.normal, q.offset_m, tol)
        if len(tris) == 0:
            raise InputError("mesh", "must have every plate in front of the others "
                             "(a corner reflector)", "a plate lies behind another")
        triangles.append(tris)
    tris = np.concatenate(triangles)
    surface = trimesh.Trimesh(tris.reshape(-1, 3), np.arange(3 * len(tris)).reshape(-1, 3),
                              process=False)
    surface.merge_vertices(digits_vertex=12)
    return surface


def _clip_triangles(tris: np.ndarray, normal: np.ndarray, offset: float, tol: float
                    ) -> np.ndarray:
    """The parts of triangles ``tris`` (n, 3, 3) with n·x ≥ offset (Sutherland–Hodgman on
    each triangle, the kept polygon fanned), winding kept; vertices within ``tol`` of the
    plane count as on it (kept as they are)."""
    dist = tris @ normal - offset
    inside = dist >= -tol
    keep = inside.all(axis=1)
    out = [tris[keep]]
    for tri, d, ins in zip(tris[~keep], dist[~keep], inside[~keep], strict=True):
        poly = []
        for k in range(3):
            a, b, da, db = tri[k], tri[(k + 1) % 3], d[k], d[(k + 1) % 3]
            if ins[k]:
                poly.append(a)
            if ins[k] != ins[(k + 1) % 3]:
                t = min(1.0, max(0.0, da / (da - db)))
                poly.append(a + (b - a) * t)
        out += [np.array([poly[0], poly[i], poly[i + 1]])[None] for i in range(1, len(poly) - 1)]
    tris = np.concatenate(out)
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]),
                                axis=1)
    return tris[area > 0]


def _on_line_projections(mesh: trimesh.Trimesh, apex: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Positions along unit ``e`` (from ``apex``) of the mesh vertices that lie on that line."""
    rel = mesh.vertices - apex
    along = rel @ e
    off = np.linalg.norm(rel - np.outer(along, e), axis=1)
    scale = float(np.ptp(mesh.vertices, axis=0).max())
    return along[off < ON_PLANE_REL * scale]


def _edge_extent(mesh: trimesh.Trimesh, apex: np.ndarray, e: np.ndarray) -> float:
    """Farthest distance along unit ``e`` from ``apex`` of mesh vertices on that line."""
    return float(_on_line_projections(mesh, apex, e).max())


def smooth_patches(mesh: trimesh.Trimesh, max_bend_rad: float = math.radians(20.0)
                   ) -> list[PlanePatch]:
    """Plates that are not exactly planar (bowed, rough, out of flat): the edge-connected
    regions of faces whose neighbours bend by less than ``max_bend_rad``, each with its
    least-squares (area-weighted) best-fit plane, largest area first. Folds of a reflector
    bend by about 90°, so they separate the plates."""
    if len(mesh.faces) == 0:
        raise InputError("mesh", "must contain at least one triangle", "an empty mesh")
    adj = mesh.face_adjacency
    keep = adj[mesh.face_adjacency_angles < max_bend_rad] if len(adj) else np.zeros((0, 2), int)
    n_faces = len(mesh.faces)
    graph = coo_matrix((np.ones(len(keep)), (keep[:, 0], keep[:, 1])), shape=(n_faces, n_faces))
    _, component = connected_components(graph, directed=False)
    areas = mesh.area_faces
    centers = mesh.triangles_center
    normals = mesh.face_normals
    out = []
    for c in np.unique(component):
        ids = np.flatnonzero(component == c)
        a = areas[ids]
        if a.sum() <= 0:
            continue
        centroid = (centers[ids] * a[:, None]).sum(0) / a.sum()
        mean_n = (normals[ids] * a[:, None]).sum(0)
        if len(ids) >= 3:
            pts = mesh.vertices[np.unique(mesh.faces[ids])]
            _, _, vt = np.linalg.svd(pts - pts.mean(0), full_matrices=False)
            nrm = vt[2]
            centroid_fit = pts.mean(0)
        else:
            nrm, centroid_fit = mean_n, centroid
        nrm = nrm / np.linalg.norm(nrm)
        if nrm @ mean_n < 0:
            nrm = -nrm
        out.append(PlanePatch(nrm, float(nrm @ centroid_fit), float(a.sum()), centroid, ids))
    out.sort(key=lambda p: -p.area_m2)
    return out


def _largest_regions_planar(mesh: trimesh.Trimesh, count: int = 3) -> bool:
    """Whether the ``count`` largest smooth regions are planes (to the float32-STL tolerance):
    then the exact planar inspection applies, else the best-fit one."""
    scale = float(np.ptp(mesh.vertices, axis=0).max()) or 1.0
    for p in smooth_patches(mesh)[:count]:
        pts = mesh.vertices[np.unique(mesh.faces[p.face_ids])]
        if np.abs(pts @ p.normal - p.offset_m).max() > 10 * ON_PLANE_REL * scale:
            return False
    return True


def find_corner_plates_fitted(mesh: trimesh.Trimesh, n_plates: int = 3, candidates: int = 12
                              ) -> list[PlanePatch]:
    """The corner's plates when they are not planar: the largest smooth regions that face one
    another (best-fit planes), see :func:`smooth_patches`."""
    patches = smooth_patches(mesh)[:candidates]
    if len(patches) < n_plates:
        raise InputError("mesh", f"must have at least {n_plates} plates to inspect as this "
                         "target", f"{len(patches)} smooth region(s)")
    scale = float(np.ptp(mesh.vertices, axis=0).max())
    best = None
    # wound normals first (thick bowed plates: the inner faces; the back faces face away),
    # then turned toward one another (an open surface wound either way)
    for as_wound in (True, False):
        best_area = -1.0
        for combo in itertools.combinations(patches, n_plates):
            combo = list(combo) if as_wound else _lit_side(list(combo))
            area = sum(p.area_m2 for p in combo)
            if area > best_area and _facing_each_other(combo, 1e-3 * scale):
                best, best_area = combo, area
        if best is not None:
            break
    if best is None:
        raise InputError("mesh", f"must contain {n_plates} plates that face one another "
                         "(a corner reflector)", "no such set of surfaces")
    return best


def inspect_trihedral(mesh: trimesh.Trimesh, plates: list[PlanePatch] | None = None) -> dict:
    """Legs, dihedral angles and errors, plate areas and boresight of a trihedral mesh.

    Returns SI values: ``legs_m`` (x, y, z), ``dihedral_angles_rad`` and
    ``dihedral_errors_rad`` ordered (xy_yz, yz_zx, zx_xy), ``plate_areas_m2`` (xy, yz, zx),
    ``boresight_rad`` (θ, φ), ``apex_m`` and ``edges`` (unit rows e_x, e_y, e_z), and the plate
    defects of :func:`plate_defects` (``flatness_m``, ``roughness_rq_m``, ``seam_gap_m``).

    Exactly planar plates are found as planes (:func:`find_corner_plates`); when there are none
    (bowed, rough or warped plates) the plates are the smooth regions of the mesh with their
    best-fit planes (:func:`find_corner_plates_fitted`, ISO 1101 datum planes): the apex is then
    the planes' common point, the legs the farthest extent of the plates along each edge, and the
    dihedral angles those between best-fit planes.
    """
    fitted = plates is not None
    if plates is None:
        plates = find_corner_plates(mesh, 3)
    n = np.array([p.normal for p in plates])
    d = np.array([p.offset_m for p in plates])
    apex = np.linalg.solve(n, d)
    # The edge shared by plates i and j runs along ±(n_i × n_j), toward the mesh vertex that
    # ends it (the tip of the leg).
    edges = {}
    for i, j in ((0, 1), (1, 2), (2, 0)):
        e = np.cross(n[i], n[j])
        e /= np.linalg.norm(e)
        along = _plate_projections(mesh, apex, e, plates[i], plates[j]) if fitted else \
            _on_line_projections(mesh, apex, e)
        if len(along) == 0:
            raise InputError("mesh", "must have its plates meet along edges ending at mesh "
                             "vertices (a corner reflector)", "no vertex on a plate joint")
        if along[np.argmax(np.abs(along))] < 0:
            e = -e
        edges[(i, j)] = e
    # Name the edges x, y, z: the right-handed cyclic order closest to the frame's axes.
    e_list = [edges[(0, 1)], edges[(1, 2)], edges[(2, 0)]]
    if float(np.cross(e_list[0], e_list[1]) @ e_list[2]) < 0:
        e_list = [e_list[0], e_list[2], e_list[1]]
    orders = [e_list[k:] + e_list[:k] for k in range(3)]
    ex, ey, ez = max(orders, key=lambda o: sum(float(o[k][k]) for k in range(3)))
    triad = {"x": ex, "y": ey, "z": ez}

    def plate_between(a: str, b: str) -> PlanePatch:
        return min(plates, key=lambda p: abs(float(p.normal @ triad[a]))
                   + abs(float(p.normal @ triad[b])))

    p_xy, p_yz, p_zx = plate_between("x", "y"), plate_between("y", "z"), plate_between("z", "x")

    def dihedral(p: PlanePatch, q: PlanePatch) -> float:
        return math.pi - math.acos(max(-1.0, min(1.0, float(p.normal @ q.normal))))

    angles = [dihedral(p_xy, p_yz), dihedral(p_yz, p_zx), dihedral(p_zx, p_xy)]
    pair = {"x": (p_zx, p_xy), "y": (p_xy, p_yz), "z": (p_yz, p_zx)}
    legs = [float(_plate_projections(mesh, apex, triad[k], *pair[k]).max()) if fitted
            else _edge_extent(mesh, apex, triad[k]) for k in "xyz"]
    bore = ex + ey + ez
    defects = plate_defects(mesh, [p_xy, p_yz, p_zx], apex, triad)
    return {
        **defects,
        "legs_m": legs,
        "dihedral_angles_rad": angles,
        "dihedral_errors_rad": [a - math.pi / 2 for a in angles],
        "plate_areas_m2": [p_xy.area_m2, p_yz.area_m2, p_zx.area_m2],
        "boresight_rad": list(spherical_angles(bore)),
        "apex_m": apex.tolist(),
        "edges": np.array([ex, ey, ez]).tolist(),
    }


def _plate_projections(mesh, apex, e, p: PlanePatch, q: PlanePatch) -> np.ndarray:
    """Positions along unit ``e`` (from ``apex``) of the vertices of plates ``p`` and ``q``."""
    ids = np.unique(mesh.faces[np.concatenate([p.face_ids, q.face_ids])])
    return (mesh.vertices[ids] - apex) @ e


def _vertex_weights(mesh: trimesh.Trimesh, face_ids: np.ndarray):
    """The vertices of some faces and their area weights (a third of each adjacent face)."""
    faces = mesh.faces[face_ids]
    ids, inv = np.unique(faces, return_inverse=True)
    w = np.zeros(len(ids))
    np.add.at(w, inv.reshape(faces.shape), np.repeat(mesh.area_faces[face_ids][:, None] / 3.0,
                                                     3, axis=1))
    return mesh.vertices[ids], w


#: Degree of the smooth surface fitted to a plate before its roughness is taken: bow
#: (27 H b₀b₁b₂, cubic) and the flatness modes (b₁b₂ × quadratic, quartic) are absorbed.
SMOOTH_FIT_DEGREE = 4


def _metal_distance(mesh: trimesh.Trimesh, p: PlanePatch, q: PlanePatch, count: int = 64
                    ) -> float:
    """Smallest distance from plate ``p``'s metal next to ``q`` to ``q``'s surface (m): the
    ``count`` vertices of p closest to q's best-fit plane, against q's triangles. Two plates that
    each stop G short of a fold of dihedral angle D are 2 G sin(D/2) apart."""
    pts = mesh.vertices[np.unique(mesh.faces[p.face_ids])]
    dist = np.abs(pts @ q.normal - q.offset_m)
    near = pts[np.argsort(dist)[:count]]
    from scipy.spatial import cKDTree

    tris = mesh.vertices[mesh.faces[q.face_ids]]  # (m, 3, 3)
    centers = tris.mean(axis=1)
    reach = float(np.linalg.norm(tris - centers[:, None], axis=2).max())
    d_center, _ = cKDTree(centers).query(near)
    best = math.inf
    tree = cKDTree(centers)
    for point, dc in zip(near, d_center, strict=True):
        cand = tree.query_ball_point(point, dc + 2.0 * reach)
        if not cand:
            continue
        foot = trimesh.triangles.closest_point(tris[cand], np.repeat(point[None], len(cand), 0))
        best = min(best, float(np.linalg.norm(foot - point, axis=1).min()))
    return best


def plate_defects(mesh: trimesh.Trimesh, plates: list[PlanePatch], apex: np.ndarray,
                  triad: dict) -> dict:
    """Flatness, roughness and seam gaps measured on the plates xy, yz, zx of a trihedral (SI).

    - ``flatness_m`` per plate: peak to valley of its vertices about its least-squares
      (area-weighted) best-fit plane — the width of the ISO 1101 tolerance zone about that
      plane (≥ the minimum-zone width);
    - ``roughness_rq_m`` per plate: the area-weighted rms of the heights about a smooth
      polynomial surface of degree :data:`SMOOTH_FIT_DEGREE` fitted in the plate's plane (form
      and waviness removed, as a profile filter does);
    - ``seam_gap_m`` per fold line (along e_x, e_y, e_z): how far each plate stops short of the
      fold, G = d / (2 sin(D/2)) from the smallest metal-to-metal distance d across the fold
      (mean of both ways, :func:`_metal_distance`) and the dihedral angle D; 0 for plates that
      meet.
    """
    flat, rough, frames = [], [], []
    for p in plates:
        pts, w = _vertex_weights(mesh, p.face_ids)
        c = (pts * w[:, None]).sum(0) / w.sum()
        cov = ((pts - c) * w[:, None]).T @ (pts - c)
        _, vecs = np.linalg.eigh(cov)
        nrm = vecs[:, 0]
        h = (pts - c) @ nrm
        flat.append(float(h.max() - h.min()))
        e1, e2 = vecs[:, 2], vecs[:, 1]
        u, v = (pts - c) @ e1, (pts - c) @ e2
        size = max(float(np.ptp(u)), float(np.ptp(v)), 1e-12)
        u, v = u / size, v / size
        cols = [u ** i * v ** j for i in range(SMOOTH_FIT_DEGREE + 1)
                for j in range(SMOOTH_FIT_DEGREE + 1 - i)]
        a = np.stack(cols, axis=1)
        sw = np.sqrt(w)
        if len(pts) > 2 * a.shape[1]:
            coef = np.linalg.lstsq(a * sw[:, None], h * sw, rcond=None)[0]
            res = h - a @ coef
            rough.append(float(math.sqrt((w * res ** 2).sum() / w.sum())))
        else:
            rough.append(0.0)
        frames.append((pts, nrm))
    names = {"x": (2, 0), "y": (0, 1), "z": (1, 2)}  # plates (zx, xy), (xy, yz), (yz, zx)
    seams = []
    for k in "xyz":
        i, j = names[k]
        cos = abs(float(plates[i].normal @ plates[j].normal))
        chord = 2.0 * math.sin(0.5 * (math.pi - math.acos(min(1.0, cos))))
        seams.append(0.5 * (_metal_distance(mesh, plates[i], plates[j])
                            + _metal_distance(mesh, plates[j], plates[i])) / chord)
    return {"flatness_m": flat, "roughness_rq_m": rough, "seam_gap_m": seams}


def inspect_dihedral(mesh: trimesh.Trimesh) -> dict:
    """Fold angle, fold length, plate areas and boresight of a dihedral mesh (SI units)."""
    p, q = find_corner_plates(mesh, 2)
    fold = math.pi - math.acos(max(-1.0, min(1.0, float(p.normal @ q.normal))))
    e = np.cross(p.normal, q.normal)
    e /= np.linalg.norm(e)
    along = mesh.vertices @ e
    bisector = p.normal + q.normal
    return {
        "fold_angle_rad": fold,
        "fold_length_m": float(np.ptp(along)),
        "plate_areas_m2": [p.area_m2, q.area_m2],
        "boresight_rad": list(spherical_angles(bisector)),
    }


def inspect_plate(mesh: trimesh.Trimesh) -> dict:
    """Area and normal (as boresight) of the largest plane of a plate mesh."""
    p = plane_patches(mesh)[0]
    return {"plate_areas_m2": [p.area_m2], "boresight_rad": list(spherical_angles(p.normal))}


def inspect_sphere(mesh: trimesh.Trimesh) -> dict:
    """Centre and mean, min and max vertex radius of a sphere mesh."""
    center = mesh.vertices.mean(axis=0)
    r = np.linalg.norm(mesh.vertices - center, axis=1)
    return {"center_m": center.tolist(), "radius_m": float(r.mean()),
            "radius_range_m": [float(r.min()), float(r.max())]}


def summary(mesh: trimesh.Trimesh) -> dict:
    """Target-independent facts: counts, area, bounds, watertightness."""
    return {
        "n_vertices": int(len(mesh.vertices)),
        "n_faces": int(len(mesh.faces)),
        "surface_area_m2": float(mesh.area),
        "bounds_m": mesh.bounds.tolist(),
        "watertight": bool(mesh.is_watertight),
    }


INSPECTORS = {
    "trihedral": inspect_trihedral,
    "square-trihedral": inspect_trihedral,
    "dihedral": inspect_dihedral,
    "plate": inspect_plate,
    "sphere": inspect_sphere,
}


#: Plate area over the parallelogram of its two legs: ½ for a triangular plate, 1 for a square
#: one. A plate is read as one or the other within this band of that ratio (seam gaps, bows and
#: cut corners move it by a few per cent); outside, its shape is ambiguous.
SHAPE_RATIO_BAND = {"trihedral": (0.42, 0.58), "square-trihedral": (0.85, 1.1)}


def plate_shape(result: dict) -> dict:
    """Which trihedral the plates' shapes say: ``{"kind": "trihedral" | "square-trihedral" |
    None (ambiguous), "area_ratios": [...]}``, each ratio the plate's area over |e_a × e_b| l_a
    l_b (the parallelogram of its two legs), plates (xy, yz, zx)."""
    e = np.asarray(result["edges"], float)
    legs = dict(zip("xyz", result["legs_m"], strict=True))
    axes = dict(zip("xyz", e, strict=True))
    ratios = []
    for (a, b), area in zip((("x", "y"), ("y", "z"), ("z", "x")), result["plate_areas_m2"],
                            strict=True):
        par = float(np.linalg.norm(np.cross(axes[a], axes[b]))) * legs[a] * legs[b]
        ratios.append(float(area / par) if par > 0 else math.nan)
    kind = next((k for k, (lo, hi) in SHAPE_RATIO_BAND.items()
                 if all(lo <= r <= hi for r in ratios)), None)
    return {"kind": kind, "area_ratios": ratios}


def inspect_mesh(mesh: trimesh.Trimesh, kind: str = "trihedral") -> dict:
    """Inspection of ``mesh`` as a target of ``kind``, plus :func:`summary` (SI units)."""
    if kind not in INSPECTORS:
        raise InputError("--target", f"must be one of {', '.join(INSPECTORS)}", kind)
    if INSPECTORS[kind] is inspect_trihedral:
        fitted = None
        if not _largest_regions_planar(mesh):
            fitted = find_corner_plates_fitted(mesh, 3)
        try:
            if fitted is None:
                # exact planes: measure on the inner (reflecting) faces alone, clipped where
                # thick plates run on behind their neighbours
                result = inspect_trihedral(
                    reflecting_surface(mesh, find_corner_plates(mesh, 3)))
            else:
                result = inspect_trihedral(mesh, fitted)
        except InputError:
            if fitted is not None:
                raise
            result = inspect_trihedral(mesh, find_corner_plates_fitted(mesh, 3))
        return {"target": kind, **summary(mesh), **result,
                "plate_shape": plate_shape(result)}
    return {"target": kind, **summary(mesh), **INSPECTORS[kind](mesh)}


def to_report_units(result: dict) -> dict:
    """The same inspection with angles in degrees (for the command line and reports)."""
    out = {}
    scale = {"flatness_m": ("flatness_mm", 1e3), "roughness_rq_m": ("roughness_rq_um", 1e6),
             "seam_gap_m": ("seam_gap_mm", 1e3)}
    for key, value in result.items():
        if key in scale:
            new, f = scale[key]
            out[new] = [v * f for v in value]
            if key == "roughness_rq_m":
                out["roughness_ra_um"] = [v * f * math.sqrt(2.0 / math.pi) for v in value]
        elif key.endswith("_rad"):
            new = key[: -len("_rad")] + "_deg"
            if key == "boresight_rad":
                out["boresight"] = {"theta_deg": math.degrees(value[0]),
                                    "phi_deg": math.degrees(value[1])}
            elif isinstance(value, list):
                out[new] = [math.degrees(v) for v in value]
            else:
                out[new] = math.degrees(value)
        else:
            out[key] = value
    return out

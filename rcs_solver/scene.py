"""Turn a triangle mesh (metres, reflector frame) into a Mitsuba 3 scene for the SBR tracer.

The surfaces are zero-thickness, two-sided perfect electric conductors: each triangle reflects on
whichever side a ray arrives (the tracer flips the face normal toward the incoming ray). A solid
(thick) target is simply a closed mesh whose outer faces are the ones rays reach.

Precision: Embree and OptiX intersect in float32. The scene is therefore built in *centred*
coordinates ``x_scene = x - c`` with ``c`` the centre of the target's bounding sphere, computed in
float64, so that absolute coordinates stay as small as the target (|x_scene| <= radius). The
phase reference, the origin of the reflector frame, is restored in float64 by the solver
(a factor exp(2jk r̂·c) per direction and frequency, see :mod:`rcs_solver.radiation`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from geometry.errors import InputError

if TYPE_CHECKING:
    import trimesh

#: Largest number of vertices projected per direction to size the ray grid; bigger meshes use
#: the vertices of their convex hull (the projection of the hull bounds the target's shadow).
#: This saves time only: the planning memory is bounded whatever the count, since the
#: projections are formed in blocks (:data:`rcs_solver.grid.PLAN_BLOCK_ELEMENTS`).
MAX_PROJECTION_POINTS = 4096


@dataclass(frozen=True)
class MeshArrays:
    """A triangle mesh as bare numpy arrays: ``vertices`` (n, 3) float64 in m, ``faces``
    (m, 3) int64. What the solver needs of a mesh; the command line builds generated targets
    this way (:func:`geometry.fast_mesh.plate_arrays`) so that a solve does not import trimesh.
    """

    vertices: np.ndarray
    faces: np.ndarray


@dataclass
class TargetScene:
    """A Mitsuba scene of the target plus the float64 facts the solver needs.

    Attributes
    ----------
    scene: the ``mitsuba.Scene`` (one mesh, vertices in centred coordinates, float32).
    center_m: bounding-sphere centre ``c`` in the reflector frame, float64 (3,).
    radius_m: bounding-sphere radius (m).
    normals: per-triangle unit normals as a Mitsuba ``Vector3f`` (centred frame = same axes).
    projection_points_m: (n, 3) float64 points in centred coordinates whose projection onto any
        plane covers the target's projection (all vertices, or the convex hull's vertices).
    offset_m: distance by which a reflected or shadow ray starts off the surface (m), a few
        hundred float32 ulps of the target size: avoids self-intersection, far below λ/100.
    n_faces: number of non-degenerate triangles.
    triangles: for a small scene on the CPU, its :class:`rcs_solver.casts.TriangleList` (the
        tracer's casts test every triangle instead of calling Embree); None: Mitsuba's casts.
    """

    scene: object
    center_m: np.ndarray
    radius_m: float
    normals: object
    projection_points_m: np.ndarray
    offset_m: float
    n_faces: int
    triangles: object = None


def check_mesh(mesh: trimesh.Trimesh, parameter: str = "--mesh") -> tuple[np.ndarray, np.ndarray]:
    """Validate a mesh for the solver and return its non-degenerate (vertices_m, faces)
    (:func:`check_mesh_kept` without the mask)."""
    vertices, faces, _ = check_mesh_kept(mesh, parameter)
    return vertices, faces


def check_mesh_kept(mesh, parameter: str = "--mesh") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate a mesh for the solver: its non-degenerate (vertices_m, faces) and the bool mask
    of the mesh's triangles kept (a coating's per-triangle stacks follow it).

    Refused with :class:`InputError`: no triangles, non-finite vertices, face indices that
    point at no vertex, or only zero-area triangles. Zero-area triangles are dropped.

    Open meshes (plates, a trihedral's three faces) and non-manifold ones (an edge shared by
    three or more triangles, as where three plate slabs meet in an STL whose vertices were
    merged) are accepted: the tracer treats every triangle as two-sided and reflects a ray on
    the side it arrives (:mod:`rcs_solver.tracer`), and the PO current is taken on that lit
    side, so no edge topology is needed. The size limits (microscopic, kilometric) are checked
    where the mesh is read, :func:`geometry.io.check_size`.
    """
    vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64)
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
    if faces.ndim != 2 or len(faces) == 0 or vertices.ndim != 2 or len(vertices) < 3:
        raise InputError(parameter, "must contain at least one triangle", "an empty mesh")
    if not np.isfinite(vertices).all():
        raise InputError(parameter, "must have finite vertex coordinates", "NaN or inf")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError(parameter, "face indices must refer to existing vertices",
                         f"index {int(faces.max())} of {len(vertices)} vertices")
    tri = vertices[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    scale = float(np.ptp(vertices, axis=0).max())
    keep = area2 > (1e-12 * scale) ** 2
    if not keep.any():
        raise InputError(parameter, "must contain triangles of non-zero area",
                         "only degenerate triangles")
    return vertices, faces[keep], keep


def bounding_sphere(vertices_m: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (bounding-box centre) and radius enclosing all vertices, float64."""
    lo, hi = vertices_m.min(axis=0), vertices_m.max(axis=0)
    center = 0.5 * (lo + hi)
    radius = float(np.linalg.norm(vertices_m - center, axis=1).max())
    return center, max(radius, 1e-9)


def projection_points(centred: np.ndarray) -> np.ndarray:
    """Points whose projection on any plane covers the mesh's: the vertices, or for big meshes
    the convex hull's vertices (the same extent along every axis, fewer points)."""
    if len(centred) <= MAX_PROJECTION_POINTS:
        return centred
    try:
        from scipy.spatial import ConvexHull

        hull = ConvexHull(centred)
        return centred[hull.vertices]
    except Exception:  # flat or degenerate point sets: fall back to all vertices
        return centred


def build_scene(mesh: trimesh.Trimesh, parameter: str = "--mesh") -> TargetScene:
    """Build the Mitsuba scene of ``mesh`` (vertices in metres) for the current variant.

    Call :func:`rcs_solver.variant.select_variant` first; the scene belongs to that variant.
    """
    import drjit as dr
    import mitsuba as mi

    vertices, faces = check_mesh(mesh, parameter)
    center, radius = bounding_sphere(vertices)
    centred = vertices - center
    tri = centred[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)

    mi_mesh = mi.Mesh("target", vertex_count=len(centred), face_count=len(faces),
                      has_vertex_normals=False, has_vertex_texcoords=False)
    params = mi.traverse(mi_mesh)
    params["vertex_positions"] = mi.Float(centred.astype(np.float32).ravel())
    params["faces"] = mi.UInt32(faces.astype(np.uint32).ravel())
    params.update()
    scene = mi.load_dict({"type": "scene", "target": mi_mesh})

    from rcs_solver.casts import small_scene_triangles
    from rcs_solver.variant import is_cuda

    n32 = normals.astype(np.float32)
    normals_dr = mi.Vector3f(mi.Float(n32[:, 0]), mi.Float(n32[:, 1]), mi.Float(n32[:, 2]))
    dr.eval(normals_dr)
    return TargetScene(
        scene=scene,
        center_m=center,
        radius_m=radius,
        normals=normals_dr,
        projection_points_m=projection_points(centred),
        offset_m=max(1e-5 * radius, 1e-9),
        n_faces=int(len(faces)),
        triangles=small_scene_triangles(centred.astype(np.float32), faces,
                                        cuda=is_cuda(mi.variant() or "")),
    )


class SceneCache:
    """The scenes of recent targets, so that many requests in one process build each once.

    Keys are whatever identifies a mesh to the caller (a target's parameters, a file's path,
    unit, size and modification time) and are combined with the Mitsuba variant the scene
    belongs to. Holds at most ``max_entries`` scenes (least recently used dropped first).
    """

    def __init__(self, max_entries: int = 8):
        self.max_entries = int(max_entries)
        self._entries: dict = {}

    def get(self, key, variant: str, build):
        """The cached value for ``(key, variant)``, else ``build()`` stored and returned."""
        full = (key, variant)
        if full in self._entries:
            value = self._entries.pop(full)
        else:
            value = build()
            while len(self._entries) >= self.max_entries:
                self._entries.pop(next(iter(self._entries)))
        self._entries[full] = value
        return value

    def __len__(self) -> int:
        return len(self._entries)

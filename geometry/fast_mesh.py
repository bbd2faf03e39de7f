"""Zero-thickness meshes straight from the plate polygons, with numpy and trimesh only.

This is the fast path that Monte Carlo campaigns use to build thousands of reflectors: no
CadQuery, microseconds per reflector. ``tests/test_geometry_cad.py`` checks that it gives the
same vertices as the CadQuery path to 1e-9 m.

Every mesh has its vertices in metres, the triangles of each plate wound so that their normals
point to the lit side (the reflector's inside), and plates that meet share their edge vertices.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from geometry.targets import Dihedral, FlatPlate, Plate, Sphere, Target, Trihedral

if TYPE_CHECKING:
    import trimesh


def plate_arrays(plates: list[Plate]) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulate convex plate polygons: ``(vertices_m (n, 3) float64, faces (m, 3) int64)``.

    Vertices that are bitwise equal (the shared tips of neighbouring plates are the very same
    float64 numbers) become one vertex, so neighbouring plates share their common edge. numpy
    only: the solver's command line uses these arrays without importing trimesh.
    """
    index: dict[bytes, int] = {}
    vertices: list[np.ndarray] = []
    faces: list[tuple[int, int, int]] = []

    def vid(p: np.ndarray) -> int:
        p = np.asarray(p, dtype=float) + 0.0  # folds -0.0 into 0.0
        key = p.tobytes()
        if key not in index:
            index[key] = len(vertices)
            vertices.append(p)
        return index[key]

    for plate in plates:
        ids = [vid(p) for p in plate.vertices_m]
        for k in range(1, len(ids) - 1):
            faces.append((ids[0], ids[k], ids[k + 1]))
    return np.array(vertices), np.array(faces, dtype=np.int64)


def mesh_from_plates(plates: list[Plate]) -> trimesh.Trimesh:
    """The trimesh of :func:`plate_arrays` (same vertices and faces, unprocessed)."""
    import trimesh

    return trimesh.Trimesh(*plate_arrays(plates), process=False)


#: Triangles of a triangular :func:`trihedral_mesh` (one per plate; the campaigns' topology).
TRIHEDRAL_TRIANGLES = 3


def trihedral_mesh(
    legs_m=(0.1, 0.1, 0.1),
    dihedral_errors_rad=(0.0, 0.0, 0.0),
    pose_rad=(0.0, 0.0, 0.0),
    square: bool = False,
) -> trimesh.Trimesh:
    """Zero-thickness triangular (or square) trihedral; see :class:`geometry.targets.Trihedral`."""
    return mesh_from_plates(Trihedral(legs_m, dihedral_errors_rad, 0.0, pose_rad, square).plates())


def plate_mesh(size_m=(0.1, 0.1), pose_rad=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """Zero-thickness rectangular plate in the xy plane, centred, lit side +z (two triangles)."""
    return mesh_from_plates(FlatPlate(size_m, 0.0, pose_rad).plates())


def dihedral_mesh(size_m=(0.1, 0.1), fold_rad: float = math.pi / 2,
                  pose_rad=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """Zero-thickness dihedral, fold along z; see :class:`geometry.targets.Dihedral`."""
    return mesh_from_plates(Dihedral(size_m, fold_rad, 0.0, pose_rad).plates())


def sphere_mesh(radius_m: float = 0.05, subdivisions: int = 5) -> trimesh.Trimesh:
    """Icosphere of ``radius_m``, outward normals; ``subdivisions`` 5 gives 20 480 faces."""
    import trimesh

    Sphere(radius_m)  # validates
    return trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius_m)


def fast_mesh(target: Target) -> trimesh.Trimesh:
    """The numpy-only mesh of a zero-thickness target (sphere: icosphere)."""
    if isinstance(target, Sphere):
        return sphere_mesh(target.radius_m)
    if target.thickness_m > 0:
        raise ValueError("fast_mesh builds zero-thickness targets only; use geometry.cad")
    return mesh_from_plates(target.plates())

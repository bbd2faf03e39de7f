"""Which layers lie on which triangles of a mesh: a target's coating (issue 24).

A :class:`Coating` holds a few layer stacks (:class:`geometry.materials.Layer` tuples, listed
from the air side down, on metal) and, for every triangle of the mesh it was made for, the
stack that triangle carries (0: bare metal). The solvers evaluate the stacks at their
frequencies (:meth:`Coating.resolved`) and reflect every hit on its triangle's stack
(:mod:`rcs_solver.layers`).

Plates are named as the targets name them (:mod:`geometry.targets`: a trihedral's ``xy``,
``yz``, ``zx``; a plate's and a dihedral's names likewise). A triangle belongs to a plate when
its centroid lies in the plate's plane (within :data:`PLANE_REL_TOL` of the target's size)
and its normal is parallel to the plate's: the lit faces of zero-thickness plates and of
solid slabs alike; a slab's back and rims stay bare metal.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from geometry.errors import InputError

#: Distance (relative to the mesh size) within which a triangle lies in a plate's plane.
PLANE_REL_TOL = 1e-6
#: |n̂_triangle · n̂_plate| above which a triangle is parallel to a plate.
PARALLEL_COS = 1.0 - 1e-9
#: Bowed, flatness-zone or rough plates (``loose``): a triangle belongs to the plate whose plane
#: is nearest to its centroid, within this share of the mesh size, and whose normal is within
#: LOOSE_ANGLE_DEG of its own (plate defects stay far below both: millimetres, degrees).
LOOSE_REL_TOL = 0.05
LOOSE_ANGLE_DEG = 30.0


@dataclass(frozen=True)
class Coating:
    """Layer stacks on the triangles of one mesh.

    ``stacks``: stack s ≥ 1 is ``stacks[s − 1]`` (a tuple of Layers from the air side down);
    ``face_stack``: (n_faces,) int, the stack of every triangle of the mesh (0 = bare metal);
    ``temperature_c``: temperature of the layers (°C); ``halfspace``: per stack, whether its
    last layer is a semi-infinite medium (a pool's water surface) rather than a layer on metal;
    ``spec``: the coating as the user wrote it (provenance).
    """

    stacks: tuple
    face_stack: np.ndarray
    temperature_c: float = 20.0
    halfspace: tuple = ()
    spec: str = ""
    plates: tuple | None = field(default=None)

    def resolved(self, freq_hz) -> list:
        """Every stack evaluated at ``freq_hz``: ``[(resolved_layers, halfspace), ...]`` as
        :class:`rcs_solver.layers.StackGammas` takes them (temperature ranges checked)."""
        from geometry.materials import resolve_layers

        half = tuple(self.halfspace) + (False,) * (len(self.stacks) - len(self.halfspace))
        return [(resolve_layers(layers, freq_hz, self.temperature_c), bool(h))
                for layers, h in zip(self.stacks, half, strict=True)]

    def kept(self, keep: np.ndarray) -> Coating:
        """The coating of the mesh reduced to the triangles ``keep`` (bool mask or indices),
        as :func:`rcs_solver.scene.check_mesh` drops degenerate ones."""
        return Coating(self.stacks, np.asarray(self.face_stack)[keep], self.temperature_c,
                       self.halfspace, self.spec, self.plates)

    @property
    def any(self) -> bool:
        return bool(np.any(np.asarray(self.face_stack) > 0))

    def attrs(self) -> dict:
        """Provenance attributes of a coated solve."""
        return {"coating": self.spec or "custom", "coating_plates":
                ",".join(self.plates) if self.plates else "all",
                "coating_temperature_c": float(self.temperature_c)}


def triangle_planes(vertices_m: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (m, 3) and centroids (m, 3) of the triangles."""
    tri = np.asarray(vertices_m, float)[np.asarray(faces)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(norm > 0, norm, 1.0), tri.mean(axis=1)


def plate_membership(vertices_m, faces, plates, loose: bool = False) -> np.ndarray:
    """(m,) int: index into ``plates`` of the plate each triangle lies on, −1 for none.

    ``plates``: objects with ``vertices_m`` (k, 3) and ``normal`` (3,), or dicts with
    ``point`` and ``normal`` (the sidecar's form). ``loose``: the tolerances of curved plates
    (:data:`LOOSE_REL_TOL`, :data:`LOOSE_ANGLE_DEG`), each triangle to its nearest plate."""
    vertices_m = np.asarray(vertices_m, float)
    n_tri, centroid = triangle_planes(vertices_m, faces)
    size = max(float(np.ptp(vertices_m, axis=0).max()), 1e-12)
    out = np.full(len(n_tri), -1, dtype=np.int64)
    dist_tol = (LOOSE_REL_TOL if loose else PLANE_REL_TOL) * size
    cos_tol = np.cos(np.radians(LOOSE_ANGLE_DEG)) if loose else PARALLEL_COS
    best = np.full(len(n_tri), np.inf)
    for i, plate in enumerate(plates):
        if isinstance(plate, dict):
            point, normal = np.asarray(plate["point"], float), np.asarray(plate["normal"], float)
        else:
            point, normal = np.asarray(plate.vertices_m, float)[0], np.asarray(plate.normal, float)
        normal = normal / np.linalg.norm(normal)
        dist = np.abs((centroid - point) @ normal)
        on = (dist <= dist_tol) & (np.abs(n_tri @ normal) >= cos_tol) & (dist < best)
        out[on] = i
        best[on] = dist[on]
    return out


def coat_plates(vertices_m, faces, layers, plates, plate_names=None, temperature_c=20.0,
                spec: str = "", parameter: str = "--coating-plates",
                loose: bool = False) -> Coating:
    """One stack ``layers`` on the plates named ``plate_names`` (all plates when None) of a
    mesh whose plates are ``plates`` (:meth:`geometry.targets.Trihedral.plates` and the like:
    objects with ``name``, ``vertices_m``, ``normal``; or sidecar dicts with ``name``,
    ``point``, ``normal``).

    Unknown plate names are refused (:class:`InputError` on ``parameter`` listing the target's
    plates); so is a coating that lands on no triangle.
    """
    names = [p["name"] if isinstance(p, dict) else p.name for p in plates]
    chosen = list(names) if plate_names is None else list(plate_names)
    unknown = [c for c in chosen if c not in names]
    if unknown:
        raise InputError(parameter, f"names plates of this target: {', '.join(names)}",
                         ",".join(unknown))
    member = plate_membership(vertices_m, faces, plates, loose)
    idx = [names.index(c) for c in chosen]
    coated = np.isin(member, idx)
    if not coated.any():
        raise InputError(parameter, "must name plates the mesh has triangles on",
                         ",".join(chosen))
    face_stack = np.where(coated, 1, 0).astype(np.int64)
    return Coating((tuple(layers),), face_stack, float(temperature_c), (False,), spec,
                   None if plate_names is None else tuple(chosen))


def coat_all(faces, layers, temperature_c=20.0, spec: str = "") -> Coating:
    """One stack ``layers`` on every triangle (a user's mesh without plate names)."""
    return Coating((tuple(layers),), np.ones(len(np.asarray(faces)), dtype=np.int64),
                   float(temperature_c), (False,), spec, None)

"""Many realizations of one fixed-topology target in one Mitsuba scene (the Monte Carlo hook).

A Monte Carlo campaign solves thousands of slightly different reflectors, each from its own
direction. Building one scene per reflector costs a scene, a BVH and a launch each (≈ 0.3 s for
one direction, see docs/benchmarks.md). This module instead keeps **one** scene of
``n_slots`` *slots*: slot ``s`` holds one realization (same vertex and face count for every
realization, e.g. the 4-vertex, 3-face trihedral of :func:`geometry.fast_mesh.trihedral_mesh`),
translated to the slot centre ``c_s`` of a square lattice in the z = 0 plane: with
``m = ceil(√n_slots)`` slots per row, ``c_s = ((s mod m - (m-1)/2) D, (⌊s/m⌋ - (m-1)/2) D, 0)``,
``D`` apart along x and along y (:attr:`SlotScene.slot_centers_m`). A new group
of realizations only rewrites the scene's vertex buffer in place (``mi.traverse`` +
``params.update()``, which refits the BVH); the compiled kernels are reused.

Every direction ``j`` carries the slot ``s_j`` it looks at. Its ray grid is planned from that
slot's own vertices exactly as :func:`rcs_solver.grid.plan_directions` plans a standalone solve
(same cells, same :data:`~rcs_solver.grid.GRID_SHIFT`), then moved to the slot: the cell origin
gets ``θ̂·c_s``, ``φ̂·c_s``. The launch-plane distance ``R_off`` is one number for the whole
call, chosen so that every slot's launch plane lies at least ``1.05 R + 10·offset`` in front of
its realization (``R_off = 1.05 R + 10·offset + max_j r̂_j·c_{s_j}``). The extra path from a
farther launch plane is the same for every ray of a direction, and the phase reference is moved
back to each realization's reflector-frame origin in float64, so ``S`` is that of a standalone
:func:`rcs_solver.solve` of the realization (to float32 rounding of the shifted coordinates).

Isolation, by construction. Realizations must not see each other, and :func:`solve_slots`
makes sure they do not, whatever the realizations' shapes and the directions asked. The
lattice pitch is ``D = spacing_factor · R`` (default 6 R, R = the bound on each realization's
bounding-sphere radius, checked by :meth:`SlotScene.set_vertices`). Every ray of direction j
is one of three kinds:

1. an incident ray: it travels along ``-r̂_j`` from the launch plane to the first hit, inside
   the half-cylinder ``{c_j + t r̂_j + ρ : t ≥ −R, |ρ| ≤ R}`` around slot j;
2. a shadow ray: it leaves a hit of slot j (inside its sphere) along ``+r̂_j``, inside the same
   half-cylinder;
3. a bounce ray: it leaves a hit of slot j along any direction (a bowed, rough or skewed plate
   reflects anywhere).

Kinds 1 and 2 are decided before any ray is traced: the half-cylinder of direction j meets the
sphere of slot k (every slot of the scene, loaded or stale) exactly when the distance from
``c_k`` to the half-line ``{c_j + t r̂_j, t ≥ −R}`` is below 2 R. Kind 3 is decided by the
trace: a straight ray that starts inside slot j's sphere stays inside it on one first segment
and never comes back, so any geometry of slot j on it comes before any other, and the closest
hit of a bounce ray is foreign exactly when it lies outside slot j's sphere (a *foreign hit*,
counted per direction in the radiation callback). A direction that fails either test is
**solved again alone**, in a one-slot scene that holds only its realization
(:meth:`SlotScene.single`), so nothing else exists to be hit. Its result is then that of a
standalone solve by construction, and the count is reported (``stats["isolated_resolves"]``).
For a trihedral near boresight every incident, shadow and reflected direction lies near one of
the eight octant diagonals (±1, ±1, ±1)/√3, which make 54.7° with the lattice axes and ≥ 35.3°
with the lattice diagonals, so their lines pass the nearest neighbours at ≥ 0.82 D = 4.9 R > 2
R and re-solves are rare; rough or strongly deformed plates scatter some rays sideways, and
only their directions pay for a solve of their own.

Precision: coordinates reach ``√2 (m-1)/2 · D + R`` (the lattice's corner slot); at most 64
slots (m = 8) and D = 6 R that is about 30 R (3 m for a 0.1 m bounding radius), where float32
resolves 0.24 µm (λ/16000 at 77 GHz); the self-intersection offset is raised to
:data:`OFFSET_ULPS` float32 ulps of the largest coordinate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from geometry.errors import InputError
from rcs_solver import variant as variant_mod
from rcs_solver.api import (
    C0_M_PER_S,
    DEFAULT_MAX_BOUNCES,
    DEFAULT_MAX_RAYS_CUDA,
    DEFAULT_MAX_RAYS_LLVM,
    DEFAULT_RAYS_PER_WAVELENGTH,
    validate_angles,
    validate_frequencies,
    validate_settings,
)
from rcs_solver.grid import (
    DirectionPlan,
    batch_directions,
    batches,
    hull_normals_uv,
    plan_from_support,
    radar_basis,
)
from rcs_solver.radiation import Accumulator
from rcs_solver.scene import TargetScene
from rcs_solver.tracer import TRACE_COUNTERS, trace_batch

DEFAULT_SPACING_FACTOR = 6.0
#: Self-intersection offset in float32 ulps of the largest scene coordinate (at least).
OFFSET_ULPS = 8.0
#: Largest slot count per scene (one launch holds them all at l = 0.1 m, 77 GHz, 10 rays/λ).
MAX_SLOTS = 64


def default_slot_count(radius_m: float, freq_hz: float,
                       rays_per_wavelength: float = DEFAULT_RAYS_PER_WAVELENGTH,
                       spacing_factor: float = DEFAULT_SPACING_FACTOR,
                       max_rays: int = DEFAULT_MAX_RAYS_LLVM) -> int:
    """Slots per scene: about enough directions to fill one launch of ``max_rays``, at most 64.

    A trihedral's projection is about ``0.8 R²`` (R its bounding radius); one direction needs
    about ``0.8 R² / Δ²`` rays at spacing Δ = λ / rays_per_wavelength.
    """
    del spacing_factor
    spacing = C0_M_PER_S / freq_hz / rays_per_wavelength
    rays_per_dir = 0.8 * (radius_m / spacing) ** 2
    return int(max(4, min(MAX_SLOTS, max_rays / max(rays_per_dir, 1.0))))


@dataclass
class SlotSolution:
    """Result of :func:`solve_slots` for ``n`` directions.

    ``S_order``: (n, n_freq, 4, 2, 2) complex scattering amplitudes (m) per bounce-order bucket
    (1, 2, 3, 4+) and (rx, tx) with V = 0, H = 1; ``S``: the sum over the selected ``orders``;
    ``n_rays``: (n,) ray tubes per direction; ``stats``: counters and seconds.
    """

    S_order: np.ndarray
    S: np.ndarray
    n_rays: np.ndarray
    stats: dict

    def sigma_m2(self, rx: int = 0, tx: int = 0) -> np.ndarray:
        """σ (n, n_freq) of one channel (0 = V, 1 = H)."""
        return np.abs(self.S[:, :, rx, tx]) ** 2


class SlotScene:
    """One Mitsuba scene with ``n_slots`` copies of a fixed-topology mesh (see module docs).

    Parameters
    ----------
    faces: (F, 3) triangle indices, shared by every realization.
    n_vertices: vertices per realization.
    n_slots: realizations per scene.
    radius_m: bound on every realization's bounding-sphere radius (about its bounding-box
        centre); :meth:`set_vertices` refuses a realization that exceeds it.
    variant: Mitsuba variant (default :func:`rcs_solver.variant.select_variant`).
    """

    def __init__(self, faces, n_vertices: int, n_slots: int, radius_m: float, *,
                 spacing_factor: float = DEFAULT_SPACING_FACTOR, variant: str | None = None):
        import drjit as dr  # noqa: F401
        import mitsuba as mi

        self.variant = variant_mod.select_variant(variant)
        self.cuda = variant_mod.is_cuda(self.variant)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.n_vertices = int(n_vertices)
        self.n_slots = int(n_slots)
        if self.n_slots < 1:
            raise InputError("n_slots", "must be >= 1", n_slots)
        if not (math.isfinite(radius_m) and radius_m > 0):
            raise InputError("radius_m", "must be > 0", radius_m)
        self.radius_m = float(radius_m)
        self.spacing_m = float(spacing_factor) * self.radius_m
        side = int(math.ceil(math.sqrt(self.n_slots)))
        idx = np.arange(self.n_slots)
        xs = (idx % side - 0.5 * (side - 1)) * self.spacing_m
        ys = (idx // side - 0.5 * (side - 1)) * self.spacing_m
        self.slot_centers_m = np.stack([xs, ys, np.zeros_like(xs)], axis=1)
        extent = float(np.linalg.norm(self.slot_centers_m, axis=1).max()) + self.radius_m
        ulp = float(np.spacing(np.float32(extent)))
        self.offset_m = max(1e-5 * self.radius_m, OFFSET_ULPS * ulp, 1e-9)
        n_f = len(self.faces)
        all_faces = (self.faces[None, :, :]
                     + self.n_vertices * np.arange(self.n_slots)[:, None, None]).reshape(-1, 3)
        self._mesh = mi.Mesh("slots", vertex_count=self.n_slots * self.n_vertices,
                             face_count=self.n_slots * n_f, has_vertex_normals=False,
                             has_vertex_texcoords=False)
        params = mi.traverse(self._mesh)
        params["vertex_positions"] = mi.Float(
            np.repeat(self.slot_centers_m, self.n_vertices, axis=0).astype(np.float32).ravel())
        params["faces"] = mi.UInt32(all_faces.astype(np.uint32).ravel())
        params.update()
        self.scene = mi.load_dict({"type": "scene", "slots": self._mesh})
        self._params = mi.traverse(self.scene)
        self._key = next(k for k in self._params.keys() if k.endswith("vertex_positions"))
        self.local_vertices_m = np.zeros((self.n_slots, self.n_vertices, 3))
        self.box_centers_m = np.zeros((self.n_slots, 3))
        self._normals = None
        self.loaded = 0
        self._single = None

    def single(self) -> SlotScene:
        """A one-slot scene of the same mesh and radius (built once), where a realization is
        solved alone: no other geometry exists to be hit."""
        if self.n_slots == 1:
            return self
        if self._single is None:
            self._single = SlotScene(self.faces, self.n_vertices, 1, self.radius_m,
                                     variant=self.variant)
        return self._single

    def set_vertices(self, vertices_m) -> None:
        """Load up to ``n_slots`` realizations, (k, V, 3) float64 in their reflector frames.

        Slots beyond ``k`` keep their previous contents and must not be addressed.
        """
        import drjit as dr
        import mitsuba as mi

        v = np.asarray(vertices_m, dtype=np.float64)
        if v.ndim != 3 or v.shape[1:] != (self.n_vertices, 3) or not 1 <= len(v) <= self.n_slots:
            raise InputError("vertices_m", f"must be (1..{self.n_slots}, {self.n_vertices}, 3)",
                             v.shape)
        if not np.isfinite(v).all():
            raise InputError("vertices_m", "must be finite", "NaN or inf")
        k = len(v)
        center = 0.5 * (v.min(axis=1) + v.max(axis=1))  # bounding-box centre, as build_scene
        local = v - center[:, None, :]
        radius = np.linalg.norm(local, axis=2).max()
        if radius > self.radius_m * (1 + 1e-12):
            raise InputError("vertices_m", f"realizations must fit in the slot radius "
                             f"{self.radius_m:g} m", f"{radius:g} m")
        self.local_vertices_m[:k] = local
        self.box_centers_m[:k] = center
        placed = self.local_vertices_m + self.slot_centers_m[:, None, :]
        self._params[self._key] = mi.Float(placed.astype(np.float32).ravel())
        self._params.update()
        tri = self.local_vertices_m[:, self.faces]  # (slots, F, 3, 3)
        n = np.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0]).reshape(-1, 3)
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0).astype(np.float32)
        self._normals = mi.Vector3f(mi.Float(n[:, 0]), mi.Float(n[:, 1]), mi.Float(n[:, 2]))
        dr.eval(self._normals)
        self.loaded = max(self.loaded, k)

    def target(self) -> TargetScene:
        """The scene as the tracer's :class:`~rcs_solver.scene.TargetScene` (cast by Embree:
        its vertices are rewritten in place, and it holds 64 slots of triangles)."""
        return TargetScene(scene=self.scene, center_m=np.zeros(3), radius_m=self.radius_m,
                           normals=self._normals, projection_points_m=np.zeros((1, 3)),
                           offset_m=self.offset_m,
                           n_faces=int(self.n_slots * len(self.faces)))


def plan_slot_directions(scene: SlotScene, slots: np.ndarray, theta_rad: np.ndarray,
                         phi_rad: np.ndarray, spacing_m: float) -> DirectionPlan:
    """Per-direction ray grids: each planned on its slot's own vertices, then moved to the slot.

    The same arithmetic as :func:`rcs_solver.grid.plan_directions` applied per direction
    (support values of the slot's local vertices, :func:`rcs_solver.grid.plan_from_support`).
    """
    r_hat, theta_hat, phi_hat = radar_basis(theta_rad, phi_rad)
    pts = scene.local_vertices_m[slots]  # (n, V, 3)
    u = np.einsum("nk,nvk->nv", theta_hat, pts)
    v = np.einsum("nk,nvk->nv", phi_hat, pts)
    c, s = hull_normals_uv()
    support = (c[None, :, None] * u[:, None, :] + s[None, :, None] * v[:, None, :]).max(axis=2)
    centre = scene.slot_centers_m[slots]
    shift = (np.einsum("nk,nk->n", theta_hat, centre), np.einsum("nk,nk->n", phi_hat, centre))
    return plan_from_support(r_hat, theta_hat, phi_hat, support, spacing_m, shift_uv_m=shift)


def solve_slots(scene: SlotScene, freq_hz, slots, theta_rad, phi_rad, *,
                rays_per_wavelength: float = DEFAULT_RAYS_PER_WAVELENGTH,
                max_bounces: int = DEFAULT_MAX_BOUNCES, orders=None,
                max_rays_per_batch: int | None = None, coating=None) -> SlotSolution:
    """Monostatic S of slot ``slots[j]`` seen from ``(theta_rad[j], phi_rad[j])``, for every j.
    ``coating``: layer stacks on every realization's triangles (:func:`_solve_shared`).

    Directions are pairs (not a θ × φ grid). Same physics and settings as
    :func:`rcs_solver.solve`; the phase reference is each realization's reflector-frame origin.
    Isolated by construction (module docs): a direction whose incident or shadow rays could
    pass another slot, or one of whose rays hit another slot, is solved again alone in
    :meth:`SlotScene.single`; ``stats["isolated_resolves"]`` counts them.
    """
    sol, redo = _solve_shared(scene, freq_hz, slots, theta_rad, phi_rad,
                              rays_per_wavelength=rays_per_wavelength,
                              max_bounces=max_bounces, orders=orders,
                              max_rays_per_batch=max_rays_per_batch, coating=coating)
    sol.stats["isolated_resolves"] = int(len(redo))
    if len(redo) == 0:
        return sol
    slots = np.atleast_1d(np.asarray(slots, dtype=np.int64)).ravel()
    theta = np.broadcast_to(np.asarray(theta_rad, float).ravel(), slots.shape)
    phi = np.broadcast_to(np.asarray(phi_rad, float).ravel(), slots.shape)
    single = scene.single()
    for s in np.unique(slots[redo]):
        rows = redo[slots[redo] == s]
        single.set_vertices((scene.local_vertices_m[s] + scene.box_centers_m[s])[None])
        alone, again = _solve_shared(single, freq_hz, np.zeros(len(rows), np.int64),
                                     theta[rows], phi[rows],
                                     rays_per_wavelength=rays_per_wavelength,
                                     max_bounces=max_bounces, orders=orders,
                                     max_rays_per_batch=max_rays_per_batch, coating=coating)
        if len(again):  # cannot happen: a one-slot scene holds nothing else to hit
            raise RuntimeError(f"a realization of slot {int(s)} is hit outside its own bounding "
                               f"sphere of {scene.radius_m:g} m: raise the SlotScene radius_m")
        sol.S_order[rows] = alone.S_order
        sol.S[rows] = alone.S
        sol.n_rays[rows] = alone.n_rays
        for key, value in alone.stats.items():
            if key != "seconds":
                sol.stats[key] = sol.stats.get(key, 0) + value
        sol.stats["seconds"] += alone.stats["seconds"]
    return sol


def crossing_directions(scene: SlotScene, slots, r_hat: np.ndarray, margin_m: float = 0.0
                        ) -> np.ndarray:
    """Indices j whose incident and shadow rays (the half-cylinder of radius R around
    ``c_j + t r̂_j``, t ≥ −R, widened by ``margin_m``) could meet another slot's sphere."""
    c = scene.slot_centers_m
    if len(c) < 2:
        return np.zeros(0, dtype=np.int64)
    r = scene.radius_m
    cj = c[slots]  # (n, 3)
    d = c[None, :, :] - cj[:, None, :]  # (n, slots, 3)
    t = np.maximum(np.einsum("nsk,nk->ns", d, r_hat), -r)
    dist = np.linalg.norm(d - t[:, :, None] * r_hat[:, None, :], axis=2)
    dist[np.arange(len(slots)), slots] = np.inf  # its own slot
    return np.flatnonzero((dist < 2.0 * r + margin_m).any(axis=1))


def _solve_shared(scene: SlotScene, freq_hz, slots, theta_rad, phi_rad, *,
                  rays_per_wavelength: float = DEFAULT_RAYS_PER_WAVELENGTH,
                  max_bounces: int = DEFAULT_MAX_BOUNCES, orders=None,
                  max_rays_per_batch: int | None = None,
                  coating=None) -> tuple[SlotSolution, np.ndarray]:
    """The shared-scene solve of every direction, and the directions that must be solved
    alone (their lines pass another slot, or a ray hit another slot). ``coating``: the
    :class:`geometry.coating.Coating` of one realization's triangles (``scene.faces``),
    the same on every slot; the rays are then traced once per frequency."""
    import drjit as dr
    import mitsuba as mi

    if scene.variant != mi.variant():
        raise InputError("variant", f"the scene belongs to {scene.variant}", mi.variant())
    freq = validate_frequencies(freq_hz)
    theta, phi = validate_angles(theta_rad, phi_rad)
    slots = np.atleast_1d(np.asarray(slots, dtype=np.int64)).ravel()
    if not (len(slots) == len(theta) == len(phi)):
        raise InputError("slots", "needs one slot per (theta, phi) pair",
                         (len(slots), len(theta), len(phi)))
    if slots.min() < 0 or slots.max() >= scene.loaded:
        raise InputError("slots", f"must address loaded slots 0..{scene.loaded - 1}",
                         int(slots.max()))
    rpw, mb, sel = validate_settings(rays_per_wavelength, max_bounces, orders)
    if max_rays_per_batch is None:
        max_rays_per_batch = DEFAULT_MAX_RAYS_CUDA if scene.cuda else DEFAULT_MAX_RAYS_LLVM

    import time

    t0 = time.perf_counter()
    target = scene.target()
    spacing_m = C0_M_PER_S / float(freq.max()) / rpw
    plan = plan_slot_directions(scene, slots, theta, phi, spacing_m)
    c = scene.slot_centers_m[slots]
    reach = float(np.einsum("nk,nk->n", plan.r_hat, c).max())
    launch_offset = 1.05 * scene.radius_m + 10.0 * scene.offset_m + max(reach, 0.0)
    k = 2.0 * math.pi * freq / C0_M_PER_S
    launch_dev = dr.opaque(mi.Float, launch_offset)
    offset_dev = dr.opaque(mi.Float, scene.offset_m)
    r2_dev = dr.opaque(mi.Float, float((scene.radius_m * 1.001 + 4 * scene.offset_m) ** 2))

    sums = np.zeros((plan.n_directions, len(freq), 4, 2, 2), dtype=np.complex128)
    counters = {"rays": 0, **dict.fromkeys(TRACE_COUNTERS, 0), "batches": 0,
                "foreign_hits": 0}
    # incident and shadow rays: lines along r̂ that pass another slot (the ray grid may reach
    # two cells beyond the realization's projected hull)
    crossing = crossing_directions(scene, slots, plan.r_hat, 2.0 * spacing_m)
    foreign_dirs = [np.zeros(0, dtype=np.int64)]
    mode = dr.ReduceMode.Local if scene.cuda else dr.ReduceMode.Auto
    passes = [(slice(None), None)]
    if coating is not None and coating.any:
        from rcs_solver.api import at_frequency
        from rcs_solver.ray_layers import RayMaterial

        if len(coating.face_stack) != len(scene.faces):
            raise InputError("coating", f"has {len(coating.face_stack)} triangle stacks for "
                             f"realizations of {len(scene.faces)} triangles",
                             len(coating.face_stack))
        resolved = coating.resolved(freq)
        stacks = np.tile(np.asarray(coating.face_stack), scene.n_slots)
        passes = [(slice(f, f + 1), RayMaterial.build(stacks, at_frequency(resolved, f),
                                                      freq[f])) for f in range(len(freq))]
    for batch in batches(plan, int(max_rays_per_batch)):
        dirs = batch_directions(plan, batch)
        cb = np.ascontiguousarray(c[batch.dir_start:batch.dir_stop], dtype=np.float32)
        centers = mi.Vector3f(mi.Float(cb[:, 0]), mi.Float(cb[:, 1]), mi.Float(cb[:, 2]))
        foreign = dr.zeros(mi.UInt32, batch.n_dirs)
        for freqs, material in passes:
            acc = Accumulator(batch.n_dirs, k[freqs], scene.cuda)

            def on_hits(hits, acc=acc, centers=centers, foreign=foreign):
                acc.add_hits(hits, launch_dev)
                own = dr.gather(mi.Vector3f, centers, hits.dir_index)
                away = dr.squared_norm(mi.Vector3f(hits.x_m) - own) > r2_dev
                dr.scatter_reduce(dr.ReduceOp.Add, foreign, mi.UInt32(1), hits.dir_index,
                                  active=away, mode=mode)

            result = trace_batch(target, batch, dirs, mb, on_hits, launch_dev, offset_dev,
                                 material=material)
            sums[batch.dir_start:batch.dir_stop, freqs] += acc.to_numpy()
            for key in TRACE_COUNTERS:
                counters[key] += result[key]
        per_dir = np.asarray(foreign, dtype=np.int64)
        counters["foreign_hits"] += int(per_dir.sum())
        foreign_dirs.append(batch.dir_start + np.flatnonzero(per_dir))
        counters["rays"] += batch.n_rays
        counters["batches"] += 1
    redo = np.union1d(crossing, np.concatenate(foreign_dirs)).astype(np.int64)
    # -jk/sqrt(4 pi) and the phase reference: scene coordinates are x_ref - c0 + c_s.
    shift = scene.box_centers_m[slots] - c
    rc = np.einsum("nk,nk->n", plan.r_hat, shift)
    factor = (-1j * k[None, :] / math.sqrt(4.0 * math.pi)) * np.exp(2j * np.outer(rc, k))
    s_order = sums * factor[:, :, None, None, None]
    s_sel = s_order[:, :, [o - 1 for o in sel]].sum(axis=2)
    counters["seconds"] = time.perf_counter() - t0
    return SlotSolution(s_order, s_sel, np.array(plan.n_rays), counters), redo


def realization_method(n_triangles: int, method: str = "auto", free_form: bool = False) -> str:
    """The engine ("rays" or "beams") that solves realizations of ``n_triangles`` triangles.

    ``auto``: the exact beam engine (:mod:`rcs_solver.beams_batch`) where the realizations are
    flat plates, at most :data:`rcs_solver.beams.MAX_PARTS` triangles each (a trihedral of
    :func:`geometry.fast_mesh.trihedral_mesh` has 3) and not a faceted free-form surface
    (``free_form``: plate bow, flatness, roughness); rays otherwise. ``beams`` where that does
    not hold is refused (:class:`InputError` naming ``--method``).
    """
    from rcs_solver.api import validate_method
    from rcs_solver.beams import MAX_PARTS

    method = validate_method(method)
    if method == "rays":
        return "rays"
    n_tri = int(n_triangles)
    if free_form or n_tri > MAX_PARTS:
        if method == "beams":
            why = ("the plate defects (bow, flatness, roughness, seam gaps) are solved on fine "
                   "meshes of curved plates" if free_form
                   else f"these realizations have {n_tri} triangles, beyond {MAX_PARTS}")
            raise InputError("--method", f"beams takes flat-plate reflectors only, and {why}; "
                             "use rays or auto", "beams")
        return "rays"
    return "beams"


def solve_realizations(scene: SlotScene, vertices_m, freq_hz, theta_rad, phi_rad, *,
                       targets=None, method: str = "rays",
                       rays_per_wavelength: float = DEFAULT_RAYS_PER_WAVELENGTH,
                       max_bounces: int = DEFAULT_MAX_BOUNCES, orders=None,
                       max_rays_per_batch: int | None = None, coating=None) -> SlotSolution:
    """Monostatic S of realization ``targets[j]`` (rows of ``vertices_m``, (G, V, 3) m in their
    reflector frames, the topology of ``scene.faces``) from ``(theta_rad[j], phi_rad[j])``.

    ``targets`` default: one direction per realization (``arange``), or all 0 with one
    realization. ``method`` "rays" (or "auto", resolved by :func:`realization_method`):
    groups of ``scene.n_slots`` realizations are loaded into the slot scene in turn and solved
    by :func:`solve_slots`; "beams": all at once by
    :func:`rcs_solver.beams_batch.solve_beams_pairs` (exact; the scene is not used). Either way
    the result is that of standalone solves; ``stats["method"]`` names the engine.
    ``coating``: a :class:`geometry.coating.Coating` of one realization's triangles (the
    same stacks on every realization, issue 24), for either engine.
    """
    verts = np.asarray(vertices_m, dtype=np.float64)
    if verts.ndim == 2:
        verts = verts[None]
    theta = np.atleast_1d(np.asarray(theta_rad, float)).ravel()
    phi = np.atleast_1d(np.asarray(phi_rad, float)).ravel()
    n = len(theta)
    if targets is None:
        targets = np.zeros(n, np.int64) if len(verts) == 1 else np.arange(n)
    targets = np.atleast_1d(np.asarray(targets, dtype=np.int64)).ravel()
    engine = realization_method(len(scene.faces), method)
    if engine == "beams":
        from rcs_solver.beams_batch import solve_beams_pairs

        s_order, s_sel, stats = solve_beams_pairs(verts, scene.faces, freq_hz, theta, phi,
                                                  targets, max_bounces=max_bounces,
                                                  orders=orders, coating=coating)
        stats.update(rays=0, isolated_resolves=0, method="beams")
        return SlotSolution(s_order, s_sel, np.zeros(n, dtype=np.int64), stats)
    settings = {"rays_per_wavelength": rays_per_wavelength, "max_bounces": max_bounces,
                "orders": orders, "max_rays_per_batch": max_rays_per_batch,
                "coating": coating}
    used = np.unique(targets)
    out = None
    for g0 in range(0, len(used), scene.n_slots):
        group = used[g0:g0 + scene.n_slots]
        rows = np.flatnonzero(np.isin(targets, group))
        scene.set_vertices(verts[group])
        slot_of = np.searchsorted(group, targets[rows])
        sol = solve_slots(scene, freq_hz, slot_of, theta[rows], phi[rows], **settings)
        if out is None:
            out = SlotSolution(np.zeros((n,) + sol.S_order.shape[1:], complex),
                               np.zeros((n,) + sol.S.shape[1:], complex),
                               np.zeros(n, dtype=np.int64), {})
        out.S_order[rows], out.S[rows], out.n_rays[rows] = sol.S_order, sol.S, sol.n_rays
        for key, value in sol.stats.items():
            out.stats[key] = out.stats.get(key, 0) + value
    out.stats["method"] = "rays"
    return out

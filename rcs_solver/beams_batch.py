"""The beam engine over many targets at once: one direction (or a few) per realization.

A Monte Carlo campaign or a tolerance row solves thousands of slightly different flat-plate
reflectors, each from its own direction (:mod:`rcs_solver.campaign`'s slot scenes do the same
for the ray engine). Calling :func:`rcs_solver.beams.solve_beams` once per realization would pay
its few hundred small numpy operations per call. Here the realizations' planar parts are
stacked (:class:`rcs_solver.beams.PartsRows`: same parts, faces and polygon vertex counts, e.g.
the 4-vertex, 3-triangle trihedral of :func:`geometry.fast_mesh.trihedral_mesh`) and every
polygon operation runs over all (realization, direction) pairs together: the same exact
clipping and closed-form PO as one target's pattern, pair by pair (:mod:`rcs_solver.beams`).

Units: vertices in m, frequencies in Hz, angles in rad; ``S`` in m (|S|² = σ in m²), phase
reference at each realization's reflector-frame origin, e^{+jωt}, V = θ̂, H = φ̂.
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from geometry.errors import InputError
from rcs_solver.api import C0_M_PER_S, validate_frequencies, validate_settings
from rcs_solver.beams import (
    DIRECTION_BLOCK,
    MAX_PARTS,
    MIN_DIRECTIONS_PER_THREAD,
    THREADS_ENV,
    PartsRows,
    topology,
    trace_block,
)
from rcs_solver.beams_faces import (
    HULL_AREA_REL_TOL,
    PLANE_REL_TOL,
    PlanarParts,
    check_part_count,
    edge_neighbours,
    part_labels,
    planar_parts,
)
from rcs_solver.grid import radar_basis
from rcs_solver.variant import usable_cpu_count


def default_threads(threads: int | None = None) -> int:
    """``threads``, else ``$CORNERCAL_DRJIT_THREADS`` when set, else the usable CPUs."""
    if threads is None:
        env = os.environ.get(THREADS_ENV, "").strip()
        threads = int(env) if env.isdigit() and int(env) >= 1 else usable_cpu_count()
    if isinstance(threads, bool) or int(threads) != threads or int(threads) < 1:
        raise InputError("threads", "must be a whole number >= 1", threads)
    return int(threads)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


class _Template:
    """One realization's planar parts, kept as mesh-vertex indices, so that the parts of other
    realizations of the same mesh topology follow by arithmetic (:meth:`rows`), each row checked
    to give what :func:`~rcs_solver.beams_faces.planar_parts` gives it on its own."""

    def __init__(self, v0: np.ndarray, faces: np.ndarray, max_parts: int):
        self.parts = planar_parts(v0, faces)
        check_part_count(self.parts, max_parts)
        p = self.parts
        tol = PLANE_REL_TOL * p.size_m
        tri = v0[faces]
        self.faces = faces
        self.poly_ids = []
        for q in range(p.n_parts):
            pts = p.origin_m[q] + p.polygons[q] @ p.basis[q].T              # (K, 3)
            dist = np.linalg.norm(v0[None, :, :] - pts[:, None, :], axis=2)  # (K, V)
            ids = dist.argmin(axis=1)
            if (dist[np.arange(len(ids)), ids] > 10 * tol).any():
                raise ValueError("a part's corner is not a mesh vertex")
            self.poly_ids.append(ids)
        # each face's triangles: in its plane, centroid inside one of its parts
        cent = tri.mean(axis=1)
        self.face_tris, self.face_parts = [], []
        owner = np.full(len(faces), -1)
        for fi in range(p.n_faces):
            qs = np.flatnonzero(p.face == fi)
            q0 = qs[0]
            on_plane = np.abs(tri @ p.normal[q0] - p.offset_m[q0]).max(axis=1) <= tol
            y = (cent - p.origin_m[q0]) @ p.basis[q0]
            inside = np.zeros(len(faces), dtype=bool)
            for q in qs:
                inside |= (y @ p.edge_alpha[q].T + p.edge_gamma[q] >= -tol).all(axis=1)
            members = np.flatnonzero(on_plane & inside)
            owner[members] = fi
            self.face_tris.append(members)
            self.face_parts.append(qs)
        if (owner < 0).any():
            raise ValueError("a triangle belongs to no planar face")
        # edges shared by triangles of different faces: they must stay apart (not coplanar)
        a, b = edge_neighbours(faces)
        apart = owner[a] != owner[b]
        self.apart_pairs = np.stack([a[apart], b[apart]], axis=1)
        self.topology = topology(p)

    def rows(self, verts: np.ndarray) -> tuple[PartsRows, np.ndarray]:
        """The parts of realizations ``verts`` (G, V, 3) m, and a (G,) flag: the row holds the
        template's grouping (else it must go through :func:`planar_parts` on its own)."""
        p, f = self.parts, self.faces
        n_g = len(verts)
        size = np.ptp(verts, axis=1).max(axis=1)                            # (G,)
        tol = PLANE_REL_TOL * size
        ok = np.ones(n_g, dtype=bool)
        tri = verts[:, f]                                                   # (G, T, 3, 3)
        cr = np.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0])
        area2 = np.linalg.norm(cr, axis=2)                                  # (G, T)
        ok &= (area2 > 0).all(axis=1)
        n_t = cr / np.where(area2 > 0, area2, 1.0)[..., None]
        normal = np.empty((n_g, p.n_parts, 3))
        origin = np.empty((n_g, p.n_parts, 3))
        basis = np.empty((n_g, p.n_parts, 3, 2))
        offset = np.empty((n_g, p.n_parts))
        polys, alphas, gammas = [None] * p.n_parts, [None] * p.n_parts, [None] * p.n_parts
        for members, qs in zip(self.face_tris, self.face_parts, strict=True):
            nt, ar = n_t[:, members], area2[:, members]
            signs = np.where((nt * nt[:, :1]).sum(axis=2) < 0, -1.0, 1.0)
            n = _unit((nt * (signs * ar)[..., None]).sum(axis=1))           # (G, 3)
            c = tri[:, members].mean(axis=2)
            o = (c * ar[..., None]).sum(axis=1) / ar.sum(axis=1)[:, None]
            axis = np.where((np.abs(n[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
            e1 = _unit(np.cross(n, axis))
            e2 = np.cross(n, e1)
            e = np.stack([e1, e2], axis=2)                                  # (G, 3, 2)
            h = (n * o).sum(axis=1)
            pts = tri[:, members].reshape(n_g, -1, 3)
            ok &= (np.abs(pts @ n[:, :, None] - h[:, None, None])[..., 0] <= tol[:, None]) \
                .all(axis=1)
            total = 0.5 * ar.sum(axis=1)
            part_area = np.zeros(n_g)
            for q in qs:
                y = np.einsum("gkj,gjl->gkl", verts[:, self.poly_ids[q]] - o[:, None, :], e)
                edge = np.roll(y, -1, axis=1) - y
                turn = edge[:, :, 0] * np.roll(edge[:, :, 1], -1, axis=1) \
                    - edge[:, :, 1] * np.roll(edge[:, :, 0], -1, axis=1)
                ok &= (turn > (PLANE_REL_TOL * size[:, None]) ** 2).all(axis=1)
                part_area += 0.5 * (y[:, :, 0] * np.roll(y[:, :, 1], -1, axis=1)
                                    - np.roll(y[:, :, 0], -1, axis=1) * y[:, :, 1]).sum(axis=1)
                length = np.linalg.norm(edge, axis=2)
                alpha = np.stack([-edge[:, :, 1], edge[:, :, 0]], axis=2) \
                    / np.where(length > 0, length, 1.0)[..., None]
                normal[:, q], origin[:, q], basis[:, q], offset[:, q] = n, o, e, h
                polys[q], alphas[q] = y, alpha
                gammas[q] = -(alpha * y).sum(axis=2)
            ok &= np.abs(part_area - total) <= HULL_AREA_REL_TOL * total
        if len(self.apart_pairs):
            a, b = self.apart_pairs[:, 0], self.apart_pairs[:, 1]
            dist_b = np.abs(np.einsum("gpj,gpkj->gpk", n_t[:, a], tri[:, b])
                            - np.einsum("gpj,gpj->gp", n_t[:, a], tri[:, a, 0])[..., None]) \
                .max(axis=2)
            dist_a = np.abs(np.einsum("gpj,gpkj->gpk", n_t[:, b], tri[:, a])
                            - np.einsum("gpj,gpj->gp", n_t[:, b], tri[:, b, 0])[..., None]) \
                .max(axis=2)
            ok &= ((dist_a > tol[:, None]) | (dist_b > tol[:, None])).all(axis=1)
        rows = PartsRows(normal, offset, origin, basis, tuple(polys), tuple(alphas),
                         tuple(gammas), p.face, self.parts_same_plane(), float(size.max()),
                         p.n_faces)
        return rows, ok

    def parts_same_plane(self) -> np.ndarray:
        from rcs_solver.beams import same_plane

        return same_plane(self.parts)


def stacked_parts(verts: np.ndarray, faces: np.ndarray, max_parts: int = MAX_PARTS
                  ) -> list[tuple[np.ndarray, PartsRows]]:
    """Planar parts of realizations ``verts`` (G, V, 3) m sharing ``faces``, as groups of one
    topology each: ``[(row indices, PartsRows), ...]``. Rows that keep the first row's grouping
    into faces and parts are computed together (:class:`_Template`); any other row goes through
    :func:`~rcs_solver.beams_faces.planar_parts` on its own and is grouped by topology."""
    template = _Template(verts[0], faces, max_parts)
    rows, ok = template.rows(verts)
    groups: list[tuple[np.ndarray, PartsRows]] = []
    fast = np.flatnonzero(ok)
    if len(fast):
        groups.append((fast, _take_rows(rows, fast)))
    others: dict[tuple, list[tuple[int, PlanarParts]]] = {}
    for g in np.flatnonzero(~ok):
        part = planar_parts(verts[g], faces)
        check_part_count(part, max_parts)
        others.setdefault(topology(part), []).append((int(g), part))
    for members in others.values():
        groups.append((np.array([g for g, _ in members]),
                       PartsRows.stack([part for _, part in members])))
    return groups


def _take_rows(rows: PartsRows, idx: np.ndarray) -> PartsRows:
    return PartsRows(rows.normal[idx], rows.offset_m[idx], rows.origin_m[idx], rows.basis[idx],
                     tuple(a[idx] for a in rows.polygons), tuple(a[idx] for a in rows.edge_alpha),
                     tuple(a[idx] for a in rows.edge_gamma), rows.face, rows.same_plane,
                     rows.size_m, rows.n_faces)


def solve_beams_pairs(vertices_m, faces, freq_hz, theta_rad, phi_rad, targets=None, *,
                      max_bounces: int = 5, orders=None, max_parts: int = MAX_PARTS,
                      threads: int | None = None, coating=None):
    """Monostatic S of target ``targets[j]`` seen from ``(theta_rad[j], phi_rad[j])``, every j.

    ``vertices_m`` (G, V, 3) m: G realizations sharing ``faces`` (F, 3) (or (V, 3): one
    target); ``targets`` (N,) their indices (default ``arange(N)``, one direction each; with
    one target all 0). Directions are pairs, not a grid. Returns ``(S_order, S, stats)``:
    ``S_order`` (N, n_freq, 4, 2, 2) complex m per bounce-order bucket (1, 2, 3, 4+) and
    (rx, tx), ``S`` the sum over ``orders``, ``stats`` counters (``pieces``, ``seconds``,
    ``groups``: the topologies traced apart). ``coating``: a :class:`geometry.coating.Coating`
    of ``faces`` (the same stacks on every target, issue 24).
    """
    t0 = time.perf_counter()
    freq = validate_frequencies(freq_hz)
    _, mb, sel = validate_settings(10.0, max_bounces, orders)
    verts = np.asarray(vertices_m, dtype=np.float64)
    if verts.ndim == 2:
        verts = verts[None]
    f = np.asarray(faces, dtype=np.int64)
    theta = np.atleast_1d(np.asarray(theta_rad, dtype=np.float64)).ravel()
    phi = np.atleast_1d(np.asarray(phi_rad, dtype=np.float64)).ravel()
    n = len(theta)
    if len(phi) != n:
        raise InputError("phi_rad", "needs one azimuth per elevation", (n, len(phi)))
    if targets is None:
        targets = np.zeros(n, np.int64) if len(verts) == 1 else np.arange(n)
    targets = np.atleast_1d(np.asarray(targets, dtype=np.int64)).ravel()
    if len(targets) != n or (n and (targets.min() < 0 or targets.max() >= len(verts))):
        raise InputError("targets", f"needs one index in [0, {len(verts) - 1}] per direction",
                         len(targets))
    if not (np.isfinite(theta).all() and np.isfinite(phi).all()):
        raise InputError("theta_rad/phi_rad", "must be finite", "nan or inf")
    threads = default_threads(threads)
    used = np.unique(targets)
    groups = [(used[idx], rows) for idx, rows in stacked_parts(verts[used], f, max_parts)]
    k = 2.0 * math.pi * freq / C0_M_PER_S
    r_hat, theta_hat, phi_hat = radar_basis(theta, phi)
    sums = np.zeros((n, len(freq), 4, 2, 2), dtype=np.complex128)
    pieces = 0
    gammas = None
    if coating is not None and coating.any:
        from rcs_solver.layers import StackGammas

        if len(coating.face_stack) != len(f):
            raise InputError("coating", f"has {len(coating.face_stack)} triangle stacks for "
                             f"{len(f)} triangles", len(coating.face_stack))
        gammas = StackGammas(coating.resolved(freq), freq)
    for members, rows in groups:
        coat = None
        if gammas is not None:
            part_stack = part_labels(planar_parts(verts[members[0]], f), verts[members[0]], f,
                                     coating.face_stack)
            if part_stack is None or len(part_stack) != rows.n_parts:
                raise InputError("--coating-plates", "must coat whole flat plates for the "
                                 "beams (a flat part carries two stacks); use --method rays",
                                 coating.spec)
            coat = (part_stack, gammas)
        local = np.full(len(verts), -1, dtype=np.int64)
        local[members] = np.arange(len(members))
        dirs = np.flatnonzero(np.isin(targets, members))
        n_dir = len(dirs)
        n_blocks = max(-(-n_dir // DIRECTION_BLOCK),
                       min(threads, n_dir // MIN_DIRECTIONS_PER_THREAD), 1)
        bounds = np.linspace(0, n_dir, n_blocks + 1).round().astype(int)
        counters = [{"pieces": 0} for _ in range(n_blocks)]

        def run(i, dirs=dirs, bounds=bounds, rows=rows, local=local, counters=counters,
                coat=coat):
            sl = dirs[bounds[i]:bounds[i + 1]]
            sums[sl] = trace_block(rows, r_hat[sl], theta_hat[sl], phi_hat[sl], k, mb,
                                   counters[i], geo=local[targets[sl]], coat=coat)

        if n_blocks > 1 and threads > 1:
            with ThreadPoolExecutor(max_workers=min(threads, n_blocks)) as pool:
                list(pool.map(run, range(n_blocks)))
        else:
            for i in range(n_blocks):
                run(i)
        pieces += sum(c["pieces"] for c in counters)
    s_sel = sums[:, :, [o - 1 for o in sel]].sum(axis=2)
    stats = {"pieces": int(pieces), "groups": len(groups), "threads": threads,
             "seconds": time.perf_counter() - t0}
    return sums, s_sel, stats

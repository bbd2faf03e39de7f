"""Exact polygon-beam tracing with closed-form PO: a second engine for flat-plate targets.

For a target made of a few flat plates, shooting rays approximates something that has an exact
answer: the illuminated part of each plate is a polygon, so is the part of it whose reflection
reaches the next plate, and so on (Keen's exact trihedral aperture, IEE Proc. H 130(1), 1983;
polygonal beam tracing in general). This engine follows those polygons and radiates the PO
current of each bounce's footprint in closed form (:mod:`rcs_solver.beams_po`, Gordon's formula).
It needs no ray grid, so it has no ray-density error, and no GPU.

Physics: the same as the ray engine's per-hit PO (:mod:`rcs_solver.tracer`,
:mod:`rcs_solver.radiation`), evaluated over whole footprints instead of ray tubes:

* The incident wave of radar direction r̂ travels along d̂₀ = −r̂ with phase e^{−jk s},
  s(x) = d̂₀·x (phase reference at the reflector-frame origin, e^{+jωt}), field ê₀ = θ̂ (transmit
  V) or φ̂ (transmit H).
* A *beam* is a convex polygon on a plate (a planar part, :mod:`rcs_solver.beams_faces`) lit by
  one plane wave: direction d̂, path s(x) = d̂·x + c, fields ê_V, ê_H (real 3-vectors). At a PEC
  plate n̂·x = h it reflects as the ray does: d̂' = d̂ − 2(n̂·d̂)n̂, ê' = −ê + 2(n̂·ê)n̂, and the
  path constant becomes c' = c + 2(n̂·d̂)h (the two plane waves agree on the plate).
* Order 1: each plate not edge-on to d̂₀, minus the shadows that the other plates in front of it
  (toward the radar) cast along d̂₀. Order m + 1: each beam of order m projected along d̂' onto
  every other plate, kept where that plate lies ahead of the beam's plate, minus the shadows of
  the plates in between (all in the target plate's coordinates, where every condition is a
  half-plane: the plates' edges mapped along d̂', and the depths along d̂', which are linear).
* A footprint radiates toward the radar where the radar sees it: its lit side (the side the beam
  arrives on) faces r̂ and no plate lies in between (the ray engine's shadow ray, as polygons).
  At order 1 that holds by construction. Its amplitude is
  S_pq += −jk/√(4π) · P_pq · e^{−jkc} · ∫ e^{jk(r̂−d̂)·x} dA (:mod:`rcs_solver.beams_po`),
  summed into the order buckets 1, 2, 3, 4+ like :func:`rcs_solver.api.solve`.

Exact for flat plates up to float64 rounding: polygons are clipped exactly
(:mod:`rcs_solver.beams_clip`); the only tolerances are pieces below 1e-12 of the target's
size² (dropped), plates coplanar to 1e-9 of its size (one plane) and depth/shadow lines
narrowed by 1e-13 of it (:data:`LINE_REL_TOL`). The triple bounce of a trihedral with leg,
dihedral and pose errors matches the exact aperture PO of :mod:`validation.laws.aperture` to
~1e-12. Every polygon operation is vectorised over all directions (numpy): one batch of pieces
per plate and bounce order, blocks of directions on threads.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from geometry.errors import InputError
from rcs_solver.api import (
    C0_M_PER_S,
    DEFAULT_MAX_BOUNCES,
    DEFAULT_RAYS_PER_WAVELENGTH,
    Solution,
    check_request_memory,
    solution_attrs,
    validate_angles,
    validate_frequencies,
    validate_settings,
)
from rcs_solver.beams_clip import clip, pad, signed_area, subtract
from rcs_solver.beams_faces import (
    PlanarParts,
    check_part_count,
    coplanar,
    part_labels,
    planar_parts,
)
from rcs_solver.beams_po import polarization_factors, polygon_phase_integral
from rcs_solver.edges import EDGE_MODEL_DESCRIPTION, EdgeModel, validate_edges
from rcs_solver.grid import radar_basis
from rcs_solver.layered_po import coated_polarization_factors, reflect_fields
from rcs_solver.layers import StackGammas
from rcs_solver.radiation import N_BUCKETS, order_bucket
from rcs_solver.scene import check_mesh_kept
from rcs_solver.variant import usable_cpu_count

#: Most convex planar parts a target may have for the beam engine (each pair of parts is one
#: projection per bounce; a free-form mesh has one part per triangle and belongs to the rays).
MAX_PARTS = 64
#: |n̂·d̂| below which a plate is edge-on to a beam: it neither catches nor shadows it (its
#: cross-section is below 1e-9 of its size).
EDGE_ON_COS = 1e-9
#: Plane tolerance (relative to the target size): parts whose planes are parallel to 1e-12 in
#: angle and within DEPTH_REL_TOL × size of each other lie in one plane, so light never goes
#: from one to the other and neither shadows the other (the other depth tests are exact up to
#: LINE_REL_TOL: plates that touch along an edge lose no measurable sliver along it).
DEPTH_REL_TOL = 1e-9
PARALLEL_TOL = 1e-12
#: Each depth and shadow half-plane is narrowed by this × size (1.4e-14 m at l = 0.1 m): a
#: vertex on an edge shared by two plates, whose depth is 0 up to ~1e-17 m of rounding, then
#: falls cleanly on one side instead of by chance on either (which leaves near-duplicate
#: vertices and needless cuts: 1.7× the time on the 8281-direction pattern). It moves ~1e-13
#: of a plate's area (7e-13 of the boresight σ₃, measured).
LINE_REL_TOL = 1e-13
#: Pieces of area at most this × size² are dropped: rounding slivers, and the slivers of width
#: LINE_REL_TOL × size (area ≤ 1e-13 size²) that the narrowed lines leave along shared edges.
AREA_REL_TOL = 1e-12
#: Directions traced together (bounds the memory of the piece arrays).
DIRECTION_BLOCK = 1 << 14
#: The campaign workers' thread count (validation.compute.engine.THREADS_ENV): when set, the
#: default number of threads here too (a single-threaded worker traces on one thread).
THREADS_ENV = "CORNERCAL_DRJIT_THREADS"
#: Fewest directions worth a thread of their own (numpy releases the GIL inside its array
#: loops, so blocks of directions traced on two threads overlap most of their work).
MIN_DIRECTIONS_PER_THREAD = 1024


@dataclass
class _Beams:
    """Pieces of beams on one plate part: direction index, polygon (plate coordinates), and
    the plane wave lighting each (direction d̂, path constant c, fields ê_V, ê_H)."""

    dirs: np.ndarray   # (M,) int
    verts: np.ndarray  # (M, K, 2) m
    d: np.ndarray      # (M, 3)
    c: np.ndarray      # (M,) m
    e: np.ndarray      # (M, 2, 3)

    def take(self, rows: np.ndarray, verts: np.ndarray | None = None) -> _Beams:
        return _Beams(self.dirs[rows], self.verts[rows] if verts is None else verts,
                      self.d[rows], self.c[rows], self.e[rows])

    @property
    def count(self) -> int:
        return len(self.dirs)

    @staticmethod
    def join(parts: list[_Beams]) -> _Beams | None:
        parts = [p for p in parts if p.count]
        if not parts:
            return None
        k = max(p.verts.shape[1] for p in parts)
        return _Beams(np.concatenate([p.dirs for p in parts]),
                      np.concatenate([pad(p.verts, k) for p in parts]),
                      np.concatenate([p.d for p in parts]), np.concatenate([p.c for p in parts]),
                      np.concatenate([p.e for p in parts]))


@dataclass(frozen=True)
class PartsRows:
    """The planar parts of G targets of one topology (same parts, faces and polygon vertex
    counts), stacked: row g is target g. Fields as :class:`~rcs_solver.beams_faces.PlanarParts`
    with a leading row axis; ``face`` and ``same_plane`` are shared. Tolerances use the largest
    target's size (``size_m``), so a row's result does not depend on the other rows beyond
    pieces below 1e-12 of size² (module docstring)."""

    normal: np.ndarray      # (G, P, 3)
    offset_m: np.ndarray    # (G, P)
    origin_m: np.ndarray    # (G, P, 3)
    basis: np.ndarray       # (G, P, 3, 2)
    polygons: tuple         # P arrays (G, K_p, 2)
    edge_alpha: tuple       # P arrays (G, K_p, 2)
    edge_gamma: tuple       # P arrays (G, K_p)
    face: np.ndarray        # (P,)
    same_plane: np.ndarray  # (P, P) bool
    size_m: float
    n_faces: int

    @property
    def n_parts(self) -> int:
        return len(self.polygons)

    @property
    def n_rows(self) -> int:
        return self.normal.shape[0]

    @staticmethod
    def stack(parts: Sequence[PlanarParts]) -> PartsRows:
        """Stack targets of one topology (:func:`topology` equal; else ``ValueError``)."""
        key = topology(parts[0])
        if any(topology(q) != key for q in parts[1:]):
            raise ValueError("the targets' planar parts differ in topology; stack each kind apart")
        n_p = parts[0].n_parts
        return PartsRows(
            np.stack([q.normal for q in parts]), np.stack([q.offset_m for q in parts]),
            np.stack([q.origin_m for q in parts]), np.stack([q.basis for q in parts]),
            tuple(np.stack([q.polygons[i] for q in parts]) for i in range(n_p)),
            tuple(np.stack([q.edge_alpha[i] for q in parts]) for i in range(n_p)),
            tuple(np.stack([q.edge_gamma[i] for q in parts]) for i in range(n_p)),
            parts[0].face, same_plane(parts[0]), max(q.size_m for q in parts),
            parts[0].n_faces)


def same_plane(parts: PlanarParts) -> np.ndarray:
    """(P, P) bool: the two parts lie in one plane (same face, or coplanar to the tolerances
    :data:`PARALLEL_TOL`, :data:`DEPTH_REL_TOL`)."""
    return (parts.face[:, None] == parts.face[None, :]) | \
        coplanar(parts, DEPTH_REL_TOL * parts.size_m, PARALLEL_TOL)


def topology(parts: PlanarParts) -> tuple:
    """What targets must share to be traced together: parts, faces, polygon vertex counts and
    which parts share a plane."""
    return (parts.n_parts, tuple(parts.face.tolist()),
            tuple(len(poly) for poly in parts.polygons),
            same_plane(parts).tobytes())


class _Tracer:
    """Beam tracing of one block of directions over the planar parts of targets.

    ``rows`` holds G targets of one topology; direction j looks at target ``geo[j]`` (one
    target: G = 1, ``geo`` all 0). Per-target quantities are gathered per piece with
    :meth:`_at`; with one target they stay (1, ...) arrays that broadcast over the pieces.
    """

    def __init__(self, rows: PartsRows, geo: np.ndarray, r_hat, theta_hat, phi_hat, k,
                 coat=None, edges=None, edge_sums=None):
        self.p = rows
        #: the edge model (:class:`rcs_solver.edges.EdgeModel`, one target) and the array its
        #: fringe radiation is summed into, (N, F, bucket, rx, tx); None: PO only (issue 22)
        self.edge_model = edges
        self.edge_sums = edge_sums
        self.edge_segments = 0
        #: (part_stack (P,), StackGammas) for coated plates (issue 24), else None: then the
        #: fields are real (M, 2, 3); coated, they are complex (M, F, 2, 3) per frequency
        self.coat = coat
        self.one = rows.n_rows == 1
        self.geo = np.asarray(geo, dtype=np.int64)
        self.r_hat = r_hat
        self.receive = np.stack([theta_hat, phi_hat], axis=1)  # (N, 2, 3)
        self.k = k
        self.same_plane = rows.same_plane
        # signed distances of every part's vertices to every part's plane: [g, a, b] the lowest
        # and highest of part b's over the plane of a (prunes pairs that cannot interact)
        n_p = rows.n_parts
        lo = np.zeros((rows.n_rows, n_p, n_p))
        hi = np.zeros((rows.n_rows, n_p, n_p))
        for b, poly in enumerate(rows.polygons):
            pts = rows.origin_m[:, b, None, :] + poly @ rows.basis[:, b].transpose(0, 2, 1)
            dist = pts @ rows.normal.transpose(0, 2, 1) - rows.offset_m[:, None, :]  # (G,K,P)
            lo[:, :, b], hi[:, :, b] = dist.min(axis=1), dist.max(axis=1)
        self.side_lo, self.side_hi = lo, hi
        self.side_tol = DEPTH_REL_TOL * rows.size_m
        self.line_tol = LINE_REL_TOL * rows.size_m
        self.area_tol = AREA_REL_TOL * rows.size_m ** 2
        self.pieces = 0
        #: per plate: directions from which the radar sees the whole plate (order 1 untouched)
        self.seen_whole: dict[int, np.ndarray] = {}

    def _gammas(self, part: int, d: np.ndarray, n: np.ndarray):
        """Γ_TE, Γ_TM (M, F) of plate ``part``'s stack for beams along ``d`` (M, 3)."""
        part_stack, gammas = self.coat
        cos = np.abs((d * np.broadcast_to(n, d.shape)).sum(axis=1))
        return gammas.at(np.full(len(d), part_stack[part]), cos)

    def _at(self, values: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Per-target ``values`` (G, ...) at the pieces' targets ``g`` (M,): (M, ...), or
        (1, ...) with one target."""
        return values[:1] if self.one else values[g]

    def _sel(self, values: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Rows ``rows`` of a per-piece array from :meth:`_at` (unchanged with one target)."""
        return values if self.one else values[rows]

    def _on_side(self, plane: int, part: int, side: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Rows where part ``part`` reaches into the open half-space of ``plane``'s plane on
        ``side`` (±1 per row): only there can it shadow, or be reached by, a beam on that
        side."""
        return np.where(side > 0, self._at(self.side_hi[:, plane, part], g) > self.side_tol,
                        self._at(self.side_lo[:, plane, part], g) < -self.side_tol)

    # -- geometry of projections ------------------------------------------------------------

    def _map(self, src: int, dst: int, d: np.ndarray, g: np.ndarray):
        """y_dst = A y_src + b: plate ``src``'s plane projected along d̂ (M, 3) onto ``dst``'s;
        (A (M, 2, 2), b (M, 2)), with n̂_dst·d̂ (M,)."""
        p = self.p
        e_dst, e_src = self._at(p.basis[:, dst], g), self._at(p.basis[:, src], g)
        n_dst = self._at(p.normal[:, dst], g)
        nd = (d * n_dst).sum(axis=1)
        ed = (d[:, :, None] * e_dst).sum(axis=1)             # (M, 2): E_dstᵀ d̂
        ne = (n_dst[:, :, None] * e_src).sum(axis=1)         # (m, 2): n̂_dstᵀ E_src
        a = e_dst.transpose(0, 2, 1) @ e_src - ed[:, :, None] * ne[:, None, :] / nd[:, None, None]
        o_src = self._at(p.origin_m[:, src], g)
        b = (e_dst * (o_src - self._at(p.origin_m[:, dst], g))[:, :, None]).sum(axis=1) \
            + ed * ((self._at(p.offset_m[:, dst], g) - (n_dst * o_src).sum(axis=1)) / nd)[:, None]
        return a, b, nd

    def _depth(self, on: int, plane: int, d: np.ndarray, g: np.ndarray):
        """u(y) = a·y + c: distance back along −d̂ from the point y of plate ``on`` to the plane
        of ``plane`` (M rows; valid where |n̂_plane·d̂| > 0)."""
        p = self.p
        n = self._at(p.normal[:, plane], g)
        nd = (d * n).sum(axis=1)
        safe = np.where(np.abs(nd) > EDGE_ON_COS, nd, 1.0)
        a = (self._at(p.basis[:, on], g) * n[:, :, None]).sum(axis=1) / safe[:, None]
        c = ((n * self._at(p.origin_m[:, on], g)).sum(axis=1)
             - self._at(p.offset_m[:, plane], g)) / safe
        return a, c

    def _shadow(self, on: int, occ: int, d: np.ndarray, source: int | None, g: np.ndarray):
        """Half-planes (in plate ``on``'s coordinates) of the points whose line back along −d̂
        crosses plate ``occ`` before reaching the source: the radar (``source`` None) or the
        plane of plate ``source``. Rows where ``occ`` is edge-on get an empty region."""
        tol = self.line_tol
        a_u, c_u = self._depth(on, occ, d, g)
        planes = [(a_u, c_u - tol)]                      # occ lies behind the point (u > 0)
        if source is not None:
            a_s, c_s = self._depth(on, source, d, g)
            planes.append((a_s - a_u, c_s - c_u - tol))  # ... and before the source plane
        n_occ = self._at(self.p.normal[:, occ], g)
        edge_on = np.abs((d * n_occ).sum(axis=1)) <= EDGE_ON_COS
        a_m, b_m, nd = self._map(on, occ, np.where(edge_on[:, None], n_occ, d), g)
        alphas = self._at(self.p.edge_alpha[occ], g)     # (m, K, 2)
        gammas = self._at(self.p.edge_gamma[occ], g)     # (m, K)
        for i in range(alphas.shape[1]):
            alpha = alphas[:, i]
            planes.append((alpha[:, 0, None] * a_m[:, 0, :] + alpha[:, 1, None] * a_m[:, 1, :],
                           (b_m * alpha).sum(axis=1) + gammas[:, i] - tol))
        if edge_on.any():
            a0, c0 = planes[0]
            planes[0] = (np.where(edge_on[:, None], 0.0, a0), np.where(edge_on, -1.0, c0))
        return planes

    def _unshadowed(self, beams: _Beams, on: int, d: np.ndarray, source: int | None
                    ) -> tuple[_Beams, np.ndarray]:
        """``beams`` on plate ``on`` minus the shadows along d̂ of every plate of another face
        (and not of ``source``'s face); with a flag per piece: no shadow touched its beam."""
        p = self.p
        skip = self.same_plane[on] | (False if source is None else self.same_plane[source])
        intact = np.ones(beams.count, dtype=bool)
        for occ in range(p.n_parts):
            if beams.count == 0:
                break
            if skip[occ]:
                continue
            g = self.geo[beams.dirs]
            # the beam arrives on `on` from the side -sign(n̂·d̂): a shadow comes from there
            n_on = self._at(p.normal[:, on], g)
            near = self._on_side(on, occ, -np.sign((d * n_on).sum(axis=1)), g)
            if not near.any():
                continue
            if near.all():
                verts, parent, whole = subtract(beams.verts,
                                                self._shadow(on, occ, d, source, g),
                                                self.area_tol)
                beams = beams.take(parent, verts)
                d = d[parent]
                intact = intact[parent] & whole
                continue
            rows = np.flatnonzero(near)
            rest = np.flatnonzero(~near)
            verts, parent, whole = subtract(beams.verts[rows],
                                            self._shadow(on, occ, d[rows], source, g[rows]),
                                            self.area_tol)
            parent = rows[parent]
            beams = _Beams.join([beams.take(rest), beams.take(parent, verts)]) or \
                beams.take(rest)
            d = np.concatenate([d[rest], d[parent]])
            intact = np.concatenate([intact[rest], intact[parent] & whole])
        return beams, intact

    # -- tracing ------------------------------------------------------------------------------

    def first_bounce(self, q: int) -> _Beams:
        """Order 1 on plate ``q``: the plate as the radar sees it."""
        d0 = -self.r_hat
        n_q = self._at(self.p.normal[:, q], self.geo)
        lit = np.flatnonzero(np.abs((d0 * n_q).sum(axis=1)) > EDGE_ON_COS)
        poly = self.p.polygons[q]
        verts = np.broadcast_to(poly[0], (len(lit),) + poly.shape[1:]).copy() if self.one \
            else poly[self.geo[lit]]
        e0 = self.receive[lit].copy()
        if self.coat is not None:
            e0 = np.broadcast_to(e0[:, None], (len(lit), len(self.k), 2, 3)).astype(complex)
        beams = _Beams(lit, verts, d0[lit], np.zeros(len(lit)), e0)
        beams, intact = self._unshadowed(beams, q, beams.d, None)
        seen = np.zeros(len(self.r_hat), dtype=bool)
        seen[beams.dirs[intact]] = True
        self.seen_whole[q] = seen
        return beams

    def next_bounce(self, beams: _Beams, p_src: int, q: int) -> _Beams | None:
        """The beams on plate ``p_src`` reflected and carried to plate ``q``."""
        p = self.p
        g = self.geo[beams.dirs]
        n, h = self._at(p.normal[:, p_src], g), self._at(p.offset_m[:, p_src], g)
        nd = (beams.d * n).sum(axis=1)
        d = beams.d - 2.0 * nd[:, None] * n
        # the reflected beam leaves into the half-space it came from, -sign(n̂·d̂_in)
        rows = np.flatnonzero(
            (np.abs((d * self._at(p.normal[:, q], g)).sum(axis=1)) > EDGE_ON_COS)
            & self._on_side(p_src, q, -np.sign(nd), g))
        if len(rows) == 0:
            return None
        d, g_r = d[rows], g[rows]
        a_m, b_m, _ = self._map(p_src, q, d, g_r)
        src = beams.verts[rows]
        verts = np.stack([a_m[:, None, 0, 0] * src[..., 0] + a_m[:, None, 0, 1] * src[..., 1],
                          a_m[:, None, 1, 0] * src[..., 0] + a_m[:, None, 1, 1] * src[..., 1]],
                         axis=2) + b_m[:, None, :]
        # the part of plate q that lies ahead of the source plate along d̂ (u_src > tol), and
        # inside plate q's edges
        a_s, c_s = self._depth(q, p_src, d, g_r)
        verts, keep = clip(verts, a_s, c_s - self.line_tol, self.area_tol)
        rows, d, g_r = rows[keep], d[keep], g_r[keep]
        alphas, gammas = p.edge_alpha[q], p.edge_gamma[q]   # (G, K, 2), (G, K)
        for i in range(alphas.shape[1]):
            if len(rows) == 0:
                return None
            m = len(rows)
            alpha = np.broadcast_to(alphas[0, i], (m, 2)) if self.one else alphas[g_r, i]
            gamma = np.full(m, gammas[0, i]) if self.one else gammas[g_r, i]
            verts, keep = clip(verts, alpha, gamma, self.area_tol)
            rows, d, g_r = rows[keep], d[keep], g_r[keep]
        if len(rows) == 0:
            return None
        e = beams.e[rows]
        n_r = self._sel(n, rows)
        if self.coat is None:
            e_out = -e + 2.0 * (e * n_r[:, None, :]).sum(axis=2)[:, :, None] * n_r[:, None, :]
        else:
            d_in = beams.d[rows]
            gte, gtm = self._gammas(p_src, d_in, np.broadcast_to(n_r, d_in.shape))
            e_out = reflect_fields(e, d_in, np.broadcast_to(n_r, d_in.shape), gte, gtm)
        c_out = beams.c[rows] + 2.0 * nd[rows] * self._sel(h, rows)
        out = _Beams(beams.dirs[rows], verts, d, c_out, e_out)
        return self._unshadowed(out, q, d, p_src)[0]

    def radiate(self, beams: _Beams, q: int, order: int, sums: np.ndarray) -> None:
        """Add the PO radiation of the footprints ``beams`` on plate ``q`` to ``sums``
        (N, F, bucket, rx, tx), where the radar sees them (always at order 1)."""
        p = self.p
        if order > 1:
            r = self.r_hat[beams.dirs]
            n = self._at(p.normal[:, q], self.geo[beams.dirs])
            lit_normal_sign = -np.sign((beams.d * n).sum(axis=1))
            beams = beams.take(np.flatnonzero(lit_normal_sign * (r * n).sum(axis=1) > 0.0))
            if beams.count == 0:
                return
            whole = self.seen_whole.get(q)
            check = np.arange(beams.count) if whole is None else \
                np.flatnonzero(~whole[beams.dirs])
            if len(check):
                shadowed = beams.take(check)
                shadowed = self._unshadowed(shadowed, q, -self.r_hat[shadowed.dirs], None)[0]
                rest = np.ones(beams.count, dtype=bool)
                rest[check] = False
                beams = _Beams.join([beams.take(np.flatnonzero(rest)), shadowed])
                if beams is None:
                    return
        if self.edge_model is not None:  # the footprints' sides on free edges (rcs_solver.edges)
            self.edge_segments += self.edge_model.radiate(
                beams, q, self.r_hat, self.receive, self.k, order_bucket(order), self.edge_sums)
        self.pieces += beams.count
        g = self.geo[beams.dirs]
        n = self._at(p.normal[:, q], g)
        w = self.r_hat[beams.dirs] - beams.d              # (M, 3)
        w_plane = (w[:, :, None] * self._at(p.basis[:, q], g)).sum(axis=1)  # in-plane r̂ − d̂
        path = (w * self._at(p.origin_m[:, q], g)).sum(axis=1) - beams.c   # (M,) m
        orientation = np.sign(signed_area(beams.verts))
        # J = 2 n̂ × H with n̂ on the lit side (n̂·d̂ < 0), as the ray engine's two-sided hits.
        # P is linear in n̂ and the integral above is unsigned (orientation), so a part stored
        # with the other normal (a face merged with a coplanar end cap of another box, a plate
        # wound backwards, a plate lit from behind) radiated with the wrong sign until
        # 2026-12-21: a thick square trihedral's triple bounce came out 14.4 dBsm, not 23.96
        n = np.where(((beams.d * n).sum(axis=1) > 0.0)[:, None], -n, n)
        if self.coat is None:
            pol = polarization_factors(beams.d, n, beams.e, self.receive[beams.dirs])
        else:  # (M, F, 2, 2): the stack's Γ in the currents (rcs_solver.layered_po)
            gte, gtm = self._gammas(q, beams.d, n)
            pol = coated_polarization_factors(beams.d, n, beams.e, self.receive[beams.dirs],
                                              self.r_hat[beams.dirs], gte, gtm)
        bucket = order_bucket(order)
        # frequencies in chunks: (M, F, K) temporaries stay below ~2^21 elements
        step = max(1, (1 << 21) // max(1, beams.count * beams.verts.shape[1]))
        for f0 in range(0, len(self.k), step):
            k = self.k[f0:f0 + step]
            gk = k[None, :, None] * w_plane[:, None, :]                   # (M, F, 2)
            integral = polygon_phase_integral(beams.verts, gk) * orientation[:, None]
            amp = (-1j * k / math.sqrt(4.0 * math.pi))[None, :] \
                * np.exp(1j * k[None, :] * path[:, None]) * integral
            p_f = pol[:, None, :, :] if self.coat is None else pol[:, f0:f0 + step]
            contrib = amp[:, :, None, None] * p_f                         # (M, F, 2, 2)
            np.add.at(sums[:, f0:f0 + step, bucket], beams.dirs, contrib)


def trace_block(parts: PlanarParts | PartsRows, r_hat: np.ndarray, theta_hat: np.ndarray,
                phi_hat: np.ndarray, k: np.ndarray, max_bounces: int,
                counters: dict | None = None, geo: np.ndarray | None = None,
                coat=None, edges=None, edge_sums: np.ndarray | None = None) -> np.ndarray:
    """Raw PO sums S (N, F, bucket, rx, tx), m, of the directions r̂ (N, 3) at wavenumbers k.

    ``parts``: one target's planar parts, or G targets of one topology (:class:`PartsRows`)
    with ``geo`` (N,) the target each direction looks at. ``coat``: ``(part_stack (P,),
    rcs_solver.layers.StackGammas)`` for plates under layer stacks (issue 24), the
    coefficients at the frequencies of ``k``; None: bare metal. ``edges``: an
    :class:`rcs_solver.edges.EdgeModel` of the one target, whose fringe radiation of the lit
    free-edge pieces is added to ``edge_sums`` (N, F, bucket, rx, tx) (issue 22)."""
    rows = parts if isinstance(parts, PartsRows) else PartsRows.stack([parts])
    if geo is None:
        if rows.n_rows != 1:
            raise ValueError("geo is required with several targets")
        geo = np.zeros(len(r_hat), dtype=np.int64)
    if edges is not None and (rows.n_rows != 1 or edge_sums is None):
        raise ValueError("edge currents need one target and an edge_sums array")
    tracer = _Tracer(rows, geo, r_hat, theta_hat, phi_hat, k, coat, edges, edge_sums)
    sums = np.zeros((len(r_hat), len(k), N_BUCKETS, 2, 2), dtype=np.complex128)
    beams = {}
    for q in range(rows.n_parts):
        b = tracer.first_bounce(q)
        if b.count:
            tracer.radiate(b, q, 1, sums)
            beams[q] = b
    for order in range(2, max_bounces + 1):
        arriving: dict[int, list[_Beams]] = {}
        for p_src, b in beams.items():
            for q in range(rows.n_parts):
                if tracer.same_plane[p_src, q]:
                    continue
                out = tracer.next_bounce(b, p_src, q)
                if out is not None and out.count:
                    arriving.setdefault(q, []).append(out)
        beams = {}
        for q, lists in arriving.items():
            joined = _Beams.join(lists)
            if joined is not None:
                tracer.radiate(joined, q, order, sums)
                beams[q] = joined
        if not beams:
            break
    if counters is not None:
        counters["pieces"] = counters.get("pieces", 0) + tracer.pieces
        if edges is not None:
            counters["edge_segments"] = counters.get("edge_segments", 0) + tracer.edge_segments
    return sums


def solve_beams(mesh, freq_hz, theta_rad, phi_rad, *, max_bounces: int = DEFAULT_MAX_BOUNCES,
                orders: Sequence[int] | None = None, target_attrs: dict | None = None,
                stats: dict | None = None, max_parts: int = MAX_PARTS,
                parts: PlanarParts | None = None, threads: int | None = None,
                coating=None, edges: str = "none") -> Solution:
    """Monostatic scattering matrix of a flat-plate PEC mesh on ``theta_rad × phi_rad`` by
    exact beam tracing, as the :class:`rcs_solver.api.Solution` of :func:`rcs_solver.api.solve`
    (same dims, order buckets, conventions; ``attrs["method"] == "beams"``, ``n_rays`` 0).

    ``mesh``: anything with ``vertices`` (m) and ``faces``; its triangles are merged into planar
    faces (:func:`rcs_solver.beams_faces.planar_parts`; ``parts`` may pass that result in). More
    than ``max_parts`` convex plate parts is refused (:class:`InputError`). ``max_bounces`` and
    ``orders`` as in :func:`rcs_solver.api.solve`; ``stats`` receives counters. ``threads``:
    blocks of directions traced in parallel (default: ``$CORNERCAL_DRJIT_THREADS`` when set,
    else the CPUs this process may use). The result does not depend on it beyond rounding.
    ``coating``: a :class:`geometry.coating.Coating` of the mesh's triangles (issue 24): the
    plates under layer stacks reflect and radiate with the stacks' Γ
    (:mod:`rcs_solver.layered_po`); a part whose triangles carry different stacks is refused.
    ``edges``: "none" (PO only; the result is bit-identical to before issue 22) or "mec":
    Michaeli's fringe equivalent edge currents on the lit pieces of the plates' free edges
    (:mod:`rcs_solver.edges`, :mod:`rcs_solver.mec`; fold/hinge edges left out), at every
    bounce order, into the Solution's separate edge bucket ``s_edge``; refused on coated
    plates (:class:`InputError`).
    """
    freq = validate_frequencies(freq_hz)
    theta, phi = validate_angles(theta_rad, phi_rad)
    _, mb, sel = validate_settings(DEFAULT_RAYS_PER_WAVELENGTH, max_bounces, orders)
    edges = validate_edges(edges)
    if edges == "mec" and coating is not None and coating.any:
        raise InputError("--edges", "mec is not available on coated plates yet (the edge "
                         "coefficients are those of a bare PEC half-plane); use --edges none",
                         edges)
    t_start = time.perf_counter()
    if parts is None or coating is not None:
        vertices, faces, keep = check_mesh_kept(mesh)
        if parts is None:
            parts = planar_parts(vertices, faces)
    check_part_count(parts, max_parts)
    coat = None
    if coating is not None and coating.any:
        part_stack = part_labels(parts, vertices, faces, coating.kept(keep).face_stack)
        if part_stack is None:
            raise InputError("--coating-plates", "must coat whole flat plates for --method "
                             "beams (a flat part carries two stacks); use --method rays",
                             coating.spec)
        coat = (part_stack, StackGammas(coating.resolved(freq), freq))
    check_request_memory(len(theta), len(phi), len(freq), 1)
    k = 2.0 * math.pi * freq / C0_M_PER_S
    th_grid, ph_grid = np.meshgrid(theta, phi, indexing="ij")
    r_hat, theta_hat, phi_hat = radar_basis(th_grid.ravel(), ph_grid.ravel())
    n_dir = len(r_hat)
    sums = np.empty((n_dir, len(freq), N_BUCKETS, 2, 2), dtype=np.complex128)
    edge_model = EdgeModel(parts) if edges == "mec" else None
    edge_sums = np.zeros_like(sums) if edge_model is not None else None
    if threads is None:
        env = os.environ.get(THREADS_ENV, "").strip()
        threads = int(env) if env.isdigit() and int(env) >= 1 else usable_cpu_count()
    if isinstance(threads, bool) or int(threads) != threads or int(threads) < 1:
        raise InputError("threads", "must be a whole number >= 1", threads)
    n_blocks = max(-(-n_dir // DIRECTION_BLOCK),
                   min(int(threads), n_dir // MIN_DIRECTIONS_PER_THREAD))
    bounds = np.linspace(0, n_dir, n_blocks + 1).round().astype(int)
    block_counters = [{"pieces": 0} for _ in range(n_blocks)]

    def run(i: int) -> None:
        lo, hi = bounds[i], bounds[i + 1]
        if edge_model is None:
            sums[lo:hi] = trace_block(parts, r_hat[lo:hi], theta_hat[lo:hi], phi_hat[lo:hi], k,
                                      mb, block_counters[i], coat=coat)
        else:
            sums[lo:hi] = trace_block(parts, r_hat[lo:hi], theta_hat[lo:hi], phi_hat[lo:hi], k,
                                      mb, block_counters[i], coat=coat, edges=edge_model,
                                      edge_sums=edge_sums[lo:hi])

    if n_blocks > 1 and int(threads) > 1:
        with ThreadPoolExecutor(max_workers=min(int(threads), n_blocks)) as pool:
            list(pool.map(run, range(n_blocks)))
    else:
        for i in range(n_blocks):
            run(i)
    counters = {"pieces": sum(c["pieces"] for c in block_counters), "threads": int(threads)}
    s_order = sums.reshape(len(theta), len(phi), len(freq), N_BUCKETS, 2, 2) \
        .transpose(3, 2, 0, 1, 4, 5)
    s_edge = None
    edge_attrs = {}
    if edge_model is not None:
        s_edge = edge_sums.reshape(len(theta), len(phi), len(freq), N_BUCKETS, 2, 2) \
            .transpose(3, 2, 0, 1, 4, 5)
        counters["edge_segments"] = sum(c.get("edge_segments", 0) for c in block_counters)
        fe = edge_model.edges
        edge_attrs = {"edges": "mec", "edge_model": EDGE_MODEL_DESCRIPTION,
                      "edge_free_segments": int(fe.free_segments),
                      "edge_free_length_m": fe.total_length_m,
                      "edge_junctions_left_out": int(fe.junction_segments),
                      "edge_segments_total": int(counters["edge_segments"])}
    elapsed = time.perf_counter() - t_start
    counters["seconds"] = elapsed
    if stats is not None:
        stats.update(counters)
    attrs = solution_attrs(
        "beams", "exact polygon-beam tracing of flat plates (clipping per bounce) with "
        "closed-form PO of every footprint (Gordon 1975)", mb, sel, parts.n_faces, elapsed,
        target_attrs, n_parts=parts.n_parts, beam_pieces_total=int(counters["pieces"]),
        threads=int(threads), **(coating.attrs() if coat is not None else {}), **edge_attrs)
    n_rays = np.zeros((len(theta), len(phi)), dtype=np.int64)
    if s_edge is None:
        return Solution(freq, theta, phi, s_order, sel, n_rays, attrs)
    return Solution(freq, theta, phi, s_order, sel, n_rays, attrs, s_edge=s_edge)


def solve_beams_dataset(mesh, freq_hz, theta_rad, phi_rad, **kwargs):
    """:func:`solve_beams` as the xarray Dataset (what :func:`rcs_solver.api.solve` returns)."""
    return solve_beams(mesh, freq_hz, theta_rad, phi_rad, **kwargs).dataset()

"""Free edges of a target's planar parts, and their lit segments under each beam footprint.

The beam engine (:mod:`rcs_solver.beams`) knows each footprint as a convex polygon on a planar
part. Where a side of that polygon lies on a *free edge* of the plate, the beam lights that
piece of the edge, and the edge radiates a fringe field beside the footprint's PO
(:mod:`rcs_solver.mec`, Michaeli's equivalent edge currents of the half-plane).

Free edge: a piece of a part's polygon side that lies on no other part (within
:data:`EDGE_REL_TOL` of the target's size). A side shared with a coplanar neighbour part (two
triangles of one flat plate, or two convex parts of one face) is a seam of one plate: no edge.
A side lying on a non-coplanar part — the fold between two plates of a trihedral or dihedral,
the rims of a thick plate's box — is a junction: a concave hinge wedge (exterior angle π/2 for
the trihedral's folds) or a convex 3π/2 rim. Neither is a half-plane, so both are left out
(counted in :attr:`FreeEdges.junction_segments`); only zero-thickness plates' outer boundaries
get edge currents. Pieces are found as parameter intervals along each side: the part of the
side that lies in another part's plane and inside its polygon is covered; what is left is free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcs_solver.beams_clip import following
from rcs_solver.beams_faces import PlanarParts, coplanar
from rcs_solver.mec import edge_amplitudes, fringe_vectors, segment_phase_integral

#: Distance (relative to the target size) within which a point lies on a line or plane.
EDGE_REL_TOL = 1e-9
#: Edge pieces shorter than this × size are dropped.
MIN_PIECE_REL = 1e-9

EDGE_MODELS = ("none", "mec")
EDGE_MODEL_DESCRIPTION = ("Michaeli's fringe equivalent edge currents of the PEC half-plane "
                          "(1984, 1986; off-cone form, exact ray-coordinate integral) on the lit "
                          "pieces of free plate edges, every bounce order; fold/hinge and thick "
                          "rims, edge-edge, edge-then-bounce and corner terms left out")


@dataclass(frozen=True)
class FreeEdges:
    """Free edge segments of each part, in the part's plane coordinates (P tuples of arrays):
    ``start``/``end`` (F_p, 2) m, ``alpha`` (F_p, 2) the unit in-plane normal pointing into the
    part, ``gamma`` (F_p,) with α·y + γ = 0 on the edge line; counts of the sides' pieces."""

    start: tuple
    end: tuple
    alpha: tuple
    gamma: tuple
    free_segments: int
    seam_segments: int
    junction_segments: int
    size_m: float

    @property
    def total_length_m(self) -> float:
        return float(sum(np.linalg.norm(e - s, axis=1).sum()
                         for s, e in zip(self.start, self.end, strict=True)))


def _covered_interval(a3, b3, parts: PlanarParts, q: int, tol: float):
    """Parameter interval [t0, t1] ⊂ [0, 1] of the segment a3 → b3 (3-D) lying in part q
    (its plane and its polygon, to ``tol``), or None."""
    n, h = parts.normal[q], parts.offset_m[q]
    if abs(n @ a3 - h) > tol or abs(n @ b3 - h) > tol:
        return None
    ya = parts.basis[q].T @ (a3 - parts.origin_m[q])
    yb = parts.basis[q].T @ (b3 - parts.origin_m[q])
    t0, t1 = 0.0, 1.0
    for alpha, gamma in zip(parts.edge_alpha[q], parts.edge_gamma[q], strict=True):
        va, vb = alpha @ ya + gamma, alpha @ yb + gamma   # ≥ 0 inside
        if va < -tol and vb < -tol:
            return None
        # an end outside by more than tol: cut at the crossing of the polygon's own side
        if va < -tol:
            t0 = max(t0, va / (va - vb))
        elif vb < -tol:
            t1 = min(t1, va / (va - vb))
    return (t0, t1) if t1 > t0 else None


def free_edges(parts: PlanarParts, rel_tol: float = EDGE_REL_TOL) -> FreeEdges:
    """The free edges of ``parts`` (module docstring)."""
    tol = rel_tol * parts.size_m
    min_len = MIN_PIECE_REL * parts.size_m
    # one plane: as rcs_solver.beams.same_plane (same face, or coplanar to 1e-9 of the size)
    same = (parts.face[:, None] == parts.face[None, :]) | coplanar(parts, tol, 1e-12)
    starts, ends, alphas, gammas = [], [], [], []
    n_free = n_seam = n_junction = 0
    for p, poly in enumerate(parts.polygons):
        s_list, e_list, a_list, g_list = [], [], [], []
        nxt = np.roll(poly, -1, axis=0)
        for i in range(len(poly)):
            ya, yb = poly[i], nxt[i]
            length = float(np.linalg.norm(yb - ya))
            if length <= min_len:
                continue
            a3 = parts.origin_m[p] + parts.basis[p] @ ya
            b3 = parts.origin_m[p] + parts.basis[p] @ yb
            covered = []
            for q in range(parts.n_parts):
                if q == p:
                    continue
                iv = _covered_interval(a3, b3, parts, q, tol)
                # (the tolerance widens a neighbour by tol: a touch at a vertex is no cover)
                if iv is not None and (iv[1] - iv[0]) * length > 4.0 * tol + min_len:
                    covered.append(iv)
                    if same[p, q]:
                        n_seam += 1
                    else:
                        n_junction += 1
            # the complement of the union of the covered intervals in [0, 1]
            covered.sort()
            pos = 0.0
            free = []
            for t0, t1 in covered:
                if t0 > pos:
                    free.append((pos, t0))
                pos = max(pos, t1)
            if pos < 1.0:
                free.append((pos, 1.0))
            for t0, t1 in free:
                if (t1 - t0) * length <= min_len:
                    continue
                s_list.append(ya + t0 * (yb - ya))
                e_list.append(ya + t1 * (yb - ya))
                a_list.append(parts.edge_alpha[p][i])
                g_list.append(parts.edge_gamma[p][i])
                n_free += 1
        starts.append(np.array(s_list, float).reshape(-1, 2))
        ends.append(np.array(e_list, float).reshape(-1, 2))
        alphas.append(np.array(a_list, float).reshape(-1, 2))
        gammas.append(np.array(g_list, float).reshape(-1))
    return FreeEdges(tuple(starts), tuple(ends), tuple(alphas), tuple(gammas), n_free, n_seam,
                     n_junction, parts.size_m)


def lit_segments(verts: np.ndarray, edges: FreeEdges, q: int):
    """Sides of the footprints ``verts`` (M, K, 2) (part q's coordinates, convex, padded)
    that lie on part q's free edges: (row (S,), free-edge index (S,), y0 (S, 2), y1 (S, 2)),
    the common part of the side and the free segment."""
    tol = EDGE_REL_TOL * edges.size_m
    min_len = MIN_PIECE_REL * edges.size_m
    start, end = edges.start[q], edges.end[q]
    rows, which, y0s, y1s = [], [], [], []
    if len(start) == 0 or len(verts) == 0:
        return (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)),
                np.zeros((0, 2)))
    nxt = following(verts)
    for f in range(len(start)):
        alpha, gamma = edges.alpha[q][f], edges.gamma[q][f]
        da = verts @ alpha + gamma
        db = nxt @ alpha + gamma
        seg = end[f] - start[f]
        length = float(np.linalg.norm(seg))
        tau = seg / length
        ua = (verts - start[f]) @ tau
        ub = (nxt - start[f]) @ tau
        lo = np.maximum(np.minimum(ua, ub), 0.0)
        hi = np.minimum(np.maximum(ua, ub), length)
        on = (np.abs(da) <= tol) & (np.abs(db) <= tol) & (hi - lo > min_len)
        m, i = np.nonzero(on)
        if len(m) == 0:
            continue
        rows.append(m)
        which.append(np.full(len(m), f))
        y0s.append(start[f] + lo[m, i, None] * tau)
        y1s.append(start[f] + hi[m, i, None] * tau)
    if not rows:
        return (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)),
                np.zeros((0, 2)))
    return np.concatenate(rows), np.concatenate(which), np.concatenate(y0s), np.concatenate(y1s)


class EdgeModel:
    """The ``mec`` edge model of one target for the beam tracer: its free edges and the
    radiation of the lit pieces (:meth:`radiate`). One target only (not the stacked rows of
    :mod:`rcs_solver.beams_batch`)."""

    def __init__(self, parts: PlanarParts):
        self.parts = parts
        self.edges = free_edges(parts)

    def radiate(self, beams, q: int, r_hat: np.ndarray, receive: np.ndarray, k: np.ndarray,
                bucket: int, edge_sums: np.ndarray) -> int:
        """Add the fringe radiation of part q's free-edge pieces under the footprints
        ``beams`` (a :class:`rcs_solver.beams._Beams`, already limited to what the radar
        sees) to ``edge_sums`` (N, F, bucket, rx, tx); returns the number of pieces."""
        rows, which, y0, y1 = lit_segments(beams.verts, self.edges, q)
        if len(rows) == 0:
            return 0
        p = self.parts
        basis, origin, normal = p.basis[q], p.origin_m[q], p.normal[q]
        x0 = origin + y0 @ basis.T
        x1 = origin + y1 @ basis.T
        d = beams.d[rows]
        x_in = self.edges.alpha[q][which] @ basis.T                   # (S, 3) into the plate
        n_lit = np.where(((d @ normal) > 0.0)[:, None], -normal, normal)
        t = np.cross(x_in, n_lit)
        dirs = beams.dirs[rows]
        s_hat = r_hat[dirs]
        fringe = fringe_vectors(d, t, x_in, n_lit, beams.e[rows], s_hat)  # (S, tx, 3)
        w = s_hat - d
        step = max(1, (1 << 20) // max(1, len(rows)))
        for f0 in range(0, len(k), step):
            kf = k[f0:f0 + step]
            seg = segment_phase_integral(x0, x1, w, kf)
            amp = edge_amplitudes(fringe, receive[dirs], beams.c[rows], seg, kf)
            np.add.at(edge_sums[:, f0:f0 + step, bucket], dirs, amp)
        return len(rows)


def validate_edges(edges) -> str:
    """``none`` or ``mec`` (the ``--edges`` option)."""
    if edges not in EDGE_MODELS:
        from geometry.errors import InputError

        raise InputError("--edges", f"must be one of {', '.join(EDGE_MODELS)}", edges)
    return str(edges)

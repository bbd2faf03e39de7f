"""Exact clipping of many convex polygons by half-planes at once (numpy), for the beam engine.

A batch of M convex polygons is an array ``verts`` (M, K, 2): each row's vertices in order,
padded to K by repeating its last vertex (a repeated vertex adds a zero-length edge, which
changes neither the polygon nor its integrals). A half-plane per row is (a (M, 2), c (M,)):
the points y with a·y + c ≥ 0.

* :func:`clip` is Sutherland–Hodgman against one half-plane per row, vectorised over rows:
  exact up to float64 rounding of the crossing points (a convex polygon cut by a line is the
  convex polygon of its inside vertices and the two crossings);
* :func:`subtract` removes a convex region B = ∩ᵢ {aᵢ·y + cᵢ > 0} from every row:
  A − B = ∪ᵢ (A ∩ H₁ ∩ … ∩ H_{i−1} ∩ ¬Hᵢ), disjoint convex pieces (only the rows that B may
  touch are cut; a row outside one Hᵢ entirely keeps its polygon, a row inside all is dropped).

Pieces of area at most ``area_tol`` are dropped (they are slivers of rounding or of a cut
along an edge; the caller sets the tolerance far below anything that radiates).
"""

from __future__ import annotations

import numpy as np


def following(a: np.ndarray) -> np.ndarray:
    """Each row's entries shifted by one, cyclically: ``following(a)[:, i] = a[:, i + 1]``
    (``np.roll(a, -1, axis=1)`` without its per-call overhead, which dominates small batches)."""
    return np.concatenate([a[:, 1:], a[:, :1]], axis=1)


def signed_area(verts: np.ndarray) -> np.ndarray:
    """Signed areas (M,) of padded polygons (M, K, 2) (shoelace; > 0 counter-clockwise)."""
    x, y = verts[..., 0], verts[..., 1]
    xn, yn = following(x), following(y)
    return 0.5 * (x * yn - xn * y).sum(axis=1)


def pad(verts: np.ndarray, k: int) -> np.ndarray:
    """Rows padded to ``k`` vertices by repeating the last one."""
    if verts.shape[1] >= k:
        return verts
    extra = np.repeat(verts[:, -1:, :], k - verts.shape[1], axis=1)
    return np.concatenate([verts, extra], axis=1)


def values(verts: np.ndarray, a: np.ndarray, c: np.ndarray) -> np.ndarray:
    """a·y + c at every vertex, (M, K)."""
    return verts[..., 0] * a[:, 0:1] + verts[..., 1] * a[:, 1:2] + c[:, None]


def _cut(verts: np.ndarray, s: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Sutherland–Hodgman of rows that cross their line: inside vertices and crossings, in
    order, padded (rows keep at least 3 entries; empty results are removed by area)."""
    m, k, _ = verts.shape
    nxt = following(verts)
    s_next = following(s)
    crossing = inside != following(inside)
    t = np.where(crossing, s / np.where(crossing, s - s_next, 1.0), 0.0)
    cross_pts = verts + t[..., None] * (nxt - verts)
    keep_vertex = inside.copy()
    keep_vertex[:, 1:] &= np.any(verts[:, 1:] != verts[:, :-1], axis=2)  # padding repeats
    mask = np.stack([keep_vertex, crossing], axis=2).reshape(m, 2 * k)
    cand = np.stack([verts, cross_pts], axis=2).reshape(m, 2 * k, 2)
    count = mask.sum(axis=1)
    k_out = max(3, int(count.max()))
    pos = np.cumsum(mask, axis=1) - 1
    out = np.zeros((m, k_out, 2))
    rr, cc = np.nonzero(mask)
    out[rr, pos[rr, cc]] = cand[rr, cc]
    fill = np.minimum(np.arange(k_out)[None, :], np.maximum(count - 1, 0)[:, None])
    return np.take_along_axis(out, fill[..., None], axis=1)


def clip(verts: np.ndarray, a: np.ndarray, c: np.ndarray, area_tol: float
         ) -> tuple[np.ndarray, np.ndarray]:
    """Each row ∩ {a·y + c ≥ 0}: ``(verts_out, rows)`` with the non-empty results only and
    ``rows`` their indices into the input. Rows wholly inside are returned as they are."""
    m = verts.shape[0]
    if m == 0:
        return verts, np.zeros(0, dtype=np.int64)
    s = values(verts, a, c)
    inside = s >= 0.0
    all_in = inside.all(axis=1)
    if all_in.all():
        return verts, np.arange(m)
    cut = np.flatnonzero(inside.any(axis=1) & ~all_in)
    whole = np.flatnonzero(all_in)
    if len(cut) == 0:
        return verts[whole], whole
    pieces = _cut(verts[cut], s[cut], inside[cut])
    big = np.abs(signed_area(pieces)) > area_tol
    pieces, cut = pieces[big], cut[big]
    k = max(verts.shape[1], pieces.shape[1])
    out = np.concatenate([pad(verts[whole], k), pad(pieces, k)])
    rows = np.concatenate([whole, cut])
    return out, rows


def subtract(verts: np.ndarray, planes: list[tuple[np.ndarray, np.ndarray]], area_tol: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each row minus B = ∩ᵢ {aᵢ·y + cᵢ > 0} (``planes``: (aᵢ (M, 2), cᵢ (M,)) per row), as
    disjoint convex pieces: ``(verts_out, parent, intact)`` with ``parent`` the input row of
    each piece and ``intact`` True where the row was outside B entirely (kept as it was).

    The half-planes are tested in their order on the rows still undecided: put first those
    most likely to hold a row outside (the depth conditions of a shadow)."""
    m = verts.shape[0]
    if m == 0 or not planes:
        return verts, np.arange(m), np.ones(m, dtype=bool)
    alive = np.arange(m)
    inside_all = np.ones(m, dtype=bool)
    for a, c in planes:
        if len(alive) == 0:
            break
        s = values(verts[alive], a[alive], c[alive])
        inside_all[alive] &= s.min(axis=1) > 0.0
        alive = alive[s.max(axis=1) > 0.0]
    intact = np.ones(m, dtype=bool)
    intact[alive] = False
    keep = np.flatnonzero(intact)
    work = alive[~inside_all[alive]]
    if len(alive) == 0:
        return verts, np.arange(m), intact
    out_verts = [verts[keep]]
    out_parent = [keep]
    cur, cur_rows = verts[work], work
    for a, c in planes:
        if len(cur_rows) == 0:
            break
        aa, cc = a[cur_rows], c[cur_rows]
        piece, rows = clip(cur, -aa, -cc, area_tol)
        out_verts.append(piece)
        out_parent.append(cur_rows[rows])
        cur, rows = clip(cur, aa, cc, area_tol)
        cur, cur_rows = cur, cur_rows[rows]
    k_max = max(v.shape[1] for v in out_verts)
    parent = np.concatenate(out_parent)
    return (np.concatenate([pad(v, k_max) for v in out_verts]), parent,
            np.concatenate([np.ones(len(keep), dtype=bool),
                            np.zeros(len(parent) - len(keep), dtype=bool)]))

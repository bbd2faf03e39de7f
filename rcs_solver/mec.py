"""Equivalent edge currents of a free plate edge: Michaeli's fringe form for the half-plane.

A free edge of a zero-thickness plate is locally a half-plane: a wedge of exterior angle 2π
(n = 2). Its fringe current J^f = J − J_PO (the exact current of the canonical half-plane less
the PO current, which :mod:`rcs_solver.beams_po` already radiates over the footprint) is
radiated here as a line source along the edge: Michaeli's equivalent edge currents (A. Michaeli,
IEEE Trans. AP-32(3), 1984; AP-34(7), 1986, "Elimination of infinities in equivalent edge
currents, part I: fringe current components"). Michaeli 1986 defines the fringe EEC as the
radiation of J^f integrated, from each edge point, along the *ray coordinate* of the diffracted
ray that grazes the face (direction ĝ below); that choice is what removes the infinities of the
1984 form away from the Keller cone. For the half-plane this integral has a closed form, derived
here and documented in ``docs/edges.md``.

Edge frame (per edge point; all unit vectors): n̂ the plate normal on the lit side (n̂·d̂ < 0),
x̂ the in-plane normal of the edge pointing *into* the plate, t̂ = x̂ × n̂ the edge direction.
The wave arrives along d̂ (propagation) with field ê (real, unit amplitude at the point), H =
d̂ × ê / η. Angles: cos β' = d̂·t̂; the source direction −d̂ has the transverse angle φ' ∈ (0, π)
from the face, sin β' (cos φ', sin φ') = (−d̂·x̂, −d̂·n̂). The observation direction is ŝ (the
radar, r̂, at every bounce order). With ĝ = sin β' x̂ + cos β' t̂ (the grazing diffracted ray,
on the Keller cone) Michaeli's parameter is

    μ = (ŝ·ĝ − cos²β') / sin²β' ≤ 1,   s = sin(α/2) = √((1 − μ)/2) = |ĝ − ŝ| / (2 sin β'),

real for the half-plane (μ ≤ 1 always, so no branch choice arises; α = φ on the cone).

The exact half-plane currents are e^{−jkz cos β'} times the 2-D Sommerfeld currents of the soft
(E_z) and hard (H_z) problems with k_t = k sin β'; their half-line Fourier transforms at the
spatial frequency k_t μ (what the ray-coordinate integral reduces to) follow from the Keller
diffraction coefficients, normalised by the GO pole they share with the PO current. Less the PO
current's transform, with c = cos(φ'/2), σ' = sin(φ'/2), h = (d̂ × ê)·t̂ = η H·t̂, e_t = ê·t̂:

    η K^f = (j/k) F,   F = [ (h/s) ĝ + 2 (h c cos β' − e_t σ') t̂ ] / (sin²β' (s + c)),

per unit length of edge (V/m·m per V/m of incident field). The poles at the reflection and
shadow boundaries (μ = −cos φ', where the exact and PO transforms both blow up) cancel in
closed form: they are absent from F. What is left:

* s → 0 (ŝ → ĝ, observation along the grazing diffracted ray): the 1/s term is along ĝ, i.e.
  along ŝ, and does not radiate. For any receive vector p̂ ⟂ ŝ, (h/s) p̂·ĝ =
  2 h sin β' p̂·ŵ with ŵ = (ĝ − ŝ)/|ĝ − ŝ|: bounded. At ĝ = ŝ exactly (to :data:`SAME_DIR`)
  the direction of ŵ is undefined and that term is set to 0 (measure zero; it needs incidence
  grazing along the face *and* observation along the continuation).
* s + c → 0: φ' → π (incidence grazing along the face from the open side) together with
  ŝ → ĝ: Ufimtsev's singularity, the one infinity Michaeli 1986 leaves. The beams never light a
  plate with |n̂·d̂| ≤ 1e-9 (``rcs_solver.beams.EDGE_ON_COS``), so c > 5e-10; the denominator
  is floored at :data:`MIN_DENOMINATOR` anyway.
* sin β' → 0 (incidence along the edge): |n̂·d̂| = sin β' sin φ' ≤ sin β', so a lit plate has
  sin β' > 1e-9; with h, e_t = O(sin β') and s ≥ O(1/sin β') in backscatter, F stays O(1).
* The Keller cone (ŝ·t̂ = d̂·t̂) and its caustic (a straight edge at broadside) need nothing:
  the segment integral (:func:`segment_phase_integral`) is finite there (L·sinc → L).

Monostatic backscatter (ŝ = −d̂) lies on the Keller cone only at broadside to the edge
(d̂·t̂ = 0); elsewhere μ = cos φ' − 2 cot²β', so the off-cone form above is the one used.

Far field (the project's S of :mod:`rcs_solver.beams_po`, S_p = −jk/√(4π) p̂·∫ηJ e^{jkr̂·x}):

    S_pq += (1/√(4π)) (p̂·F_q) e^{−jkc} ∫_segment e^{jk(r̂ − d̂)·x} dl.

:func:`gordon_edge_weights` gives the PO of a flat polygon in the same line-integral form
(Gordon 1975): the check that the edge machinery reproduces the exact PO of a plate.
"""

from __future__ import annotations

import math

import numpy as np

#: |ĝ − ŝ| below which observation is taken as along the grazing ray (the ĝ term dropped).
SAME_DIR = 1e-12
#: Floor of s + c (Ufimtsev's singularity; unreachable for lit plates, see the docstring).
MIN_DENOMINATOR = 1e-12
#: 1/√(4π): the amplitude normalisation of S (σ = |S|²).
INV_SQRT_4PI = 1.0 / math.sqrt(4.0 * math.pi)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a * b).sum(axis=-1)


def edge_angles(d: np.ndarray, t: np.ndarray, x_in: np.ndarray, n_lit: np.ndarray):
    """(sin β', cos β', c = cos(φ'/2), σ' = sin(φ'/2)) for waves along ``d`` (M, 3) on edges
    (t̂, x̂, n̂ (M, 3), the frame of the module docstring)."""
    cos_b = _dot(d, t)
    sx, sy = -_dot(d, x_in), -_dot(d, n_lit)      # sin β' (cos φ', sin φ')
    sin_b = np.hypot(sx, sy)
    phi = np.arctan2(sy, sx)                        # φ' ∈ (0, π) on the lit side
    return sin_b, cos_b, np.cos(0.5 * phi), np.sin(0.5 * phi)


def fringe_vectors(d: np.ndarray, t: np.ndarray, x_in: np.ndarray, n_lit: np.ndarray,
                   fields: np.ndarray, s_hat: np.ndarray) -> np.ndarray:
    """F (M, Q, 3), real: the fringe current per unit edge length is η K^f = (j/k) F for each of
    the Q fields ``fields`` (M, Q, 3) arriving along ``d`` (M, 3), observed along ``s_hat``
    (M, 3). F is exact only in its components ⟂ ŝ (the ones that radiate)."""
    sin_b, cos_b, c, sn = edge_angles(d, t, x_in, n_lit)
    sin_b = np.maximum(sin_b, 1e-300)
    g = sin_b[:, None] * x_in + cos_b[:, None] * t
    w = g - s_hat
    wn = np.sqrt(_dot(w, w))
    s = wn / (2.0 * sin_b)
    w_hat = np.where((wn > SAME_DIR)[:, None], w / np.where(wn > SAME_DIR, wn, 1.0)[:, None],
                     0.0)
    h = _dot(np.cross(d[:, None, :], fields), t[:, None, :])      # (M, Q): η H·t̂
    e_t = _dot(fields, t[:, None, :])                              # (M, Q)
    scale = 1.0 / (sin_b ** 2 * np.maximum(s + c, MIN_DENOMINATOR))  # (M,)
    along_w = (2.0 * sin_b * scale)[:, None] * h                    # (M, Q)
    along_t = 2.0 * scale[:, None] * (h * (c * cos_b)[:, None] - e_t * sn[:, None])
    return along_w[..., None] * w_hat[:, None, :] + along_t[..., None] * t[:, None, :]


def exact_and_po_transforms(d, t, x_in, n_lit, fields, s_hat):
    """The two terms F is the difference of, unsimplified (for the tests): (F_exact, F_po),
    each (M, Q, 3) complex-free real arrays with η K = (j/k) F, components in (x̂, t̂) as
    derived (exact: the Sommerfeld currents' transforms; PO: 2 n̂ × (d̂ × ê) over the face).
    Both are singular at μ = −cos φ' (the GO boundaries); their difference is
    :func:`fringe_vectors` (up to components along ŝ)."""
    sin_b, cos_b, c, sn = edge_angles(d, t, x_in, n_lit)
    g = sin_b[:, None] * x_in + cos_b[:, None] * t
    mu = (_dot(s_hat, g) - cos_b ** 2) / sin_b ** 2
    s = np.sqrt(np.maximum(0.0, 0.5 * (1.0 - mu)))
    den = mu + (c ** 2 - sn ** 2)                                  # μ + cos φ'
    h = _dot(np.cross(d[:, None, :], fields), t[:, None, :])
    e_t = _dot(fields, t[:, None, :])
    # η K_x (times k/j): hard problem, [u_h]~ = (2j/k_t) c / (s (μ + cos φ'))
    kx = h * (2.0 * c / (sin_b * s * den))[:, None]
    # η K_z (times k/j): μ cot β' K_x − (k/k_t²)(k/j)·(−j/k)... the soft transform
    # [∂_y u_s]~ = −4 s σ' / (μ + cos φ'), entering as −(j k/k_t²) e_t [∂_y u_s]~ · (k/j)/k
    kz = (mu * cos_b / sin_b)[:, None] * kx + e_t * (4.0 * s * sn / (sin_b ** 2 * den))[:, None]
    exact = kx[..., None] * x_in[:, None, :] + kz[..., None] * t[:, None, :]
    po_vec = 2.0 * np.cross(n_lit[:, None, :], np.cross(d[:, None, :], fields))
    po = po_vec / (sin_b * den)[:, None, None]                     # (k/j)·2n̂×(d̂×ê)·j/(k_t(μ+cosφ'))
    return exact, po


def segment_phase_integral(x0: np.ndarray, x1: np.ndarray, w: np.ndarray,
                           k: np.ndarray) -> np.ndarray:
    """∫ e^{jk w·x} dl along the straight segments x0 → x1 (S, 3) m, for phase vectors ``w``
    (S, 3) (r̂ − d̂) at wavenumbers ``k`` (F,): L e^{jk w·m} sinc(k w·(x1 − x0)/2), (S, F)."""
    edge = x1 - x0
    length = np.sqrt(_dot(edge, edge))
    mid = 0.5 * (x0 + x1)
    half = 0.5 * k[None, :] * _dot(w, edge)[:, None]
    tiny = np.abs(half) < 1e-30
    sinc = np.where(tiny, 1.0, np.sin(half) / np.where(tiny, 1.0, half))
    phase = k[None, :] * _dot(w, mid)[:, None]
    return length[:, None] * sinc * (np.cos(phase) + 1j * np.sin(phase))


def gordon_edge_weights(g_plane: np.ndarray, nu_out: np.ndarray) -> np.ndarray:
    """Gordon's PO line weights −j (g·ν̂)/|g|² (m) of polygon edges with outward unit normals
    ``nu_out`` (..., 2) for in-plane phase gradients ``g_plane`` (..., 2) rad/m:
    ∫_P e^{j g·y} dA = Σ_edges weight · ∫_edge e^{j g·y} dl (exact for g ≠ 0)."""
    gg = _dot(g_plane, g_plane)
    return -1j * _dot(g_plane, nu_out) / gg


def edge_amplitudes(fringe: np.ndarray, receive: np.ndarray, c_path: np.ndarray,
                    seg: np.ndarray, k: np.ndarray) -> np.ndarray:
    """S (S, F, rx, tx) of fringe vectors ``fringe`` (S, tx, 3) seen with ``receive`` (S, rx, 3),
    beam path constants ``c_path`` (S,) m and segment integrals ``seg`` (S, F)."""
    pf = np.einsum("srk,stk->srt", receive, fringe)                 # (S, rx, tx)
    ph = -k[None, :] * c_path[:, None]
    amp = INV_SQRT_4PI * seg * (np.cos(ph) + 1j * np.sin(ph))       # (S, F)
    return amp[:, :, None, None] * pf[:, None, :, :]

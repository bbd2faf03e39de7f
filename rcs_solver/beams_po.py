"""Closed-form physical-optics integral of a plane wave over a flat polygon (the beam engine).

The PO current of a footprint lit by a plane wave radiates toward the radar with the phase
e^{−jk(d̂·x + c − r̂·x)} (the path s(x) = d̂·x + c of the beam, see :mod:`rcs_solver.beams`),
linear across the flat footprint. In the footprint's plane coordinates y the integral is

    I(g) = ∫_P e^{j g·y} dA,   g = k Eᵀ(r̂ − d̂)  (rad/m, the in-plane phase gradient).

Gordon's formula (W. B. Gordon, "Far-field approximations to the Kirchhoff–Helmholtz
representations of scattered fields", IEEE Trans. AP-23(4), 1975): with the divergence theorem,
e^{j g·y} = ∇·(g e^{j g·y})/(j|g|²), so for a polygon with edges eᵢ = vᵢ₊₁ − vᵢ, midpoints mᵢ
and outward edge normals ν̂ᵢ (|eᵢ| ν̂ᵢ = (e_{i,y}, −e_{i,x}) counter-clockwise)

    I(g) = (−j/|g|²) Σᵢ (g·|eᵢ|ν̂ᵢ) e^{j g·mᵢ} sinc(g·eᵢ/2),   sinc z = sin z / z,

exact for any g ≠ 0. Its terms cancel as g → 0 (their sum is j|g|²A): the relative rounding
error is about ε/(|g| D) for a polygon of radius D. Below |g| D = :data:`SERIES_BELOW` the
integral is the Taylor series of the exponential instead, exact at g = 0 (I = A): on the fan
of triangles (0, zᵢ, zᵢ₊₁) about the vertex mean, with a = g·zᵢ, b = g·zᵢ₊₁,

    ∫_T (g·z)ⁿ dA = 2A_T n!/(n+2)! hₙ(a, b),   hₙ(a, b) = Σ_{i=0}^{n} aⁱ bⁿ⁻ⁱ,

so I = Σ_T 2A_T Σₙ jⁿ hₙ(a, b)/(n+2)!, truncated after :data:`SERIES_TERMS` terms (|a|, |b| ≤ 1
there, so the first term left out is below (n+1)/(n+2)! < 1e-18).

Polarization (as :mod:`rcs_solver.radiation`): J = 2 n̂ × H, so per unit area the received
p̂ component of the radiated field carries P_pq = 2[(p̂·d̂)(n̂·ê_q) − (p̂·ê_q)(n̂·d̂)] with ê_q
the (real) field of transmit q on the footprint, and S_pq = −jk/√(4π) · P_pq · e^{−jkc} · I.
"""

from __future__ import annotations

import numpy as np

from rcs_solver.beams_clip import following

#: |g|·D below which the series replaces Gordon's formula (relative rounding error of the
#: formula there: ~ K ε / (|g| D) ≈ 1e-15 for K ≈ 8 edges).
SERIES_BELOW = 1.0
#: Terms of the series (first neglected term < 21/22! ≈ 2e-20 at |g| D = 1).
SERIES_TERMS = 20


def polygon_phase_integral(verts: np.ndarray, g: np.ndarray) -> np.ndarray:
    """I = ∫ e^{j g·y} dA over each padded polygon, ``verts`` (M, K, 2) in m, ``g`` (M, F, 2)
    in rad/m; returns (M, F) complex (m²), signed by the polygon's orientation (> 0 area for
    counter-clockwise)."""
    centre = verts.mean(axis=1)                       # (M, 2): any point near the polygon
    z = verts - centre[:, None, :]
    edge = following(z) - z
    mid = z + 0.5 * edge
    radius = np.sqrt((z ** 2).sum(axis=2)).max(axis=1)  # (M,)
    gg = (g ** 2).sum(axis=2)                          # (M, F)
    use_series = np.sqrt(gg) * radius[:, None] < SERIES_BELOW
    out = np.zeros(gg.shape, dtype=np.complex128)

    big = np.nonzero(~use_series)
    if len(big[0]):
        gm, fm = big
        if len(gm) == gg.size:   # every entry: no gathers (the usual case away from specular)
            gb = g.reshape(-1, 2)
            rep = np.repeat(np.arange(len(verts)), gg.shape[1])
            e, mm = (edge, mid) if gg.shape[1] == 1 else (edge[rep], mid[rep])
        else:
            gb = g[gm, fm]                               # (n, 2)
            e, mm = edge[gm], mid[gm]                    # (n, K, 2)
        g_nu = gb[:, None, 0] * e[..., 1] - gb[:, None, 1] * e[..., 0]
        g_mid = gb[:, None, 0] * mm[..., 0] + gb[:, None, 1] * mm[..., 1]
        g_e = gb[:, None, 0] * e[..., 0] + gb[:, None, 1] * e[..., 1]
        half = 0.5 * g_e
        tiny = np.abs(half) < 1e-30
        sinc = np.where(tiny, 1.0, np.sin(half) / np.where(tiny, 1.0, half))
        terms = g_nu * sinc * (np.cos(g_mid) + 1j * np.sin(g_mid))
        out[big] = -1j * terms.sum(axis=1) / gg[big]

    small = np.nonzero(use_series)
    if len(small[0]):
        gm, fm = small
        gs = g[gm, fm]
        zi = z[gm]
        zj = following(zi)
        area_t = 0.5 * (zi[..., 0] * zj[..., 1] - zi[..., 1] * zj[..., 0])  # (n, K)
        a = gs[:, None, 0] * zi[..., 0] + gs[:, None, 1] * zi[..., 1]
        b = gs[:, None, 0] * zj[..., 0] + gs[:, None, 1] * zj[..., 1]
        h = np.ones_like(a)
        b_pow = np.ones_like(b)
        total = h / 2.0 + 0j                               # n = 0: h₀/(2)!
        fact = 2.0
        jn = 1.0 + 0j
        for n in range(1, SERIES_TERMS):
            b_pow = b_pow * b
            h = a * h + b_pow
            fact *= n + 2
            jn *= 1j
            total = total + (jn / fact) * h
        out[small] = (2.0 * area_t * total).sum(axis=1)

    shift = np.exp(1j * (g[..., 0] * centre[:, None, 0] + g[..., 1] * centre[:, None, 1]))
    return out * shift


def polarization_factors(d: np.ndarray, n: np.ndarray, fields: np.ndarray,
                         receive: np.ndarray) -> np.ndarray:
    """P[rx, tx] = 2[(p̂·d̂)(n̂·ê_tx) − (p̂·ê_tx)(n̂·d̂)], (M, 2, 2).

    ``d`` (M, 3) incoming direction, ``n`` (3,) or (M, 3) the normal **on the lit side**
    (n̂·d̂ < 0): P is linear in n̂, so the other side's normal flips the sign of the current
    (J = 2 n̂ × H), ``fields`` (M, 2, 3) ê_V, ê_H on the footprint, ``receive`` (M, 2, 3) θ̂, φ̂
    at the radar."""
    n = np.broadcast_to(n, d.shape)
    pd = (receive * d[:, None, :]).sum(axis=2)               # p̂·d̂ (M, rx)
    ne = (fields * n[:, None, :]).sum(axis=2)                # n̂·ê (M, tx)
    pe = (receive[:, :, None, :] * fields[:, None, :, :]).sum(axis=3)  # p̂·ê (M, rx, tx)
    nd = (n * d).sum(axis=1)
    return 2.0 * (pd[:, :, None] * ne[:, None, :] - pe * nd[:, None, None])

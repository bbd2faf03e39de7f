"""Triple-bounce return of a trihedral with *bowed* plates: GO rays on the analytic surfaces,
PO on the last one. Shares no code with ``rcs_solver`` nor with the mesher (numpy only).

An independent reference for the solver's bow loss, of both signs and of any size up to the
slopes geometry allows (issue 19): the aperture-phase model of :mod:`validation.laws.aperture`
keeps the perfect reflector's rays (a phase screen, even in the bow), this module follows the
rays the bowed plates really steer.

Surfaces. The pillow bow of :func:`geometry.defects.bow_w`, rewritten here from its docstring: on
a triangular plate with barycentric coordinates (b₀, b₁, b₂) the plate moves along its lit
(inner) normal by w = 27 H b₀ b₁ b₂, H the sagitta at the centroid (H > 0 towards the inside),
w = 0 on the three edges. For the plate in the plane x_a = 0 with in-plane axes (x_b, x_c)
(CONVENTIONS.md: xy, yz, zx) and legs l, b₁ = x_b/l, b₂ = x_c/l, b₀ = 1 − b₁ − b₂ and the
surface is the cubic x_a = w(x_b, x_c), its lit normal n ∝ e_a − ∂_b w e_b − ∂_c w e_c.

GO. Rays leave a square grid (pitch δ) on a plane ⊥ r̂ outside the reflector along d = −r̂.
Each ray is intersected with the three cubic surfaces (Newton's method from the plane
intersection, to float64 precision), the nearest hit inside its plate's triangle taken,
and reflected with the exact normal, d' = d − 2 (d·n) n. The bounce order is counted per ray
as in SBR: a ray's third hit radiates the order-3 term whatever it does afterwards.

PO at the third hit, summed on the launch grid. The on-axis far field of the exit wave is its
plane-wave component along r̂, which propagation does not change; on the launch plane the GO
field is exact and uniform (the incident plane wave), so each ray carries its launch tube δ²
and the phase of its whole path to the radar (scalar PO on the last plate, obliquity
(cos θᵢ + n·r̂)/2 over cos θᵢ, which is 1 on the perfect reflector):

    c = δ² · ½ (1 + n·r̂ / cos θᵢ) · e^{−jk (s − r̂·p)},      S ∝ Σ c,

s the path from the launch plane to the third hit p. On the perfect reflector at boresight
s − r̂·p is the same for every ray and Σ c = δ² N₃ → A = l²/√3, the hexagonal aperture:
σ = 4π A²/λ² = 4π l⁴/(3λ²) (eq. 2.2). The loss of a bow is |Σ c|² / |Σ c (flat)|², both on the
same grid. Rays that the slopes steer off the third plate (inward bow) or onto it (outward
bow) leave or join the sum: the part of the loss odd in H, which a phase screen cannot hold.

``weight="go_amplitude"`` multiplies each ray by √J (J the tube's section at the third hit over
δ², from two neighbour rays offset by 1e-6 m and traced through the same plates): the PO
integral of the GO field over the footprint on the last plate. It is a diagnostic only. For a
thin lens of focal length f followed by a gap z (1-D, paraxial), the exact on-axis integral is
∫ e^{−jk x²/2f} dx; the launch-grid sum gives ∫ e^{−jk J x²/2f} dx (J = 1 + z/f: an error of
second order, in the phase only), the GO-amplitude integral J^{1/2} ∫ e^{−jk J x²/2f} dx (an
error of first order in z/f: a spurious gain that GO at the plate's finite Fresnel number
leaves uncorrected). At l = 0.1 m, 77 GHz boresight the two differ by up to about 2 dB for
|H| ≤ 0.6 mm (H = 0.4 mm: −0.24 dB against −1.57 dB; H = −0.45 mm: −2.9 dB against −0.73 dB;
docs/validation.md §6).

Approximations: scalar PO (the polarization of three reflections turns by angles of the order
of the slopes, ≤ 0.03 rad, a change of σ of order 10⁻³); no edge diffraction; GO between the
plates; a ray is not allowed to hit the plate it has just left (it leaves at ~35° above the
plate, and the plate's radius of curvature, ≥ l²/(27 |H|) = 0.46 m at |H| = 0.8 mm, is far too
large to bring it back within l). Precision: the grid samples the aperture's rim; the grid is
turned against the rim (:data:`GRID_ROTATION_RAD`) and its noise is estimated by a second grid
offset by (δ/2, δ/2) (:func:`bow_losses` returns both): on the perfect reflector
|Σ c| = l²/√3 within 1e-4 at δ = λ/10.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.constants

C0_M_PER_S = scipy.constants.c
#: (a, b, c): the plate in the plane x_a = 0 spans the axes x_b, x_c (plate order xy, yz, zx).
PLATE_AXES = ((2, 0, 1), (0, 1, 2), (1, 2, 0))
#: Newton iterations for a ray-cubic intersection (quadratic convergence from the plane hit:
#: the first correction is ≤ |w| ≈ 1 mm, the fourth is below 1e-18 m).
NEWTON_STEPS = 6
#: Launch-plane offset (m) of the two neighbour rays that give the tube section J.
DIFF_STEP_M = 1e-6
#: Ray weights: "launch" (every ray its launch tube δ², the reference) or "go_amplitude" (δ² √J,
#: the GO amplitude at the last plate; a diagnostic, see the module docstring).
WEIGHTS = ("launch", "go_amplitude")


def bow_w(b: np.ndarray, c: np.ndarray, sagitta_m: float, leg_m: float):
    """w = 27 H b₀ b₁ b₂ (m) and its partial derivatives ∂w/∂x_b, ∂w/∂x_c at (x_b, x_c)."""
    u, v = b / leg_m, c / leg_m
    g = 27.0 * sagitta_m
    w = g * (1.0 - u - v) * u * v
    dw_db = g / leg_m * v * (1.0 - 2.0 * u - v)
    dw_dc = g / leg_m * u * (1.0 - u - 2.0 * v)
    return w, dw_db, dw_dc


def _intersect(o: np.ndarray, d: np.ndarray, plate: int, sagitta_m: float, leg_m: float):
    """Ray parameter t (inf where none), hit point, lit normal and 'inside the plate' mask."""
    a, b, c = PLATE_AXES[plate]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[:, a] / d[:, a]
        for _ in range(NEWTON_STEPS if sagitta_m else 0):
            pb, pc = o[:, b] + t * d[:, b], o[:, c] + t * d[:, c]
            w, wb, wc = bow_w(pb, pc, sagitta_m, leg_m)
            f = o[:, a] + t * d[:, a] - w
            t = t - f / (d[:, a] - wb * d[:, b] - wc * d[:, c])
    p = o + t[:, None] * d
    _, wb, wc = bow_w(p[:, b], p[:, c], sagitta_m, leg_m)
    n = np.zeros_like(p)
    n[:, a], n[:, b], n[:, c] = 1.0, -wb, -wc
    n /= np.linalg.norm(n, axis=1)[:, None]
    inside = ((p[:, b] >= 0) & (p[:, c] >= 0) & (p[:, b] + p[:, c] <= leg_m)
              & np.isfinite(t) & (t > 1e-12) & (np.einsum("ij,ij->i", d, n) < 0))
    return t, p, n, inside


def _reflect(d: np.ndarray, n: np.ndarray) -> np.ndarray:
    return d - 2.0 * np.einsum("ij,ij->i", d, n)[:, None] * n


def trace(origins: np.ndarray, direction: np.ndarray, sagittas_m, leg_m: float):
    """Follow rays to their third hit. Returns (mask of rays with a third hit, the plate
    sequence (n, 3), path s (m) from the origin to the third hit, third hit p, its normal n,
    the direction arriving there)."""
    m = len(origins)
    o = origins.copy()
    d = np.broadcast_to(direction, (m, 3)).copy()
    alive = np.ones(m, bool)
    last = np.full(m, -1)
    seq = np.full((m, 3), -1)
    s = np.zeros(m)
    n_out = np.zeros((m, 3))
    d_in = np.zeros((m, 3))
    for hit in range(3):
        best_t = np.full(m, np.inf)
        best_p, best_n = np.zeros((m, 3)), np.zeros((m, 3))
        best_k = np.full(m, -1)
        for k in range(3):
            t, p, n, ok = _intersect(o, d, k, sagittas_m[k], leg_m)
            ok &= alive & (last != k) & (t < best_t)
            best_t[ok], best_p[ok], best_n[ok], best_k[ok] = t[ok], p[ok], n[ok], k
        alive &= best_k >= 0
        s[alive] += best_t[alive]
        seq[alive, hit] = best_k[alive]
        if hit == 2:
            n_out[alive], d_in[alive] = best_n[alive], d[alive]
        o[alive] = best_p[alive]
        d[alive] = _reflect(d[alive], best_n[alive])
        last = np.where(alive, best_k, last)
    return alive, seq, s, o, n_out, d_in


def _trace_fixed(origins, direction, seq, sagittas_m, leg_m):
    """Rays forced through the plate sequence ``seq`` (the analytic cubics extended beyond the
    triangles): their third hit points (for the tube sections of neighbour rays)."""
    o = origins.copy()
    d = np.broadcast_to(direction, (len(o), 3)).copy()
    for hit in range(3):
        p_all = np.zeros_like(o)
        n_all = np.zeros_like(o)
        for k in range(3):
            sel = seq[:, hit] == k
            if sel.any():
                _, p, n, _ = _intersect(o[sel], d[sel], k, sagittas_m[k], leg_m)
                p_all[sel], n_all[sel] = p, n
        o = p_all
        if hit < 2:
            d = _reflect(d, n_all)
    return o


#: Rotation (rad) of the launch grid about r̂: no grid line runs along an aperture edge, so the
#: rim's sampling error does not add up along a whole edge (0.3 rad = 17.2°, far from 0°, 30°,
#: 60° and 90°, the directions of the hexagon's edges in the (φ̂, r̂ × φ̂) basis).
GRID_ROTATION_RAD = 0.3


def _basis(theta_rad: float, phi_rad: float):
    st, ct = math.sin(theta_rad), math.cos(theta_rad)
    sp, cp = math.sin(phi_rad), math.cos(phi_rad)
    r_hat = np.array([st * cp, st * sp, ct])
    h = np.array([-sp, cp, 0.0])
    v = np.cross(r_hat, h)
    ca, sa = math.cos(GRID_ROTATION_RAD), math.sin(GRID_ROTATION_RAD)
    return r_hat, ca * h + sa * v, -sa * h + ca * v


def triple_bounce_sum(sagittas_m, leg_m: float, freq_hz: float, theta_rad: float,
                      phi_rad: float, pitch_m: float, offset=(0.0, 0.0),
                      weight: str = "launch") -> complex:
    """Σ c (m²) over a launch grid of pitch ``pitch_m`` shifted by ``offset`` × pitch.

    ``|Σ c|`` is the effective aperture: 4π |Σ c|²/λ² is the triple-bounce σ (scalar PO).
    """
    if weight not in WEIGHTS:
        raise ValueError(f"weight must be one of {', '.join(WEIGHTS)}, got {weight!r}")
    sag = tuple(float(h) for h in np.broadcast_to(np.asarray(sagittas_m, float), (3,)))
    k = 2.0 * math.pi * freq_hz / C0_M_PER_S
    r_hat, e1, e2 = _basis(theta_rad, phi_rad)
    half = math.sqrt(2.0 / 3.0) * leg_m * 1.02  # projected tips of the legs, with a margin
    n = int(math.ceil(2 * half / pitch_m))
    g = (np.arange(n) - n / 2 + 0.5) * pitch_m
    total = 0j
    for row in np.array_split(np.arange(n), max(1, n // 200)):  # bounded memory
        uu, vv = np.meshgrid(g[row] + offset[0] * pitch_m, g + offset[1] * pitch_m,
                             indexing="ij")
        uu, vv = uu.ravel(), vv.ravel()
        origins = 2.0 * leg_m * r_hat + uu[:, None] * e1 + vv[:, None] * e2
        ok, seq, s, p, nrm, d_in = trace(origins, -r_hat, sag, leg_m)
        if not ok.any():
            continue
        origins, seq, s, p, nrm, d_in = origins[ok], seq[ok], s[ok], p[ok], nrm[ok], d_in[ok]
        cos_i = -np.einsum("ij,ij->i", d_in, nrm)
        obliq = 0.5 * (1.0 + (nrm @ r_hat) / cos_i)
        if weight == "go_amplitude":
            p1 = _trace_fixed(origins + DIFF_STEP_M * e1, -r_hat, seq, sag, leg_m)
            p2 = _trace_fixed(origins + DIFF_STEP_M * e2, -r_hat, seq, sag, leg_m)
            jac = np.abs(np.einsum("ij,ij->i", np.cross(p1 - p, p2 - p), d_in)) / DIFF_STEP_M**2
            amp = np.sqrt(jac)
        else:
            amp = 1.0
        total += complex(np.sum(pitch_m**2 * amp * obliq * np.exp(-1j * k * (s - p @ r_hat))))
    return total


def bow_losses(sagittas, leg_m: float = 0.1, freq_hz: float = 77e9,
               theta_rad: float | None = None, phi_rad: float | None = None,
               pitch_m: float | None = None, weight: str = "launch") -> np.ndarray:
    """Triple-bounce losses |Σ c(bow)|² / |Σ c(flat)|² of each bow in ``sagittas`` (each one
    H or three per-plate sagittas, m) on two launch grids, the second offset by half a pitch in
    both directions: an array (len(sagittas), 2). Default: boresight, pitch λ/10."""
    th = math.acos(1.0 / math.sqrt(3.0)) if theta_rad is None else theta_rad
    ph = math.pi / 4 if phi_rad is None else phi_rad
    pitch = C0_M_PER_S / freq_hz / 10.0 if pitch_m is None else pitch_m
    out = np.zeros((len(sagittas), 2))
    for j, off in enumerate(((0.0, 0.0), (0.5, 0.5))):
        flat = triple_bounce_sum((0.0, 0.0, 0.0), leg_m, freq_hz, th, ph, pitch, off, weight)
        for i, h in enumerate(sagittas):
            bent = triple_bounce_sum(h, leg_m, freq_hz, th, ph, pitch, off, weight)
            out[i, j] = abs(bent) ** 2 / abs(flat) ** 2
    return out


def bow_loss(sagittas_m, **kw) -> tuple[float, float]:
    """:func:`bow_losses` of one bow: (loss on grid 1, loss on grid 2)."""
    a, b = bow_losses([sagittas_m], **kw)[0]
    return float(a), float(b)

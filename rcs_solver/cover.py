"""A protective cover in front of the aperture (issue 24 item 3): two passes through a dielectric
slab, plus the slab's own specular return.

Geometry: a flat square slab of side ``size_m`` and thickness ``thickness_m``, its front face
centred at ``centre_m`` (reflector frame) with unit normal ``normal`` (toward the radar side).
:func:`cover_pose` places it a distance in front of the apex along the reflector's boresight,
tilted about the horizontal axis ⟂ boresight.

Physics (plane-parallel slab in air, the transmission-line/ABCD method of
:mod:`rcs_solver.layers`; Orfanidis, *Electromagnetic Waves and Antennas*, ch. 8):

* The incident wave of radar direction r̂ meets the slab at cos θ_c = |r̂·n̂_c| and leaves it
  parallel to itself, multiplied per polarization (TE: E along ŝ = unit(d̂ × n̂_c); TM: along
  p̂ = d̂ × ŝ) by the insertion transmission T = t·e^{+j k₀ d cos θ_c} (the slab's amplitude
  transmission over the free-space propagation across its thickness). The reflector's return
  travels back along r̂ through the slab at the same angle, with the same ŝ, p̂ up to sign, so
  both passes apply the same operator Π = T_TE ŝŝᵀ + T_TM p̂p̂ᵀ, and in the radar's V/H basis

      S_covered = Π_VH · S · Π_VH,    Π_VH[a, b] = ê_a·Π ê_b.

  This holds where every ray to and from the reflector crosses the cover (a cover larger than
  the aperture, directions within its acceptance) and leaves out the waves that bounce
  between cover and reflector (at a tilt they leave away from the radar; at zero tilt they
  add ripples of order |r|²).
* The cover's own return: the PO of its front face with the slab's reflection coefficients in
  the currents (:func:`rcs_solver.layered_po.coated_polarization_factors`, Γ_TE = r_TE and
  Γ_TM = the H-ratio), over the square in closed form (Gordon,
  :func:`rcs_solver.beams_po.polygon_phase_integral`). At normal incidence this is
  σ = 4πA²|r|²/λ²: for a 3 mm polycarbonate cover of 0.2 m side at 77 GHz, tens of dBsm,
  more than the reflector. Tilting the cover by more than its main lobe's half-width
  (≈ λ/(2·size) rad, a degree or two) moves that lobe off the boresight: the tilt the docs
  recommend is several lobe widths (10° gives sidelobes ~40 dB down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rcs_solver.beams_po import polygon_phase_integral
from rcs_solver.layered_po import coated_polarization_factors
from rcs_solver.layers import C0_M_PER_S, MIN_COS, kz_branch


@dataclass(frozen=True)
class Cover:
    """A dielectric slab: ε_r, μ_r per frequency (F,), thickness (m), front-face centre (3,)
    in m and unit normal (3,) toward the radar, square side (m)."""

    eps: np.ndarray
    mu: np.ndarray
    thickness_m: float
    centre_m: np.ndarray
    normal: np.ndarray
    size_m: float


def cover_pose(boresight: np.ndarray, distance_m: float, tilt_rad: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """(front-face centre, unit normal) of a cover ``distance_m`` in front of the apex along
    the unit ``boresight``, tilted by ``tilt_rad`` about the horizontal axis ⟂ boresight
    (b̂ × ẑ; + turns the normal toward +z)."""
    b = np.asarray(boresight, float) / np.linalg.norm(boresight)
    axis = np.cross(b, [0.0, 0.0, 1.0])
    if np.linalg.norm(axis) < 1e-9:  # boresight vertical: tilt about x
        axis = np.array([1.0, 0.0, 0.0])
    axis /= np.linalg.norm(axis)
    # Rodrigues rotation of b about the axis by -tilt (b̂ × ẑ turned by +tilt lowers b̂)
    t = -float(tilt_rad)
    n = (b * math.cos(t) + np.cross(axis, b) * math.sin(t)
         + axis * float(axis @ b) * (1.0 - math.cos(t)))
    return b * float(distance_m), n / np.linalg.norm(n)


def slab_coefficients(eps, mu, thickness_m: float, freq_hz, cos_theta):
    """(r_TE, r_TM, T_TE, T_TM), each (F, M): the slab's reflection (r_TE: E ratio; r_TM:
    H ratio, the solvers' convention) and insertion transmission (module docstring) at
    ``cos_theta`` (M,) in the air, frequencies (F,)."""
    f = np.atleast_1d(np.asarray(freq_hz, float))[:, None]
    cos = np.clip(np.asarray(cos_theta, float), MIN_COS, 1.0)[None, :]
    k0 = 2.0 * math.pi * f / C0_M_PER_S
    eps = np.asarray(eps, complex).reshape(-1, 1)
    mu = np.asarray(mu, complex).reshape(-1, 1)
    kz = k0 * kz_branch(eps * mu - (1.0 - cos ** 2))
    beta_d = kz * float(thickness_m)
    out = []
    for z_layer, z_air in ((mu * k0 / kz, 1.0 / cos), (kz / (eps * k0), cos)):
        a = np.cos(beta_d)
        b = 1j * z_layer * np.sin(beta_d)
        c = 1j * np.sin(beta_d) / z_layer
        den = a + b / z_air + c * z_air + a
        r_v = (b / z_air - c * z_air) / den
        t_v = 2.0 / den
        out.append((r_v, t_v * np.exp(1j * k0 * cos * float(thickness_m))))
    (r_te, t_te), (r_tm_v, t_tm) = out
    return r_te, -r_tm_v, t_te, t_tm


def _projector(r_hat, n, t_te, t_tm, theta_hat, phi_hat):
    """Π_VH (M, F, 2, 2): the slab's transmission operator in the V/H basis."""
    d = -r_hat
    s = np.cross(d, n)
    norm = np.linalg.norm(s, axis=1, keepdims=True)
    s = np.where(norm > 1e-9, s / np.where(norm > 1e-9, norm, 1.0), theta_hat)
    p = np.cross(d, s)
    basis = np.stack([theta_hat, phi_hat], axis=1)               # (M, 2, 3)
    bs = basis @ s[:, :, None]                                   # (M, 2, 1)
    bp = basis @ p[:, :, None]
    ss = bs @ bs.transpose(0, 2, 1)                              # (M, 2, 2)
    pp = bp @ bp.transpose(0, 2, 1)
    return t_te.T[:, :, None, None] * ss[:, None] + t_tm.T[:, :, None, None] * pp[:, None]


def cover_return(cover: Cover, freq_hz, r_hat, theta_hat, phi_hat) -> np.ndarray:
    """S (M, F, 2, 2) in m of the cover's front face alone, phase at the frame's origin."""
    k = 2.0 * math.pi * np.atleast_1d(np.asarray(freq_hz, float)) / C0_M_PER_S
    n = np.broadcast_to(cover.normal, r_hat.shape)
    cos = np.abs(r_hat @ cover.normal)
    r_te, r_tm, _, _ = slab_coefficients(cover.eps, cover.mu, cover.thickness_m, freq_hz, cos)
    lit = np.where((r_hat @ cover.normal)[:, None] >= 0, n, -n)   # lit side: toward the radar
    d = -r_hat
    e = np.broadcast_to(np.stack([theta_hat, phi_hat], axis=1)[:, None],
                        (len(r_hat), len(k), 2, 3)).astype(complex)
    pol = coated_polarization_factors(d, lit, e, np.stack([theta_hat, phi_hat], axis=1), r_hat,
                                      r_te.T, r_tm.T)            # (M, F, 2, 2)
    # the square in its plane: basis e1 ⟂ n (horizontal where possible), e2 = n × e1
    e1 = np.cross([0.0, 0.0, 1.0], cover.normal)
    if np.linalg.norm(e1) < 1e-9:
        e1 = np.array([1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(cover.normal, e1)
    h = 0.5 * cover.size_m
    square = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    w = r_hat - d                                                 # 2 r̂
    g = k[None, :, None] * np.stack([w @ e1, w @ e2], axis=1)[:, None, :]
    integral = polygon_phase_integral(np.broadcast_to(square, (len(r_hat), 4, 2)), g)
    phase = np.exp(1j * k[None, :] * (w @ cover.centre_m)[:, None])
    amp = (-1j * k / math.sqrt(4.0 * math.pi))[None, :] * phase * integral
    return amp[:, :, None, None] * pol


def apply_cover(s: np.ndarray, cover: Cover, freq_hz, r_hat, theta_hat, phi_hat
                ) -> tuple[np.ndarray, np.ndarray]:
    """(S through the cover, the cover's own S), each (M, F, 2, 2), for the reflector's
    ``s`` (M, F, 2, 2) at the directions r̂ (M, 3)."""
    cos = np.abs(r_hat @ cover.normal)
    _, _, t_te, t_tm = slab_coefficients(cover.eps, cover.mu, cover.thickness_m, freq_hz, cos)
    pi = _projector(r_hat, cover.normal, t_te, t_tm, theta_hat, phi_hat)
    return pi @ s @ pi, cover_return(cover, freq_hz, r_hat, theta_hat, phi_hat)

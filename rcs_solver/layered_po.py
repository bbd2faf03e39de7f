"""The per-hit physics of a coated plate (issue 24): reflected field and PO currents with Γ.

On bare metal the tracers mirror the field, E' = −E + 2(n̂·E)n̂, and radiate the PO current
η J = 2 n̂ × (d̂ × E) (:mod:`rcs_solver.radiation`). On a plate under a layer stack
(:mod:`rcs_solver.layers`) the same steps take the stack's coefficients in place of −1 and +1.
About the plane of incidence (ŝ = (d̂ × n̂)/|d̂ × n̂|, p̂_i = d̂ × ŝ, p̂_r = d̂_r × ŝ, with
d̂_r = d̂ − 2(n̂·d̂)n̂):

    E_r = Γ_TE (E·ŝ) ŝ + Γ_TM (E·p̂_i) p̂_r                  (PEC: Γ_TE = −1, Γ_TM = +1),

and the equivalent currents of the total field on the lit side (n̂ toward the incoming wave;
Balanis, *Advanced Engineering Electromagnetics*, 2nd ed., ch. 7, the physical equivalent)

    η J = n̂ × (d̂ × E + d̂_r × E_r),     M = −n̂ × (E + E_r),

radiate toward the radar r̂ with the far-zone field ∝ η J_⊥ − r̂ × M (Balanis ch. 6), so the
polarization factor of a footprint, receive p̂, becomes

    P_p = p̂·(η J) − p̂·(r̂ × M).

On PEC the tangential E + E_r vanishes (M = 0) and η J = 2 n̂ × (d̂ × E): the bare-metal factor
2[(p̂·d̂)(n̂·E) − (p̂·E)(n̂·d̂)] of :func:`rcs_solver.beams_po.polarization_factors`. At normal
incidence on a coated plate P = −2Γ p̂·E, so σ = σ_PEC |Γ(0)|²; in the specular direction the
footprint's radiation is the reflected plane wave, so a double bounce carries Γ₁Γ₂.

Where d̂ ∥ n̂ (normal incidence) the plane of incidence is undefined; any ŝ ⟂ d̂ gives the same
E_r there (Γ_TM = −Γ_TE), and one is picked.

numpy, for the beam engine (fields (M, F, 2, 3) complex: pieces, frequencies, transmit V/H);
the ray engine does the same in Dr.Jit (:mod:`rcs_solver.radiation`).
"""

from __future__ import annotations

import numpy as np

#: |d̂ × n̂| below which the incidence is taken as normal (ŝ picked ⟂ d̂).
NORMAL_SIN = 1e-9


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def incidence_basis(d: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                            np.ndarray]:
    """(ŝ, p̂_i, p̂_r, d̂_r), each (M, 3), for incoming directions ``d`` and normals ``n``."""
    n = np.broadcast_to(n, d.shape)
    s = np.cross(d, n)
    norm = np.linalg.norm(s, axis=1)
    normal = norm < NORMAL_SIN
    if normal.any():  # any ŝ ⟂ d̂: d̂ × (x̂ or ŷ, whichever is farther from d̂)
        axis = np.where((np.abs(d[normal, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        s[normal] = np.cross(d[normal], axis)
    s = _unit(s)
    d_r = d - 2.0 * (d * n).sum(axis=1, keepdims=True) * n
    return s, np.cross(d, s), np.cross(d_r, s), d_r


def reflect_fields(e: np.ndarray, d: np.ndarray, n: np.ndarray, gamma_te: np.ndarray,
                   gamma_tm: np.ndarray) -> np.ndarray:
    """E_r (M, F, 2, 3) of the fields ``e`` (M, F, 2, 3) arriving along ``d`` (M, 3) on a
    plate of normal ``n`` (either side) with coefficients Γ (M, F)."""
    s, p_i, p_r, _ = incidence_basis(d, n)
    es = (e * s[:, None, None, :]).sum(axis=3)       # (M, F, 2)
    ep = (e * p_i[:, None, None, :]).sum(axis=3)
    return (gamma_te[:, :, None, None] * es[..., None] * s[:, None, None, :]
            + gamma_tm[:, :, None, None] * ep[..., None] * p_r[:, None, None, :])


def coated_polarization_factors(d: np.ndarray, n: np.ndarray, e: np.ndarray,
                                receive: np.ndarray, r_hat: np.ndarray, gamma_te: np.ndarray,
                                gamma_tm: np.ndarray) -> np.ndarray:
    """P[rx, tx] (M, F, 2, 2) complex of footprints lit along ``d`` (M, 3), lit-side normal
    ``n`` (M, 3) (n̂·d̂ < 0), fields ``e`` (M, F, 2, 3), receive vectors (M, 2, 3) at the
    radar r̂ (M, 3), coefficients Γ (M, F)."""
    e_r = reflect_fields(e, d, n, gamma_te, gamma_tm)
    _, _, _, d_r = incidence_basis(d, n)
    eta_h = np.cross(d[:, None, None, :], e) + np.cross(d_r[:, None, None, :], e_r)
    eta_j = np.cross(n[:, None, None, :], eta_h)
    m = np.cross(e + e_r, n[:, None, None, :])
    rad = eta_j - np.cross(r_hat[:, None, None, :], m)          # (M, F, tx, 3)
    return np.einsum("mrk,mftk->mfrt", receive, rad)

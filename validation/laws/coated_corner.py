"""Geometric optics of coated corner reflectors, without the solver (issue 24 checks).

The triple bounce of a trihedral whose three plates lie in the planes xy, yz, zx: a ray from
the radar r̂ meets the plates in one of the six orders (a, b, c); at each plate the field is
split into TE (along ŝ = unit(d̂ × n̂)) and TM (along p̂ = d̂ × ŝ) and multiplied by the
stack's Γ_TE, Γ_TM at that plate's incidence angle (the direction is mirrored, the TM unit
vector follows the mirrored direction: p̂_r = d̂_r × ŝ). Every triple-bounce path of a
trihedral has the same length (it is retro-reflected through the apex's image), so the
scattering matrix is the sum over the orders of each order's aperture area times its Jones
matrix, and at the boresight of a perfect trihedral the six apertures are equal (the three-fold
symmetry and the mirror planes of the corner). So the coated over the bare triple bounce is

    S₃,coated / S₃,bare = Σ_orders J_coated / Σ_orders J_bare   (per channel, boresight),

with J the 2 × 2 map from the transmitted V/H to the received V/H. The reflection coefficients
come from :func:`validation.laws.coating_optics.stack_reflection` (characteristic matrices),
the geometry from plain vector algebra here: nothing of the solver.

The 90° dihedral likewise: its double bounce at θ = 90° meets both plates at 45° in both orders,
E along the fold is TE at both bounces, so σ_VV loses |Γ_TE(45°)|⁴ and σ_HH |Γ_TM(45°)|⁴.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

#: The plate normals of the trihedral of CONVENTIONS.md (xy, yz, zx).
PLATE_NORMALS = {"xy": np.array([0.0, 0.0, 1.0]), "yz": np.array([1.0, 0.0, 0.0]),
                 "zx": np.array([0.0, 1.0, 0.0])}


def radar_vectors(theta_rad: float, phi_rad: float):
    """r̂, θ̂ (V), φ̂ (H) of CONVENTIONS.md."""
    st, ct, sp, cp = math.sin(theta_rad), math.cos(theta_rad), math.sin(phi_rad), \
        math.cos(phi_rad)
    return (np.array([st * cp, st * sp, ct]), np.array([ct * cp, ct * sp, -st]),
            np.array([-sp, cp, 0.0]))


def reflect(e: np.ndarray, d: np.ndarray, n: np.ndarray, gamma) -> tuple[np.ndarray, np.ndarray]:
    """(field, direction) after one reflection of the complex field ``e`` travelling along
    ``d`` on a plate of normal ``n``; ``gamma(cos θ) -> (Γ_TE, Γ_TM)``."""
    cos = abs(float(d @ n))
    s = np.cross(d, n)
    s = s / np.linalg.norm(s)
    d_r = d - 2.0 * (d @ n) * n
    g_te, g_tm = gamma(cos)
    return g_te * (e @ s) * s + g_tm * (e @ np.cross(d, s)) * np.cross(d_r, s), d_r


def triple_bounce_jones(theta_rad: float, phi_rad: float, gamma) -> np.ndarray:
    """Σ over the six plate orders of the 2 × 2 Jones matrix J[rx, tx] of the triple bounce
    (receive along θ̂, φ̂ of the radar; ``gamma`` as in :func:`reflect`)."""
    r_hat, v, h = radar_vectors(theta_rad, phi_rad)
    total = np.zeros((2, 2), dtype=complex)
    for order in itertools.permutations(PLATE_NORMALS.values()):
        for tx, e0 in enumerate((v, h)):
            e, d = e0.astype(complex), -r_hat
            for n in order:
                e, d = reflect(e, d, n, gamma)
            for rx, p in enumerate((v, h)):
                total[rx, tx] += p @ e
    return total


def coated_over_bare_triple(theta_rad: float, phi_rad: float, gamma) -> np.ndarray:
    """S₃,coated / S₃,bare per channel (2 × 2, complex; NaN where the bare channel is 0) at a
    direction where the six orders' apertures are equal (the boresight of a perfect corner)."""
    bare = triple_bounce_jones(theta_rad, phi_rad, lambda c: (-1.0, 1.0))
    coated = triple_bounce_jones(theta_rad, phi_rad, gamma)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(bare) > 1e-12 * np.abs(bare).max(), coated / bare, np.nan)

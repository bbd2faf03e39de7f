"""Ruze's law for the rough plates of a trihedral: the coherent loss of random surface heights.

A plate whose height about its mean plane is a Gaussian random surface of rms ``Rq`` and
correlation length ``LC`` changes the path of a ray reflected at incidence θᵢ by 2 w cos θᵢ
(w the local height). When LC ≫ λ each ray tube sees a locally plane mirror (geometric optics
holds patch by patch) and when the slopes are small the rays keep their perfect-reflector paths
(Fermat: the slopes enter at second order); the three bounces of a triple-bounce ray hit three
different plates whose surfaces are independent, so the phase error is a sum of three
independent Gaussians of variance (2k Rq cos θᵢ)². At boresight of a triangular trihedral every
bounce meets cos θᵢ = 1/√3 (Ruck), so the phase variance is 3 · 4k²Rq²/3 = (4π Rq/λ)² and the
**coherent** loss is (Ruze 1966, Proc. IEEE 54, 633, eq. 1, with the trihedral's geometry)

    L_coh = |⟨S⟩|² / |S₀|² = exp(−(4π Rq / λ)²).

The mean power ⟨|S|²⟩ adds an incoherent part of order (1 − L_coh) · (correlation area /
aperture area), small for LC ≪ l. Where it stops: LC ≲ λ (sub-wavelength roughness scatters
diffusely; a PO-SBR ray grid of λ/10 then samples facets of LC/4 and the GO picture fails) and
large slopes √2 Rq/LC (the second-order path terms k s² l and the beam tilt of the exit rays
grow; docs/defects.md maps it).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.constants

C0_M_PER_S = scipy.constants.c
#: cos θᵢ at each of the three bounces at boresight of a triangular trihedral.
COS_BORESIGHT = 1.0 / math.sqrt(3.0)


def phase_variance(rq_m, freq_hz, cosines=(COS_BORESIGHT,) * 3) -> np.ndarray:
    """Σᵢ (2 k Rq cos θᵢ)² (rad²) of independent rough bounces."""
    k = 2.0 * math.pi * np.asarray(freq_hz, float) / C0_M_PER_S
    return sum((2.0 * k * np.asarray(rq_m, float) * c) ** 2 for c in cosines)


def ruze_loss(rq_m, freq_hz, cosines=(COS_BORESIGHT,) * 3) -> np.ndarray:
    """Coherent loss exp(−Σ (2k Rq cos θᵢ)²); at boresight exp(−(4π Rq/λ)²)."""
    return np.exp(-phase_variance(rq_m, freq_hz, cosines))


def ruze_rq_for_loss(loss_ratio: float, freq_hz: float) -> float:
    """Rq (m) whose boresight coherent loss is ``loss_ratio`` (inverse of :func:`ruze_loss`)."""
    lam = C0_M_PER_S / float(freq_hz)
    return lam / (4.0 * math.pi) * math.sqrt(-math.log(loss_ratio))


def coherent_estimate_tolerance(law: float, s_inphase: float, s_quad: float, n: int,
                                n_pilot: int, z: float = 3.0, level: float = 0.95) -> float:
    """Tolerance on the estimator |⟨S⟩_n|²/|S₀|² of the coherent loss, fixed before the run from
    the per-realization spread of a *pilot* sample (another seed).

    With r = S/S₀ = μ + ε_I + j ε_Q (ε along and across the mean direction; |μ|² = ``law``),
    the mean of n realizations gives |mean|² = (|μ| + ε̄_I)² + ε̄_Q², so
    E |mean|² = |μ|² + (s_I² + s_Q²)/n (the incoherent part of one realization over n: a bias)
    and its standard deviation is 2|μ| s_I/√n to first order. The pilot's sample standard
    deviations (n_pilot realizations) are raised to their one-sided ``level`` upper confidence
    bounds s √((n_pilot − 1)/χ²_{1−level}(n_pilot − 1)) so that the tolerance does not rest on a
    lucky pilot. Returns z · 2|μ| s_I⁺/√n + (s_I⁺² + s_Q⁺²)/n.
    """
    from scipy.stats import chi2

    dof = n_pilot - 1
    if dof < 1 or n < 1:
        raise ValueError("need n >= 1 and n_pilot >= 2")
    up = math.sqrt(dof / chi2.ppf(1.0 - level, dof))
    si, sq = s_inphase * up, s_quad * up
    return z * 2.0 * math.sqrt(law) * si / math.sqrt(n) + (si**2 + sq**2) / n

"""The search range of the plate-defect families (flatness, roughness, seam): the largest limit
searched and a first guess from closed laws.

Shared by the spread search (:func:`validation.montecarlo.tolerance.family_limit`,
:func:`~validation.montecarlo.tolerance.first_guess`) and the drawing-units table
(:mod:`validation.montecarlo.defect_tolerance`, which re-exports both), so that neither of those
two modules imports the other's callers.
"""

from __future__ import annotations

import math

NEW_FAMILIES = ("flatness", "roughness", "seam")
DEFAULT_CORR_M = 5e-3


def family_limit(family: str, leg_m: float, corr_m: float = DEFAULT_CORR_M) -> float:
    """Largest limit searched (SI): the geometry's own bounds (plates must not intersect)."""
    if family == "flatness":
        return 0.02 * leg_m  # 2 mm at l = 0.1 m: a slope of ≈ 8° on the plate
    if family == "roughness":
        from geometry.defects import MAX_RMS_SLOPE

        return min(leg_m / 100.0, MAX_RMS_SLOPE * corr_m / math.sqrt(2.0))
    if family == "seam":
        return 0.2 * leg_m
    raise KeyError(family)


def first_guess(family: str, leg_m: float, threshold: float, freq_max_hz: float) -> float:
    """A start from closed laws (Ruze; the phase of a zone ≈ 4 rms; GO aperture of the seams)."""
    from validation.laws.ruze import ruze_rq_for_loss

    rq = ruze_rq_for_loss(threshold, freq_max_hz)
    if family == "roughness":
        return rq
    if family == "flatness":
        return 4.0 * rq
    # seam: the cut aperture (l − 2G)²/l² per plate, squared for σ
    return 0.5 * leg_m * (1.0 - threshold ** 0.25)

"""A loss bound for any plate surface inside a flatness zone (smooth or not), from the phase.

Statement. A trihedral's plates each lie inside a flatness zone of width T: the surface of plate
p is displaced from its nominal plane, along the plate normal n_p, by w_p(x) with
``a_p ≤ w_p(x) ≤ a_p + T`` for some offset a_p (a slab of width T parallel to the nominal plate;
any shape inside it, smooth, faceted or rough). Then the triple-bounce RCS at incidence r̂ and
wavenumber k keeps at least

    L ≥ cos²(Δ/2),   Δ = 2 k T (|r̂·n_1| + |r̂·n_2| + |r̂·n_3|)   (while Δ < π),

of the perfect reflector's, i.e. ``loss_db ≥ 20 log10 cos(Δ/2)``; at boresight the sum is √3.

Derivation (aperture-phase model of the seed's section 3.3 and
:func:`validation.laws.aperture.defect_loss`):

1. A triple-bounce ray of the perfect reflector meets each plate once. Moving the hit on plate p
   by w_p along n_p lengthens the two-way path by 2 w_p cos θ_p to first order (the extra
   path of a specular reflection at a plane displaced by w, θ_p the angle of incidence on that
   plate; for the three mutually orthogonal plates cos θ_p = |r̂·n_p|).
2. The extra path of a ray is therefore Σ_p 2 cos θ_p w_p. Its part Σ_p 2 cos θ_p a_p is the
   same for every ray (a common phase, no effect on |S|); what remains lies in
   [0, 2 T Σ_p cos θ_p] for every ray: the phases of all ray contributions lie in one
   interval of width Δ = k · 2 T Σ_p cos θ_p.
3. A sum of contributions a_i e^{jφ_i} with a_i ≥ 0 and all φ_i in an interval of width Δ < π
   has, projected on the interval's mid direction, Re(e^{j(φ_i − φ_mid)}) ≥ cos(Δ/2) for each
   term, so |Σ a_i e^{jφ_i}| ≥ cos(Δ/2) Σ a_i = cos(Δ/2) |S₀| (the perfect reflector's
   contributions are all in phase at the triple-bounce aperture).

Assumptions (where the bound does not hold): the phase-screen model — the ray amplitudes and
the set of triple-bounce rays are the perfect reflector's (slopes do not steer rays out of or
into the aperture: no beam walk-off, first order in the slope), the zone's slab is parallel to
the nominal plate (a tilted datum is a dihedral error, bounded separately), single and double
bounces are neglected (they are ≥ 20 dB below the triple bounce near boresight), and
``Δ < π`` (beyond it no positive bound exists). The solver keeps walk-off and the other orders;
where its loss for a shape inside the zone is worse than this bound, that is a finding about
the walk-off, not a contradiction of the bound's arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.constants import c as C0

from geometry.errors import InputError


def direction_cosine_sum(theta_rad: float, phi_rad: float) -> float:
    """Σ_p |r̂·n_p| for the three plate normals x̂, ŷ, ẑ (√3 at boresight)."""
    r = (math.sin(theta_rad) * math.cos(phi_rad), math.sin(theta_rad) * math.sin(phi_rad),
         math.cos(theta_rad))
    return float(sum(abs(v) for v in r))


def phase_width_rad(zone_m: float, freq_hz, cos_sum: float = math.sqrt(3.0)) -> np.ndarray:
    """Δ = 2 k T Σ cos θ_p (rad): the width of the interval holding every ray's phase."""
    k = 2.0 * math.pi * np.asarray(freq_hz, float) / C0
    return 2.0 * k * float(zone_m) * cos_sum


def any_surface_loss_db(zone_m: float, freq_hz, cos_sum: float = math.sqrt(3.0)) -> float:
    """The bound 20 log10 cos(Δ/2) (dB, ≤ 0) at the worst (highest) frequency; −inf where
    Δ ≥ π (no bound)."""
    if not (math.isfinite(zone_m) and zone_m >= 0):
        raise InputError("zone_m", "must be a flatness zone >= 0 m", zone_m)
    delta = float(np.max(phase_width_rad(zone_m, freq_hz, cos_sum)))
    if delta >= math.pi:
        return -math.inf
    return 20.0 * math.log10(math.cos(0.5 * delta))


def any_surface_limit_m(loss_budget_db: float, freq_hz, cos_sum: float = math.sqrt(3.0)
                        ) -> float:
    """The largest zone T whose bound meets the budget at every frequency:
    T = arccos(10^(−budget/20)) / (k_max Σ cos θ_p)."""
    if not (math.isfinite(loss_budget_db) and loss_budget_db > 0):
        raise InputError("--loss-budget-db", "must be a loss budget > 0 dB", loss_budget_db)
    k_max = 2.0 * math.pi * float(np.max(np.asarray(freq_hz, float))) / C0
    return math.acos(10.0 ** (-loss_budget_db / 20.0)) / (k_max * cos_sum)

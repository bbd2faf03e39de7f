"""The GO closed form of a uniformly coated trihedral at boresight, vectorised (no solver code).

:func:`validation.laws.coated_corner.coated_over_bare_triple` sums the six three-bounce paths of
the corner with per-bounce Γ_TE, Γ_TM. At the boresight of a perfect trihedral every bounce is
at cos θᵢ = 1/√3, so with one stack on all plates every bounce sees the same pair (Γ_TE, Γ_TM);
each reflection is linear in that pair, so S₃,coated/S₃,bare is a homogeneous cubic
Σ_k c_k Γ_TE^(3−k) Γ_TM^k. Its four coefficients are read off coated_corner once (and the cubic
is held to it at a random pair); Γ comes from the characteristic matrices of
:mod:`validation.laws.coating_optics`. Thousands of (thickness, frequency) cells are then one
numpy expression: what the weather suite and the report's weather section compare the solver
with.
"""

from __future__ import annotations

import functools
import math

import numpy as np

COS_BORESIGHT = 1.0 / math.sqrt(3.0)


@functools.lru_cache(maxsize=1)
def _cubic_coefficients():
    """(4, 2) complex: S₃,coated/S₃,bare (VV, HH) = Σ_k c_k Γ_TE^(3−k) Γ_TM^k at boresight,
    read off :func:`validation.laws.coated_corner.coated_over_bare_triple`."""
    from validation.laws.coated_corner import coated_over_bare_triple

    th0, ph0 = math.acos(COS_BORESIGHT), math.pi / 4

    def law(g_te, g_tm):
        r = coated_over_bare_triple(th0, ph0, lambda c: (g_te, g_tm))
        return np.array([r[0, 0], r[1, 1]])

    # p(x, y) = c0 x³ + c1 x² y + c2 x y² + c3 y³ (each bounce is linear in (Γ_TE, Γ_TM))
    c0, c3 = law(1.0, 0.0), law(0.0, 1.0)
    plus, minus = law(1.0, 1.0), law(1.0, -1.0)
    c1_plus_c2 = plus - c0 - c3
    c2_minus_c1 = minus - c0 + c3
    c = np.array([c0, 0.5 * (c1_plus_c2 - c2_minus_c1), 0.5 * (c1_plus_c2 + c2_minus_c1), c3])
    x, y = 0.3 - 0.7j, -0.45 + 0.2j  # the cubic must be the law at any pair
    fit = c[0] * x**3 + c[1] * x**2 * y + c[2] * x * y**2 + c[3] * y**3
    if not np.allclose(fit, law(x, y), rtol=1e-12, atol=1e-14):
        raise AssertionError("the GO ratio is not the homogeneous cubic it must be")
    return c


def go_triple_db(material: str, thickness_m, freq_hz, temperature_c: float) -> np.ndarray:
    """(T, F, 2) GO triple-bounce loss 10 log10 |S₃,c/S₃,b|² at boresight (VV, HH), closed form."""
    from geometry.materials import get_material
    from validation.laws.coating_optics import stack_reflection

    f = np.atleast_1d(np.asarray(freq_hz, float))
    eps, mu = get_material(material).evaluate(f, temperature_c)
    c = _cubic_coefficients()
    theta = math.acos(COS_BORESIGHT)
    out = np.zeros((len(np.atleast_1d(thickness_m)), len(f), 2))
    for i, d in enumerate(np.atleast_1d(thickness_m)):
        if d == 0:
            continue
        g_te, g_tm = stack_reflection([eps], [mu], [float(d)], f, theta)
        ratio = sum(c[k][None, :] * (g_te ** (3 - k) * g_tm ** k)[:, None] for k in range(4))
        out[i] = 20.0 * np.log10(np.abs(ratio))
    return out


def go_first_crossing(material: str, budget_db: float, freqs, temperature_c: float,
                      step_m: float, max_m: float = 10e-3) -> float:
    """The smallest thickness whose worst GO triple-bounce loss over ``freqs`` exceeds the
    budget: marched on a grid 4 times finer than ``step_m``, then bisected to 1e-4 of it."""
    h = step_m / 4.0
    d = 0.0
    while d < max_m:
        block = d + h * np.arange(1, 65)
        worst = go_triple_db(material, block, freqs, temperature_c).reshape(len(block), -1)
        bad = np.nonzero(worst.min(axis=1) < -budget_db)[0]
        if bad.size:
            hi = float(block[bad[0]])
            lo = hi - h
            while hi - lo > 1e-4 * step_m:
                mid = 0.5 * (lo + hi)
                w = go_triple_db(material, [mid], freqs, temperature_c).min()
                lo, hi = (lo, mid) if w < -budget_db else (mid, hi)
            return lo
        d = float(block[-1])
    return math.inf

"""validation.laws.bowed_po: GO/PO of the triple bounce on the analytic bowed plates.

Each test states an expectation that does not come from the module itself: the exact trihedral
aperture l²/√3 and eq. 2.2, the trihedral's symmetries, the first-order path change of a bow
(hand computed below), and the aperture-phase model of validation.laws.aperture (separate code).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.constants

from validation.laws import bowed_po

FREQ = 77e9
LAM = scipy.constants.c / FREQ
TH, PH = math.acos(1 / math.sqrt(3)), math.pi / 4
LEG = 0.05  # half the report's leg: four times fewer rays, the same physics at this pitch
PITCH = LAM / 10


def test_flat_limit_is_the_exact_trihedral_aperture_and_eq_2_2():
    # perfect reflector at boresight: |Σ c| = A = l²/√3 and σ = 4π A²/λ² = 4π l⁴/(3λ²).
    # Tolerance 1e-3: the rotated grid samples the hexagon's rim (perimeter P ≈ 3.5 l) at
    # random phases; the area error has a standard deviation ≈ √(P/δ) δ²/√12, 2.5e-4 of A here
    # (l = 0.05 m, δ = λ/10), so 1e-3 is four standard deviations.
    area = LEG**2 / math.sqrt(3)
    for off in ((0.0, 0.0), (0.5, 0.5), (0.2, 0.9)):
        s = bowed_po.triple_bounce_sum((0, 0, 0), LEG, FREQ, TH, PH, PITCH, off)
        assert abs(s) / area == pytest.approx(1.0, abs=1e-3)
        sigma = 4 * math.pi * abs(s) ** 2 / LAM**2
        assert sigma == pytest.approx(4 * math.pi * LEG**4 / (3 * LAM**2), rel=2e-3)
    # no tube spreading on flat plates: the GO-amplitude weight √J is 1 (J from rays 1e-6 m
    # apart, float64: 1e-9 relative)
    a = bowed_po.triple_bounce_sum((0, 0, 0), LEG, FREQ, TH, PH, PITCH, weight="launch")
    b = bowed_po.triple_bounce_sum((0, 0, 0), LEG, FREQ, TH, PH, PITCH, weight="go_amplitude")
    assert abs(b / a - 1) < 1e-6


def test_symmetries_of_the_trihedral_at_boresight():
    # boresight is the trihedral's 3-fold axis (x -> y -> z -> x takes plate xy to yz to zx)
    # and lies in the mirror plane x = y (which swaps yz and zx): the loss of bows
    # (H_xy, H_yz, H_zx) is unchanged by a cyclic shift and by swapping the last two. Two grids
    # that are not symmetric sample the rims: 2e-3 (twice the flat-limit bound, for a ratio).
    h = (0.3e-3, 0.1e-3, -0.2e-3)
    shifted = (h[2], h[0], h[1])
    swapped = (h[0], h[2], h[1])
    base, cyc, mir = bowed_po.bow_losses([h, shifted, swapped], LEG, FREQ, TH, PH, PITCH)[:, 0]
    assert cyc == pytest.approx(base, abs=2e-3)
    assert mir == pytest.approx(base, abs=2e-3)
    assert abs(base - 1) > 1e-2  # and the bows do change the return


def test_first_order_phase_of_a_small_bow_by_hand():
    # Fermat: to first order in H the rays keep their perfect-reflector paths and each hit
    # moves the path by -2 w cos θᵢ, cos θᵢ = 1/√3; the return turns by k (2/√3) Σ mean(w) over
    # the three hits of the triple-bounce rays (shorter paths: e^{-jk(s - r̂·p)} gains phase).
    # By hand, on plate xy in units of l (u = x/l, v = y/l, w = 27 H u v (1 - u - v)):
    # - 2nd hits (images: back along (-1,1,1) to x = 0, on along (1,-1,1) to y = 0) fill
    #   Q = {u, v >= 0, 2u + v <= 1, u + 2v <= 1}, area 1/6; over each half-triangle
    #   (0,0),(1/2,0),(1/3,1/3) the integral of w/H is 9/40 · 1/6 = 0.0375 (simplex moments
    #   ∫st = 1/24, ∫t² = 1/12, ∫s²t = ∫st² = 1/60, ∫t³ = 1/20): mean 0.075 / (1/6) = 0.45;
    # - 1st (and, reciprocally, 3rd) hits fill the plate without the corner triangles
    #   (1,0),(1/2,0),(2/3,1/3) and its mirror (the hexagon T ∩ -T cuts T's corners), area 1/3;
    #   ∫ w/H = 27/120 - 2 · 1/48 = 11/60: mean 0.55.
    # So the phase is k (2/√3) (0.55 + 0.45 + 0.55) H = 1.7898 k H, a third of it for one plate.
    # Tolerance 2 %: the terms left out are of order the slope 27H/(4l) ~ 1e-3 and the grid's
    # rim noise (1e-3 of the sum).
    h = LAM / 400
    k = 2 * math.pi / LAM
    flat = bowed_po.triple_bounce_sum((0, 0, 0), LEG, FREQ, TH, PH, PITCH)
    bent = bowed_po.triple_bounce_sum((h, h, h), LEG, FREQ, TH, PH, PITCH)
    expected = k * (2 / math.sqrt(3)) * (0.55 + 0.45 + 0.55) * h
    assert np.angle(bent / flat) == pytest.approx(expected, rel=0.02)
    # one plate bowed: a third of it
    one = bowed_po.triple_bounce_sum((h, 0, 0), LEG, FREQ, TH, PH, PITCH)
    assert np.angle(one / flat) == pytest.approx(expected / 3, rel=0.02)


def test_even_part_of_a_small_bow_matches_the_aperture_phase_model():
    # At H = λ/40 the walk-off is first order in H and odd: ½(L(+H) + L(-H)) is the phase
    # screen of validation.laws.aperture.defect_loss (separate code: the perfect reflector's
    # rays, Gauss quadrature) up to second-order path terms k s² l < 0.01 rad, with s the
    # largest slope 27H/(4l): ±0.6 % (the same budget as the solver's check of that model).
    from geometry.defects import Defects
    from geometry.targets import Trihedral
    from validation.laws import aperture

    h = LAM / 40
    lp, lm = bowed_po.bow_losses([(h,) * 3, (-h,) * 3], 0.1, FREQ, TH, PH, PITCH)[:, 0]
    model = float(aperture.defect_loss(Trihedral(), Defects(bow_m=(h,) * 3), FREQ, TH, PH)[0])
    assert 0.5 * (lp + lm) == pytest.approx(model, abs=6e-3)
    # and the odd part is there: the inward bow loses more than the outward one
    assert lp < lm


def test_bad_weight_is_refused():
    with pytest.raises(ValueError, match="weight"):
        bowed_po.triple_bounce_sum((0, 0, 0), LEG, FREQ, TH, PH, PITCH, weight="area")


@pytest.mark.parametrize("profile", ["quick", "full"])
def test_defects_suite_checks_the_bow_up_to_the_zones_that_are_decided(monkeypatch, profile):
    # issue 19: the bow is checked against this module up to at least 0.6 mm (l = 0.1 m), odd
    # part included (both signs), in each profile; the Ruze tolerance comes from the pilot.
    import xarray as xr

    from validation.suites import defects_suite as d

    seen = {}

    def record(name):
        def fake(*args, **_kw):
            seen[name] = args
            return [], xr.Dataset()
        return fake

    for name in ("seam_checks", "bow_checks", "bow_po_checks", "ruze_checks"):
        monkeypatch.setattr(d, name, record(name))
    monkeypatch.setattr(d, "tolerance_datasets", lambda *a, **k: {})
    d.run(profile)
    sizes = seen["bow_po_checks"][0]
    assert max(sizes) >= 0.6e-3 and min(sizes) <= -0.6e-3
    for rq, lc, checked in seen["ruze_checks"][0]:
        assert not checked or (rq, lc) in d.RUZE_PILOT

"""Closed forms of layered reflection and slab transmission (validation/laws/coating_optics.py,
issue 24 item 5), against limits and textbook results derived by other routes.

Conventions (the module's docstring): e^{+jωt}; Γ_TE of tangential E (metal: −1), Γ_TM of
tangential H (metal: +1). Each test states the fact, the reference and its tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.constants

from geometry import materials as mat
from validation.laws import coating_optics as co

C0 = scipy.constants.c
ETA0 = scipy.constants.mu_0 * scipy.constants.c
F0_HZ = 77e9
LAMBDA0_M = C0 / F0_HZ
ANGLES_RAD = np.radians([0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 89.0])
#: float64 rounding through a few 2×2 products of O(1) numbers
TIGHT = 1e-12


def water(freq_hz, temperature_c=20.0):
    return mat.get_material("water").evaluate(freq_hz, temperature_c)[0]


def test_bare_and_zero_thickness_stacks_are_perfect_conductors():
    """An empty stack and a water layer of zero thickness on metal reflect as metal: Γ_TE = −1
    (tangential E vanishes), Γ_TM = +1 (tangential H doubles), at every angle."""
    for layers in ([], [water(F0_HZ)]):
        te, tm = co.stack_reflection(layers, None, [0.0] * len(layers), F0_HZ, ANGLES_RAD)
        assert np.allclose(te, -1.0, atol=TIGHT, rtol=0)
        assert np.allclose(tm, 1.0, atol=TIGHT, rtol=0)


def test_lossless_quarter_wave_layer_on_metal_has_unit_modulus_and_its_phase():
    """A lossless layer (ε = 4) on metal at normal incidence: shorted line of input impedance
    Z = j (η₀/n) tan(k₀ n d) (Pozar, Microwave Engineering, §2.3), hence Γ_TE = (j tan β/n
    − 1)/(j tan β/n + 1) with |Γ| = 1, and Γ_TE = +1 (an open circuit) at the quarter-wave
    frequency. Rounding only."""
    n = 2.0
    d = LAMBDA0_M / (4 * n)
    f = F0_HZ * np.linspace(0.5, 1.5, 11)
    te, tm = co.stack_reflection([n ** 2], [1.0], [d], f, 0.0)
    tb = np.tan(2 * np.pi * f / C0 * n * d)
    expected = (1j * tb / n - 1) / (1j * tb / n + 1)
    assert np.allclose(np.abs(te), 1.0, atol=TIGHT, rtol=0)
    assert np.allclose(te, expected, atol=1e-9, rtol=0)  # tan β is large near β = π/2
    te0, tm0 = co.stack_reflection([n ** 2], [1.0], [d], F0_HZ, 0.0)
    assert abs(te0 - 1.0) < TIGHT and abs(tm0 + 1.0) < TIGHT


def test_lossless_layers_on_metal_reflect_everything_at_every_angle():
    """Energy: a lossless stack on a perfect conductor absorbs nothing, |Γ| = 1 for TE and TM
    at every angle (rounding only)."""
    te, tm = co.stack_reflection([2.06, 6.0, 1.0], None, [0.3e-3, 0.1e-3, 1e-3], F0_HZ,
                                 ANGLES_RAD)
    assert np.allclose(np.abs(te), 1.0, atol=TIGHT) and np.allclose(np.abs(tm), 1.0, atol=TIGHT)


def test_salisbury_screen_absorbs_everything_at_its_design_frequency():
    """A resistive sheet of R = η₀ a quarter wavelength (of air) above metal: the shorted
    spacer is an open circuit, the sheet a matched load, Γ = 0 at normal incidence (Salisbury
    1952, US patent 2 599 944). With R = 377 Ω, Γ_TE = (R − η₀)/(R + η₀);
    off the design frequency the screen reflects again."""
    spacer = LAMBDA0_M / 4
    te, tm = co.stack_reflection([1.0, 1.0], None, [0.0, spacer], F0_HZ, 0.0,
                                 sheet_ohm_list=[ETA0, None])
    assert abs(te) < TIGHT and abs(tm) < TIGHT
    te, tm = co.stack_reflection([1.0, 1.0], None, [0.0, spacer], F0_HZ, 0.0,
                                 sheet_ohm_list=[377.0, None])
    assert abs(te - (377.0 - ETA0) / (377.0 + ETA0)) < TIGHT and abs(tm + te) < TIGHT
    te_off, _ = co.stack_reflection([1.0, 1.0], None, [0.0, spacer], 1.5 * F0_HZ, 0.0,
                                    sheet_ohm_list=[ETA0, None])
    assert abs(te_off) > 0.3  # at 3λ/8 the spacer is a reactance −j η₀: |Γ| = 1/√5


@pytest.mark.parametrize("eps", [2.06, 6.0, 12.0])
def test_lossless_slab_conserves_energy(eps):
    """A lossless slab in air neither absorbs nor creates power: |r|² + |t|² = 1 for TE and
    TM at every angle (rounding only)."""
    r_te, r_tm, t_te, t_tm = co.slab_reflection_transmission(eps, 1.0, 3.1e-3, F0_HZ,
                                                             ANGLES_RAD)
    assert np.allclose(np.abs(r_te) ** 2 + np.abs(t_te) ** 2, 1.0, atol=TIGHT, rtol=0)
    assert np.allclose(np.abs(r_tm) ** 2 + np.abs(t_tm) ** 2, 1.0, atol=TIGHT, rtol=0)


def test_lossy_slab_absorbs_and_a_thin_film_is_a_sheet():
    """A lossy slab (PC, tan δ = 0.01, 3 mm) absorbs at every angle: |r|² + |t|² < 1. A thin
    water film (d = 10 µm ≪ λ/|n|) at normal incidence is a shunt admittance y = g + jb with
    g = k₀ ε″ d, b = k₀ (ε′ − 1) d (its polarization current), whose absorption is
    A = 4g/((2 + g)² + b²) (transmission-line shunt); the film's own phase k₀|n|d ≈ 0.07
    leaves O((k₀|n|d)²) ≈ 0.5 %: 2 %."""
    eps = mat.get_material("pc").evaluate(F0_HZ, 20.0)[0][0]
    r_te, r_tm, t_te, t_tm = co.slab_reflection_transmission(eps, 1.0, 3e-3, F0_HZ, ANGLES_RAD)
    assert np.all(np.abs(r_te) ** 2 + np.abs(t_te) ** 2 < 1.0)
    assert np.all(np.abs(r_tm) ** 2 + np.abs(t_tm) ** 2 < 1.0)
    eps_w, d = water(F0_HZ)[0], 10e-6
    k0 = 2 * math.pi / LAMBDA0_M
    g, b = k0 * -eps_w.imag * d, k0 * (eps_w.real - 1) * d
    r, _, t, _ = co.slab_reflection_transmission(eps_w, 1.0, d, F0_HZ, 0.0)
    absorbed = 1 - abs(r) ** 2 - abs(t) ** 2
    assert abs(absorbed / (4 * g / ((2 + g) ** 2 + b ** 2)) - 1) < 0.02


def test_half_wave_slab_is_transparent_and_brewster_kills_tm():
    """Two textbook facts of the Airy sum: a lossless slab n d = λ/2 is transparent at normal
    incidence (r = 0, t = −1 raw phase e^{−jπ}); at Brewster's angle tan θ_B = n the TM
    interface coefficient vanishes, so r_TM = 0 for any thickness, while r_TE does not."""
    n = math.sqrt(2.75)
    r_te, r_tm, t_te, _ = co.slab_reflection_transmission(n ** 2, 1.0, LAMBDA0_M / (2 * n),
                                                          F0_HZ, 0.0)
    assert abs(r_te) < TIGHT and abs(r_tm) < TIGHT and abs(t_te + 1.0) < TIGHT
    theta_b = math.atan(n)
    r_te, r_tm, _, _ = co.slab_reflection_transmission(n ** 2, 1.0, 1.0e-3, F0_HZ, theta_b)
    assert abs(r_tm) < TIGHT and abs(r_te) > 0.1


def test_insertion_transmission_of_air_is_one():
    """A 'slab' of air changes nothing: t_ins = 1, r = 0 (the insertion phase reference);
    the raw t is the free-space phase e^{−j k₀ d cos θ}."""
    d = 2.345e-3
    _, _, t_te, t_tm = co.slab_reflection_transmission(1.0, 1.0, d, F0_HZ, ANGLES_RAD,
                                                       insertion=True)
    assert np.allclose(t_te, 1.0, atol=TIGHT) and np.allclose(t_tm, 1.0, atol=TIGHT)
    r_te, _, t_raw, _ = co.slab_reflection_transmission(1.0, 1.0, d, F0_HZ, ANGLES_RAD)
    assert np.allclose(r_te, 0.0, atol=TIGHT)
    assert np.allclose(t_raw, np.exp(-2j * np.pi / LAMBDA0_M * d * np.cos(ANGLES_RAD)),
                       atol=TIGHT)


def test_matrix_route_equals_airy_route_for_a_slab():
    """Two derivations, one number: the slab's r by the characteristic matrix (a stack ending
    in an air half-space) equals the Airy sum, lossy and lossless, all angles (rounding)."""
    for eps in (2.06 - 0.0004j, water(F0_HZ)[0], 6.0 - 0.18j):
        r_te, r_tm, _, _ = co.slab_reflection_transmission(eps, 1.0, 0.4e-3, F0_HZ, ANGLES_RAD)
        m_te, m_tm = co.stack_reflection([eps, 1.0], None, [0.4e-3, 0.0], F0_HZ, ANGLES_RAD,
                                         backing="halfspace")
        assert np.allclose(m_te, r_te, atol=TIGHT) and np.allclose(m_tm, r_tm, atol=TIGHT)


def test_half_space_is_fresnel_and_deep_water_on_metal_is_a_half_space():
    """A water half-space is Fresnel's interface: Γ_TE = (cos θ − √(ε − sin²θ))/(cos θ +
    √(ε − sin²θ)), Γ_TM (of H) = (ε cos θ − √(ε − sin²θ))/(ε cos θ + √(ε − sin²θ))
    (Born & Wolf §1.5.2, written here in e^{+jωt}); a 10 mm film on metal is the same to
    e^{−2 Im(k_z) d} ~ 1e-28, far below rounding."""
    eps = water(F0_HZ)[0]
    root = np.sqrt(eps - np.sin(ANGLES_RAD) ** 2)
    cos = np.cos(ANGLES_RAD)
    te_ref = (cos - root) / (cos + root)
    tm_ref = (eps * cos - root) / (eps * cos + root)
    te, tm = co.stack_reflection([eps], None, [0.0], F0_HZ, ANGLES_RAD, backing="halfspace")
    assert np.allclose(te, te_ref, atol=TIGHT) and np.allclose(tm, tm_ref, atol=TIGHT)
    te, tm = co.stack_reflection([eps], None, [10e-3], F0_HZ, ANGLES_RAD)
    assert np.allclose(te, te_ref, atol=1e-10) and np.allclose(tm, tm_ref, atol=1e-10)


def test_normal_incidence_te_and_tm_are_one_polarization():
    """At θ = 0 TE and TM are the same wave; with Γ_TE of E and Γ_TM of H, Γ_TM = −Γ_TE, for
    any stack (lossy layers, a sheet, on metal or on a half-space). Rounding only."""
    f = np.linspace(76e9, 81e9, 5)
    stack = ([3.0 - 0.06j, 1.0, water(f)], None, [80e-6, 0.0, 150e-6])
    for backing in ("pec", "halfspace"):
        te, tm = co.stack_reflection(*stack, f, 0.0, backing=backing,
                                     sheet_ohm_list=[None, 500.0, None])
        assert np.allclose(tm, -te, atol=TIGHT)


def test_resolved_layers_are_the_same_stack():
    """The resolved form of a parsed coating gives the stack's Γ: a (Nθ, F) table through
    broadcasting equals the layer-list call at each angle (the same computation)."""
    f = np.linspace(76e9, 81e9, 4)
    layers = mat.resolve_layers(mat.parse_coating("powder:80um,water:100um"), f, 20.0)
    te, tm = co.stack_reflection_resolved(layers, f, ANGLES_RAD[:, None])
    assert te.shape == (len(ANGLES_RAD), len(f))
    one_te, one_tm = co.stack_reflection([layers[0][0], layers[1][0]], None, [80e-6, 100e-6],
                                         f, ANGLES_RAD[3])
    assert np.allclose(te[3], one_te, atol=TIGHT) and np.allclose(tm[3], one_tm, atol=TIGHT)


#: Issue 24's table, water film on PEC at 20 °C ("a transmission-line computation", 77 GHz
#: assumed): thickness (m) -> (TE at 45°, TM at 45°, normal incidence), dB per bounce.
ISSUE_TABLE_DB = {100e-6: (0.31, 0.69, 0.44), 200e-6: (2.4, 4.6, 3.5)}


@pytest.mark.parametrize("thickness_m", sorted(ISSUE_TABLE_DB))
def test_water_film_loss_reproduces_the_issues_table(thickness_m):
    """The issue's figures (their model unstated) against LHM91 water at 77 GHz, 20 °C: they
    agree to the digits printed, so the tolerance is half a unit of the last printed digit
    (0.005 dB for 0.31, 0.05 dB for 2.4). Ellison 2007's water would give 0.32/0.70/0.46 and
    2.6/4.9/3.7 dB: the issue used LHM91 (or a model within 1 % of it)."""
    expected = ISSUE_TABLE_DB[thickness_m]
    half_unit = 0.005 if thickness_m < 150e-6 else 0.05
    te45, tm45 = co.water_film_loss_db(thickness_m, F0_HZ, 20.0, math.pi / 4)
    te0, tm0 = co.water_film_loss_db(thickness_m, F0_HZ, 20.0, 0.0)
    assert abs(te45 - expected[0]) <= half_unit
    assert abs(tm45 - expected[1]) <= half_unit
    assert abs(te0 - expected[2]) <= half_unit and abs(tm0 - te0) < TIGHT

"""Plane-wave reflection and transmission of layer stacks, by routes that share no code with
the solver (issue 24 §5): the characteristic matrix of Born & Wolf and the Airy summation.

The solver (:mod:`rcs_solver.layers`) reflects every hit by the impedance (transmission-line)
recursion; this module computes the same physics independently, for the checks:

- :func:`stack_reflection` — a stack of layers on metal (or on a half-space), by the product of
  the layers' 2×2 characteristic matrices, Born & Wolf, *Principles of Optics* (7th ed., 1999),
  §1.6.2–1.6.3 (characteristic matrix and reflection of a stratified medium); a resistive
  sheet enters as a jump of the tangential H (a shunt admittance 1/R);
- :func:`slab_reflection_transmission` — a free-standing slab in air (a cover), by the Airy
  summation of multiple reflections, Born & Wolf §7.6.1, or Orfanidis, *Electromagnetic
  Waves and Antennas* (2016), the chapter on multilayer structures (a single slab);
- :func:`water_film_loss_db` — the loss of one bounce off a water film on metal.

Conventions (fixed; CONVENTIONS.md): time dependence e^{+jωt}, so Born & Wolf's e^{−iωt}
formulas are used with i → −j (their complex conjugate), and ε_r = ε′ − jε″; the incidence
angle θ is in the air, from the surface normal; k_z = k₀ √(ε_r μ_r − sin²θ) on the branch
Im k_z ≤ 0 (a wave e^{−j k_z z} decays into the stack); layers are listed from the air side
down. TE: Γ_TE is the ratio of the reflected to the incident tangential **E** (a perfect
conductor gives −1). TM: Γ_TM is the ratio of the reflected to the incident tangential **H**
(a perfect conductor gives +1). At θ = 0 the two polarizations are one, and Γ_TM = −Γ_TE.

Born & Wolf's normalised admittances, per layer j: TE p_j = k_zj / (k₀ μ_j) (tangential H over
tangential E, in units of 1/η₀); TM q_j = k_zj / (k₀ ε_j) (tangential E over tangential H, in
units of η₀). In the air p₀ = q₀ = cos θ. Everything in SI (Hz, m, rad, Ω).
"""

from __future__ import annotations

import numpy as np
import scipy.constants

C0_M_PER_S = scipy.constants.c
#: Impedance of free space η₀ = μ₀ c (Ω).
ETA0_OHM = scipy.constants.mu_0 * scipy.constants.c
BACKINGS = ("pec", "halfspace")


def kz_over_k0(eps, mu, theta_rad) -> np.ndarray:
    """k_z / k₀ = √(ε_r μ_r − sin²θ) on the branch Im ≤ 0 (decay along +z for e^{+jωt})."""
    arg = np.asarray(eps, np.complex128) * np.asarray(mu, np.complex128) \
        - np.sin(np.asarray(theta_rad, np.float64)) ** 2
    root = np.sqrt(arg)
    return np.where(root.imag > 0.0, -root, root)


def _k0(freq_hz) -> np.ndarray:
    return 2.0 * np.pi * np.asarray(freq_hz, np.float64) / C0_M_PER_S


def _layer_matrix(beta, admittance):
    """Born & Wolf's characteristic matrix of one layer (§1.6.2) in e^{+jωt}:
    [[cos β, (j/p) sin β], [j p sin β, cos β]], β = k_z d, as the tuple (m11, m12, m21, m22)."""
    c, s = np.cos(beta), np.sin(beta)
    return c, 1j * s / admittance, 1j * admittance * s, c


def _sheet_matrix(g, polarization: str):
    """A resistive sheet (zero thickness, normalised sheet conductance g = η₀/R): the jump of
    the tangential H by the sheet current E_t/R. TE (U = E, V = η₀H): [[1, 0], [g, 1]];
    TM (U = H, V = E/η₀): [[1, g], [0, 1]]."""
    one, zero = np.ones_like(g), np.zeros_like(g)
    return (one, zero, g, one) if polarization == "te" else (one, g, zero, one)


def _matmul(a, b):
    a11, a12, a21, a22 = a
    b11, b12, b21, b22 = b
    return (a11 * b11 + a12 * b21, a11 * b12 + a12 * b22,
            a21 * b11 + a22 * b21, a21 * b12 + a22 * b22)


def _normalise_layers(eps_list, mu_list, thickness_m_list, sheet_ohm_list):
    n = len(eps_list)
    mu_list = [1.0] * n if mu_list is None else list(mu_list)
    sheet_ohm_list = [None] * n if sheet_ohm_list is None else list(sheet_ohm_list)
    if not (len(mu_list) == len(thickness_m_list) == len(sheet_ohm_list) == n):
        raise ValueError("eps_list, mu_list, thickness_m_list and sheet_ohm_list differ in length")
    return list(eps_list), mu_list, [float(d) for d in thickness_m_list], sheet_ohm_list


def characteristic_matrix(eps_list, mu_list, thickness_m_list, freq_hz, theta_rad,
                          polarization: str, sheet_ohm_list=None):
    """The product M = M₁ M₂ … M_N of the layers' characteristic matrices (air side first),
    Born & Wolf §1.6.2: (U, V) at the top of the stack = M (U, V) at its bottom.
    ``polarization``: "te" (admittances p_j) or "tm" (impedances q_j)."""
    eps_list, mu_list, thickness_m_list, sheet_ohm_list = _normalise_layers(
        eps_list, mu_list, thickness_m_list, sheet_ohm_list)
    k0 = _k0(freq_hz)
    theta = np.asarray(theta_rad, np.float64)
    shape = np.broadcast_shapes(k0.shape, theta.shape,
                                *(np.shape(e) for e in eps_list), *(np.shape(m) for m in mu_list))
    one = np.ones(shape, np.complex128)
    m = (one, 0 * one, 0 * one, one)
    for eps, mu, d, sheet in zip(eps_list, mu_list, thickness_m_list, sheet_ohm_list,
                                 strict=True):
        if sheet is not None:
            m = _matmul(m, _sheet_matrix(ETA0_OHM / float(sheet) * one, polarization))
            continue
        kz = kz_over_k0(eps, mu, theta)
        admittance = kz / np.asarray(mu if polarization == "te" else eps, np.complex128)
        m = _matmul(m, _layer_matrix(k0 * kz * d, admittance * one))
    return m


def stack_reflection(eps_list, mu_list, thickness_m_list, freq_hz, theta_rad, backing="pec",
                     sheet_ohm_list=None) -> tuple[np.ndarray, np.ndarray]:
    """(Γ_TE, Γ_TM) of a layer stack, complex, by Born & Wolf's characteristic matrices.

    ``eps_list``, ``mu_list`` (None: μ_r = 1): per layer from the air side down, the complex
    ε_r, μ_r (ε′ − jε″), scalars or arrays that broadcast (numpy rules) with ``freq_hz`` (Hz)
    and ``theta_rad`` (incidence angle in the air, rad); ``thickness_m_list``: thicknesses (m).
    ``sheet_ohm_list``: per layer None, or the surface resistance R (Ω) of a resistive sheet of
    zero thickness that stands in that place (its ε, μ and thickness are then ignored).
    ``backing``: "pec" (the stack lies on a perfect conductor) or "halfspace" (the last layer
    is a semi-infinite medium; its thickness is ignored). An empty stack on "pec" is bare metal,
    (−1, +1).

    Reflection coefficient, Born & Wolf §1.6.3, with incident admittance p₁ = cos θ and
    substrate admittance p_l: r = [(m11 + m12 p_l) p₁ − (m21 + m22 p_l)] / [(m11 + m12 p_l) p₁
    + (m21 + m22 p_l)]. On a perfect conductor p_l → ∞ (TE) and q_l → 0 (TM):
    Γ_TE = (m12 p₁ − m22)/(m12 p₁ + m22), Γ_TM = (m11 q₁ − m21)/(m11 q₁ + m21).
    """
    if backing not in BACKINGS:
        raise ValueError(f"backing must be one of {BACKINGS}, got {backing!r}")
    eps_list, mu_list, thickness_m_list, sheet_ohm_list = _normalise_layers(
        eps_list, mu_list, thickness_m_list, sheet_ohm_list)
    p1 = np.cos(np.asarray(theta_rad, np.float64))
    if backing == "halfspace":
        if not eps_list or sheet_ohm_list[-1] is not None:
            raise ValueError("a half-space backing needs a material as the last layer")
        kz = kz_over_k0(eps_list[-1], mu_list[-1], theta_rad)
        sub = {"te": kz / np.asarray(mu_list[-1], np.complex128),
               "tm": kz / np.asarray(eps_list[-1], np.complex128)}
        eps_list, mu_list = eps_list[:-1], mu_list[:-1]
        thickness_m_list, sheet_ohm_list = thickness_m_list[:-1], sheet_ohm_list[:-1]
    gammas = []
    for pol in ("te", "tm"):
        m11, m12, m21, m22 = characteristic_matrix(eps_list, mu_list, thickness_m_list,
                                                   freq_hz, theta_rad, pol, sheet_ohm_list)
        if backing == "halfspace":
            top, bottom = m11 + m12 * sub[pol], m21 + m22 * sub[pol]
            gammas.append((top * p1 - bottom) / (top * p1 + bottom))
        elif pol == "te":
            gammas.append((m12 * p1 - m22) / (m12 * p1 + m22))
        else:
            gammas.append((m11 * p1 - m21) / (m11 * p1 + m21))
    return gammas[0], gammas[1]


def stack_reflection_resolved(resolved_layers, freq_hz, theta_rad, backing="pec"):
    """:func:`stack_reflection` of layers as :func:`geometry.materials.resolve_layers` gives
    them, ``[(eps (F,), mu (F,), thickness_m, sheet_ohm), ...]``; ``freq_hz`` (F,) and
    ``theta_rad`` must broadcast with the (F,) arrays (pass θ[:, None] and freq (F,) for a
    (Nθ, F) table)."""
    eps, mu, thick, sheet = zip(*resolved_layers, strict=True) if resolved_layers else ((),) * 4
    return stack_reflection(list(eps), list(mu), list(thick), freq_hz, theta_rad, backing,
                            list(sheet))


def slab_reflection_transmission(eps, mu, thickness_m, freq_hz, theta_rad, insertion=False
                                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(r_TE, r_TM, t_TE, t_TM) of a free-standing slab in air (a cover), by the Airy sum.

    ``eps``, ``mu``: the slab's complex ε_r, μ_r (ε′ − jε″); ``thickness_m`` (m); ``freq_hz``
    (Hz) and ``theta_rad`` (incidence angle in the air) broadcast with them. With the single
    interface coefficient r₀₁ = (p₀ − p₁)/(p₀ + p₁) (TE, p = k_z/(k₀μ)) or (q₀ − q₁)/(q₀ + q₁)
    (TM, q = k_z/(k₀ε)), p₀ = q₀ = cos θ, and the one-way phase β = k_z d, the sum of the
    multiple reflections inside the slab (Born & Wolf §7.6.1, in e^{+jωt}) is

        r = r₀₁ (1 − e^{−2jβ}) / (1 − r₀₁² e^{−2jβ}),
        t = (1 − r₀₁²) e^{−jβ} / (1 − r₀₁² e^{−2jβ}).

    Field ratios: r_TE, t_TE of the tangential E; r_TM, t_TM of the tangential H (in the air
    on both sides the E and H ratios of t are equal; a TM r of tangential E would be −r_TM).
    Phase references: r relates the reflected to the incident field at the front face (z = 0);
    the raw t (``insertion=False``) relates the transmitted field at the back face (z = d) to
    the incident field at the front face, at the same transverse position. ``insertion=True``
    gives the insertion coefficient instead: the transmitted field over the field the incident
    wave would have at the same point (z = d) with the slab absent, t_ins = t e^{+j k₀ d cos θ}
    (1 for a slab of air; what multiplies a ray that passes the cover).
    """
    theta = np.asarray(theta_rad, np.float64)
    kz = kz_over_k0(eps, mu, theta)
    beta = _k0(freq_hz) * kz * float(thickness_m)
    cos0 = np.cos(theta)
    phase2 = np.exp(-2j * beta)
    out_r, out_t = [], []
    for admittance in (kz / np.asarray(mu, np.complex128), kz / np.asarray(eps, np.complex128)):
        r01 = (cos0 - admittance) / (cos0 + admittance)
        den = 1.0 - r01 ** 2 * phase2
        out_r.append(r01 * (1.0 - phase2) / den)
        out_t.append((1.0 - r01 ** 2) * np.exp(-1j * beta) / den)
    if insertion:
        shift = np.exp(1j * _k0(freq_hz) * float(thickness_m) * cos0)
        out_t = [t * shift for t in out_t]
    return out_r[0], out_r[1], out_t[0], out_t[1]


def water_film_loss_db(thickness_m, freq_hz, temperature_c, theta_rad, material="water"
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(TE, TM) loss of one bounce off a water film of ``thickness_m`` (m) on a perfect
    conductor, −20 log10 |Γ| (dB, ≥ 0), at ``freq_hz`` (Hz), ``temperature_c`` (°C) and the
    incidence angle ``theta_rad``; ε of water from :mod:`geometry.materials` (``material``:
    "water" = Liebe, Hufford & Manabe 1991, or "water-ellison" = Ellison 2007). ``freq_hz``
    and ``theta_rad`` broadcast (numpy rules)."""
    from geometry.materials import get_material

    f = np.asarray(freq_hz, np.float64)
    eps, mu = get_material(material).evaluate(f.ravel(), temperature_c)
    gamma_te, gamma_tm = stack_reflection([eps.reshape(f.shape)], [mu.reshape(f.shape)],
                                          [thickness_m], f, theta_rad, "pec")
    return -20.0 * np.log10(np.abs(gamma_te)), -20.0 * np.log10(np.abs(gamma_tm))

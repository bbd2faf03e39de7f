"""Reflection of a plane wave by a stack of layers on metal (or on a half-space), per polarization.

Issue 24: a painted, wet, iced or dusty plate is metal under a stack of dielectric layers. At
every hit the solvers split the ray field into its TE and TM parts about the local plane of
incidence and multiply each by the stack's reflection coefficient at the local incidence angle
(:mod:`rcs_solver.radiation`, :mod:`rcs_solver.beams`); this module computes those
coefficients.

Method: the transmission-line (wave-impedance) recursion (Collin, *Field Theory of Guided
Waves*, 2nd ed., ch. 2; Orfanidis, *Electromagnetic Waves and Antennas*, ch. 8). Conventions
(CONVENTIONS.md): e^{+jωt}, ε_r = ε′ − jε″, layers listed from the air side down, incidence
angle θ in the air from the surface normal. In layer i

    k_z,i = k₀ √(ε_i μ_i − sin²θ)  on the branch Im k_z ≤ 0 (the wave decays into the stack),
    Z_TE,i = μ_i k₀ / k_z,i,   Z_TM,i = k_z,i / (ε_i k₀)     (wave impedances, units of η₀),

air: Z_TE,0 = 1/cos θ, Z_TM,0 = cos θ. From the bottom up: a perfect conductor is Z = 0 (a
half-space backing is its own impedance), a layer of thickness d turns a load Z_L into

    Z_in = Z_i (Z_L + j Z_i t) / (Z_i + j Z_L t),   t = tan(k_z,i d),

and a resistive sheet of surface resistance R (ohm) is a shunt admittance η₀/R. The voltage
reflection Γ_V = (Z_in − Z_0)/(Z_in + Z_0) is the ratio of tangential E. The coefficients
returned follow the solvers' convention:

* Γ_TE = Γ_V(TE): reflected over incident E along ŝ (E ⟂ plane of incidence); PEC: −1;
* Γ_TM = −Γ_V(TM): reflected over incident H along ŝ, i.e. E_r·p̂_r / E_i·p̂_i with
  p̂ = d̂ × ŝ for each wave; PEC: +1.

So E_r = Γ_TE (E·ŝ) ŝ + Γ_TM (E·p̂_i) p̂_r, which for Γ_TE = −1, Γ_TM = +1 is the PEC mirror
E' = −E + 2(n̂·E)n̂ of the tracer. At normal incidence Γ_TM = −Γ_TE (one tangential Γ_V).

t is evaluated as −j(1 − e^{−2jx})/(1 + e^{−2jx}), finite for any loss (Im x ≤ 0 makes the
exponential decay), so a layer thicker than many skin depths gives Z_in = Z_i cleanly.

The checks of :mod:`validation.laws.coating_optics` compute the same coefficients by the
characteristic-matrix method, sharing no code with this module.
"""

from __future__ import annotations

import numpy as np

#: Speed of light (m/s), exact (= scipy.constants.c).
C0_M_PER_S = 299_792_458.0
#: Free-space impedance η₀ (ohm), from μ₀ = 4π·1e-7·(1 + 5.5e-10) H/m (CODATA 2018) and c.
ETA0_OHM = 376.730313668
#: Floor on cos θ in the air (grazing incidence): Z_TE,0 = 1/cos θ stays finite.
MIN_COS = 1e-6


def kz_branch(value: np.ndarray) -> np.ndarray:
    """√value on the branch Im ≤ 0 (a wave e^{−j k_z z} that decays into the stack)."""
    root = np.sqrt(np.asarray(value, dtype=np.complex128))
    return np.where(root.imag > 0.0, -root, root)


def _tan_stable(x: np.ndarray) -> np.ndarray:
    """tan x for Im x ≤ 0, finite however lossy: −j (1 − e^{−2jx}) / (1 + e^{−2jx})."""
    e = np.exp(-2j * x)
    return -1j * (1.0 - e) / (1.0 + e)


def stack_gamma(layers, freq_hz, cos_theta, halfspace: bool = False
                ) -> tuple[np.ndarray, np.ndarray]:
    """(Γ_TE, Γ_TM) of a stack on metal, shaped (F, *cos_theta.shape), complex.

    ``layers``: from the air side down, each ``(eps (F,), mu (F,), thickness_m, sheet_ohm)``
    as :func:`geometry.materials.resolve_layers` gives them (ε_r, μ_r at the frequencies
    ``freq_hz`` (F,); a resistive sheet has ``sheet_ohm`` set and no thickness). ``halfspace``:
    the last layer is a semi-infinite medium (standing water deeper than its penetration
    depth), not a layer on metal. ``cos_theta``: cosine of the incidence angle in the air
    (clipped to [MIN_COS, 1]). An empty stack is bare metal: (−1, +1).
    """
    f = np.atleast_1d(np.asarray(freq_hz, dtype=np.float64))
    cos = np.clip(np.asarray(cos_theta, dtype=np.float64), MIN_COS, 1.0)
    shape = (len(f),) + cos.shape
    k0 = (2.0 * np.pi * f / C0_M_PER_S).reshape((len(f),) + (1,) * cos.ndim)
    sin2 = 1.0 - cos ** 2
    z0_te = np.broadcast_to(1.0 / cos, shape).astype(np.complex128)
    z0_tm = np.broadcast_to(cos, shape).astype(np.complex128)
    layers = list(layers)
    z_te = np.zeros(shape, dtype=np.complex128)
    z_tm = np.zeros(shape, dtype=np.complex128)
    for i, (eps, mu, thickness_m, sheet_ohm) in enumerate(reversed(layers)):
        if sheet_ohm is not None:
            y = ETA0_OHM / float(sheet_ohm)
            z_te = z_te / (1.0 + z_te * y)
            z_tm = z_tm / (1.0 + z_tm * y)
            continue
        eps = np.asarray(eps, dtype=np.complex128).reshape(k0.shape)
        mu = np.asarray(mu, dtype=np.complex128).reshape(k0.shape)
        kz = k0 * kz_branch(eps * mu - sin2)
        zi_te = mu * k0 / kz
        zi_tm = kz / (eps * k0)
        if halfspace and i == 0:
            z_te, z_tm = np.broadcast_to(zi_te, shape).copy(), np.broadcast_to(zi_tm, shape).copy()
            continue
        t = _tan_stable(kz * float(thickness_m))
        z_te = zi_te * (z_te + 1j * zi_te * t) / (zi_te + 1j * z_te * t)
        z_tm = zi_tm * (z_tm + 1j * zi_tm * t) / (zi_tm + 1j * z_tm * t)
    gamma_te = (z_te - z0_te) / (z_te + z0_te)
    gamma_tm = -(z_tm - z0_tm) / (z_tm + z0_tm)
    return gamma_te, gamma_tm


#: Samples of the Γ tables the ray engine interpolates (uniform in cos θ on [0, 1]). Γ is a
#: smooth function of cos θ for films up to 10 mm at 77-81 GHz; linear interpolation between
#: 4097 nodes errs by h²/8·|Γ''| ≈ 7e-9·|Γ''|, below 1e-5 for |Γ''| < 1e3 (a test holds the
#: table to the direct evaluation at random angles).
TABLE_SAMPLES = 4097


def gamma_table(layers, freq_hz: float, halfspace: bool = False,
                samples: int = TABLE_SAMPLES) -> np.ndarray:
    """(samples, 4) float64: Re Γ_TE, Im Γ_TE, Re Γ_TM, Im Γ_TM at cos θ = i/(samples − 1)
    and one frequency (the ray engine's lookup table)."""
    cos = np.linspace(0.0, 1.0, int(samples))
    gte, gtm = stack_gamma(layers, [freq_hz], cos, halfspace)
    return np.stack([gte[0].real, gte[0].imag, gtm[0].real, gtm[0].imag], axis=1)


def interpolate_table(table: np.ndarray, cos_theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Γ_TE, Γ_TM from a :func:`gamma_table` by linear interpolation in cos θ (numpy; the
    reference of the ray engine's Dr.Jit lookup)."""
    n = len(table)
    x = np.clip(np.asarray(cos_theta, dtype=np.float64), 0.0, 1.0) * (n - 1)
    i = np.minimum(np.floor(x).astype(np.int64), n - 2)
    w = (x - i)[..., None]
    v = table[i] * (1.0 - w) + table[i + 1] * w
    return v[..., 0] + 1j * v[..., 1], v[..., 2] + 1j * v[..., 3]


class StackGammas:
    """The reflection coefficients of a target's stacks at a solve's frequencies.

    ``stacks``: stack s ≥ 1 is ``stacks[s − 1]``, each ``(resolved_layers, halfspace)``
    (:func:`stack_gamma`'s arguments); stack 0 is bare metal. :meth:`at` gives Γ per piece.
    """

    def __init__(self, stacks, freq_hz):
        self.stacks = list(stacks)
        self.freq_hz = np.atleast_1d(np.asarray(freq_hz, dtype=np.float64))

    @property
    def n_freq(self) -> int:
        return len(self.freq_hz)

    def at(self, stack_ids, cos_theta) -> tuple[np.ndarray, np.ndarray]:
        """(Γ_TE, Γ_TM), each (M, F) complex, of the pieces with stack ``stack_ids`` (M,)
        lit at ``cos_theta`` (M,); bare metal (stack 0) is exactly (−1, +1)."""
        ids = np.broadcast_to(np.asarray(stack_ids, dtype=np.int64),
                              np.shape(cos_theta))
        cos = np.asarray(cos_theta, dtype=np.float64)
        gte = np.full(cos.shape + (self.n_freq,), -1.0 + 0j)
        gtm = np.full(cos.shape + (self.n_freq,), 1.0 + 0j)
        for s in np.unique(ids):
            if s == 0:
                continue
            rows = ids == s
            layers, halfspace = self.stacks[int(s) - 1]
            te, tm = stack_gamma(layers, self.freq_hz, cos[rows], halfspace)
            gte[rows] = te.T
            gtm[rows] = tm.T
        return gte, gtm

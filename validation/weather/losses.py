"""The loss of a wet, iced, snowed-on, dusty or painted trihedral (issue 24 §6), solved.

The loss factor of a weather or finish layer is (CONVENTIONS.md, loss factors)

    L = σ_coated / σ_bare,     in dB 10·log10 L (≤ 0 usually),

of the nominal triangular trihedral (legs ``leg_m``, 0.1 m by default) with the **same** layer
stack on all three plates, at the same frequency, direction and polarization (VV and HH, receive
= transmit). At boresight σ_bare is the ideal of CONVENTIONS.md, so L is a loss factor of the
seed's kind; at other directions (the highway's incidence window) L is the weather's share alone,
to be multiplied with L_elev, L_azi, ... (the bare pattern's own loss), which is how the drive-by
and the fleet combine factors.

Everything is solved by the beam engine (:func:`rcs_solver.api.solve_method`, ``method="beams"``:
exact polygon beams and closed-form PO of flat plates, float64), all frequencies of a request in
one call and one call per stack (a solve of the 0.1 m trihedral takes about 0.03 s on one core,
whatever the number of frequencies). Besides the total σ (every bounce order, what a radar sees)
the triple-bounce bucket alone is kept (``triple_loss_db``): that is the retro-reflection that
geometric optics predicts (:mod:`validation.laws.coated_corner`); the total differs from it by
the interference with the plates' own (single-bounce) PO return, which at boresight is 36 dB
below the triple bounce for any leg (|S₁|/|S₃| ≈ 0.016) and so moves the total by up to about
±0.3 dB where a layer has cut the triple bounce by 10 dB.

Scenarios (each a material of :mod:`geometry.materials`, its model and range there):

- water film: ``water`` (Liebe, Hufford & Manabe 1991) at 0–40 °C, 0–500 µm;
- ice: ``ice`` (Mätzler 2006), −40–0 °C (default −5 °C), 0–5 mm;
- wet snow: ``snow-wet(DENSITY,LIQUID_FRACTION)`` (Looyenga mix at 0 °C), liquid fraction 0–20 %;
- dust: ``dust`` (a rough value), 0–2 mm;
- paints and powder coat: ``paint``, ``powder`` (rough values) or any registered or custom
  material.

Thicknesses in m inside (µm and mm only at the command line). A thickness of 0 is the bare
reflector: L = 1 exactly, no solve.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from geometry.errors import InputError

C0_M_PER_S = 299_792_458.0
DEFAULT_LEG_M = 0.1
BAND_HZ = (76e9, 81e9)
#: The frequencies of a table when none are given: 76, 77, ..., 81 GHz.
DEFAULT_FREQS_HZ = tuple(np.linspace(76e9, 81e9, 6))
POLARIZATIONS = ("VV", "HH")
#: Default temperature of each scenario (°C): ice below freezing, wet snow at 0 °C.
DEFAULT_TEMPERATURE_C = {"water": 20.0, "ice": -5.0, "snow": 0.0, "dust": 20.0, "finish": 20.0}
#: The scenario ranges of issue 24 §6 (SI), used as the defaults of the tables.
WATER_THICKNESS_M = tuple(np.array([0, 25, 50, 100, 150, 200, 300, 400, 500]) * 1e-6)
WATER_TEMPERATURES_C = (0.0, 10.0, 20.0, 30.0, 40.0)
ICE_THICKNESS_M = tuple(np.array([0, 0.25, 0.5, 1, 2, 3, 4, 5]) * 1e-3)
SNOW_LIQUID_FRACTIONS = (0.0, 0.02, 0.05, 0.1, 0.15, 0.2)
SNOW_DENSITIES_KG_M3 = (300.0, 500.0)
SNOW_THICKNESS_M = (1e-3, 2e-3, 5e-3)
DUST_THICKNESS_M = tuple(np.array([0, 0.1, 0.25, 0.5, 1, 1.5, 2]) * 1e-3)
FINISH_THICKNESS_M = tuple(np.array([0, 25, 50, 80, 100, 150, 200, 300, 500]) * 1e-6)
FINISHES = ("paint", "powder")


def _layers(material: str, thickness_m: float) -> tuple:
    """The one-layer stack of ``material`` (a registry or family name) ``thickness_m`` thick
    (() for 0: bare metal). The thickness is checked as the coating spec checks it."""
    from geometry.materials import MAX_LAYER_THICKNESS_M, Layer, get_material

    d = float(thickness_m)
    if not (math.isfinite(d) and 0.0 <= d <= MAX_LAYER_THICKNESS_M):
        raise InputError("thickness", f"within [0, {MAX_LAYER_THICKNESS_M * 1e3:g}] mm", d)
    if d == 0.0:
        return ()
    return (Layer(get_material(material).name, d),)


@functools.lru_cache(maxsize=8)
def nominal_mesh(leg_m: float = DEFAULT_LEG_M):
    """(mesh, (θ₀, φ₀)): the zero-thickness mesh of the perfect trihedral of legs ``leg_m``
    (:class:`rcs_solver.scene.MeshArrays`, three triangles) and its boresight (rad)."""
    from geometry.fast_mesh import plate_arrays
    from geometry.targets import Trihedral
    from rcs_solver.scene import MeshArrays

    leg = float(leg_m)
    if not (math.isfinite(leg) and leg > 0):
        raise InputError("--leg", "a leg length > 0 m", leg_m)
    tri = Trihedral(legs_m=(leg,) * 3)
    return MeshArrays(*plate_arrays(tri.plates())), tri.boresight_rad


def _directions(leg_m, theta_rad, phi_rad):
    mesh, (th0, ph0) = nominal_mesh(leg_m)
    th = np.atleast_1d(np.asarray(th0 if theta_rad is None else theta_rad, float))
    ph = np.atleast_1d(np.asarray(ph0 if phi_rad is None else phi_rad, float))
    return mesh, th, ph


def _freqs(freq_hz) -> np.ndarray:
    f = np.atleast_1d(np.asarray(DEFAULT_FREQS_HZ if freq_hz is None else freq_hz, float))
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f) & (f > 0)):
        raise InputError("--freq", "positive finite frequencies (Hz)", freq_hz)
    return f


def solve_amplitudes(layers, freq_hz, *, leg_m: float = DEFAULT_LEG_M,
                     temperature_c: float = 20.0, theta_rad=None, phi_rad=None) -> np.ndarray:
    """S by bounce-order bucket, (4, F, Θ, Φ, 2, 2) complex (m), of the trihedral of legs
    ``leg_m`` under ``layers`` (a Layer tuple on all three plates; () bare) at ``freq_hz`` on
    the grid ``theta_rad × phi_rad`` (default its boresight), by the beam engine."""
    from geometry.coating import coat_all
    from geometry.materials import format_coating
    from rcs_solver.api import solve_method

    mesh, th, ph = _directions(leg_m, theta_rad, phi_rad)
    coating = None
    if layers:
        coating = coat_all(mesh.faces, tuple(layers), float(temperature_c),
                           format_coating(layers))
    return solve_method(mesh, _freqs(freq_hz), th, ph, method="beams", threads=1,
                        coating=coating).s_order


def _ratio_db(coated: np.ndarray, bare: np.ndarray) -> np.ndarray:
    """10 log10 |S_c/S_b|² of the co-polar channels: (..., 2, 2) -> (..., 2) [VV, HH]."""
    c = np.stack([coated[..., 0, 0], coated[..., 1, 1]], axis=-1)
    b = np.stack([bare[..., 0, 0], bare[..., 1, 1]], axis=-1)
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.abs(c) / np.abs(b))


@dataclass
class LossGrid:
    """Losses of one material over thicknesses, frequencies and directions.

    ``loss_db`` (T, F, Θ, Φ, 2): 10 log10 σ_coated/σ_bare of the total return, channels VV, HH;
    ``triple_loss_db``: the same of the triple-bounce bucket alone; ``cross_pol_db``: the
    coated cross-polar σ_VH over the bare co-polar σ_VV (dB; −inf where it vanishes, as at
    boresight by symmetry). Thicknesses in m, frequencies in Hz, angles in rad.
    """

    material: str
    thickness_m: np.ndarray
    freq_hz: np.ndarray
    theta_rad: np.ndarray
    phi_rad: np.ndarray
    loss_db: np.ndarray
    triple_loss_db: np.ndarray
    cross_pol_db: np.ndarray
    temperature_c: float
    leg_m: float
    seconds: float = 0.0
    solves: int = 0
    attrs: dict = field(default_factory=dict)

    def worst_db(self, triple: bool = False) -> np.ndarray:
        """(T,) the most negative L (dB) over frequencies, directions and both channels."""
        x = self.triple_loss_db if triple else self.loss_db
        return x.reshape(len(self.thickness_m), -1).min(axis=1)

    def boresight_db(self, triple: bool = False) -> np.ndarray:
        """(T, F, 2) at the only direction (the grid must be one direction)."""
        x = self.triple_loss_db if triple else self.loss_db
        if x.shape[2:4] != (1, 1):
            raise ValueError("more than one direction: index loss_db yourself")
        return x[:, :, 0, 0, :]


def loss_grid(material: str, thickness_m: Sequence[float], freq_hz=None, *,
              temperature_c: float = 20.0, leg_m: float = DEFAULT_LEG_M, theta_rad=None,
              phi_rad=None, progress: Callable[[int], None] | None = None) -> LossGrid:
    """:class:`LossGrid` of ``material`` (registry or family name, e.g. ``water``,
    ``snow-wet(300,0.05)``, ``custom(3,0.02)``) at every thickness of ``thickness_m`` (m)
    on all three plates; ``progress(k)`` after each solve."""
    from geometry.materials import get_material

    t0 = time.perf_counter()
    name = get_material(material, "material").name
    f = _freqs(freq_hz)
    d = np.atleast_1d(np.asarray(thickness_m, float))
    stacks = [_layers(name, x) for x in d]
    if any(stacks):  # the temperature against the model's range, before any solve
        get_material(name, "material").evaluate(f, temperature_c, "--temperature-c")
    bare = solve_amplitudes((), f, leg_m=leg_m, theta_rad=theta_rad, phi_rad=phi_rad)
    bare_tot, bare_3 = bare.sum(axis=0), bare[2]
    shape = (len(d),) + bare_tot.shape[:-2] + (2,)
    loss, triple = np.zeros(shape), np.zeros(shape)
    xpol = np.full(shape[:-1], -np.inf)
    solves = 1
    for i, layers in enumerate(stacks):
        if layers:
            s = solve_amplitudes(layers, f, leg_m=leg_m, temperature_c=temperature_c,
                                 theta_rad=theta_rad, phi_rad=phi_rad)
            solves += 1
            tot = s.sum(axis=0)
            loss[i] = _ratio_db(tot, bare_tot)
            triple[i] = _ratio_db(s[2], bare_3)
            with np.errstate(divide="ignore"):
                xpol[i] = 20.0 * np.log10(np.abs(tot[..., 0, 1]) / np.abs(bare_tot[..., 0, 0]))
        if progress is not None:
            progress(1)
    _, th, ph = _directions(leg_m, theta_rad, phi_rad)
    return LossGrid(name, d, f, th, ph, loss, triple, xpol, float(temperature_c),
                    float(leg_m), time.perf_counter() - t0, solves,
                    {"material_description": get_material(name).description,
                     "rough_value": int(get_material(name).rough_value)})


# -- the scenario tables (what `cornercal weather` prints) ------------------------------------

def water_table(thickness_m=WATER_THICKNESS_M, temperatures_c=WATER_TEMPERATURES_C,
                freq_hz=None, *, leg_m: float = DEFAULT_LEG_M, material: str = "water",
                progress=None) -> list[LossGrid]:
    """One :class:`LossGrid` of a water film per temperature (°C)."""
    return [loss_grid(material, thickness_m, freq_hz, temperature_c=t, leg_m=leg_m,
                      progress=progress) for t in temperatures_c]


def ice_table(thickness_m=ICE_THICKNESS_M, freq_hz=None, *, temperature_c: float = -5.0,
              leg_m: float = DEFAULT_LEG_M, progress=None) -> LossGrid:
    return loss_grid("ice", thickness_m, freq_hz, temperature_c=temperature_c, leg_m=leg_m,
                     progress=progress)


def snow_material(density_kg_m3: float, liquid_fraction: float) -> str:
    """The material name of wet snow of that bulk density (kg/m³) and liquid fraction (0–1)."""
    from geometry.materials import wet_snow

    return wet_snow(density_kg_m3, liquid_fraction, "--snow").name


def snow_table(liquid_fractions=SNOW_LIQUID_FRACTIONS, densities_kg_m3=SNOW_DENSITIES_KG_M3,
               thickness_m=SNOW_THICKNESS_M, freq_hz=None, *, temperature_c: float = 0.0,
               leg_m: float = DEFAULT_LEG_M, progress=None) -> list[tuple[float, float, LossGrid]]:
    """[(density, liquid fraction, LossGrid over ``thickness_m``), ...]."""
    out = []
    for rho in densities_kg_m3:
        for w in liquid_fractions:
            out.append((float(rho), float(w),
                        loss_grid(snow_material(rho, w), thickness_m, freq_hz,
                                  temperature_c=temperature_c, leg_m=leg_m, progress=progress)))
    return out


def dust_table(thickness_m=DUST_THICKNESS_M, freq_hz=None, *, leg_m: float = DEFAULT_LEG_M,
               progress=None) -> LossGrid:
    return loss_grid("dust", thickness_m, freq_hz, temperature_c=20.0, leg_m=leg_m,
                     progress=progress)


def finish_table(materials=FINISHES, thickness_m=FINISH_THICKNESS_M, freq_hz=None, *,
                 leg_m: float = DEFAULT_LEG_M, temperature_c: float = 20.0,
                 progress=None) -> list[LossGrid]:
    return [loss_grid(m, thickness_m, freq_hz, temperature_c=temperature_c, leg_m=leg_m,
                      progress=progress) for m in materials]


def highway_window(n: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """θ (n,) and φ (n,) spanning the incidence-angle window of the seed's highway
    (:func:`geometry.highway.configuration`, appendix A), rad."""
    from geometry.highway import configuration

    hw = configuration()
    return (np.linspace(hw.theta_min_rad, hw.theta_max_rad, n),
            np.linspace(hw.phi_min_rad, hw.phi_max_rad, n))


# -- the electrical thickness: how fine a thickness grid must be ------------------------------

#: Thickness-grid points per standing-wave period λ_z/2 of a layer (see :func:`thickness_step_m`).
POINTS_PER_PERIOD = 64


def thickness_step_m(material: str, freq_hz, temperature_c: float = 20.0,
                     points_per_period: int = POINTS_PER_PERIOD) -> float:
    """The step of a thickness grid that resolves a layer's resonances.

    Γ of a layer on metal depends on its thickness d through the round-trip phase
    2 k₀ Re√(εμ − sin²θ) d, periodic in d with period λ_z/2 = λ₀ / (2 Re√(εμ − sin²θ)) (damped
    by the loss). The step is that period for the highest frequency and the largest
    Re√(εμ) over the frequencies (water disperses: its largest index is at the low edge), at
    normal incidence (the largest Re√(εμ − sin²θ): conservative for the trihedral's 54.7°
    bounces), divided by ``points_per_period``: 64 points put at most 5.6° of round-trip phase
    between neighbours."""
    from geometry.materials import get_material

    f = _freqs(freq_hz)
    eps, mu = get_material(material, "material").evaluate(f, temperature_c, "--temperature-c")
    n_re = float(np.max(np.sqrt(eps * mu).real))
    lam_z = C0_M_PER_S / (float(f.max()) * max(n_re, 1.0))
    return lam_z / (2.0 * points_per_period)


# -- a loss distribution of a film-thickness distribution --------------------------------------

@dataclass
class FilmLossSample:
    """Loss factors L (linear, σ_coated/σ_bare) of a drawn film-thickness sample.

    ``thickness_m`` (n,) the draws, ``loss`` (n,) L at ``freq_hz`` and ``polarization``;
    ``seed`` and the lognormal parameters recorded. :meth:`empirical` gives the
    :class:`validation.estimators.loss_distributions.EmpiricalLoss` the drive-by, the fleet and
    the estimators take; :attr:`samples` the raw sample it is built on."""

    material: str
    thickness_m: np.ndarray
    loss: np.ndarray
    freq_hz: float
    polarization: str
    temperature_c: float
    leg_m: float
    seed: int
    median_m: float
    sigma_ln: float
    grid_step_m: float
    grid_points: int

    @property
    def samples(self) -> np.ndarray:
        return self.loss

    @property
    def loss_db(self) -> np.ndarray:
        return 10.0 * np.log10(self.loss)

    def empirical(self, bandwidth: float | None = None):
        from validation.estimators.loss_distributions import EmpiricalLoss

        return EmpiricalLoss(self.loss, bandwidth)

    def attrs(self) -> dict:
        return {"material": self.material, "freq_hz": self.freq_hz,
                "polarization": self.polarization, "temperature_c": self.temperature_c,
                "leg_m": self.leg_m, "seed": self.seed, "median_thickness_m": self.median_m,
                "sigma_ln": self.sigma_ln, "grid_step_m": self.grid_step_m,
                "grid_points": self.grid_points,
                "thickness_distribution": "lognormal: ln d ~ N(ln median, sigma_ln²)"}


def film_loss_sample(median_m: float = 100e-6, sigma_ln: float = 0.5, n: int = 1000,
                     seed: int = 0, *, material: str = "water", temperature_c: float = 20.0,
                     freq_hz: float = 77e9, polarization: str = "VV",
                     leg_m: float = DEFAULT_LEG_M,
                     points_per_period: int = POINTS_PER_PERIOD) -> FilmLossSample:
    """L of ``n`` films with lognormal thickness (ln d ~ N(ln ``median_m``, ``sigma_ln``²),
    drawn from ``numpy.random.default_rng(seed)``; draws above the coating limit of 10 mm are
    refused), on the nominal trihedral at boresight.

    The solver is run on a thickness grid over the sample's range with
    :func:`thickness_step_m`'s step (64 points per standing-wave period), and L (in dB) is
    interpolated between grid points by a cubic spline: against direct solves of water at
    77 GHz, 0–590 µm, its largest error was 1.4e-5 dB (linear interpolation: 0.014 dB on the
    steep flank near 200 µm); tests/test_weather.py holds it to 1e-3 dB."""
    from scipy.interpolate import CubicSpline

    from geometry.materials import MAX_LAYER_THICKNESS_M

    if not (isinstance(n, int | np.integer) and 2 <= int(n) <= 1_000_000):
        raise InputError("n", "a whole number of draws in [2, 1000000]", n)
    if not (math.isfinite(median_m) and median_m > 0):
        raise InputError("median_m", "a median thickness > 0 m", median_m)
    if not (math.isfinite(sigma_ln) and sigma_ln > 0):
        raise InputError("sigma_ln", "a log-standard deviation > 0", sigma_ln)
    if polarization not in POLARIZATIONS:
        raise InputError("polarization", "VV or HH", polarization)
    rng = np.random.default_rng(int(seed))
    d = np.exp(math.log(median_m) + sigma_ln * rng.standard_normal(int(n)))
    if d.max() > MAX_LAYER_THICKNESS_M:
        raise InputError("median_m/sigma_ln", "a distribution whose draws stay below 10 mm",
                         f"largest draw {d.max() * 1e3:.3g} mm")
    step = thickness_step_m(material, [freq_hz], temperature_c, points_per_period)
    lo = math.floor(d.min() / step) * step
    k = int(math.ceil((d.max() - lo) / step)) + 1
    grid = np.minimum(lo + step * np.arange(k + 1), MAX_LAYER_THICKNESS_M)
    lg = loss_grid(material, grid, [freq_hz], temperature_c=temperature_c, leg_m=leg_m)
    p = POLARIZATIONS.index(polarization)
    loss = 10.0 ** (CubicSpline(grid, lg.boresight_db()[:, 0, p])(d) / 10.0)
    return FilmLossSample(lg.material, d, loss, float(freq_hz), polarization,
                          float(temperature_c), float(leg_m), int(seed), float(median_m),
                          float(sigma_ln), float(step), int(len(grid)))

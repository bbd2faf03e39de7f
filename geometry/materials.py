"""Material registry: complex ε_r(f, T) and μ_r(f, T) of coatings, weather and covers (issue 24).

Every entry is a :class:`Material` in a registry (as Sionna RT keeps its radio materials), so a
user adds one with :func:`register` without touching the solver; :func:`get_material` looks
one up by name. Conventions (CONVENTIONS.md): time dependence e^{+jωt}, so a lossy medium has
ε_r = ε′ − jε″ with ε″ ≥ 0 and tan δ = ε″/ε′; models published in the e^{−iωt} convention
(the water and ice fits are) are conjugated here, at the edge. Frequencies in Hz, temperatures
in °C, thicknesses in m inside; µm or mm only in the coating spec (:func:`parse_coating`).

Entries (each cited in its description and in the docstring of its model function):

- ``water`` — Liebe, Hufford & Manabe 1991, double Debye; ``water-ellison`` — Ellison 2007;
- ``ice`` — Mätzler 2006 (ε′ of Mätzler & Wegmüller, ε″ of Hufford 1991 as Mätzler revised it);
- ``snow-wet`` — Looyenga 1965 mixing of ice, air and water (:func:`wet_snow` for other mixes);
- ``dust`` — dry soil/dust, a rough value (Hallikainen et al. 1985; Ulaby, Moore & Fung 1986);
- ``paint``, ``powder`` — automotive paint and powder coat, typical values (rough: no single
  source verified);
- ``ptfe``, ``pc``, ``abs``, ``pmma`` — plastics, mm-wave measurements (Lamb 1996; Afsar 1984);
- ``air`` — ε = 1 (spacers).

Custom materials are written ``custom(EPS,TAND)`` (ε′ and tan δ, :func:`custom_material`), and
wet snow of another mix ``snow-wet(DENSITY_KG_M3,LIQUID_FRACTION)``; :func:`get_material` makes
both on the fly.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from geometry.errors import InputError

#: Largest thickness of one layer (m) that a coating spec may give.
MAX_LAYER_THICKNESS_M = 10e-3
#: The material name of a resistive sheet (zero thickness) in a coating spec.
SHEET = "sheet"
#: Plastics, paints and dust: their published values are room-temperature measurements, taken
#: here as valid over the automotive operating range (their change with T is small at mm-wave).
AUTOMOTIVE_RANGE_C = (-40.0, 85.0)
#: Density of ice (kg/m³) and of liquid water (kg/m³) near 0 °C, for the snow mixture.
ICE_DENSITY_KG_M3 = 917.0
WATER_DENSITY_KG_M3 = 1000.0
KELVIN_OFFSET = 273.15


def _ones(freq_hz: np.ndarray, temperature_c: float) -> np.ndarray:
    """μ_r = 1 (non-magnetic)."""
    return np.ones(np.shape(freq_hz), dtype=np.complex128)


@dataclass(frozen=True)
class Material:
    """One material: ε_r(f, T) (and μ_r) in the e^{+jωt} convention, ε′ − jε″.

    ``eps_r`` and ``mu_r`` take (freq_hz array (Hz), temperature_c (°C)) and return complex
    arrays of the same shape; ``temperature_range_c`` is the model's range of validity (°C);
    ``rough_value``: the data are approximate (typical values, not a model of a measured
    material), which reports should say.
    """

    name: str
    description: str
    eps_r: Callable[[np.ndarray, float], np.ndarray]
    mu_r: Callable[[np.ndarray, float], np.ndarray] = field(default=_ones)
    temperature_range_c: tuple[float, float] = (-math.inf, math.inf)
    rough_value: bool = False

    def evaluate(self, freq_hz, temperature_c: float, parameter: str = "--temperature-c"
                 ) -> tuple[np.ndarray, np.ndarray]:
        """(ε_r (F,), μ_r (F,)) complex at ``freq_hz`` (Hz) and ``temperature_c`` (°C).

        Refuses a temperature outside :attr:`temperature_range_c` with an
        :class:`InputError` naming ``parameter``."""
        lo, hi = self.temperature_range_c
        t = float(temperature_c)
        if not (math.isfinite(t) and lo <= t <= hi):
            raise InputError(parameter, f"must be within [{lo:g}, {hi:g}] °C for {self.name}",
                             temperature_c)
        f = np.atleast_1d(np.asarray(freq_hz, dtype=np.float64))
        if f.ndim != 1 or not np.all(np.isfinite(f) & (f > 0)):
            raise InputError("freq_hz", "positive finite frequencies (Hz), one axis", freq_hz)
        eps = np.asarray(self.eps_r(f, t), dtype=np.complex128) * np.ones_like(f)
        mu = np.asarray(self.mu_r(f, t), dtype=np.complex128) * np.ones_like(f)
        return eps, mu


# -- the registry -------------------------------------------------------------------------------

_REGISTRY: dict[str, Material] = {}
#: Parametrised families: name prefix -> (factory of float arguments, its argument names).
_FACTORIES: dict[str, tuple[Callable[..., Material], str]] = {}
_CALL = re.compile(r"^\s*([a-z][a-z0-9_-]*)\s*\(([^()]*)\)\s*$")


def register(material: Material, replace: bool = False) -> Material:
    """Add ``material`` to the registry under its name (lower case); returns it.

    A name already registered is refused unless ``replace``; the names ``sheet`` and those
    of the parametrised families (``custom(...)``, ``snow-wet(...)``) are reserved."""
    name = material.name
    if not name or name != name.strip().lower() or "," in name or ":" in name:
        raise InputError("material.name", "a non-empty lower-case name without ',' or ':'",
                         name)
    if name == SHEET or _CALL.match(name):
        raise InputError("material.name", f"not '{SHEET}' nor a 'family(args)' name", name)
    if name in _REGISTRY and not replace:
        raise InputError("material.name", "a name not yet registered (or replace=True)", name)
    _REGISTRY[name] = material
    return material


def material_names() -> tuple[str, ...]:
    """The registered names, sorted."""
    return tuple(sorted(_REGISTRY))


def _known(parameter: str, got: str) -> InputError:
    families = ", ".join(f"{p}({args})" for p, (_, args) in sorted(_FACTORIES.items()))
    return InputError(parameter, f"a known material ({', '.join(material_names())}) "
                      f"or {families}", got)


def get_material(name: str, parameter: str = "--coating") -> Material:
    """The material called ``name``: a registered one, or a family member such as
    ``custom(2.9,0.01)`` or ``snow-wet(300,0.05)`` made on the fly. Unknown names give an
    :class:`InputError` naming ``parameter`` and listing the known names."""
    key = str(name).strip().lower()
    if key in _REGISTRY:
        return _REGISTRY[key]
    call = _CALL.match(key)
    if call and call.group(1) in _FACTORIES:
        factory, args = _FACTORIES[call.group(1)]
        try:
            values = [float(v) for v in call.group(2).split(",")]
        except ValueError:
            raise InputError(parameter, f"{call.group(1)}({args}) with numbers", name) from None
        if len(values) != len(args.split(",")):
            raise InputError(parameter, f"{call.group(1)}({args})", name)
        return factory(*values, parameter=parameter)
    raise _known(parameter, name)


def _num(x: float) -> str:
    """A float written so that ``float()`` reads it back exactly."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


# -- liquid water -------------------------------------------------------------------------------

def water_lhm91_eps(freq_hz: np.ndarray, temperature_c: float) -> np.ndarray:
    """ε_r of liquid water, Liebe, Hufford & Manabe (1991), "A model for the complex
    permittivity of water at frequencies below 1 THz", Int. J. Infrared Millim. Waves 12(7),
    659–675: the double-Debye model, eqs. (2)–(4), with θ = 300/T(K),

        ε₀ = 77.66 + 103.3 (θ − 1),  ε₁ = 0.0671 ε₀,  ε₂ = 3.52 − 7.52 (θ − 1),
        γ₁ = 20.20 − 146.4 (θ − 1) + 316 (θ − 1)² GHz,  γ₂ = 39.8 γ₁,
        ε = ε₀ − f [(ε₀ − ε₁)/(f + iγ₁) + (ε₁ − ε₂)/(f + iγ₂)]   (e^{−iωt}, ε′ + iε″),

    conjugated here to e^{+jωt} (ε′ − jε″). Stated for 0–1000 GHz and −10 to 60 °C in
    issue 24 (LHM91 fit 0–1 THz data of −20 to 60 °C water). ``freq_hz`` in Hz."""
    f_ghz = np.asarray(freq_hz, dtype=np.float64) / 1e9
    th = 300.0 / (temperature_c + KELVIN_OFFSET) - 1.0
    eps0 = 77.66 + 103.3 * th
    eps1 = 0.0671 * eps0
    eps2 = 3.52 - 7.52 * th
    gamma1 = 20.20 - 146.4 * th + 316.0 * th ** 2
    gamma2 = 39.8 * gamma1
    eps_minus_iwt = eps0 - f_ghz * ((eps0 - eps1) / (f_ghz + 1j * gamma1)
                                    + (eps1 - eps2) / (f_ghz + 1j * gamma2))
    return np.conj(eps_minus_iwt)


#: Ellison (2007), Table 2: three relaxations (Δᵢ = aᵢ e^{−bᵢ t}, τᵢ = cᵢ e^{dᵢ/(t + t_c)}, s).
_ELLISON_RELAX = ((79.23882, 0.004300598, 1.382264e-13, 652.7648),
                  (3.815866, 0.01117295, 3.510354e-16, 1249.533),
                  (1.634967, 0.006841548, 6.30035e-15, 405.5169))
_ELLISON_TC = 133.1383
#: Ellison (2007), Table 2: two resonances, polynomials in t (°C) of Δ, f (Hz) and τ (s).
_ELLISON_RESON = (((0.8379692, -0.006118594, -0.000012936798),
                   (4235901000000.0, -14260880000.0, 273815700.0, -1246943.0),
                   (9.618642e-14, 1.795786e-16, -9.310017e-18, 1.655473e-19)),
                  ((0.6165532, 0.007238532, -0.00009523366),
                   (15983170000000.0, -74413570000.0, 497448000.0),
                   (2.882476e-14, -3.142118e-16, 3.528051e-18)))


def _poly(coeffs, t: float) -> float:
    return sum(c * t ** k for k, c in enumerate(coeffs))


def water_ellison_static(temperature_c: float) -> float:
    """Static permittivity ε_s(t) of Ellison (2007), eq. (6)/Table 2, t in °C."""
    return _poly((87.9144, -0.404399, 9.58726e-4, -1.32802e-6), temperature_c)


def water_ellison_eps(freq_hz: np.ndarray, temperature_c: float) -> np.ndarray:
    """ε_r of pure water, Ellison (2007), "Permittivity of pure water, at standard atmospheric
    pressure, over the frequency range 0–25 THz and the temperature range 0–100 °C",
    J. Phys. Chem. Ref. Data 36(1), 1–18: eqs. (17a,b), three Debye relaxations and two
    damped resonances, parameters of Table 2; ε′ − jε″ (e^{+jωt}). ``freq_hz`` in Hz."""
    nu = np.asarray(freq_hz, dtype=np.float64)
    t = float(temperature_c)
    w = 2.0 * np.pi * nu
    eps_re = np.full_like(nu, water_ellison_static(t))
    eps_im = np.zeros_like(nu)
    for a, b, c, d in _ELLISON_RELAX:
        delta, tau = a * math.exp(-b * t), c * math.exp(d / (t + _ELLISON_TC))
        den = 1.0 + (w * tau) ** 2
        eps_re -= w ** 2 * tau ** 2 * delta / den
        eps_im += w * tau * delta / den
    for d_c, f_c, tau_c in _ELLISON_RESON:
        delta, f0, tau = _poly(d_c, t), _poly(f_c, t), _poly(tau_c, t)
        plus = 1.0 + (2.0 * np.pi * tau * (f0 + nu)) ** 2
        minus = 1.0 + (2.0 * np.pi * tau * (f0 - nu)) ** 2
        eps_re -= (2.0 * np.pi * tau) ** 2 * delta / 2.0 * (nu * (f0 + nu) / plus
                                                             - nu * (f0 - nu) / minus)
        eps_im += np.pi * nu * tau * delta * (1.0 / plus + 1.0 / minus)
    return eps_re - 1j * eps_im


# -- ice, snow ----------------------------------------------------------------------------------

def ice_eps(freq_hz: np.ndarray, temperature_c: float) -> np.ndarray:
    """ε_r of pure ice, Mätzler (2006), "Thermal Microwave Radiation: Applications for Remote
    Sensing", IET, §5.3 (pure ice): ε′ = 3.1884 + 9.1e-4 t (t in °C, Mätzler & Wegmüller 1987),
    ε″ = α/f + β f (f in GHz) with Hufford's (1991) α = (0.00504 + 0.0062 θ) e^{−22.1 θ},
    θ = 300/T − 1, and Mätzler's β = (0.0207/T) e^{335/T}/(e^{335/T} − 1)² + 1.16e-11 f²
    + e^{−9.963 + 0.0372 (T − 273.16)} (T in K); valid −40 to 0 °C. ε′ − jε″ (e^{+jωt})."""
    f_ghz = np.asarray(freq_hz, dtype=np.float64) / 1e9
    t_k = temperature_c + KELVIN_OFFSET
    theta = 300.0 / t_k - 1.0
    alpha = (0.00504 + 0.0062 * theta) * math.exp(-22.1 * theta)
    x = math.exp(335.0 / t_k)
    beta = (0.0207 / t_k) * x / (x - 1.0) ** 2 + 1.16e-11 * f_ghz ** 2 \
        + math.exp(-9.963 + 0.0372 * (t_k - 273.16))
    eps_prime = 3.1884 + 9.1e-4 * temperature_c
    return eps_prime - 1j * (alpha / f_ghz + beta * f_ghz)


def looyenga_mix(fractions, eps_list) -> np.ndarray:
    """Looyenga (1965), "Dielectric constants of heterogeneous mixtures", Physica 31(3),
    401–406: ε_mix^{1/3} = Σ vᵢ εᵢ^{1/3} (volume fractions vᵢ summing to 1; principal complex
    cube roots, which keep ε″ ≥ 0 for ε′ − jε″ constituents)."""
    root = sum(v * np.power(np.asarray(e, dtype=np.complex128), 1.0 / 3.0)
               for v, e in zip(fractions, eps_list, strict=True))
    return root ** 3


def snow_volume_fractions(density_kg_m3: float, liquid_fraction: float) -> tuple[float, ...]:
    """(v_ice, v_water, v_air) of wet snow of bulk density ``density_kg_m3`` whose liquid water
    takes ``liquid_fraction`` of the volume: ρ = 917 v_ice + 1000 v_water."""
    v_w = float(liquid_fraction)
    v_i = (float(density_kg_m3) - WATER_DENSITY_KG_M3 * v_w) / ICE_DENSITY_KG_M3
    return v_i, v_w, 1.0 - v_i - v_w


def wet_snow(density_kg_m3: float, liquid_fraction: float, parameter: str = "--coating"
             ) -> Material:
    """Wet snow as a Looyenga (1965) mixture of ice (Mätzler 2006), liquid water (Liebe et al.
    1991) and air; ``liquid_fraction`` is the liquid water content by volume (0–1), the
    density the bulk density in kg/m³. Wet snow is in equilibrium at 0 °C: its constituents are
    evaluated at 0 °C, and air temperatures of −5 to +5 °C (at which wet snow is observed) are
    accepted. A rough value: mixing rules for wet snow differ by tens of percent in ε″ at
    mm-wave (the water's inclusion shape matters; Sihvola 1999, "Electromagnetic Mixing
    Formulas and Applications", IEE)."""
    v_i, v_w, v_a = snow_volume_fractions(density_kg_m3, liquid_fraction)
    if not (0.0 <= liquid_fraction < 1.0 and min(v_i, v_a) >= -1e-12 and density_kg_m3 > 0):
        raise InputError(parameter, "snow-wet(DENSITY_KG_M3,LIQUID_FRACTION) with "
                         "0 <= liquid fraction < 1 and 1000*fraction <= density <= "
                         "917 + 83*fraction kg/m³", f"({density_kg_m3:g}, {liquid_fraction:g})")
    fractions = (max(v_i, 0.0), v_w, max(v_a, 0.0))

    def eps(freq_hz: np.ndarray, temperature_c: float) -> np.ndarray:
        parts = (ice_eps(freq_hz, 0.0), water_lhm91_eps(freq_hz, 0.0), np.ones_like(freq_hz))
        return looyenga_mix(fractions, parts)

    name = f"snow-wet({_num(density_kg_m3)},{_num(liquid_fraction)})"
    return Material(name, f"wet snow {density_kg_m3:g} kg/m³, {100 * liquid_fraction:g} % "
                    "liquid by volume: Looyenga 1965 mix of ice (Mätzler 2006), water "
                    "(Liebe 1991), air (rough value)", eps, _ones, (-5.0, 5.0), True)


# -- constant materials -------------------------------------------------------------------------

def constant_eps(eps_prime: float, tan_delta: float) -> Callable[[np.ndarray, float], np.ndarray]:
    """ε_r = ε′ (1 − j tan δ), the same at every frequency and temperature."""
    value = complex(eps_prime, -eps_prime * tan_delta)
    return lambda freq_hz, temperature_c: np.full(np.shape(freq_hz), value, np.complex128)


def custom_material(eps_prime: float, tan_delta: float, parameter: str = "--coating"
                    ) -> Material:
    """A user's material of given ε′ (≥ 1) and tan δ (≥ 0), constant in f and T; named
    ``custom(EPS,TAND)`` so that the coating spec reads it back."""
    if not (math.isfinite(eps_prime) and eps_prime >= 1.0):
        raise InputError(parameter, "custom(EPS,TAND) with EPS (ε′) >= 1", eps_prime)
    if not (math.isfinite(tan_delta) and tan_delta >= 0.0):
        raise InputError(parameter, "custom(EPS,TAND) with TAND (tan δ) >= 0", tan_delta)
    name = f"custom({_num(eps_prime)},{_num(tan_delta)})"
    return Material(name, f"custom: ε′ = {eps_prime:g}, tan δ = {tan_delta:g}",
                    constant_eps(eps_prime, tan_delta))


def _constant(name: str, eps_prime: float, tan_delta: float, source: str,
              rough: bool = False, range_c: tuple[float, float] = AUTOMOTIVE_RANGE_C) -> Material:
    tag = " (rough value)" if rough else ""
    return Material(name, f"ε′ = {eps_prime:g}, tan δ = {tan_delta:g} at mm-wave, "
                    f"{source}{tag}", constant_eps(eps_prime, tan_delta), _ones, range_c, rough)


def _register_builtins() -> None:
    """The built-in entries of issue 24 (values and sources in their descriptions)."""
    register(Material("water", "liquid water, Liebe, Hufford & Manabe 1991 double Debye "
                      "(Int. J. IR & MM Waves 12(7), 659-675)", water_lhm91_eps, _ones,
                      (-10.0, 60.0)))
    register(Material("water-ellison", "liquid water, Ellison 2007 (J. Phys. Chem. Ref. Data "
                      "36(1), 1-18), its published range 0-100 °C", water_ellison_eps, _ones,
                      (0.0, 100.0)))
    register(Material("ice", "pure ice, Mätzler 2006 (Thermal Microwave Radiation, IET, §5.3; "
                      "ε″ after Hufford 1991)", ice_eps, _ones, (-40.0, 0.0)))
    register(Material("air", "air, ε = 1 (spacers)", constant_eps(1.0, 0.0)))
    default_snow = wet_snow(300.0, 0.05)
    register(Material("snow-wet", "wet snow 300 kg/m³, 5 % liquid by volume: "
                      + default_snow.description.split(": ", 1)[1], default_snow.eps_r,
                      _ones, default_snow.temperature_range_c, True))
    # Dry soil and dust: ε′ ≈ 2.5–3.5, ε″ ≈ 0.05–0.3 (Hallikainen et al. 1985, IEEE TGRS
    # 23(1), dry soils 1.4–18 GHz; Ulaby, Moore & Fung 1986, Microwave Remote Sensing III).
    register(_constant("dust", 3.0, 0.1 / 3.0, "dry dust/soil, Hallikainen et al. 1985 and "
                       "Ulaby, Moore & Fung 1986 (dry soil)", rough=True))
    # Automotive paint (base coat + clear coat) at 76–81 GHz: ε′ ≈ 5–8, tan δ ≈ 0.02–0.05 as
    # the radar-radome literature reports it (metallic base coats higher); no single source
    # was verified, hence a rough value.
    register(_constant("paint", 6.0, 0.03, "typical automotive paint at 76-81 GHz "
                       "(ε′ 5-8, tan δ 0.02-0.05 reported; no single source verified)",
                       rough=True))
    # Polyester/epoxy powder coat: ε′ ≈ 3, tan δ ≈ 0.02, typical of cured resins at mm-wave;
    # no single source verified, hence a rough value.
    register(_constant("powder", 3.0, 0.02, "typical polyester/epoxy powder coat at mm-wave "
                       "(no single source verified)", rough=True))
    lamb = ("Lamb 1996 (Int. J. IR & MM Waves 17(12), 1997-2034); Afsar 1984 "
            "(IEEE Trans. MTT 32(12), 1598-1609)")
    register(_constant("ptfe", 2.06, 2e-4, f"PTFE, {lamb}"))
    register(_constant("pc", 2.75, 0.01, f"polycarbonate, {lamb}"))
    register(_constant("abs", 2.5, 0.006, f"ABS, {lamb}"))
    register(_constant("pmma", 2.6, 0.008, f"PMMA, {lamb}"))


_FACTORIES["custom"] = (custom_material, "EPS,TAND")
_FACTORIES["snow-wet"] = (wet_snow, "DENSITY_KG_M3,LIQUID_FRACTION")
_register_builtins()


# -- layers and the coating spec ----------------------------------------------------------------

@dataclass(frozen=True)
class Layer:
    """One layer of a stack, listed from the air side down: ``material`` (a registry or family
    name, or ``sheet``), ``thickness_m`` (m; 0 for a sheet), ``sheet_ohm``: the surface
    resistance (Ω) of a resistive sheet of zero thickness (material ``sheet``), else None."""

    material: str
    thickness_m: float
    sheet_ohm: float | None = None


#: Units of a thickness: the number of them in a metre (the spec's number is divided by it).
_UNITS_PER_M = {"um": 1e6, "µm": 1e6, "μm": 1e6, "mm": 1e3}
_NUMBER = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_AMOUNT = re.compile(rf"^\s*({_NUMBER})\s*([^\d\s.+-][^\s]*)?\s*$")


def split_layers(spec: str) -> list[str]:
    """The layers of a spec: split on the commas outside parentheses."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(spec):
        depth += (ch == "(") - (ch == ")")
        if ch == "," and depth == 0:
            parts.append(spec[start:i])
            start = i + 1
    parts.append(spec[start:])
    return parts


def _amount(text: str, units: dict[str, float], allowed: str, parameter: str, got: str
            ) -> float:
    """A number with one of ``units`` (each: how many make the SI unit), in SI; refuses
    missing or unknown units and non-numbers."""
    match = _AMOUNT.match(text)
    if not match:
        raise InputError(parameter, allowed, got)
    number, unit = match.groups()
    if unit is None or unit.lower() not in units:
        raise InputError(parameter, allowed, got)
    return float(number) / units[unit.lower()]


def _parse_layer(text: str, parameter: str) -> Layer:
    layer_form = ("MATERIAL:THICKNESS with a thickness in µm, um or mm, "
                  f"0 < thickness <= {MAX_LAYER_THICKNESS_M * 1e3:g} mm per layer, "
                  "or sheet:OHMSohm")
    name, colon, amount = text.rpartition(":")
    name = name.strip().lower()
    if not colon or not name:
        raise InputError(parameter, layer_form, text.strip())
    if name == SHEET:
        ohm = _amount(amount, {"ohm": 1.0, "Ω": 1.0, "ω": 1.0},
                      "sheet:OHMSohm with a surface resistance > 0 ohm", parameter, text.strip())
        if not (math.isfinite(ohm) and ohm > 0):
            raise InputError(parameter, "sheet:OHMSohm with a surface resistance > 0 ohm",
                             text.strip())
        return Layer(SHEET, 0.0, ohm)
    material = get_material(name, parameter)
    thickness_m = _amount(amount, _UNITS_PER_M, layer_form, parameter, text.strip())
    if not (math.isfinite(thickness_m) and 0 < thickness_m <= MAX_LAYER_THICKNESS_M):
        raise InputError(parameter, layer_form, text.strip())
    return Layer(material.name, thickness_m)


def parse_coating(spec: str, parameter: str = "--coating") -> tuple[Layer, ...]:
    """The layers of ``MATERIAL:THICKNESS[,MATERIAL:THICKNESS…]`` from the air side down
    (issue 24 §4), e.g. ``water:200um`` or ``powder:80um,water:100um``; thickness units µm,
    um or mm; ``custom(EPS,TAND):THICKNESS`` for a custom material; ``sheet:377ohm`` for a
    resistive sheet. Every refusal is one :class:`InputError` naming ``parameter``."""
    if spec is None or not str(spec).strip():
        raise InputError(parameter, "a non-empty MATERIAL:THICKNESS[,MATERIAL:THICKNESS...]",
                         spec if spec is None else repr(spec))
    return tuple(_parse_layer(part, parameter) for part in split_layers(str(spec)))


def format_coating(layers) -> str:
    """The spec of ``layers`` (thicknesses in um), which :func:`parse_coating` reads back."""
    parts = []
    for layer in layers:
        if layer.sheet_ohm is not None:
            parts.append(f"{SHEET}:{format(float(layer.sheet_ohm), '.15g')}ohm")
        else:
            parts.append(f"{layer.material}:{format(layer.thickness_m * 1e6, '.12g')}um")
    return ",".join(parts)


def resolve_layers(layers, freq_hz, temperature_c: float, parameter: str = "--temperature-c"
                   ) -> list[tuple[np.ndarray, np.ndarray, float, float | None]]:
    """Every layer at the solve's frequencies: ``[(eps (F,), mu (F,), thickness_m,
    sheet_ohm), ...]`` from the air side down, complex ε′ − jε″ (e^{+jωt}); a sheet gives
    ε = μ = 1, thickness 0 and its surface resistance (Ω). Each material's temperature range is
    checked (an :class:`InputError` naming ``parameter``)."""
    f = np.atleast_1d(np.asarray(freq_hz, dtype=np.float64))
    out = []
    for layer in layers:
        if layer.sheet_ohm is not None:
            one = np.ones(f.shape, dtype=np.complex128)
            out.append((one, one.copy(), 0.0, float(layer.sheet_ohm)))
            continue
        eps, mu = get_material(layer.material, "--coating").evaluate(f, temperature_c,
                                                                     parameter)
        out.append((eps, mu, float(layer.thickness_m), None))
    return out


# -- the JSON sidecar ---------------------------------------------------------------------------

def coating_to_dict(layers, plates=None, temperature_c: float = 20.0) -> dict:
    """The coating as a JSON-able dict (the sidecar beside a mesh): ``{"layers": [{"material",
    "thickness_m", "sheet_ohm"}, ...], "plates": [names] or None, "temperature_c": float}``."""
    return {"layers": [{"material": layer.material, "thickness_m": float(layer.thickness_m),
                        "sheet_ohm": None if layer.sheet_ohm is None else float(layer.sheet_ohm)}
                       for layer in layers],
            "plates": None if plates is None else [str(p) for p in plates],
            "temperature_c": float(temperature_c)}


def coating_from_dict(d: dict, parameter: str = "coating sidecar"
                      ) -> tuple[tuple[Layer, ...], tuple[str, ...] | None, float]:
    """(layers, plates or None, temperature_c) read back from :func:`coating_to_dict`'s dict;
    every layer is checked as :func:`parse_coating` checks it."""
    try:
        rows, plates, temperature_c = d["layers"], d.get("plates"), float(d["temperature_c"])
        layers = tuple(Layer(str(r["material"]), float(r["thickness_m"]),
                             None if r.get("sheet_ohm") is None else float(r["sheet_ohm"]))
                       for r in rows)
    except (KeyError, TypeError, ValueError, AttributeError):
        raise InputError(parameter, 'a dict with "layers" [{"material", "thickness_m", '
                         '"sheet_ohm"}], "plates" and "temperature_c"', None) from None
    if not layers:
        raise InputError(parameter, "at least one layer", d)
    checked = parse_coating(format_coating(layers), parameter)
    if [(c.material, c.sheet_ohm) for c in checked] != [(x.material, x.sheet_ohm)
                                                        for x in layers]:
        raise InputError(parameter, "layers of registered materials", d)
    if plates is not None and not (isinstance(plates, list | tuple)
                                   and all(isinstance(p, str) for p in plates)):
        raise InputError(parameter, '"plates" a list of plate names or null', plates)
    return layers, None if plates is None else tuple(plates), temperature_c

"""The material registry and the coating spec (geometry/materials.py, issue 24 items 1 and 4).

Each test states the physical fact, the independent value it is checked against, and why its
tolerance is what it is.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from geometry import materials as mat
from geometry.errors import InputError

F_BAND_HZ = np.linspace(76e9, 81e9, 6)


def eps_of(name: str, freq_hz, temperature_c: float) -> np.ndarray:
    return mat.get_material(name).evaluate(freq_hz, temperature_c)[0]


def malmberg_maryott_static(temperature_c: float) -> float:
    """Static permittivity of water, Malmberg & Maryott (1956), J. Res. NBS 56(1), 1–8,
    ε_s = 87.740 − 0.40008 t + 9.398e-4 t² − 1.410e-6 t³ (0–100 °C): measured, not a model."""
    t = temperature_c
    return 87.740 - 0.40008 * t + 9.398e-4 * t ** 2 - 1.410e-6 * t ** 3


def meissner_wentz_eps(freq_hz, temperature_c: float) -> np.ndarray:
    """Pure water, Meissner & Wentz (2004), IEEE TGRS 42(9), 1836–1849, eqs. (6)–(8) and
    Table III: a third double-Debye fit, to other data (lab and satellite) than LHM91 or
    Ellison 2007. Published with ε′ − jε″ already (e^{+jωt})."""
    a = (5.7230, 2.2379e-2, -7.1237e-4, 5.0478, -7.0315e-2, 6.0059e-4, 3.6143, 2.8841e-2,
         1.3652e-1, 1.4825e-3, 2.4166e-4)
    t, nu = temperature_c, np.asarray(freq_hz) / 1e9
    eps_s = (3.70886e4 - 8.2168e1 * t) / (4.21854e2 + t)
    eps_1 = a[0] + a[1] * t + a[2] * t ** 2
    nu_1 = (45 + t) / (a[3] + a[4] * t + a[5] * t ** 2)
    eps_inf = a[6] + a[7] * t
    nu_2 = (45 + t) / (a[8] + a[9] * t + a[10] * t ** 2)
    return (eps_s - eps_1) / (1 + 1j * nu / nu_1) + (eps_1 - eps_inf) / (1 + 1j * nu / nu_2) \
        + eps_inf


# -- liquid water -------------------------------------------------------------------------------

@pytest.mark.parametrize("temperature_c", [-10.0, 0.0, 20.0, 40.0, 60.0])
def test_lhm91_static_limit_is_its_eps0_formula(temperature_c):
    """At 1 MHz the double Debye has relaxed to its static value ε₀ = 77.66 + 103.3 (θ − 1),
    θ = 300/T (LHM91 eq. 2a, written out here); the dispersion left at f/γ₁ ~ 1e-4 moves ε′
    by (f/γ₁)² Δε ~ 1e-7, hence 1e-6 relative."""
    theta = 300.0 / (temperature_c + 273.15)
    eps0 = 77.66 + 103.3 * (theta - 1.0)
    eps = eps_of("water", 1e6, temperature_c)[0]
    assert abs(eps.real / eps0 - 1.0) < 1e-6
    # e^{+jωt}: loss is a negative imaginary part, ε″ ≈ Δε f/γ₁ < 1e-3 ε′ at 1 MHz
    assert 0.0 < -eps.imag < 1e-3 * eps.real


@pytest.mark.parametrize("temperature_c", [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
def test_static_permittivity_matches_malmberg_maryott(temperature_c):
    """Both water models at 1 MHz against the measured ε_s of Malmberg & Maryott (1956).
    LHM91's ε₀ is linear in θ = 300/T and cannot follow the measured curvature: 1 % (it is
    0.85 % off at 60 °C). Ellison's ε_s is a fit to later data (Kaatze 1989), which lie up to
    0.2 % above MM56 near 0 °C: 0.25 %."""
    ref = malmberg_maryott_static(temperature_c)
    assert abs(eps_of("water", 1e6, temperature_c)[0].real / ref - 1.0) < 0.01
    if temperature_c >= 0.0:
        assert abs(eps_of("water-ellison", 1e6, temperature_c)[0].real / ref - 1.0) < 0.0025


def test_water_models_agree_at_77ghz_20c():
    """LHM91, Ellison 2007 and Meissner & Wentz 2004 (coded here from its paper) are three
    fits to different measurement sets; at 20 °C, 76–81 GHz the loss term ε″ (≈ 15–16, which
    sets the film loss) agrees within 2 %, and ε as a whole within 6 % of |ε|: the spread of
    the three published fits in this band (ε′ ≈ 8.5–9.8), where measured data are few. Neither
    paper states a tighter accuracy here."""
    models = {name: eps_of(name, F_BAND_HZ, 20.0) for name in ("water", "water-ellison")}
    models["mw2004"] = meissner_wentz_eps(F_BAND_HZ, 20.0)
    names = list(models)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            ea, eb = models[a], models[b]
            assert np.all(np.abs(ea.imag / eb.imag - 1.0) < 0.02), (a, b)
            assert np.all(np.abs(ea - eb) / np.abs(eb) < 0.06), (a, b)
    # the order of magnitude a reader expects at 77 GHz: ε′ ≈ 9, ε″ ≈ 16 (MW2004: 9.09, 15.92)
    e77 = eps_of("water", 77e9, 20.0)[0]
    assert 8.0 < e77.real < 10.0 and 15.0 < -e77.imag < 17.0


@pytest.mark.parametrize("name", ["water", "water-ellison"])
def test_water_loss_peak_at_the_debye_relaxation_frequency(name):
    """ε″ of water at 25 °C peaks at 1/(2π τ) with τ = 8.27 ps (Kaatze 1989, J. Chem. Eng.
    Data 34, 371) – 8.38 ps (Buchner et al. 1999, Chem. Phys. Lett. 306, 57): 19.0–19.2 GHz.
    The peak of a multi-relaxation model sits a few % off 1/(2π τ₁): 4 %."""
    f = np.linspace(10e9, 30e9, 4001)
    f_peak = f[np.argmax(-eps_of(name, f, 25.0).imag)]
    assert abs(f_peak / (1.0 / (2 * math.pi * 8.3e-12)) - 1.0) < 0.04


@pytest.mark.parametrize("temperature_c", [-11.0, 61.0, math.nan])
def test_water_refuses_temperatures_outside_its_range(temperature_c):
    """Issue 24: LHM91 water only within −10..60 °C; the refusal names the option."""
    with pytest.raises(InputError) as err:
        mat.get_material("water").evaluate(F_BAND_HZ, temperature_c)
    assert err.value.parameter == "--temperature-c"
    assert "[-10, 60] °C for water" in str(err.value)


def test_range_edges_are_accepted_and_each_model_keeps_its_own_range():
    """−10 and 60 °C are inside LHM91's range; Ellison's published range is 0–100 °C; ice is
    refused above its melting point; the parameter name is the caller's."""
    for t in (-10.0, 60.0):
        assert np.all(-eps_of("water", F_BAND_HZ, t).imag > 0)
    with pytest.raises(InputError, match="water-ellison"):
        mat.get_material("water-ellison").evaluate(F_BAND_HZ, -1.0)
    with pytest.raises(InputError) as err:
        mat.get_material("ice").evaluate(F_BAND_HZ, 1.0, parameter="--cover-temperature")
    assert err.value.parameter == "--cover-temperature"


# -- ice and snow -------------------------------------------------------------------------------

@pytest.mark.parametrize("temperature_c", [-40.0, -20.0, -5.0, 0.0])
def test_ice_permittivity_is_mätzlers(temperature_c):
    """Pure ice: measured ε′ = 3.15–3.19 from −40 to 0 °C, independent of frequency (Mätzler
    2006 §5.3); its mm-wave loss is three orders below water's and grows
    toward the melting point (the phonon term βf, Hufford 1991)."""
    eps = eps_of("ice", F_BAND_HZ, temperature_c)
    assert np.all((eps.real >= 3.15) & (eps.real <= 3.19))
    water = eps_of("water", F_BAND_HZ, 0.0)
    assert np.all((0 < -eps.imag) & (-eps.imag < 1e-3 * -water.imag))
    assert np.all(-eps_of("ice", F_BAND_HZ, -40.0).imag <= -eps.imag)


@pytest.mark.parametrize("density_kg_m3", [100.0, 200.0, 300.0, 400.0, 500.0])
def test_dry_snow_limit_matches_tiuri(density_kg_m3):
    """Dry snow (no liquid) against Tiuri et al. (1984), IEEE J. Oceanic Eng. 9(5), 377–382:
    ε′ = 1 + 1.7 ρ + 0.7 ρ² (ρ in g/cm³), a fit to measurements; the measured scatter and the
    mixing rule's own error are a few %: 4 %."""
    rho = density_kg_m3 / 1000.0
    eps = mat.wet_snow(density_kg_m3, 0.0).evaluate(77e9, 0.0)[0][0]
    assert abs(eps.real / (1 + 1.7 * rho + 0.7 * rho ** 2) - 1.0) < 0.04


def test_wet_snow_limits_and_liquid_water():
    """Solid ice (917 kg/m³, dry) is ice and near-zero density is air (the mixing rule's
    limits, to rounding); liquid water raises ε″ steeply (water's ε″ is 2500× ice's)."""
    ice = mat.wet_snow(917.0, 0.0).evaluate(F_BAND_HZ, 0.0)[0]
    assert np.allclose(ice, eps_of("ice", F_BAND_HZ, 0.0), rtol=1e-12)
    air = mat.wet_snow(1e-9, 0.0).evaluate(F_BAND_HZ, 0.0)[0]
    assert np.allclose(air, 1.0, atol=1e-9)
    losses = [-mat.wet_snow(400.0, w).evaluate(77e9, 0.0)[0][0].imag for w in (0, .02, .05, .1)]
    assert all(b > 2 * a for a, b in zip(losses, losses[1:], strict=False))
    assert mat.get_material("snow-wet").rough_value
    with pytest.raises(InputError):
        mat.wet_snow(50.0, 0.1)  # 10 % liquid water alone weighs 100 kg/m³


# -- the constant materials, custom ones and the registry ---------------------------------------

def test_every_entry_is_cited_and_the_rough_ones_are_marked():
    """Issue 24: each measured or modelled entry cites its source (a year in the description);
    dust, paint, powder coat and wet snow are approximate and say so."""
    expected = {"water", "water-ellison", "ice", "snow-wet", "dust", "paint", "powder",
                "ptfe", "pc", "abs", "pmma", "air"}
    assert expected <= set(mat.material_names())
    rough = {n for n in expected if mat.get_material(n).rough_value}
    assert rough == {"dust", "paint", "powder", "snow-wet"}
    for name in expected - {"air"}:
        m = mat.get_material(name)
        cited = any(str(y) in m.description for y in range(1950, 2030))
        assert cited or (m.rough_value and "rough value" in m.description), name


def test_custom_material_is_eps_prime_and_tan_delta():
    """tan δ = ε″/ε′ with ε = ε′ − jε″ (CONVENTIONS.md): custom(2.9,0.01) is 2.9 − j0.029 at
    every frequency, to rounding."""
    m = mat.get_material("custom(2.9, 0.01)")
    assert m.name == "custom(2.9,0.01)"
    eps, mu = m.evaluate(F_BAND_HZ, 20.0)
    assert np.allclose(eps, 2.9 - 0.029j, rtol=1e-15) and np.allclose(mu, 1.0)
    assert mat.custom_material(2.9, 0.01).name == m.name


def test_plastics_are_low_loss_dielectrics():
    """PTFE, PC, ABS, PMMA at mm-wave (Lamb 1996): ε′ between 2 and 3, tan δ below 0.02; PTFE
    the lowest of all (tan δ ~ 2e-4)."""
    tans = {}
    for name in ("ptfe", "pc", "abs", "pmma"):
        eps = eps_of(name, 77e9, 20.0)[0]
        assert 2.0 < eps.real < 3.0
        tans[name] = -eps.imag / eps.real
        assert 0 < tans[name] < 0.02
    assert min(tans, key=tans.get) == "ptfe"


def test_registry_adds_and_refuses_names():
    """A user adds a material without touching the solver; a second entry of the same name is
    refused unless replaced; an unknown name lists the known ones and names the option."""
    name = "test-glass"
    glass = mat.Material(name, "a test glass, ε = 6 − j0.06", mat.constant_eps(6.0, 0.01))
    try:
        mat.register(glass)
        assert mat.get_material(name) is glass and name in mat.material_names()
        with pytest.raises(InputError):
            mat.register(glass)
        mat.register(glass, replace=True)
    finally:
        mat._REGISTRY.pop(name, None)
    with pytest.raises(InputError) as err:
        mat.get_material("unobtanium", parameter="--cover")
    assert err.value.parameter == "--cover" and "water" in str(err.value)


# -- the coating spec ---------------------------------------------------------------------------

def test_parse_coating_reads_the_issues_examples():
    """`water:200um` and `powder:80um,water:100um` (issue 24 §4), µm/um/mm alike; custom
    materials and sheets; thicknesses in metres to float rounding."""
    assert mat.parse_coating("water:200um") == (mat.Layer("water", 200e-6),)
    two = mat.parse_coating("powder:80um, water:100µm")
    assert [layer.material for layer in two] == ["powder", "water"]
    assert np.allclose([layer.thickness_m for layer in two], [80e-6, 100e-6], rtol=1e-15)
    three = mat.parse_coating("custom(2.9,0.01):0.5mm,sheet:377ohm,air:0.97mm")
    assert three[0] == mat.Layer("custom(2.9,0.01)", 0.5e-3)
    assert three[1] == mat.Layer("sheet", 0.0, 377.0)
    assert math.isclose(mat.parse_coating("water:10mm")[0].thickness_m, 0.01)


@pytest.mark.parametrize("spec", [
    "", "   ", "unobtanium:1mm", "water", "water:", "water:200", "water:200nm", "water:abcum",
    "water:-5um", "water:0um", "water:10.5mm", "water:nanum", "custom(0.5,0.01):1mm",
    "custom(2,-0.1):1mm", "custom(a,b):1mm", "custom(2):1mm", "sheet:0ohm", "sheet:377",
    ",water:1mm", "water:1mm,", "water:1mm,ice",
])
def test_parse_coating_refuses_with_the_parameter(spec):
    """Every bad spec is one InputError naming the option (here a cover's) and what is
    allowed, never a traceback of some other type."""
    with pytest.raises(InputError) as err:
        mat.parse_coating(spec, parameter="--cover")
    assert err.value.parameter == "--cover"
    assert str(err.value).startswith("--cover: ")


def test_format_round_trips_through_parse():
    """format_coating writes a spec that parse_coating reads back to the same layers (float
    thicknesses to 1e-12 relative, the precision the spec is written with)."""
    spec = "powder:80um,custom(2.9,0.0123):0.05mm,sheet:376.73ohm,air:970um,water:0.2mm"
    layers = mat.parse_coating(spec)
    back = mat.parse_coating(mat.format_coating(layers))
    assert [(x.material, x.sheet_ohm) for x in back] == [(x.material, x.sheet_ohm)
                                                         for x in layers]
    assert np.allclose([x.thickness_m for x in back], [x.thickness_m for x in layers],
                       rtol=1e-12, atol=0)


def test_sidecar_dict_round_trips_through_json():
    """The sidecar (layers, plates, temperature) survives JSON exactly; a damaged one is
    refused with an InputError."""
    layers = mat.parse_coating("powder:80um,water:100um")
    d = json.loads(json.dumps(mat.coating_to_dict(layers, plates=["xy", "yz"],
                                                  temperature_c=5.0)))
    assert set(d) == {"layers", "plates", "temperature_c"}
    assert set(d["layers"][0]) == {"material", "thickness_m", "sheet_ohm"}
    assert mat.coating_from_dict(d) == (layers, ("xy", "yz"), 5.0)
    assert mat.coating_from_dict(mat.coating_to_dict(layers))[1:] == (None, 20.0)
    d["layers"][1]["material"] = "unobtanium"
    with pytest.raises(InputError):
        mat.coating_from_dict(d)
    with pytest.raises(InputError):
        mat.coating_from_dict({"layers": []})


def test_resolve_layers_evaluates_every_layer_at_the_solve():
    """resolve_layers gives (ε (F,), μ (F,), thickness, sheet) per layer, each material at the
    solve's frequencies and temperature (water's own table at 20 °C), and checks each
    material's range."""
    layers = mat.parse_coating("powder:80um,sheet:377ohm,water:100um")
    out = mat.resolve_layers(layers, F_BAND_HZ, 20.0)
    assert [len(row) for row in out] == [4, 4, 4]
    assert np.allclose(out[2][0], eps_of("water", F_BAND_HZ, 20.0), rtol=0)
    assert out[1][2:] == (0.0, 377.0) and np.allclose(out[1][0], 1.0)
    assert out[0][0].shape == F_BAND_HZ.shape and out[0][2] == layers[0].thickness_m
    with pytest.raises(InputError) as err:
        mat.resolve_layers(mat.parse_coating("ice:1mm"), F_BAND_HZ, 20.0)
    assert err.value.parameter == "--temperature-c"

"""The drive-by scenario: a TOML file (or the ``appendix-a`` preset) validated into SI.

Every key, its unit and its default (``presets/appendix-a.toml`` is the reference and the
documentation, ``docs/driveby.md`` the prose). Keys that carry a physical dimension take a
string with a unit (``spacing = "66.243 m"``); a bare number there, an unknown table or key, a
value out of range, a lane that does not exist: :class:`geometry.errors.InputError` naming
``[table].key``, before any work. ``"auto"`` means "from appendix A / the radar preset".

Tables (units in brackets; defaults in ``presets/appendix-a.toml``):

- ``[road]``: n_lanes, lane_width [length], esl_width [length], target_offset [length] (the
  seed's d₁, from the outer ESL edge to the reflector), length [length];
- ``[reflectors]``: spacing [length] (seed's d = 66.243 m), height [length | auto = h_rad + h_max
  of appendix A], leg [length], aim_distance [length | auto], tolerance_class (none | f | m | c |
  v: ISO 2768-1), sigma_dihedral [angle] and sigma_leg [length] (normal spreads when
  tolerance_class = none), sigma_pose_elevation, sigma_pose_azimuth, sigma_roll [angle]
  (installation), n_patterns (distinct manufactured reflectors solved), pattern_step [angle |
  auto = λ/(4 l)], rays_per_wavelength [rays per λ | auto: ray spacing Δ = l/256.8, the Δ/l of
  l = 0.1 m at 10 rays/λ and 77 GHz, clamped to 2.5 … 10 rays/λ
  (:func:`validation.driveby.reflectors.auto_rays_per_wavelength`; the preset's default: the
  solver's tube integral is exact for the linear phase over a tube's footprint on a flat plate,
  so the ray-grid error comes from the tubes cut by plate edges and scales as Δ/l — the same
  Δ/l keeps the relative error of l = 0.1 m at 10 rays/λ, ±0.3 % of σ, at every leg, and a
  solve costs ∝ l² (directions of the λ/(4l) grid) instead of ∝ l⁴)], method (auto | beams |
  rays: the engine of the patterns; auto = beams, the exact polygon-beam engine, since every
  manufactured reflector is a trihedral of flat plates; rays_per_wavelength then does not
  apply);
- ``[radar]``: preset (a ``cornercal size`` preset or TOML file), height [length | auto],
  frame_rate [frequency], azimuth_fov, elevation_fov [angle | auto: the preset's scan],
  detection_range [length | auto], polarization (V | H), false_alarm_probability, health
  (constant | step | ramp), q, q_degraded, degrade_at [length], ramp_length [length];
- ``[car]``: lane (1 = next to the ESL … n_lanes), speed [speed], start [length];
- ``[propagation]``: model (free-space | two-ray), asphalt_permittivity ([ε', ε''] for
  ε = ε' − jε''), roughness_rms [length], atmospheric_attenuation [attenuation, one way];
- ``[estimation]``: q_nominal, q_alarm, false_alarms_per_1e6_km, snr_margin_db (frames whose
  predicted SNR is this far above the detection threshold are used), calibration_samples,
  calibration_patterns (manufactured reflectors of the loss model's own population, drawn
  independently of the road's), confidence;
- ``[weather]`` (optional: the preset has none, the defaults are
  :data:`validation.driveby.weather.DEFAULTS`): rain ("none" | "all" | "START:END[,…]", each
  bound a time with its unit s, min or h; or a list of such strings), film_median [length],
  film_sigma_ln (sd of ln h), temperature_c (°C, the water's), radome_loss_db (L_rad, two-way,
  during rain) — :mod:`validation.driveby.weather` has the meaning and the sources.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from geometry.errors import InputError
from validation.driveby import weather as _weather
from validation.driveby.quantities import parse_quantity

PRESET_DIR = Path(__file__).parent / "presets"
PRESETS = ("appendix-a", "rainy-day")

# kind: ("q", dimension, lo, hi) quantity | ("qa", dimension, lo, hi) quantity or "auto"
#       ("n", lo, hi) number | ("na", lo, hi) number or "auto" | ("i", lo, hi) integer
#       ("s", choices) | ("s*",) any string
#       ("c",) complex as [re, im] | ("r",) rain periods (validation.driveby.weather)
INF = math.inf
SCHEMA: dict[str, dict[str, tuple]] = {
    "meta": {"name": ("s*",), "source": ("s*",)},
    "road": {
        "n_lanes": ("i", 1, 20),
        "lane_width": ("q", "length", 0.5, 20.0),
        "esl_width": ("q", "length", 0.0, 20.0),
        "target_offset": ("q", "length", 0.0, 100.0),
        "length": ("q", "length", 1.0, 2.0e6),
    },
    "reflectors": {
        "spacing": ("q", "length", 1.0, 1.0e5),
        "height": ("qa", "length", 0.0, 50.0),
        "leg": ("q", "length", 0.01, 2.0),
        "aim_distance": ("qa", "length", 1.0, 1.0e4),
        "tolerance_class": ("s", ("none", "f", "m", "c", "v")),
        "sigma_dihedral": ("q", "angle", 0.0, math.radians(3.0)),
        "sigma_leg": ("q", "length", 0.0, 0.01),
        "sigma_pose_elevation": ("q", "angle", 0.0, math.radians(10.0)),
        "sigma_pose_azimuth": ("q", "angle", 0.0, math.radians(10.0)),
        "sigma_roll": ("q", "angle", 0.0, math.radians(10.0)),
        "n_patterns": ("i", 1, 256),
        "pattern_step": ("qa", "angle", math.radians(0.01), math.radians(5.0)),
        "rays_per_wavelength": ("na", 2.0, 40.0),
        "method": ("s", ("auto", "beams", "rays")),
        "coating": ("coat",),
    },
    "radar": {
        "preset": ("s*",),
        "height": ("qa", "length", 0.05, 10.0),
        "frame_rate": ("q", "frequency", 0.1, 1000.0),
        "azimuth_fov": ("qa", "angle", math.radians(0.1), math.radians(89.0)),
        "elevation_fov": ("qa", "angle", math.radians(0.1), math.radians(89.0)),
        "detection_range": ("qa", "length", 1.0, 1.0e4),
        "polarization": ("s", ("V", "H")),
        "false_alarm_probability": ("n", 1e-15, 0.5),
        "health": ("s", ("constant", "step", "ramp")),
        "q": ("n", 1e-3, 10.0),
        "q_degraded": ("n", 1e-3, 10.0),
        "degrade_at": ("q", "length", 0.0, 2.0e6),
        "ramp_length": ("q", "length", 0.0, 2.0e6),
    },
    "car": {
        "lane": ("i", 1, 20),
        "speed": ("q", "speed", 0.5, 150.0),
        "start": ("q", "length", -1.0e4, 1.0e6),
    },
    "propagation": {
        "model": ("s", ("free-space", "two-ray")),
        "asphalt_permittivity": ("c",),
        "roughness_rms": ("q", "length", 0.0, 0.05),
        "atmospheric_attenuation": ("q", "attenuation", 0.0, 1.0),
    },
    "estimation": {
        "q_nominal": ("n", 1e-3, 10.0),
        "q_alarm": ("n", 1e-3, 10.0),
        "false_alarms_per_1e6_km": ("n", 1e-9, 1e9),
        "snr_margin_db": ("n", 0.0, 60.0),
        "calibration_samples": ("i", 50, 1_000_000),
        "calibration_patterns": ("i", 1, 256),
        "confidence": ("n", 0.5, 0.9999),
    },
    "weather": {
        "rain": ("r",),
        "film_median": ("q", "length", 1e-6, 1e-3),
        "film_sigma_ln": ("n", 0.0, 1.5),
        "temperature_c": ("n", -10.0, 60.0),
        "radome_loss_db": ("n", 0.0, 40.0),
    },
}
#: Tables a file (the preset included) may leave out: their keys' defaults (raw TOML values).
OPTIONAL_TABLES: dict[str, dict] = {"weather": _weather.DEFAULTS}
#: Keys a file (the preset included) may leave out, with their defaults (raw TOML values):
#: the reflectors' finish (issue 24), a coating spec, "" = bare metal.
OPTIONAL_KEYS: dict[tuple[str, str], object] = {("reflectors", "coating"): ""}


@dataclass(frozen=True)
class DriveConfig:
    """The validated scenario: ``values[table][key]`` in SI (angles rad, lengths m, ...).

    ``"auto"`` stays ``None`` here; :mod:`validation.driveby.road` resolves it from appendix A
    and the radar preset. ``origin`` names the file (or preset) in messages and provenance.
    """

    values: dict
    origin: str
    radar_preset_path: str

    def __getitem__(self, table: str) -> dict:
        return self.values[table]

    def with_overrides(self, overrides: dict) -> DriveConfig:
        """A copy with ``{(table, key): si_value}`` replaced (the CLI options)."""
        vals = copy.deepcopy(self.values)
        for (table, key), v in overrides.items():
            vals[table][key] = v
        cfg = DriveConfig(vals, self.origin, self.radar_preset_path)
        check_consistency(cfg)
        return cfg


def _value(where: str, spec: tuple, raw: object):
    kind = spec[0]
    if kind in ("q", "qa"):
        if kind == "qa" and raw == "auto":
            return None
        v = parse_quantity(where, raw, spec[1])
        if not (spec[2] <= v <= spec[3]):
            raise InputError(where, f"must be between {spec[2]:g} and {spec[3]:g} (SI) "
                                    f"in {spec[1]} units", raw)
        return v
    if kind == "na" and raw == "auto":
        return None
    if kind in ("n", "na", "i"):
        if isinstance(raw, bool) or not isinstance(raw, int | float) or \
                (kind == "i" and not isinstance(raw, int)):
            what = "an integer" if kind == "i" else "a number"
            alt = ' or "auto"' if kind == "na" else ""
            raise InputError(where, f"must be {what} {spec[1]:g} … {spec[2]:g}{alt}", raw)
        if not (math.isfinite(raw) and spec[1] <= raw <= spec[2]):
            alt = ' or "auto"' if kind == "na" else ""
            raise InputError(where, f"must be {spec[1]:g} … {spec[2]:g}{alt}", raw)
        return raw
    if kind == "s":
        if raw not in spec[1]:
            raise InputError(where, f"one of {' | '.join(spec[1])}", raw)
        return raw
    if kind == "s*":
        if not isinstance(raw, str):
            raise InputError(where, "a string", raw)
        return raw
    if kind == "r":
        return _weather.parse_periods(raw, where)
    if kind == "c":
        ok = isinstance(raw, list) and len(raw) == 2 and all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
            for x in raw)
        if not ok or raw[0] < 1.0 or raw[1] < 0:
            raise InputError(where, "[eps_real, eps_imag] with eps_real >= 1, eps_imag >= 0 "
                                    "(epsilon = eps_real - j eps_imag)", raw)
        return complex(raw[0], -raw[1])
    if kind == "coat":  # a coating spec (geometry.materials.parse_coating), "" = none
        if not isinstance(raw, str):
            raise InputError(where, 'a coating spec such as "powder:80um" ("" = bare metal)',
                             raw)
        if raw.strip():
            from geometry.materials import format_coating, parse_coating

            return format_coating(parse_coating(raw, where))
        return ""
    raise AssertionError(kind)


def parse(doc: dict, origin: str, base: dict | None = None) -> dict:
    """Validate a TOML document; keys missing from it come from ``base`` (the preset)."""
    for table in doc:
        if table not in SCHEMA:
            raise InputError(f"{origin} [{table}]", f"unknown table; allowed: {', '.join(SCHEMA)}")
    out = copy.deepcopy(base) if base else {t: {} for t in SCHEMA}
    for table, spec in SCHEMA.items():
        given = doc.get(table, {})
        if not isinstance(given, dict):
            raise InputError(f"{origin} [{table}]", "must be a TOML table", given)
        for key in given:
            if key not in spec:
                raise InputError(f"{origin} [{table}].{key}",
                                 f"unknown key; allowed: {', '.join(spec)}")
        for key, kspec in spec.items():
            if key in given:
                out[table][key] = _value(f"{origin} [{table}].{key}", kspec, given[key])
            elif base is None and (table, key) in OPTIONAL_KEYS:
                out[table][key] = _value(f"{origin} [{table}].{key}", kspec,
                                         OPTIONAL_KEYS[(table, key)])
            elif base is None and table in OPTIONAL_TABLES:
                out[table][key] = _value(f"{origin} [{table}].{key}", kspec,
                                         OPTIONAL_TABLES[table][key])
            elif base is None:
                raise InputError(f"{origin} [{table}].{key}", "missing key (the preset gives "
                                                             "every key)")
    return out


def check_consistency(cfg: DriveConfig) -> None:
    """Cross-key rules: the lane exists, q_alarm < q_nominal, the spacing fits the road."""
    v, o = cfg.values, cfg.origin
    if v["car"]["lane"] > v["road"]["n_lanes"]:
        raise InputError(f"{o} [car].lane", f"a lane 1 … {v['road']['n_lanes']} ([road].n_lanes)",
                         v["car"]["lane"])
    if not v["estimation"]["q_alarm"] < v["estimation"]["q_nominal"]:
        raise InputError(f"{o} [estimation].q_alarm", "must be < q_nominal",
                         v["estimation"]["q_alarm"])
    if v["reflectors"]["spacing"] > v["road"]["length"]:
        raise InputError(f"{o} [reflectors].spacing",
                         f"at most the road length {v['road']['length']:g} m (else no reflector "
                         "stands on the road, none comes into view)", v["reflectors"]["spacing"])


def _read(path: Path, where: str) -> dict:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(where, f"not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(where, f"cannot read the file: {exc}") from None


def load(config: str) -> DriveConfig:
    """``appendix-a``, ``rainy-day`` or a TOML file; a file's (and the rainy-day preset's)
    missing keys take appendix-a's values."""
    preset_doc = _read(PRESET_DIR / "appendix-a.toml", "appendix-a")
    base = parse(preset_doc, "appendix-a")
    if config == "appendix-a":
        values, origin, folder = base, config, PRESET_DIR
    elif config in PRESETS:  # the other presets: appendix-a with the keys they change
        values = parse(_read(PRESET_DIR / f"{config}.toml", config), config, base)
        origin, folder = config, PRESET_DIR
    else:
        path = Path(config)
        if not path.is_file():
            raise InputError("--config", f"{' | '.join(PRESETS)} or a TOML file", config)
        values = parse(_read(path, f"--config {config}"), path.name, base)
        origin, folder = path.name, path.parent
    preset = values["radar"]["preset"]
    from validation.radar.config import PRESETS as RADAR_PRESETS

    if preset in RADAR_PRESETS:
        radar_path = preset
    else:
        p = Path(preset) if Path(preset).is_absolute() else folder / preset
        if not p.is_file():
            raise InputError(f"{origin} [radar].preset",
                             f"one of {', '.join(RADAR_PRESETS)} or a radar TOML file", preset)
        radar_path = str(p)
    cfg = DriveConfig(values, origin, radar_path)
    check_consistency(cfg)
    return cfg

"""Rain on the drive-by (issue 24, item 7): rain periods, water films on the reflectors, the
wet radome of the car's own radar, and the wet reflector's pattern.

**Scenario** (``[weather]`` of the drive-by TOML; ``cornercal driveby --rain …`` overrides):

- ``rain``: when it rains, in seconds since the start of the drive (the drive file's ``time``):
  ``"none"`` (the default: a dry drive, bit-for-bit the drive without weather), ``"all"`` (the
  whole drive), or periods ``"START:END[,START:END…]"``, each bound a time with its unit in a
  file (``"0 s:60 s, 2 min:3 min"``; a TOML list of such strings is read the same) and bare
  seconds allowed on the command line (``--rain 0:60,120:180``). A frame at time t is in
  rain period p when START_p ≤ t < END_p. Periods must be ordered, must not overlap, and each
  must overlap the drive.
- ``film_median`` [length] and ``film_sigma_ln`` (the standard deviation of ln h): the water film
  on a reflector is lognormal, h = film_median · e^{film_sigma_ln · Z}; **each reflector draws its
  own film for each rain period** (seeded, :func:`draw_films`) and keeps it for the whole period.
  The draws are clipped at the film table's top, :func:`film_table_top_m` (film_median
  e^{4 film_sigma_ln}, at most :data:`FILM_TABLE_MAX_M`): a probability of 3·10⁻⁵ per draw.
  Defaults 60 µm and 0.5: light rain (a film of tens of µm on a vertical plate; the issue's
  table gives 0.44 dB per normal bounce at 100 µm), not a downpour.
- ``temperature_c``: the water's temperature (°C) for the permittivity (Liebe, Hufford & Manabe
  1991, :mod:`geometry.materials`), default 20 °C as in the issue's table.
- ``radome_loss_db``: L_rad, the two-way loss of the wet radome on the car's own radar while it
  rains (dB, ≥ 0), seed eq. (2.12) (L_sys = L_rad). The thesis takes L_rad = 20 dB, the worst
  case of a thick water film on the radome after Chen 2016 (seed ref. [11], §2 "Specifications
  Recommendation ITU-R, M.2057-0"); by the slab formula
  (:func:`validation.laws.coating_optics.slab_reflection_transmission`, water LHM91 at 20 °C,
  76.5 GHz, normal incidence) that is a continuous film of ≈ 170 µm. Scaled to light rain the
  default is **3 dB**: the two-way transmission loss of a ≈ 15 µm film by the same formula
  (10 µm: 2.1 dB, 20 µm: 4.0 dB) — an assumption for light rain on a radome at speed, not a
  value from the thesis.

**The wet pattern.** The loss of a wet trihedral depends on the aspect (each bounce has its own
incidence angle and TE/TM mix) and on the film, so a film is not one number: for every
manufactured reflector the solver's pattern is solved again with the plates coated by water of
thickness h_k (:func:`validation.driveby.reflectors.solve_wet_pattern`, ``coat_all`` and
``solve_method``: beams, exact on flat plates) on the same (θ, φ) grid, for a table of
thicknesses h_k = 0, Δ, 2Δ, … up to the table's top (:func:`table_thicknesses`, Δ =
:data:`FILM_TABLE_STEP_M` = 25 µm). :class:`WetTable` gives the loss in dB at any (θ, φ,
polarization) as the dB ratio of the interpolated co-polar powers at every node, then a cubic
spline over h (not-a-knot) at the sample's own film: ≤ 0.002 dB off a direct coated solve
between nodes at 25 µm steps up to 500 µm (measured at three directions; the driveby suite checks
it against 0.02 dB). The tables are cached like the dry patterns.

**What the radar knows of the weather** (for :mod:`validation.driveby.health`'s weather-aware
estimators): which frames are in rain (a rain sensor, the wipers), L_rad, and the film
distribution; not the film each reflector carries. :func:`expected_wet_factor` is
E_h[W(h; θ, φ)] at the nominal reflector's aspect, W = σ_wet/σ_dry (Gauss–Hermite over ln h).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from geometry.errors import InputError

#: The defaults of ``[weather]`` (raw TOML values: the preset file has no ``[weather]`` table).
DEFAULTS = {"rain": "none", "film_median": "60 um", "film_sigma_ln": 0.5,
            "temperature_c": 20.0, "radome_loss_db": 3.0}
#: Thickness step of the film table (m): cubic spline in dB over h, ≤ 0.002 dB between nodes.
FILM_TABLE_STEP_M = 25e-6
#: Largest film of the table (m): beyond ~1 mm the film is an absorbing layer whose loss no
#: longer changes the picture (and the table would grow).
FILM_TABLE_MAX_M = 2e-3
#: The table reaches film_median · e^{FILM_TAIL_SIGMAS σ}: P(h above) = 3.2e-5.
FILM_TAIL_SIGMAS = 4.0
#: Gauss–Hermite nodes of the expectation over the film distribution.
N_FILM_QUADRATURE = 32
#: Where the default L_rad comes from (provenance and reports).
RADOME_SOURCE = ("L_rad: seed eq. (2.12), 20 dB worst case after Chen 2016 [11] (≈170 µm water "
                 "film by the slab formula); default 3 dB = light rain, the two-way loss of a "
                 "≈15 µm film at 76.5 GHz by the same formula (an assumption, not the thesis's)")

_TIME_UNITS = {"s": 1.0, "min": 60.0, "h": 3600.0}
_BOUND = re.compile(r"^\s*([+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([a-z]*)\s*$")
PERIODS_FORM = ('"none", "all", or START:END[,START:END…] in seconds since the start of the '
                'drive (0 <= START < END, ordered, not overlapping)')


def _bound(text: str, parameter: str, bare_seconds: bool, whole: str) -> float:
    m = _BOUND.match(text)
    unit_text = "bare seconds or a unit s, min, h" if bare_seconds else \
        "each bound with its unit s, min or h, e.g. \"0 s:60 s\""
    if not m:
        raise InputError(parameter, f"{PERIODS_FORM}; {unit_text}", whole)
    num, unit = m.groups()
    if not unit:
        if not bare_seconds:
            raise InputError(parameter, f"{PERIODS_FORM}; {unit_text}", whole)
        unit = "s"
    if unit not in _TIME_UNITS:
        raise InputError(parameter, f"{PERIODS_FORM}; {unit_text}", whole)
    v = float(num) * _TIME_UNITS[unit]
    if not math.isfinite(v):
        raise InputError(parameter, PERIODS_FORM, whole)
    return v


def parse_periods(raw, parameter: str, bare_seconds: bool = False
                  ) -> tuple[tuple[float, float], ...]:
    """Rain periods ``((start_s, end_s), …)`` from ``"none"``, ``"all"`` (one period, end
    ∞) or ``"START:END[,…]"`` (a TOML list of such strings also); ``()`` is a dry drive.

    Every refusal is one :class:`InputError` naming ``parameter``."""
    if isinstance(raw, list | tuple):
        if not all(isinstance(x, str) for x in raw):
            raise InputError(parameter, PERIODS_FORM, raw)
        if not raw:
            return ()
        text = ",".join(raw)
    elif isinstance(raw, str):
        text = raw
    else:
        raise InputError(parameter, PERIODS_FORM, raw)
    whole = text.strip()
    if whole.lower() == "none":
        return ()
    if whole.lower() == "all":
        return ((0.0, math.inf),)
    if not whole:
        raise InputError(parameter, PERIODS_FORM, repr(text))
    out = []
    for part in whole.split(","):
        a, colon, b = part.partition(":")
        if not colon or ":" in b:
            raise InputError(parameter, PERIODS_FORM, whole)
        start = _bound(a, parameter, bare_seconds, whole)
        end = _bound(b, parameter, bare_seconds, whole)
        if not (0.0 <= start < end):
            raise InputError(parameter, f"{PERIODS_FORM}: {part.strip()} has START >= END",
                             whole)
        if out and start < out[-1][1]:
            raise InputError(parameter, f"{PERIODS_FORM}: {part.strip()} starts before the "
                                        "period before it ends", whole)
        out.append((start, end))
    return tuple(out)


def format_periods(periods) -> str:
    """The spec of ``periods`` in bare seconds (``--rain``'s syntax): ``"none"``, ``"all"``,
    ``"0:60,120:180"``."""
    if not periods:
        return "none"
    if len(periods) == 1 and periods[0][0] == 0.0 and math.isinf(periods[0][1]):
        return "all"
    return ",".join(f"{a:g}:{b:g}" for a, b in periods)


def check_periods(periods, time_s, parameter: str) -> None:
    """Each period must overlap the drive's frames (else it is surely a typo)."""
    if not len(time_s):
        return
    t0, t1 = float(time_s[0]), float(time_s[-1])
    for a, b in periods:
        if a > t1 or b <= t0:
            raise InputError(parameter, f"rain periods overlapping the drive, {t0:g} … {t1:g} s",
                             f"{a:g}:{b:g}")


def frame_periods(time_s, periods) -> np.ndarray:
    """Per frame: the rain period it lies in (START ≤ t < END), −1 when dry."""
    t = np.asarray(time_s, float)
    out = np.full(t.shape, -1, np.int32)
    for p, (a, b) in enumerate(periods):
        out[(t >= a) & (t < b)] = p
    return out


def is_rainy(weather: dict) -> bool:
    return bool(weather.get("rain"))


def film_table_top_m(weather: dict) -> float:
    """The table's (and the draws') largest film (m)."""
    return float(min(FILM_TABLE_MAX_M, weather["film_median"]
                     * math.exp(FILM_TAIL_SIGMAS * weather["film_sigma_ln"])))


def table_thicknesses(weather: dict) -> np.ndarray:
    """h_k = 0, Δ, 2Δ, … ≥ the table's top (at least 5 nodes, Δ ≤ 25 µm)."""
    top = film_table_top_m(weather)
    n = max(4, int(math.ceil(top / FILM_TABLE_STEP_M - 1e-9)))
    return np.arange(n + 1) * (top / n)


def draw_films(rng: np.random.Generator, n_reflectors: int, n_periods: int, weather: dict
               ) -> np.ndarray:
    """(n_reflectors, n_periods) films (m): lognormal, clipped at :func:`film_table_top_m`."""
    z = rng.standard_normal((n_reflectors, n_periods))
    h = weather["film_median"] * np.exp(weather["film_sigma_ln"] * z)
    return np.minimum(h, film_table_top_m(weather))


def film_quadrature(weather: dict, n: int = N_FILM_QUADRATURE) -> tuple[np.ndarray, np.ndarray]:
    """(films m, weights) of E_h[f(h)] over the clipped lognormal (Gauss–Hermite in ln h)."""
    if weather["film_sigma_ln"] == 0.0:
        return np.array([min(weather["film_median"], film_table_top_m(weather))]), np.ones(1)
    x, w = np.polynomial.hermite.hermgauss(n)
    h = weather["film_median"] * np.exp(weather["film_sigma_ln"] * math.sqrt(2.0) * x)
    return np.minimum(h, film_table_top_m(weather)), w / math.sqrt(math.pi)


def _co_power(pattern, theta, phi, a) -> np.ndarray:
    s = pattern(np.clip(theta, pattern.theta_rad[0], pattern.theta_rad[-1]),
                np.clip(phi, pattern.phi_rad[0], pattern.phi_rad[-1]))
    return np.abs(np.einsum("ni,nij,nj->n", a, s, a)) ** 2


@dataclass
class WetTable:
    """One reflector's patterns at the film thicknesses ``thickness_m`` (node 0: the dry
    pattern, h = 0), on one (θ, φ) grid: the loss in dB at any direction and film."""

    thickness_m: np.ndarray
    patterns: list
    solve_seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    def node_loss_db(self, theta, phi, a) -> np.ndarray:
        """(K, n): 10 log10(σ_dry/σ_k) at each node k for the co-polar channel ``a`` (n, 3)."""
        p = np.array([_co_power(pat, theta, phi, a) for pat in self.patterns])
        with np.errstate(divide="ignore", invalid="ignore"):
            db = 10.0 * np.log10(p[0] / p)
        return np.where(np.isfinite(db), db, 0.0)

    def _coefficients(self, node_db) -> np.ndarray:
        """(4, K − 1, n) cubic-spline (not-a-knot) coefficients over h of every sample."""
        from scipy.interpolate import CubicSpline

        return CubicSpline(self.thickness_m, node_db, axis=0).c

    def _evaluate(self, c, film_m) -> np.ndarray:
        h = np.clip(np.asarray(film_m, float), self.thickness_m[0], self.thickness_m[-1])
        k = np.clip(np.searchsorted(self.thickness_m, h, side="right") - 1, 0,
                    self.thickness_m.size - 2)
        dx = h - self.thickness_m[k]
        cols = np.arange(h.size)
        return ((c[0, k, cols] * dx + c[1, k, cols]) * dx + c[2, k, cols]) * dx + c[3, k, cols]

    def loss_db(self, film_m, theta, phi, a) -> np.ndarray:
        """(n,) loss in dB at each sample's own film ``film_m`` (n,): cubic spline over h
        (films clipped to the table)."""
        if np.shape(theta)[0] == 0:
            return np.zeros(0)
        return self._evaluate(self._coefficients(self.node_loss_db(theta, phi, a)), film_m)

    def factor(self, film_m, theta, phi, a) -> np.ndarray:
        """W = σ_wet/σ_dry (linear) at each sample's film."""
        return 10.0 ** (-self.loss_db(film_m, theta, phi, a) / 10.0)

    def expected_factor(self, theta, phi, a, weather: dict) -> np.ndarray:
        """E_h[W(h; θ, φ)] over the film distribution at each sample's direction (n,)."""
        n = np.shape(theta)[0]
        if n == 0:
            return np.zeros(0)
        hq, wq = film_quadrature(weather)
        c = self._coefficients(self.node_loss_db(theta, phi, a))
        out = np.zeros(n)
        for h, w in zip(hq, wq, strict=True):
            out += w * 10.0 ** (-self._evaluate(c, np.full(n, h)) / 10.0)
        return out


@dataclass
class Rain:
    """The weather of one drive, per sample unless stated (SI, linear factors)."""

    periods: tuple
    frame_period: np.ndarray  # per frame: rain period, −1 dry
    films_m: np.ndarray  # (n_reflectors, n_periods)
    sample_rain: np.ndarray  # bool
    film_m: np.ndarray  # the sample's film (0 when dry)
    wet: np.ndarray  # W = σ_wet/σ_dry, 1 when dry
    radome: np.ndarray  # 10^(−L_rad/10) in rain, 1 when dry
    wet_expected: np.ndarray  # E_h[W] at the nominal aspect in rain, 1 when dry
    seed: int
    weather: dict
    tables: list = field(default_factory=list)  # the road pool's WetTables
    nominal_table: object = None
    calibration_tables: list = field(default_factory=list)

    @property
    def factor(self) -> np.ndarray:
        """What rain multiplies the true SNR by: W × 10^(−L_rad/10)."""
        return self.wet * self.radome


def frame_runs(mask) -> list[list[int]]:
    """``[[first, last], …]``: the runs of consecutive True frames (inclusive indices)."""
    m = np.asarray(mask, bool).astype(np.int8)
    d = np.diff(np.concatenate([[0], m, [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    return [[int(a), int(b)] for a, b in zip(starts, ends, strict=True)]


def summary(ds) -> dict:
    """The weather of a drive Dataset for the command's record: rain frames and the truth of
    the losses (empty for a dry drive)."""
    if "rain" not in ds:
        return {}
    rain = ds["rain"].values.astype(bool)
    films = ds["film_draws"].values
    wet = ds["film_thickness"].values > 0
    w_db = -10.0 * np.log10(ds["wet_loss"].values[wet]) if wet.any() else np.zeros(0)

    def stat(x, f):
        return float(f(x)) if x.size else None

    return {
        "rain": ds.attrs["rain"],
        "rain_frames": int(rain.sum()),
        "rain_frame_ranges": frame_runs(rain),
        "rain_sightings": int(wet.sum()),
        "film_median_um": float(f"{float(ds.attrs['film_median_m']) * 1e6:.9g}"),
        "film_sigma_ln": float(ds.attrs["film_sigma_ln"]),
        "film_um_drawn": {k: stat(films * 1e6, f) for k, f in
                          (("min", np.min), ("median", np.median), ("max", np.max))},
        "wet_loss_db_true": {"mean": stat(w_db, np.mean), "min": stat(w_db, np.min),
                             "max": stat(w_db, np.max)},
        "radome_loss_db": float(ds.attrs["radome_loss_db"]),
        "radome_loss_source": ds.attrs["radome_loss_source"],
    }

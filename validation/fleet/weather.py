"""Weather of the fleet simulation: rain days and hours, wet reflectors, wet radomes.

**Rain schedule** (:func:`rain_schedule`, the setup stream): ``rain_days`` distinct days drawn
uniformly without replacement; on each a shower of :data:`SHOWER_HOURS` (2 … 6, uniform) whole
hours starting at an hour uniform in 6 … 18 (clipped to the day), each rain hour with an
intensity u ~ U(0, 1).

**Wet radome** (every car, the same rain hour): a loss of ``1 + 2 u`` dB two-way
(:data:`RADOME_LOSS_DB`: 1 … 3 dB at light rain, the thesis's L_rad order), common to all cars.

**Water film on the reflector** (every reflector, its own draw each rain hour, from the day's
stream): film thickness lognormal, median ``40 + 60 u`` µm (:data:`FILM_MEDIAN_UM`), log-sd
:data:`FILM_LOG_SD`, capped at :data:`FILM_MAX_UM`. The loss of a film of thickness d on metal
(a lossy layer on PEC, transmission line: Z_in = j z₁ tan(k₀ k_z d), Γ = (Z_in − z₀)/(Z_in + z₀),
TE z = 1/cos θ, 1/k_z; TM z = cos θ, k_z/ε, k_z = √(ε − sin² θ)), with the permittivity of
liquid water from the Liebe–Hufford–Manabe 1991 double-Debye model (20 °C: ε = 8.81 − j15.90 at
77 GHz). It reproduces the table of issue 24 (100 µm: 0.44 dB at normal incidence, 0.31 / 0.69 dB
TE / TM at 45°; 200 µm: 3.47 dB, 2.44 / 4.60 dB; ``tests/test_fleet_simulate.py``). A trihedral
near boresight bounces three times at 54.74° from each plate's normal (cos θ = 1/√3): the loss is
three times the per-bounce loss of the mean of the TE and TM powers (the polarization splits
differently on each plate; the mean is the documented approximation). The materials work of
issue 24 is used where it is present (``geometry.materials`` "water",
``validation.laws.coating_optics.water_film_loss_db``); this module's own transmission line is
the fallback, and the two agree (``tests/test_fleet_simulate.py``).

``true_w_db`` (per hour bin) is the common part the model's w(t) can explain: the radome loss
plus the mean film loss over the reflectors that hour; ``true_film_db`` keeps every
reflector's own film loss (its deviation from the mean is what no common term absorbs).
"""

from __future__ import annotations

import math

import numpy as np

#: Radome loss (dB, positive = loss) at intensity 0 and 1.
RADOME_LOSS_DB = (1.0, 3.0)
#: Median film thickness (µm) at intensity 0 and 1, log-sd of the thickness, cap (µm).
FILM_MEDIAN_UM = (40.0, 100.0)
FILM_LOG_SD = 0.2
FILM_MAX_UM = 250.0
#: Shower length (hours, inclusive range) and start hour range.
SHOWER_HOURS = (2, 6)
SHOWER_START_H = (6, 18)
#: Incidence angle of each of a trihedral's three bounces at boresight (rad from the normal).
TRIHEDRAL_BOUNCE_RAD = math.acos(1.0 / math.sqrt(3.0))
C0 = 299_792_458.0


def water_permittivity(freq_hz: float, temperature_c: float = 20.0) -> complex:
    """ε' − jε'' of liquid water: :mod:`geometry.materials` ("water", the same LHM 1991 model)
    when present, else Liebe–Hufford–Manabe 1991 here (double Debye; Int. J. Infrared
    Millim. Waves 12(7), 659–675)."""
    try:
        from geometry.materials import get_material

        eps = complex(get_material("water").evaluate([freq_hz], temperature_c)[0][0])
        return complex(eps.real, -abs(eps.imag))
    except ImportError:
        pass
    f = freq_hz / 1e9
    th = 300.0 / (temperature_c + 273.15) - 1.0
    e0 = 77.66 + 103.3 * th
    e1 = 0.0671 * e0
    e2 = 3.52
    g1 = 20.20 - 146.0 * th + 316.0 * th**2
    g2 = 39.8 * g1
    eps = e0 - f * ((e0 - e1) / (f + 1j * g1) + (e1 - e2) / (f + 1j * g2))
    return complex(eps.real, -abs(eps.imag))


def film_gamma(thickness_m, incidence_rad: float, eps: complex, freq_hz: float, pol: str):
    """Reflection coefficient of a lossy film of ``thickness_m`` (array) on metal."""
    k0 = 2.0 * math.pi * freq_hz / C0
    s2 = math.sin(incidence_rad) ** 2
    kz = np.sqrt(complex(eps) - s2)
    if pol == "TE":
        z0, z1 = 1.0 / math.cos(incidence_rad), 1.0 / kz
    else:
        z0, z1 = math.cos(incidence_rad), kz / eps
    zin = 1j * z1 * np.tan(k0 * kz * np.asarray(thickness_m, float))
    return (zin - z0) / (zin + z0)


def bounce_loss_db(thickness_m, incidence_rad: float, freq_hz: float = 77e9,
                   temperature_c: float = 20.0, pol: str | None = None):
    """Loss (dB, positive) of one bounce: TE, TM, or (None) the mean of the TE and TM powers."""
    eps = water_permittivity(freq_hz, temperature_c)
    if pol is not None:
        return -20.0 * np.log10(np.abs(film_gamma(thickness_m, incidence_rad, eps, freq_hz, pol)))
    p = 0.5 * (np.abs(film_gamma(thickness_m, incidence_rad, eps, freq_hz, "TE")) ** 2
               + np.abs(film_gamma(thickness_m, incidence_rad, eps, freq_hz, "TM")) ** 2)
    return -10.0 * np.log10(p)


class FilmLoss:
    """The trihedral's film loss (dB, positive) as a function of thickness: tabulated once on a
    fine grid (0 … :data:`FILM_MAX_UM`, 0.5 µm) and interpolated linearly (fast per pass).

    The per-bounce TE and TM losses come from :func:`validation.laws.coating_optics.
    water_film_loss_db` (issue 24's layer optics, Born & Wolf's characteristic matrix) when
    present, else from :func:`bounce_loss_db` here (the same transmission line); ``source``
    says which."""

    def __init__(self, freq_hz: float = 77e9, temperature_c: float = 20.0):
        self.grid_um = np.arange(0.0, FILM_MAX_UM + 0.25, 0.5)
        try:
            from validation.laws.coating_optics import water_film_loss_db

            te, tm = (np.array(v, float) for v in zip(*(
                water_film_loss_db(d * 1e-6, freq_hz, temperature_c, TRIHEDRAL_BOUNCE_RAD)
                for d in self.grid_um), strict=True))
            p = 0.5 * (10.0 ** (-te.ravel() / 10.0) + 10.0 ** (-tm.ravel() / 10.0))
            self.loss_db = -3.0 * 10.0 * np.log10(p)
            self.source = "validation.laws.coating_optics.water_film_loss_db"
        except ImportError:
            self.loss_db = 3.0 * bounce_loss_db(self.grid_um * 1e-6, TRIHEDRAL_BOUNCE_RAD,
                                                freq_hz, temperature_c)
            self.source = "validation.fleet.weather.bounce_loss_db"

    def __call__(self, thickness_um):
        return np.interp(np.asarray(thickness_um, float), self.grid_um, self.loss_db)


def rain_schedule(rng: np.random.Generator, n_days: int, rain_days: int) -> dict[int, dict]:
    """{day: {"hours": [h...], "intensity": [u...]}} for ``rain_days`` distinct days."""
    days = np.sort(rng.choice(n_days, size=int(rain_days), replace=False)) if rain_days else []
    out = {}
    for d in days:
        n = int(rng.integers(SHOWER_HOURS[0], SHOWER_HOURS[1] + 1))
        start = int(rng.integers(SHOWER_START_H[0], SHOWER_START_H[1] + 1))
        hours = [h for h in range(start, start + n) if h < 24]
        out[int(d)] = {"hours": hours,
                       "intensity": [float(v) for v in rng.uniform(0.0, 1.0, len(hours))]}
    return out


def radome_loss_db(intensity) -> np.ndarray:
    lo, hi = RADOME_LOSS_DB
    return lo + (hi - lo) * np.asarray(intensity, float)


def draw_films_um(rng: np.random.Generator, intensity, n_reflectors: int) -> np.ndarray:
    """Film thickness (µm) of every reflector in each rain hour: (hours, reflectors)."""
    u = np.asarray(intensity, float)
    med = FILM_MEDIAN_UM[0] + (FILM_MEDIAN_UM[1] - FILM_MEDIAN_UM[0]) * u
    z = rng.standard_normal((u.size, int(n_reflectors)))
    return np.minimum(med[:, None] * np.exp(FILM_LOG_SD * z), FILM_MAX_UM)

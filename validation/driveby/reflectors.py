"""Reflector realizations, their solver patterns over the drive's angular window, interpolation.

**Realizations.** Every installed reflector is one seeded draw, fixed for the whole simulation
(every car passes the same reflector): a manufactured reflector (legs, dihedral errors) and an
installation pose (Δθ, Δφ, roll). Solving a pattern per installed reflector would cost one
solver run per 66 m of road, so the manufacturing draws form a pool of ``n_patterns`` distinct
reflectors (each solved once) and installed reflector i is pool member i mod n_patterns with its
own installation pose (the pose only rotates the line of sight, no new solve). With no more
reflectors than ``n_patterns`` every reflector is its own manufacturing draw.

Manufacturing spreads: normal (``sigma_dihedral``, ``sigma_leg``) or, with a tolerance class,
uniform within the ISO 2768-1 general tolerances (:data:`ISO2768_ANGULAR_DEG`,
:data:`ISO2768_LINEAR_MM`): a part anywhere inside its tolerance is accepted. The angular
tolerance is looked up by the reflector's leg (the shorter side of the angle), the linear one
by the leg as the nominal size.

**Patterns.** :func:`solve_pattern` calls :func:`rcs_solver.solve` on a regular (θ, φ) grid in
the reflector's own frame covering every line of sight the drive produces (plus margins for the
installation spreads) and keeps the full complex scattering matrix S[rx, tx]. :class:`Pattern`
interpolates the real and imaginary parts of the four channels with bicubic splines
(``scipy.interpolate.RectBivariateSpline``); :func:`interpolation_error` measures the error
against direct solves at random off-grid directions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import RectBivariateSpline

#: ISO 2768-1:1989 Table 3, general tolerances of angles, by the length of the shorter leg (mm):
#: upper bound of the range -> (f, m, c, v) in degrees (f and m share the same values).
ISO2768_ANGULAR_DEG = (
    (10.0, (1.0, 1.0, 1.5, 3.0)),
    (50.0, (0.5, 0.5, 1.0, 2.0)),
    (120.0, (20 / 60, 20 / 60, 0.5, 1.0)),
    (400.0, (10 / 60, 10 / 60, 15 / 60, 0.5)),
    (math.inf, (5 / 60, 5 / 60, 10 / 60, 20 / 60)),
)
#: ISO 2768-1:1989 Table 1, linear dimensions: upper bound of the nominal size range (mm) ->
#: (f, m, c, v) permissible deviations in mm (v undefined below 3 mm: the c value is used).
ISO2768_LINEAR_MM = (
    (3.0, (0.05, 0.1, 0.2, 0.2)),
    (6.0, (0.05, 0.1, 0.3, 0.5)),
    (30.0, (0.1, 0.2, 0.5, 1.0)),
    (120.0, (0.15, 0.3, 0.8, 1.5)),
    (400.0, (0.2, 0.5, 1.2, 2.5)),
    (1000.0, (0.3, 0.8, 2.0, 4.0)),
    (2000.0, (0.5, 1.2, 3.0, 6.0)),
)
CLASSES = ("f", "m", "c", "v")

#: Speed of light (m/s), for the wavelength of the auto ray density.
C0_M_PER_S = 299_792_458.0
#: The auto ray density's reference case: l = 0.1 m at 10 rays/λ and 77 GHz, where the solver's
#: ray-grid noise was measured (±0.3 % of σ, docs/validation.md §1) and the non_orth suite's
#: tolerance on a loss (6e-3) was set.
AUTO_REFERENCE = {"leg_m": 0.1, "rays_per_wavelength": 10.0, "freq_hz": 77e9}
#: Ray spacing over leg of the reference: λ(77 GHz) / (10 × 0.1 m) = 1/256.8.
AUTO_SPACING_OVER_LEG = C0_M_PER_S / AUTO_REFERENCE["freq_hz"] / (
    AUTO_REFERENCE["rays_per_wavelength"] * AUTO_REFERENCE["leg_m"])
#: Bounds of the auto density (rays per λ): never finer than the project's default 10, never
#: coarser than 2.5 (a tube of at most 0.4 λ: a guard, below which the Δ/l argument is not
#: checked).
AUTO_RAYS_PER_WAVELENGTH_MIN = 2.5
AUTO_RAYS_PER_WAVELENGTH_MAX = 10.0


def auto_rays_per_wavelength(leg_m: float, freq_hz: float) -> float:
    """Solver ray density (rays per λ) whose spacing scales with the leg: Δ = l / 256.8.

    The solver's tube integral is exact for the linear phase across a tube's footprint on a flat
    plate (:mod:`rcs_solver.radiation`), so on flat-plate reflectors its ray-grid error comes
    from the tubes that plate edges cut: ~ perimeter × Δ over the aperture area, a relative
    error ∝ Δ/l. Keeping Δ/l at the reference's (l = 0.1 m, 10 rays/λ, 77 GHz:
    :data:`AUTO_SPACING_OVER_LEG`) keeps its relative error at every leg, while the rays per
    direction stay ∝ (l/Δ)² = constant — a pattern on the λ/(4l) grid then costs ∝ l² (its
    directions) instead of ∝ l⁴. Clamped to [:data:`AUTO_RAYS_PER_WAVELENGTH_MIN`,
    :data:`AUTO_RAYS_PER_WAVELENGTH_MAX`]: 10 rays/λ at l ≤ 0.1 m (finer Δ/l is not bought),
    2.5 at l ≥ 0.4 m (there Δ/l is below the reference's). 77 GHz: 10 at 0.1 m, 5.0 at 0.2 m,
    3.33 at 0.3 m.
    """
    wavelength_m = C0_M_PER_S / float(freq_hz)
    rpw = wavelength_m / (AUTO_SPACING_OVER_LEG * float(leg_m))
    return float(min(AUTO_RAYS_PER_WAVELENGTH_MAX, max(AUTO_RAYS_PER_WAVELENGTH_MIN, rpw)))


def rays_per_wavelength_for(refl: dict, freq_hz: float) -> tuple[float, str]:
    """(rays per λ, how it was chosen) for a ``[reflectors]`` table (``None`` = auto)."""
    given = refl["rays_per_wavelength"]
    if given is not None:
        return float(given), "configured"
    rpw = auto_rays_per_wavelength(refl["leg"], freq_hz)
    raw = C0_M_PER_S / freq_hz / (AUTO_SPACING_OVER_LEG * refl["leg"])
    bound = ("" if math.isclose(raw, rpw, rel_tol=1e-12) else
             f", clamped to {AUTO_RAYS_PER_WAVELENGTH_MIN:g} … {AUTO_RAYS_PER_WAVELENGTH_MAX:g}")
    return rpw, (f"auto: ray spacing = leg / {1 / AUTO_SPACING_OVER_LEG:.2f} (the spacing/leg "
                 f"of l = 0.1 m at 10 rays/λ, 77 GHz) = {raw:.3f} rays/λ{bound}")


def iso2768_tolerances(leg_m: float, tolerance_class: str) -> tuple[float, float]:
    """(± angular tolerance in rad, ± linear tolerance in m) for a leg of ``leg_m``."""
    j = CLASSES.index(tolerance_class)
    mm = leg_m * 1e3
    ang = next(vals[j] for upper, vals in ISO2768_ANGULAR_DEG if mm <= upper)
    lin = next((vals[j] for upper, vals in ISO2768_LINEAR_MM if mm <= upper),
               ISO2768_LINEAR_MM[-1][1][j])
    return math.radians(ang), lin * 1e-3


@dataclass(frozen=True)
class Manufactured:
    """One manufactured reflector (SI). ``coating``: its finish as a coating spec
    (:func:`geometry.materials.parse_coating`, e.g. ``powder:80um``; "" = bare metal) on every
    plate, evaluated at 20 °C (paints, powder and plastics are constant over the automotive
    range): the reflector's own pattern carries it, wet or dry (issue 24)."""

    legs_m: tuple[float, float, float]
    dihedral_errors_rad: tuple[float, float, float]
    coating: str = ""


def draw_manufactured(rng: np.random.Generator, n: int, refl: dict) -> list[Manufactured]:
    """``n`` manufacturing draws from the ``[reflectors]`` spreads or tolerance class."""
    leg = refl["leg"]
    if refl["tolerance_class"] != "none":
        ang, lin = iso2768_tolerances(leg, refl["tolerance_class"])
        dih = rng.uniform(-ang, ang, size=(n, 3))
        legs = leg + rng.uniform(-lin, lin, size=(n, 3))
    else:
        dih = rng.normal(0.0, refl["sigma_dihedral"], size=(n, 3))
        legs = leg + rng.normal(0.0, refl["sigma_leg"], size=(n, 3))
    return [Manufactured(tuple(map(float, legs[i])), tuple(map(float, dih[i])),
                         str(refl.get("coating", "")))
            for i in range(n)]


def draw_poses(rng: np.random.Generator, n: int, refl: dict) -> np.ndarray:
    """(n, 3) installation poses (Δθ, Δφ, roll) in rad, normal with the configured spreads."""
    sig = np.array([refl["sigma_pose_elevation"], refl["sigma_pose_azimuth"],
                    refl["sigma_roll"]])
    return rng.normal(0.0, 1.0, size=(n, 3)) * sig


class Pattern:
    """S[rx, tx](θ, φ) of one reflector on a regular grid, bicubic interpolation (SI, m)."""

    def __init__(self, theta_rad: np.ndarray, phi_rad: np.ndarray, s: np.ndarray,
                 solve_seconds: float = 0.0):
        self.theta_rad, self.phi_rad = np.asarray(theta_rad), np.asarray(phi_rad)
        self.s = np.asarray(s, complex)  # (n_theta, n_phi, 2, 2)
        self.solve_seconds = solve_seconds
        kx = min(3, self.theta_rad.size - 1)
        ky = min(3, self.phi_rad.size - 1)
        th, ph = self.theta_rad, self.phi_rad
        self._splines = [[(RectBivariateSpline(th, ph, self.s[:, :, i, j].real, kx=kx, ky=ky),
                           RectBivariateSpline(th, ph, self.s[:, :, i, j].imag, kx=kx, ky=ky))
                          for j in range(2)] for i in range(2)]

    def covers(self, theta_rad, phi_rad) -> bool:
        """True when every (θ, φ) lies inside the grid."""
        return bool(np.all((theta_rad >= self.theta_rad[0]) & (theta_rad <= self.theta_rad[-1])
                           & (phi_rad >= self.phi_rad[0]) & (phi_rad <= self.phi_rad[-1])))

    def __call__(self, theta_rad, phi_rad) -> np.ndarray:
        """Interpolated S (n, 2, 2) at the points (θ_k, φ_k)."""
        th, ph = np.asarray(theta_rad, float), np.asarray(phi_rad, float)
        out = np.empty(th.shape + (2, 2), complex)
        for i in range(2):
            for j in range(2):
                re, im = self._splines[i][j]
                out[..., i, j] = re.ev(th, ph) + 1j * im.ev(th, ph)
        return out


def window_grid(theta_lo, theta_hi, phi_lo, phi_hi, step_rad):
    """Regular grids (at least 4 points each) covering [lo, hi] with spacing <= ``step_rad``."""
    def axis(lo, hi):
        n = max(4, int(math.ceil((hi - lo) / step_rad)) + 1)
        return np.linspace(lo, hi, n)
    return axis(theta_lo, theta_hi), axis(phi_lo, phi_hi)


def _mesh(m: Manufactured):
    from geometry import build_mesh
    from geometry.targets import Trihedral

    return build_mesh(Trihedral(legs_m=m.legs_m, dihedral_errors_rad=m.dihedral_errors_rad))


#: The temperature (°C) a reflector's finish is evaluated at (:class:`Manufactured`).
FINISH_TEMPERATURE_C = 20.0


def finish_coating(m: Manufactured, mesh, water_m: float = 0.0, temperature_c: float = 20.0):
    """The :class:`geometry.coating.Coating` of ``m``'s mesh: a water film of ``water_m`` (m)
    at ``temperature_c`` over its finish (the film on the air side), or None when both are
    absent."""
    from geometry.coating import coat_all
    from geometry.materials import Layer, format_coating, parse_coating

    layers = ((Layer("water", float(water_m)),) if water_m > 0 else ()) + \
        (parse_coating(m.coating) if m.coating else ())
    if not layers:
        return None
    return coat_all(mesh.faces, layers, temperature_c if water_m > 0 else FINISH_TEMPERATURE_C,
                    spec=format_coating(layers))


def pattern_engine(refl: dict) -> str:
    """The engine of the patterns ("beams" or "rays"): ``[reflectors].method``, where auto
    means beams (every manufactured reflector is a trihedral of three flat plates)."""
    method = refl.get("method", "auto")
    return "rays" if method == "rays" else "beams"


def solve_pattern(m: Manufactured, freq_hz: float, theta_rad, phi_rad,
                  rays_per_wavelength: float, method: str = "rays") -> Pattern:
    """Solve S over the grid ``theta_rad × phi_rad`` (own frame, installation pose 0) with the
    engine ``method`` (``rays_per_wavelength``: the rays' density; beams have none)."""
    from rcs_solver.api import solve_method
    from rcs_solver.dataset import total_amplitude

    mesh = _mesh(m)
    sol = solve_method(mesh, freq_hz, theta_rad, phi_rad, method=method,
                       rays_per_wavelength=rays_per_wavelength, coating=finish_coating(m, mesh))
    s = total_amplitude(sol.s_order, sol.orders)[0]              # (theta, phi, rx, tx)
    return Pattern(theta_rad, phi_rad, s, float(sol.attrs["solve_seconds"]))


def solve_wet_pattern(m: Manufactured, freq_hz: float, theta_rad, phi_rad, thickness_m: float,
                      temperature_c: float, rays_per_wavelength: float,
                      method: str = "beams") -> Pattern:
    """:func:`solve_pattern` with every plate under a water film of ``thickness_m`` (m) at
    ``temperature_c`` (°C): :func:`geometry.coating.coat_all` with ``water:THICKNESS``
    (Liebe, Hufford & Manabe 1991) through :func:`rcs_solver.api.solve_method` (issue 24,
    the drive-by's rain: :mod:`validation.driveby.weather`). ``thickness_m = 0``: the dry
    pattern."""
    if thickness_m <= 0.0:
        return solve_pattern(m, freq_hz, theta_rad, phi_rad, rays_per_wavelength, method)
    from rcs_solver.api import solve_method
    from rcs_solver.dataset import total_amplitude

    mesh = _mesh(m)
    coat = finish_coating(m, mesh, float(thickness_m), temperature_c)
    sol = solve_method(mesh, freq_hz, theta_rad, phi_rad, method=method,
                       rays_per_wavelength=rays_per_wavelength, coating=coat)
    s = total_amplitude(sol.s_order, sol.orders)[0]              # (theta, phi, rx, tx)
    return Pattern(theta_rad, phi_rad, s, float(sol.attrs["solve_seconds"]))


def solve_directions(m: Manufactured, freq_hz: float, theta_rad, phi_rad,
                     rays_per_wavelength: float, method: str = "rays") -> np.ndarray:
    """Direct solves of S (n, 2, 2) at scattered directions ``(theta_rad[j], phi_rad[j])``.

    The engine is resolved once. Beams solve the n direction pairs in one call
    (:func:`rcs_solver.beams_batch.solve_beams_pairs`); rays, whose grid is θ × φ, one solver
    call per direction."""
    from rcs_solver.api import resolve_method, solve_method
    from rcs_solver.beams_batch import solve_beams_pairs
    from rcs_solver.dataset import total_amplitude

    mesh = _mesh(m)
    theta = np.atleast_1d(np.asarray(theta_rad, dtype=float))
    phi = np.atleast_1d(np.asarray(phi_rad, dtype=float))
    if len(theta) != len(phi):
        raise ValueError(f"theta_rad and phi_rad need the same length ({len(theta)}, {len(phi)})")
    coat = finish_coating(m, mesh)
    engine, _ = resolve_method(mesh, method, coating=coat)
    if engine == "beams":
        _, s, _ = solve_beams_pairs(np.asarray(mesh.vertices), np.asarray(mesh.faces),
                                    freq_hz, theta, phi, coating=coat)
        return s[:, 0]
    out = []
    for th, ph in zip(theta, phi, strict=True):
        sol = solve_method(mesh, freq_hz, [th], [ph], method="rays",
                           rays_per_wavelength=rays_per_wavelength, coating=coat)
        out.append(total_amplitude(sol.s_order, sol.orders)[0, 0, 0])
    return np.array(out)


def interpolation_error(pattern: Pattern, m: Manufactured, freq_hz: float,
                        rays_per_wavelength: float, rng: np.random.Generator,
                        n_points: int = 8, floor_db: float = -20.0,
                        method: str = "rays") -> dict:
    """Interpolated against directly solved co-polar σ (VV, HH) at random in-window points.

    Returns the max and rms |Δσ| in dB over points whose σ is within ``floor_db`` of the
    window's peak (deeper values are noise-dominated on the road anyway), and the max |ΔS|
    relative to the window's peak |S|.
    """
    th = rng.uniform(pattern.theta_rad[0], pattern.theta_rad[-1], n_points)
    ph = rng.uniform(pattern.phi_rad[0], pattern.phi_rad[-1], n_points)
    direct = solve_directions(m, freq_hz, th, ph, rays_per_wavelength, method)
    interp = pattern(th, ph)
    peak = float(np.max(np.abs(pattern.s[..., [0, 1], [0, 1]])))
    diffs = []
    for c in (0, 1):
        sd, si = np.abs(direct[:, c, c]) ** 2, np.abs(interp[:, c, c]) ** 2
        keep = sd >= peak**2 * 10 ** (floor_db / 10)
        diffs.append(10 * np.log10(si[keep] / sd[keep]))
    d = np.abs(np.concatenate(diffs))
    return {"interp_error_db_max": float(d.max()) if d.size else float("nan"),
            "interp_error_db_rms": float(np.sqrt(np.mean(d**2))) if d.size else float("nan"),
            "interp_error_rel_s_max": float(np.max(np.abs(direct - interp)) / peak),
            "interp_error_points": int(n_points)}

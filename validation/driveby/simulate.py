"""The drive: every radar frame, every reflector in view, vectorised over (frame, reflector).

:func:`prepare` does the deterministic work once per road (geometry, patterns of the reflector
realizations, RCS, propagation factor, SNR); :func:`observe` draws the radar's noise (for one
car, or many independent cars at once); :func:`drive_dataset` writes the result as an xarray
Dataset. :func:`simulate_drive` chains the three (``cornercal driveby``).

**Dataset layout (in memory).** Dimensions ``frame`` (time, car position, Q(t)), ``reflector``
(position, pattern id, installation pose) and ``sample``: one per (frame, reflector) pair in
view, with ``frame_index`` and ``reflector_index`` and the per-pair variables range, θ, φ (line
of sight in the reflector's own frame), σ_true, F⁴, SNR, detected, σ_measured; plus what the
radar knows to
predict (θ, φ and σ of the nominal reflector, the predicted F⁴, the atmospheric transmission and
its SNR per m²). ``sample`` is the sparse (stacked) form of the frame × reflector matrix: a
100 km drive has 5·10⁴ frames × 1.5·10³ reflectors but only ~3 reflectors in view per frame;
:func:`to_frame_by_reflector` unstacks it into the dense frame × reflector Dataset (small
drives), and :mod:`validation.driveby.store` writes the file in the issue's frame × reflector
layout, chunked and compressed (and reads it back).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from validation.driveby import measurement, propagation, reflectors, road
from validation.driveby import weather as wx

TITLE = "cornercal drive-by simulation"
#: Patterns already solved in this process: (manufactured, freq, grid, rays) -> Pattern.
_PATTERN_CACHE: dict = {}


@dataclass
class Echoes:
    """The deterministic part of a drive (per sample unless stated; SI, linear)."""

    cfg: object
    scene: road.Scene
    frame: np.ndarray
    refl: np.ndarray
    range_m: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    theta_nominal: np.ndarray
    phi_nominal: np.ndarray
    sigma_true: np.ndarray
    sigma_nominal: np.ndarray
    f4: np.ndarray
    f4_predicted: np.ndarray
    atm: np.ndarray
    snr1: np.ndarray
    q_frame: np.ndarray  # per frame
    sigma_ideal_m2: float
    pattern_id: np.ndarray  # per reflector
    poses: np.ndarray  # per reflector (n, 3)
    manufactured: list
    threshold: float
    info: dict = field(default_factory=dict)
    patterns: list = field(default_factory=list)  # the pool's Pattern objects, by pattern_id
    #: the loss model's population: manufactured reflectors drawn independently of the road's
    calibration_manufactured: list = field(default_factory=list)
    calibration_patterns: list = field(default_factory=list)
    road_pool: str = "own"
    #: the drive's weather (:class:`validation.driveby.weather.Rain`); None: a dry drive
    rain: object = None

    def snr(self, q_frame=None):
        """True SNR per sample: Q σ_true F⁴ A_atm SNR₁, in rain × W × 10^(−L_rad/10)."""
        q = self.q_frame if q_frame is None else np.asarray(q_frame, float)
        out = q[self.frame] * self.sigma_true * self.f4 * self.atm * self.snr1
        if self.rain is not None:
            out = out * self.rain.factor
        return out


def health_profile(cfg, car_x_m: np.ndarray) -> np.ndarray:
    """Q(x) per frame: constant, a step at ``degrade_at``, or a linear ramp over ``ramp_length``."""
    r = cfg["radar"]
    q0, q1, x0 = r["q"], r["q_degraded"], r["degrade_at"]
    if r["health"] == "constant":
        return np.full(car_x_m.shape, q0)
    if r["health"] == "step":
        return np.where(car_x_m >= x0, q1, q0)
    frac = np.clip((car_x_m - x0) / max(r["ramp_length"], 1e-9), 0.0, 1.0)
    return q0 + (q1 - q0) * frac


def pattern_key(m, freq_hz, th, ph, rpw, method: str = "rays") -> tuple:
    """The cache key of one pattern: the manufactured reflector, frequency, grid, ray density
    and engine."""
    return (m, float(freq_hz), float(th[0]), float(th[-1]), int(th.size), float(ph[0]),
            float(ph[-1]), int(ph.size), float(rpw), str(method))


def _pattern(m, freq_hz, th, ph, rpw, progress, method: str = "rays"):
    key = pattern_key(m, freq_hz, th, ph, rpw, method)
    if key not in _PATTERN_CACHE:
        if progress:
            progress(f"solving a reflector pattern: {th.size} x {ph.size} directions, legs "
                     f"{', '.join(f'{v * 1e3:.2f}' for v in m.legs_m)} mm, dihedral errors "
                     f"{', '.join(f'{math.degrees(v):.3f}' for v in m.dihedral_errors_rad)} deg")
        _PATTERN_CACHE[key] = reflectors.solve_pattern(m, freq_hz, th, ph, rpw, method)
    return _PATTERN_CACHE[key]


def wet_table(m, freq_hz, th, ph, rpw, weather: dict, progress=None,
              method: str = "rays") -> wx.WetTable:
    """The :class:`validation.driveby.weather.WetTable` of one manufactured reflector: its
    pattern at every film of :func:`validation.driveby.weather.table_thicknesses` (node 0 the
    cached dry pattern), cached like the patterns (key: the pattern's, the films, the
    temperature)."""
    nodes = wx.table_thicknesses(weather)
    key = pattern_key(m, freq_hz, th, ph, rpw, method) + (
        "water", tuple(float(h) for h in nodes), float(weather["temperature_c"]))
    if key not in _PATTERN_CACHE:
        if progress:
            progress(f"solving a wet reflector pattern: {nodes.size - 1} water films "
                     f"{nodes[1] * 1e6:.1f} … {nodes[-1] * 1e6:.1f} µm, {th.size} x {ph.size} "
                     "directions each")
        dry = _pattern(m, freq_hz, th, ph, rpw, None, method)
        pats = [dry] + [reflectors.solve_wet_pattern(m, freq_hz, th, ph, float(h),
                                                     weather["temperature_c"], rpw, method)
                        for h in nodes[1:]]
        _PATTERN_CACHE[key] = wx.WetTable(nodes, pats, float(sum(p.solve_seconds
                                                                  for p in pats[1:])))
    return _PATTERN_CACHE[key]


def pattern_task(legs_m, dihedral_errors_rad, freq_hz, theta_rad, phi_rad, rpw,
                 ctx: dict | None = None, method: str = "rays", coating: str = "") -> dict:
    """One manufactured reflector's pattern, on an engine's worker: parameters in (legs m,
    dihedral errors rad, frequency Hz, the θ and φ grids rad, rays per λ), S out
    (``{"s": (n_θ, n_φ, 2, 2) complex, m; "solve_seconds"}``); the worker meshes it itself."""
    from validation.compute import prepare_worker

    prepare_worker(ctx)
    m = reflectors.Manufactured(tuple(map(float, legs_m)), tuple(map(float, dihedral_errors_rad)),
                                str(coating))
    pat = reflectors.solve_pattern(m, freq_hz, np.asarray(theta_rad), np.asarray(phi_rad), rpw,
                                   method)
    return {"s": pat.s, "solve_seconds": pat.solve_seconds}


def solve_patterns(requests, progress=None, engine=None) -> int:
    """Solve the patterns of ``requests`` (``(m, freq_hz, θ grid, φ grid, rays per λ)`` each)
    that are not yet cached, as tasks on ``engine`` (default: the current campaign engine,
    :func:`validation.compute.current`), and cache them; returns how many were solved.

    In-process (no ``--workers`` / ``--scheduler``) nothing is done here: :func:`prepare` solves
    each pattern when it first needs it, exactly as without an engine. On a Dask engine one task
    per manufactured reflector carries its parameters (never a mesh); the patterns equal the
    in-process ones to the solver's float round-off (its float64 sums are atomic adds whose
    order varies with the threads: ~4e-15 relative, also between two in-process runs).
    """
    from validation import compute

    eng = compute.current() if engine is None else engine
    if not getattr(eng, "distributed", False):
        return 0
    todo: dict = {}
    for m, freq_hz, th, ph, rpw, method in requests:
        key = pattern_key(m, freq_hz, th, ph, rpw, method)
        if key not in _PATTERN_CACHE and key not in todo:
            todo[key] = (m, freq_hz, np.asarray(th), np.asarray(ph), rpw, method)
    if not todo:
        return 0
    if progress:
        progress(f"solving {len(todo)} reflector patterns on {eng.name}")
    ctx = eng.worker_context()
    keys = list(todo)
    items = [(m.legs_m, m.dihedral_errors_rad, f, th, ph, rpw, ctx, method, m.coating)
             for m, f, th, ph, rpw, method in todo.values()]
    for i, out in eng.map_unordered(pattern_task, items):
        _, _, th, ph, _, _ = todo[keys[i]]
        _PATTERN_CACHE[keys[i]] = reflectors.Pattern(th, ph, out["s"], out["solve_seconds"])
    return len(todo)


def angular_window(scene: road.Scene, refl_cfg: dict, step_rad: float):
    """(θ grid, φ grid) covering the nominal pass and 4σ of the installation errors."""
    dx = np.linspace(scene.dx_min_m, scene.dx_max_m, 64)
    los = np.column_stack([-dx, np.full(dx.size, scene.lane_y_m - scene.reflector_y_m),
                           np.full(dx.size, scene.h_radar_m - scene.h_target_m)])
    los /= np.linalg.norm(los, axis=1, keepdims=True)
    rot = np.broadcast_to(scene.rotation_nominal, (dx.size, 3, 3))
    th, ph, _, _ = road.own_frame_angles(los, rot)
    tilt = 4.0 * math.sqrt(refl_cfg["sigma_pose_elevation"] ** 2
                           + refl_cfg["sigma_pose_azimuth"] ** 2 + refl_cfg["sigma_roll"] ** 2)
    m_th = tilt + 2 * step_rad
    m_ph = tilt / math.sin(float(th.min())) + 2 * step_rad
    return reflectors.window_grid(th.min() - m_th, th.max() + m_th, ph.min() - m_ph,
                                  ph.max() + m_ph, step_rad)


def _co_polar(pattern, theta, phi, a):
    s = pattern(np.clip(theta, pattern.theta_rad[0], pattern.theta_rad[-1]),
                np.clip(phi, pattern.phi_rad[0], pattern.phi_rad[-1]))
    return np.einsum("ni,nij,nj->n", a, s, a)


@dataclass
class Populations:
    """A drive's manufactured reflectors and installation draws, before anything is solved."""

    theta_grid: np.ndarray
    phi_grid: np.ndarray
    step_rad: float
    rays_per_wavelength: float
    rays_rule: str
    method: str  # the patterns' engine: "beams" or "rays"
    perfect: reflectors.Manufactured
    manufactured: list  # the road's pool
    calibration_manufactured: list  # the loss model's own population
    poses: np.ndarray
    pattern_id: np.ndarray
    road_pool: str
    rng_interp: np.random.Generator

    def requests(self, freq_hz: float) -> list:
        """Every pattern the drive needs: ``(m, freq_hz, θ grid, φ grid, rays per λ,
        engine)``."""
        own = [] if self.road_pool == "calibration" else self.calibration_manufactured
        return [(m, freq_hz, self.theta_grid, self.phi_grid, self.rays_per_wavelength,
                 self.method) for m in [self.perfect, *self.manufactured, *own]]


def populations(cfg, scene: road.Scene, seed: int, manufacturing_seed: int | None = None,
                calibration_seed: int | None = None, road_pool: str = "own") -> Populations:
    """The seeded draws of :func:`prepare` (see there), the pattern grid and the ray density.

    Cheap (no solve): :func:`validation.driveby.deploy.design_table` uses it to list every
    pattern of a design table before solving them all on an engine.
    """
    refl_cfg = cfg["reflectors"]
    if road_pool not in ("own", "calibration"):
        raise ValueError("road_pool must be 'own' or 'calibration'")
    ss = np.random.SeedSequence(seed)
    # spawn(4): the first three children are those of spawn(3) (seeded runs stay as they were)
    rng_man, rng_pose, rng_interp, rng_cal_man = (np.random.default_rng(s) for s in ss.spawn(4))
    if manufacturing_seed is not None:
        rng_man = np.random.default_rng(np.random.SeedSequence(manufacturing_seed).spawn(3)[0])
    if calibration_seed is not None:
        rng_cal_man = np.random.default_rng(np.random.SeedSequence(calibration_seed).spawn(4)[3])
    lam = propagation.c / scene.freq_hz
    step = refl_cfg["pattern_step"] or lam / (4.0 * refl_cfg["leg"])
    th_grid, ph_grid = angular_window(scene, refl_cfg, step)
    n_refl = scene.n_reflectors
    n_cal = int(cfg["estimation"]["calibration_patterns"])
    cal_manufactured = reflectors.draw_manufactured(rng_cal_man, n_cal, refl_cfg)
    poses = reflectors.draw_poses(rng_pose, n_refl, refl_cfg)
    if road_pool == "own":
        n_pool = min(refl_cfg["n_patterns"], n_refl)
        manufactured = reflectors.draw_manufactured(rng_man, n_pool, refl_cfg)
        pattern_id = np.arange(n_refl) % n_pool
    else:
        manufactured = cal_manufactured
        pattern_id = rng_pose.integers(0, n_cal, n_refl)
    rpw, rule = reflectors.rays_per_wavelength_for(refl_cfg, scene.freq_hz)
    leg = refl_cfg["leg"]
    # the nominal reflector the radar's prediction uses carries the known finish too
    perfect = reflectors.Manufactured((leg, leg, leg), (0.0, 0.0, 0.0),
                                      str(refl_cfg.get("coating", "")))
    return Populations(th_grid, ph_grid, step, rpw, rule, reflectors.pattern_engine(refl_cfg),
                       perfect, manufactured,
                       cal_manufactured, poses, pattern_id, road_pool, rng_interp)


def prepare(cfg, seed: int, progress=None, measure_interpolation: bool = True,
            manufacturing_seed: int | None = None, calibration_seed: int | None = None,
            road_pool: str = "own") -> Echoes:
    """Geometry, reflector realizations, patterns and every noise-free per-sample quantity.

    Two populations of manufactured reflectors, from independent seeded streams, solved on the
    same grid:

    * the **road's** pool (``[reflectors].n_patterns`` draws): the reflectors installed on this
      road, installed reflector i = pool member i mod n_patterns with its own pose;
    * the **calibration** population (``[estimation].calibration_patterns`` draws): what a road
      operator knows — the manufacturer's certified distribution of the product, not the
      installed units. :func:`calibration_samples` draws the estimators' loss model p(L) from it.

    ``manufacturing_seed`` / ``calibration_seed`` (default ``seed``) seed the two populations
    alone: Monte Carlo studies fix them (same solved patterns) and vary ``seed`` (installation,
    noise). ``road_pool="calibration"`` installs the calibration population itself (each
    reflector a uniformly drawn member, own pose): the road's losses are then i.i.d. draws of
    exactly the distribution the estimators assume — the correctly specified case the
    statistical checks of the ``driveby`` suite need. The default ``"own"`` is the honest case.
    """
    from validation.radar.config import load as load_radar

    radar = load_radar(cfg.radar_preset_path)
    scene = road.build_scene(cfg, radar)
    refl_cfg, prop = cfg["reflectors"], cfg["propagation"]
    pol = cfg["radar"]["polarization"]
    pop = populations(cfg, scene, seed, manufacturing_seed, calibration_seed, road_pool)
    th_grid, ph_grid, rpw = pop.theta_grid, pop.phi_grid, pop.rays_per_wavelength
    method = pop.method
    manufactured, cal_manufactured = pop.manufactured, pop.calibration_manufactured
    poses, pattern_id, step = pop.poses, pop.pattern_id, pop.step_rad
    t0 = time.perf_counter()
    solve_patterns(pop.requests(scene.freq_hz), progress)  # on a Dask engine: all at once
    perfect = pop.perfect
    nominal = _pattern(perfect, scene.freq_hz, th_grid, ph_grid, rpw, progress, method)
    pool = [_pattern(m, scene.freq_hz, th_grid, ph_grid, rpw, progress, method)
            for m in manufactured]
    cal_pool = pool if road_pool == "calibration" else [
        _pattern(m, scene.freq_hz, th_grid, ph_grid, rpw, progress, method)
        for m in cal_manufactured]
    # σ_ideal: the perfect reflector at boresight, same frequency and polarization (eq. 4.10)
    s_bore = reflectors.solve_directions(perfect, scene.freq_hz, [road.BORESIGHT_THETA_RAD],
                                         [road.BORESIGHT_PHI_RAD], rpw, method)[0]
    sigma_ideal = float(abs(s_bore[0, 0] if pol == "V" else s_bore[1, 1]) ** 2)
    solve_s = time.perf_counter() - t0
    info = {"pattern_theta_deg": f"{math.degrees(th_grid[0]):.3f}:{math.degrees(th_grid[-1]):.3f}"
                                 f" ({th_grid.size} points)",
            "pattern_phi_deg": f"{math.degrees(ph_grid[0]):.3f}:{math.degrees(ph_grid[-1]):.3f}"
                               f" ({ph_grid.size} points)",
            "pattern_step_deg": math.degrees(step), "pattern_solve_seconds": solve_s,
            "rays_per_wavelength": rpw, "rays_per_wavelength_rule": pop.rays_rule,
            "method": method}
    if measure_interpolation:
        if progress:
            progress("measuring the pattern interpolation error against direct solves")
        info.update(reflectors.interpolation_error(pool[0], manufactured[0], scene.freq_hz,
                                                   rpw, pop.rng_interp, method=method))
    frame, refl = road.in_view(scene)
    if frame.size == 0:
        from geometry.errors import InputError

        raise InputError(f"{cfg.origin} [reflectors].spacing / [road].length",
                         "at least one reflector must come into view during the drive",
                         f"spacing {refl_cfg['spacing']:g} m")
    los, rng_m, ground = road.line_of_sight(scene, frame, refl)
    rot_nom = np.broadcast_to(scene.rotation_nominal, (frame.size, 3, 3))
    th_n, ph_n, av_n, ah_n = road.own_frame_angles(los, rot_nom)
    rots = road.installed_rotations(scene, poses)
    th, ph, av, ah = road.own_frame_angles(los, rots[refl])
    a, a_n = (av, av_n) if pol == "V" else (ah, ah_n)
    s_true = np.empty(frame.size, complex)
    for k, pat in enumerate(pool):
        sel = pattern_id[refl] == k
        s_true[sel] = _co_polar(pat, th[sel], ph[sel], a[sel])
    s_nom = _co_polar(nominal, th_n, ph_n, a_n)
    info["samples_outside_pattern_window"] = int(np.sum(
        (th < th_grid[0]) | (th > th_grid[-1]) | (ph < ph_grid[0]) | (ph > ph_grid[-1])))
    if prop["model"] == "two-ray":
        f4 = propagation.two_ray_f4(ground, scene.h_radar_m, scene.h_target_m, scene.freq_hz,
                                    prop["asphalt_permittivity"], pol, prop["roughness_rms"])
    else:
        f4 = np.ones(frame.size)
    atm = propagation.atmospheric_loss(rng_m, prop["atmospheric_attenuation"])
    rain = None
    if wx.is_rainy(cfg["weather"]):
        rain = _rain(cfg, scene, seed, frame, refl, th, ph, a, th_n, ph_n, a_n, pattern_id,
                     manufactured, cal_manufactured, road_pool, pop, progress, info)
    return Echoes(cfg, scene, frame, refl, rng_m, th, ph, th_n, ph_n, np.abs(s_true) ** 2,
                  np.abs(s_nom) ** 2, f4, f4.copy(), atm, measurement.snr_per_m2(radar, rng_m),
                  health_profile(cfg, scene.car_x_m), sigma_ideal, pattern_id, poses,
                  manufactured, measurement.detection_threshold(
                      cfg["radar"]["false_alarm_probability"]), info, pool, cal_manufactured,
                  cal_pool, road_pool, rain)


def weather_seed(seed: int) -> np.random.SeedSequence:
    """The film draws' stream: ``SeedSequence([seed, 2])``, apart from every dry stream (the
    populations' ``SeedSequence(seed)`` children, the noise's and calibration's
    ``[seed, 1]``), so a rainy drive has the dry drive's reflectors, poses and noise draws."""
    return np.random.SeedSequence([seed, 2])


def _rain(cfg, scene, seed, frame, refl, th, ph, a, th_n, ph_n, a_n, pattern_id, manufactured,
          cal_manufactured, road_pool, pop, progress, info) -> wx.Rain:
    """The drive's weather: rain frames, each reflector's film per rain period (seeded), the
    wet-pattern tables (road pool, nominal, calibration population), W and L_rad per sample."""
    w = cfg["weather"]
    periods = w["rain"]
    wx.check_periods(periods, scene.time_s, f"{cfg.origin} [weather].rain")
    fp = wx.frame_periods(scene.time_s, periods)
    films = wx.draw_films(np.random.default_rng(weather_seed(seed)), scene.n_reflectors,
                          len(periods), w)
    f, th_g, ph_g = scene.freq_hz, pop.theta_grid, pop.phi_grid
    rpw, method = pop.rays_per_wavelength, pop.method
    t0 = time.perf_counter()
    tables = [wet_table(m, f, th_g, ph_g, rpw, w, progress, method) for m in manufactured]
    nominal = wet_table(pop.perfect, f, th_g, ph_g, rpw, w, progress, method)
    cal = tables if road_pool == "calibration" else [
        wet_table(m, f, th_g, ph_g, rpw, w, progress, method) for m in cal_manufactured]
    info["wet_pattern_solve_seconds"] = time.perf_counter() - t0
    p = fp[frame]
    wet_s = p >= 0
    film = np.where(wet_s, films[refl, np.maximum(p, 0)], 0.0)
    wet = np.ones(frame.size)
    for k, tab in enumerate(tables):
        sel = wet_s & (pattern_id[refl] == k)
        wet[sel] = tab.factor(film[sel], th[sel], ph[sel], a[sel])
    expected = np.ones(frame.size)
    expected[wet_s] = nominal.expected_factor(th_n[wet_s], ph_n[wet_s], a_n[wet_s], w)
    radome = np.where(wet_s, 10.0 ** (-w["radome_loss_db"] / 10.0), 1.0)
    return wx.Rain(periods, fp, films, wet_s, film, wet, radome, expected, seed, w, tables,
                   nominal, cal)


def observe(echoes: Echoes, rng: np.random.Generator, n_cars: int | None = None, q_frame=None):
    """(detected, σ_measured) per sample; ``n_cars`` adds a leading axis of independent cars."""
    size = () if n_cars is None else (n_cars,)
    det, sig, _ = measurement.measure(rng, echoes.snr(q_frame), echoes.snr1, echoes.threshold,
                                      size)
    return det, sig


def calibration_samples(echoes: Echoes, rng: np.random.Generator, n: int) -> dict:
    """Monte Carlo draws of the loss factor each model assumes (independent stream).

    Each draw: a uniformly chosen member of the **calibration** population
    (``echoes.calibration_patterns``, manufactured independently of the road's reflectors) with
    a fresh installation pose — the manufacturer's certified distribution, not the road's units.

    ``extended``: the reflector's deviation from the nominal pattern over a pass, the weighted
    mean of σ_true/σ_nominal with the extended likelihood's weights (see
    :mod:`validation.driveby.health`); ``thesis``: σ_true/σ_ideal at one random frame of a pass
    in free space (the seed's L_total with the vehicle-position loss: aspect included, fixed per
    target). ``extended_member`` / ``thesis_member``: the calibration unit of each draw (what
    :func:`validation.driveby.health.loss_mean_rel_se` needs: the model's mean is known only
    as well as K units pin it).
    """
    from validation.driveby import health

    sc = echoes.scene
    mid = sc.n_reflectors // 2
    sel = echoes.refl == mid  # one reflector's pass: the relative trajectory every pass repeats
    los, _, _ = road.line_of_sight(sc, echoes.frame[sel], echoes.refl[sel])
    refl_cfg = echoes.cfg["reflectors"]
    pats = echoes.calibration_patterns
    pol = echoes.cfg["radar"]["polarization"]
    ids = rng.integers(0, len(pats), n)
    poses = reflectors.draw_poses(rng, n, refl_cfg)
    w, used = health.pass_weights(echoes.sigma_nominal[sel], echoes.f4_predicted[sel],
                                  echoes.atm[sel], echoes.snr1[sel], echoes.sigma_ideal_m2,
                                  echoes.threshold, echoes.cfg["estimation"])
    ext, thesis = np.empty(n), np.empty(n)
    pick = rng.integers(0, int(sel.sum()), n)
    for i in range(n):
        rot = sc.rotation_nominal @ road.pose_rotation(poses[i])
        th, ph, av, ah = road.own_frame_angles(los, np.broadcast_to(rot, (los.shape[0], 3, 3)))
        s = np.abs(_co_polar(pats[ids[i]], th, ph, av if pol == "V" else ah)) ** 2
        r = s / echoes.sigma_nominal[sel]
        ext[i] = np.sum(w[used] * r[used]) / np.sum(w[used]) if used.any() else np.nan
        thesis[i] = s[pick[i]] / echoes.sigma_ideal_m2
    ok = np.isfinite(ext)
    return {"extended": ext[ok], "thesis": thesis,
            "extended_member": ids[ok], "thesis_member": ids}


def wet_calibration_samples(echoes: Echoes, rng: np.random.Generator, n: int) -> dict:
    """The extended model's loss draws **in rain**: p(L) widened by the film distribution.

    As :func:`calibration_samples` (a uniform member of the calibration population, a fresh
    installation pose, one pass of the middle reflector's trajectory), and a fresh film h from
    ``[weather]``'s lognormal, the whole pass in rain: the draw is the weighted pass mean of
    σ_wet/(σ_nominal E_h[W_nominal]) with the weights of the weather-aware extended likelihood
    (σ_nominal × E_h[W_nominal] × 10^(−L_rad/10) in place of σ_nominal). The estimator that
    knows the weather divides each rain frame by the same expected factor
    (:func:`validation.driveby.health.weather_arrays`), so its Q̂ is unbiased when the road's
    films come from this distribution. ``extended_member``: each draw's calibration unit.
    """
    from validation.driveby import health

    rain = echoes.rain
    w_cfg = rain.weather
    sc = echoes.scene
    mid = sc.n_reflectors // 2
    sel = echoes.refl == mid
    los, _, _ = road.line_of_sight(sc, echoes.frame[sel], echoes.refl[sel])
    pol = echoes.cfg["radar"]["polarization"]
    rot_n = np.broadcast_to(sc.rotation_nominal, (los.shape[0], 3, 3))
    th_n, ph_n, av_n, ah_n = road.own_frame_angles(los, rot_n)
    expected = rain.nominal_table.expected_factor(th_n, ph_n, av_n if pol == "V" else ah_n,
                                                  w_cfg)
    radome = 10.0 ** (-w_cfg["radome_loss_db"] / 10.0)
    sig_n = echoes.sigma_nominal[sel] * expected
    tabs = rain.calibration_tables
    ids = rng.integers(0, len(tabs), n)
    poses = reflectors.draw_poses(rng, n, echoes.cfg["reflectors"])
    films = wx.draw_films(rng, n, 1, w_cfg)[:, 0]
    w, used = health.pass_weights(sig_n * radome, echoes.f4_predicted[sel], echoes.atm[sel],
                                  echoes.snr1[sel], echoes.sigma_ideal_m2, echoes.threshold,
                                  echoes.cfg["estimation"])
    ext = np.empty(n)
    for i in range(n):
        rot = sc.rotation_nominal @ road.pose_rotation(poses[i])
        th, ph, av, ah = road.own_frame_angles(los, np.broadcast_to(rot, (los.shape[0], 3, 3)))
        a = av if pol == "V" else ah
        tab = tabs[ids[i]]
        s = np.abs(_co_polar(tab.patterns[0], th, ph, a)) ** 2 \
            * tab.factor(np.full(th.size, films[i]), th, ph, a)
        r = s / sig_n
        ext[i] = np.sum(w[used] * r[used]) / np.sum(w[used]) if used.any() else np.nan
    ok = np.isfinite(ext)
    return {"extended": ext[ok], "extended_member": ids[ok]}


def drive_dataset(echoes: Echoes, detected, sigma_measured, seed: int,
                  calibration: dict | None = None) -> xr.Dataset:
    """The drive as an xarray Dataset (units on every variable, provenance in the attributes)."""
    sc, cfg = echoes.scene, echoes.cfg
    u = {"units": "1"}
    ds = xr.Dataset(
        {
            "time": ("frame", sc.time_s, {"units": "s", "long_name": "time since the start"}),
            "car_x": ("frame", sc.car_x_m,
                      {"units": "m", "long_name": "radar position along the road"}),
            "Q_true": ("frame", echoes.q_frame, {**u, "long_name": "true radar health Q"}),
            "reflector_x": ("reflector", sc.reflector_x_m, {"units": "m"}),
            "pattern_id": ("reflector", echoes.pattern_id,
                           {**u, "long_name": "manufactured reflector (pattern) of the pool"}),
            "pose": (("reflector", "pose_axis"), echoes.poses,
                     {"units": "rad", "long_name": "installation error (dtheta, dphi, roll)"}),
            "pattern_legs": (("pattern", "axis3"),
                             np.array([m.legs_m for m in echoes.manufactured]), {"units": "m"}),
            "pattern_dihedral_errors": (("pattern", "axis3"), np.array(
                [m.dihedral_errors_rad for m in echoes.manufactured]), {"units": "rad"}),
            "calibration_pattern_legs": (("calibration_pattern", "axis3"), np.array(
                [m.legs_m for m in echoes.calibration_manufactured]),
                {"units": "m", "long_name": "legs of the loss model's population (independent "
                                            "of the road's reflectors)"}),
            "calibration_pattern_dihedral_errors": (("calibration_pattern", "axis3"), np.array(
                [m.dihedral_errors_rad for m in echoes.calibration_manufactured]),
                {"units": "rad"}),
            "frame_index": ("sample", echoes.frame.astype(np.int32), u),
            "reflector_index": ("sample", echoes.refl.astype(np.int32), u),
            "range": ("sample", echoes.range_m, {"units": "m", "long_name": "slant range"}),
            "theta": ("sample", echoes.theta,
                      {"units": "rad", "long_name": "θ of the line of sight, reflector frame"}),
            "phi": ("sample", echoes.phi,
                    {"units": "rad", "long_name": "φ of the line of sight, reflector frame"}),
            "sigma_true": ("sample", echoes.sigma_true,
                           {"units": "m2", "long_name": "co-polar RCS of this realization"}),
            "F4": ("sample", echoes.f4, {**u, "long_name": "propagation factor F⁴"}),
            "SNR": ("sample", echoes.snr(), {**u, "long_name": "true SNR (linear)"}),
            "detected": ("sample", np.asarray(detected, bool), {"long_name": "detected"}),
            "sigma_measured": ("sample", sigma_measured,
                               {"units": "m2", "long_name": "RCS the radar reports (NaN: missed)"}),
            "theta_nominal": ("sample", echoes.theta_nominal, {"units": "rad"}),
            "phi_nominal": ("sample", echoes.phi_nominal, {"units": "rad"}),
            "sigma_nominal": ("sample", echoes.sigma_nominal,
                              {"units": "m2", "long_name": "nominal reflector's RCS (predicted)"}),
            "F4_predicted": ("sample", echoes.f4_predicted,
                             {**u, "long_name": "F⁴ the radar predicts"}),
            "atmosphere": ("sample", echoes.atm,
                           {**u, "long_name": "two-way atmospheric transmission"}),
            "snr_per_m2": ("sample", echoes.snr1,
                           {"units": "m-2", "long_name": "free-space SNR per m² at this range"}),
        },
        coords={"frame": np.arange(sc.n_frames), "reflector": np.arange(sc.n_reflectors),
                "pose_axis": ["dtheta", "dphi", "roll"], "axis3": ["x", "y", "z"]},
    )
    if calibration is not None:
        ds["loss_samples_extended"] = ("calibration_extended", calibration["extended"],
                                       {**u, "long_name": "loss factor draws, extended model"})
        ds["loss_samples_thesis"] = ("calibration_thesis", calibration["thesis"],
                                     {**u, "long_name": "loss factor draws, thesis model"})
        for model, dim in (("extended", "calibration_extended"), ("thesis", "calibration_thesis")):
            if f"{model}_member" in calibration:
                ds[f"loss_samples_{model}_member"] = (
                    dim, np.asarray(calibration[f"{model}_member"], np.int32),
                    {**u, "long_name": "calibration_pattern (unit) of each loss draw"})
    if echoes.rain is not None:
        _add_rain(ds, echoes, calibration)
    from rcs_solver.api import git_commit, package_version

    values = {t: {k: (str(v) if isinstance(v, complex) else v) for k, v in kv.items()}
              for t, kv in cfg.values.items() if t != "weather"}
    if echoes.rain is not None:  # a dry drive's provenance stays as it was before weather
        values["weather"] = {**cfg["weather"], "rain": wx.format_periods(cfg["weather"]["rain"])}
    ds.attrs.update({
        "title": TITLE,
        "config": cfg.origin,
        "config_values_si": json.dumps(values),
        "radar_preset": str(cfg.radar_preset_path),
        "seed": str(seed),
        "package_version": package_version(),
        "git_commit": git_commit(),
        "freq_hz": sc.freq_hz,
        "polarization": cfg["radar"]["polarization"],
        "propagation": cfg["propagation"]["model"],
        "sigma_ideal_m2": echoes.sigma_ideal_m2,
        "detection_threshold": echoes.threshold,
        "h_radar_m": sc.h_radar_m,
        "h_target_m": sc.h_target_m,
        "lane_y_m": sc.lane_y_m,
        "reflector_y_m": sc.reflector_y_m,
        "spacing_m": float(cfg["reflectors"]["spacing"]),
        "speed_mps": sc.speed_mps,
        "frame_rate_hz": sc.frame_rate_hz,
        "leg_m": float(cfg["reflectors"]["leg"]),
        "q_nominal": float(cfg["estimation"]["q_nominal"]),
        "q_alarm": float(cfg["estimation"]["q_alarm"]),
        "false_alarms_per_1e6_km": float(cfg["estimation"]["false_alarms_per_1e6_km"]),
        "snr_margin_db": float(cfg["estimation"]["snr_margin_db"]),
        "confidence": float(cfg["estimation"]["confidence"]),
        "layout": "in memory: sample = stacked (frame, reflector) pairs in view "
                  "(validation.driveby.store writes the frame x reflector file)",
        "road_pool": echoes.road_pool,
        "loss_model_population": (
            "the road's own reflectors (correctly specified study)"
            if echoes.road_pool == "calibration" else
            f"{len(echoes.calibration_manufactured)} manufactured reflectors drawn independently "
            "of the road's (the manufacturer's distribution, not the installed units)"),
        **{k: v for k, v in echoes.info.items()},
    })
    return ds


def _add_rain(ds: xr.Dataset, echoes: Echoes, calibration: dict | None) -> None:
    """The weather's variables and attributes (a rainy drive only; see :func:`drive_dataset`)."""
    rain = echoes.rain
    u = {"units": "1"}
    w = rain.weather
    ds["rain"] = ("frame", rain.frame_period >= 0, {"long_name": "frame in rain"})
    ds["rain_period"] = ("frame", rain.frame_period.astype(np.int32),
                         {**u, "long_name": "rain period of the frame (-1: dry)"})
    ds["rain_period_bounds"] = (("period", "bound"), np.array(rain.periods, float),
                                {"units": "s", "long_name": "rain periods: start, end (time "
                                                            "since the start of the drive)"})
    ds["film_draws"] = (("reflector", "period"), rain.films_m,
                        {"units": "m", "long_name": "water film of each reflector in each "
                                                    "rain period (lognormal, seeded)"})
    ds["film_thickness"] = ("sample", rain.film_m,
                            {"units": "m", "long_name": "water film on the reflector (0: dry)"})
    ds["wet_loss"] = ("sample", rain.wet,
                      {**u, "long_name": "true wet factor W = sigma_wet / sigma_true of the "
                                         "reflector's film at this aspect (1: dry)"})
    ds["radome_transmission"] = ("sample", rain.radome,
                                 {**u, "long_name": "two-way wet-radome factor "
                                                    "10^(-L_rad/10) (1: dry)"})
    ds["wet_loss_expected"] = ("sample", rain.wet_expected,
                               {**u, "long_name": "E_h[W] of the nominal reflector at its "
                                                  "aspect (what the radar can predict in rain)"})
    if calibration is not None and "extended_wet" in calibration:
        ds["loss_samples_extended_wet"] = ("calibration_extended_wet",
                                           calibration["extended_wet"],
                                           {**u, "long_name": "loss factor draws in rain, "
                                                              "extended model (film included)"})
        ds["loss_samples_extended_wet_member"] = (
            "calibration_extended_wet", np.asarray(calibration["extended_wet_member"], np.int32),
            {**u, "long_name": "calibration_pattern (unit) of each wet loss draw"})
    wet = rain.sample_rain
    loss_db = -10.0 * np.log10(rain.wet[wet]) if wet.any() else np.zeros(0)
    ds.attrs.update({
        "rain": wx.format_periods(rain.periods),
        "rain_frames": int(np.sum(rain.frame_period >= 0)),
        "weather_seed": f"SeedSequence([{rain.seed}, 2])",
        "film_median_m": float(w["film_median"]),
        "film_sigma_ln": float(w["film_sigma_ln"]),
        "film_table_top_m": wx.film_table_top_m(w),
        "film_table_nodes": int(wx.table_thicknesses(w).size),
        "film_temperature_c": float(w["temperature_c"]),
        "radome_loss_db": float(w["radome_loss_db"]),
        "radome_loss_source": wx.RADOME_SOURCE,
        "wet_loss_db_mean": float(loss_db.mean()) if loss_db.size else float("nan"),
        "wet_loss_db_min": float(loss_db.min()) if loss_db.size else float("nan"),
        "wet_loss_db_max": float(loss_db.max()) if loss_db.size else float("nan"),
    })


def to_frame_by_reflector(ds: xr.Dataset) -> xr.Dataset:
    """The per-sample variables as a dense frame × reflector Dataset (NaN / False: not in view)."""
    per = [v for v in ds.data_vars if ds[v].dims == ("sample",)
           and v not in ("frame_index", "reflector_index")]
    sub = ds[per].assign_coords(frame=("sample", ds["frame_index"].values),
                                reflector=("sample", ds["reflector_index"].values))
    return sub.set_index(sample=["frame", "reflector"]).unstack("sample")


def simulate_drive(cfg, seed: int, progress=None, measure_interpolation: bool = True
                   ) -> xr.Dataset:
    """One car's drive (``cornercal driveby``): the Dataset, with calibration draws attached."""
    t0 = time.perf_counter()
    echoes = prepare(cfg, seed, progress, measure_interpolation)
    rng_noise, rng_cal = (np.random.default_rng(s)
                          for s in np.random.SeedSequence([seed, 1]).spawn(2))
    if progress:
        progress(f"{echoes.scene.n_frames} frames, {echoes.frame.size} reflector sightings: "
                 "drawing the radar's noise")
    det, sig = observe(echoes, rng_noise)
    if progress:
        progress("calibrating the loss distributions (Monte Carlo of the reflector population)")
    cal = calibration_samples(echoes, rng_cal, int(cfg["estimation"]["calibration_samples"]))
    if echoes.rain is not None:
        if progress:
            progress("calibrating the loss distribution in rain (films of [weather])")
        wet = wet_calibration_samples(echoes, np.random.default_rng(
            np.random.SeedSequence([seed, 3])), int(cfg["estimation"]["calibration_samples"]))
        cal.update(extended_wet=wet["extended"], extended_wet_member=wet["extended_member"])
    ds = drive_dataset(echoes, det, sig, seed, cal)
    ds.attrs["simulation_seconds"] = time.perf_counter() - t0
    return ds

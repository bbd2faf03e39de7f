"""``cornercal driveby``: a car drives past the embedded reflectors; what its radar measures.

Thin layer: parse and check the options (SI handed on), run
:func:`validation.driveby.simulate.simulate_drive`, write the Dataset as netCDF through
:func:`reports.atomic.atomic_path`, estimate Q from the drive (extended multi-target MLE,
:mod:`validation.driveby.health`) and print the summary.

``--json``: ``{"out", "frames", "reflectors", "detections", "Q_hat", "Q_interval"}`` plus
``Q_interval_noise`` (eq. 4.29's interval with p(L) taken as known; ``Q_interval`` adds the
uncertainty of the loss model's mean, estimated from ``calibration_patterns`` units:
:func:`validation.driveby.health.interval_with_loss_model`), ``loss_mean_rel_se``,
``Q_hat_thesis_model`` (the thesis's F = 1 model on the same data), ``alarm_reflector``
(CUSUM, null if none), ``seed``, ``interp_error_db_max``, ``rays_per_wavelength`` (and
``rays_per_wavelength_rule``: how it was chosen) and ``seconds``.

**Rain** (issue 24, :mod:`validation.driveby.weather`; the file's ``[weather]`` table, these
options override it): ``--rain all | none | START_S:END_S[,START_S:END_S…]`` (seconds since the
start of the drive, the drive file's ``time``; units s, min, h allowed: ``--rain 1min:2min``),
``--film-median 60um`` (median water film on the reflectors; bare numbers in µm),
``--film-sigma-ln 0.5`` (standard deviation of ln h; each reflector draws its own film per rain
period, lognormal, from ``SeedSequence([seed, 2])``), ``--radome-loss-db 3`` (L_rad, two-way,
on the car's radar during rain; default 3 dB, light rain: the thesis's 20 dB scaled down, see
:mod:`validation.driveby.weather`). A rainy drive adds to ``--json``: ``rain``,
``rain_frames``, ``rain_frame_ranges`` ([first, last] frame indices), ``rain_sightings``, the
film distribution and its draws (``film_um_drawn``), ``wet_loss_db_true`` (the true wet loss
of the sightings in rain: mean, min, max), ``radome_loss_db`` and its source, and Q̂ three
ways: ``Q_hat`` (rain ignored, as always), ``Q_hat_rain_dropped`` / ``Q_interval_rain_dropped``
(rain frames left out) and ``Q_hat_weather_corrected`` / ``Q_interval_weather_corrected`` (rain
frames divided by the expected wet loss and L_rad, the film-widened p(L)); the drive file adds
``rain`` (per frame), ``film_thickness``, ``wet_loss``, ``radome_transmission``,
``wet_loss_expected`` and ``film_draws``. Without rain the drive, its file and its record are
the same as before (bit for bit).

``--workers N`` / ``--scheduler ADDRESS`` (:mod:`reports.commands.engine_options`): the
pattern solves (one per manufactured reflector) run as tasks on Dask; neither option: all in
this process, as before. The numbers are the same (to the solver's float round-off).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Annotated

import typer

from geometry.errors import InputError
from reports.commands.engine_options import SchedulerOpt, WorkersOpt, check_engine_options
from reports.commands.progress import QUIET_HELP

CONFIG_HELP = ("appendix-a, rainy-day (two showers of light rain), or a TOML file "
               "(validation / driveby / presets / appendix-a.toml has every key; [weather] in "
               "rainy-day.toml)")


#: Cost model of ``driveby`` (reports.commands.progress): seconds of a drive at the defaults
#: (rough, not calibrated per option; its stage lines follow on stderr).
DRIVEBY_SECONDS = 30.0


def _finite_or_none(v):
    return float(v) if v is not None and math.isfinite(v) else None


def overrides_from_options(km, q, propagation, leg, spacing_m, lane, method=None, rain=None,
                           film_median=None, film_sigma_ln=None, radome_loss_db=None,
                           coating=None) -> dict:
    """The CLI's overrides as {(table, key): SI value}, each checked (InputError names it)."""
    out = {}

    def num(option, v, lo, hi, text):
        if v is None:
            return None
        if not (math.isfinite(v) and lo <= v <= hi):
            raise InputError(option, text, v)
        return float(v)

    if km is not None:
        out[("road", "length")] = 1e3 * num("--km", km, 1e-3, 2000.0, "must be 0.001 … 2000 km")
    if q is not None:
        out[("radar", "q")] = num("--q", q, 1e-3, 10.0, "must be 0.001 … 10")
    if propagation is not None:
        if propagation not in ("free-space", "two-ray"):
            raise InputError("--propagation", "free-space | two-ray", propagation)
        out[("propagation", "model")] = propagation
    if leg is not None:
        out[("reflectors", "leg")] = num("--leg", leg, 0.01, 2.0, "a leg in m, 0.01 … 2")
    if spacing_m is not None:
        out[("reflectors", "spacing")] = num("--spacing-m", spacing_m, 1.0, 1e5,
                                             "must be 1 … 100000 m")
    if lane is not None:
        out[("car", "lane")] = int(lane)
    if method is not None:
        if method not in ("auto", "beams", "rays"):
            raise InputError("--method", "must be one of auto, beams, rays", method)
        out[("reflectors", "method")] = method
    if rain is not None:
        from validation.driveby.weather import parse_periods

        out[("weather", "rain")] = parse_periods(rain, "--rain", bare_seconds=True)
    if film_median is not None:
        from reports.commands.quantities import LENGTH, quantity

        um, _ = quantity("--film-median", film_median, LENGTH, "um")
        out[("weather", "film_median")] = 1e-6 * num("--film-median", um, 1.0, 1000.0,
                                                     "a film of 1 … 1000 µm")
    if film_sigma_ln is not None:
        out[("weather", "film_sigma_ln")] = num("--film-sigma-ln", film_sigma_ln, 0.0, 1.5,
                                                "must be 0 … 1.5 (sd of ln h)")
    if coating is not None:  # the reflectors' finish (issue 24), "" or "none" = bare metal
        from geometry.materials import format_coating, parse_coating

        out[("reflectors", "coating")] = "" if coating.strip() in ("", "none") else \
            format_coating(parse_coating(coating, "--coating"))
    if radome_loss_db is not None:
        out[("weather", "radome_loss_db")] = num("--radome-loss-db", radome_loss_db, 0.0, 40.0,
                                                 "must be 0 … 40 dB")
    return out


def load_config(config: str, overrides: dict):
    """The validated scenario with the CLI's overrides (cross-key rules re-checked)."""
    from validation.driveby.config import load

    cfg = load(config)
    if overrides:
        try:
            cfg = cfg.with_overrides(overrides)
        except InputError as exc:  # name the option when the rule concerns an overridden key
            names = {("reflectors", "spacing"): "--spacing-m", ("car", "lane"): "--lane",
                     ("road", "length"): "--km"}
            for key, opt in names.items():
                if key in overrides and f"[{key[0]}].{key[1]}" in str(exc.parameter):
                    raise InputError(opt, exc.allowed, exc.got) from None
            raise
    return cfg


def register(app: typer.Typer) -> None:
    """Add the ``driveby`` command to ``app``."""

    @app.command("driveby")
    def driveby(
        config: Annotated[str, typer.Option("--config", help=CONFIG_HELP)],
        seed: Annotated[int, typer.Option("--seed", help="seed of every random draw")],
        out: Annotated[Path, typer.Option("--out", help="the drive as netCDF (drive.nc)")],
        km: Annotated[float | None, typer.Option("--km", help="road length in km")] = None,
        q: Annotated[float | None, typer.Option("--q", help="radar health Q (before any "
                                                            "degradation the file sets)")] = None,
        propagation: Annotated[str | None, typer.Option(
            "--propagation", help="free-space | two-ray")] = None,
        leg: Annotated[float | None, typer.Option("--leg", help="reflector leg in m")] = None,
        spacing_m: Annotated[float | None, typer.Option(
            "--spacing-m", help="reflector spacing in m")] = None,
        lane: Annotated[int | None, typer.Option("--lane", help="1 = next to the ESL")] = None,
        method: Annotated[str | None, typer.Option(
            "--method", help="engine of the reflector patterns: auto (= beams, exact polygon "
            "beams: the reflectors are flat plates), beams or rays; default: the config's "
            "[reflectors].method")] = None,
        rain: Annotated[str | None, typer.Option(
            "--rain", help="rain periods: all, none or START_S:END_S[,START_S:END_S...] "
            "(seconds since the start of the drive); default: the config's [weather].rain")
        ] = None,
        film_median: Annotated[str | None, typer.Option(
            "--film-median", help="median water film on the reflectors in rain (µm, or with "
            "a unit: 60um, 0.06mm)")] = None,
        film_sigma_ln: Annotated[float | None, typer.Option(
            "--film-sigma-ln", help="spread of the film: standard deviation of ln h")] = None,
        radome_loss_db: Annotated[float | None, typer.Option(
            "--radome-loss-db", help="L_rad: two-way wet-radome loss of the car's radar "
            "during rain (dB)")] = None,
        coating: Annotated[str | None, typer.Option(
            "--coating", help="the reflectors' finish on every plate, from the air side down "
            "(MATERIAL:THICKNESS, comma list: powder:80um; none = bare metal), known to the "
            "radar's prediction too; default: the config's [reflectors].coating")] = None,
        json_out: Annotated[bool, typer.Option("--json", help="print the summary as JSON")] = False,
        no_progress: Annotated[bool, typer.Option("--quiet", "--no-progress",
                                                  help=QUIET_HELP)] = False,
        workers: WorkersOpt = None,
        scheduler: SchedulerOpt = None,
    ) -> None:
        """Simulate a drive past the reflectors; write frame × reflector measurements."""
        from reports.atomic import atomic_path, check_writable
        from reports.commands.engine_options import engine_for

        check_engine_options(workers, scheduler)

        if seed < 0:
            raise InputError("--seed", "must be >= 0", seed)
        if out.suffix != ".nc":
            raise InputError("--out", "a netCDF file name ending in .nc", str(out))
        cfg = load_config(config, overrides_from_options(km, q, propagation, leg, spacing_m,
                                                         lane, method, rain, film_median,
                                                         film_sigma_ln, radome_loss_db,
                                                         coating))
        check_writable(out)
        from validation.driveby import health, simulate
        from validation.driveby import weather as wx
        from validation.driveby.road import build_scene
        from validation.radar.config import load as load_radar

        scene = build_scene(cfg, load_radar(cfg.radar_preset_path))  # errors before solving
        wx.check_periods(cfg["weather"]["rain"], scene.time_s,
                         "--rain" if rain is not None else f"{cfg.origin} [weather].rain")

        from reports.commands.progress import Reporter

        reporter = Reporter(quiet=no_progress)
        reporter.estimate("driveby: reflector patterns, loss calibration, then the drive",
                          DRIVEBY_SECONDS)

        def progress(msg: str) -> None:
            reporter.line(f"[driveby] {msg}")

        t0 = time.perf_counter()
        with engine_for(workers, scheduler):
            ds = simulate.simulate_drive(cfg, seed, progress)
        progress("estimating Q from the drive")
        e = health.estimate_drive(ds, "extended")
        e_thesis = health.estimate_drive(ds, "thesis")
        cus = health.cusum_drive(ds, "extended")
        weather_rec = wx.summary(ds)
        if weather_rec:
            for mode, key in (("drop", "rain_dropped"), ("correct", "weather_corrected")):
                em = health.estimate_drive(ds, "extended", weather=mode)
                weather_rec[f"Q_hat_{key}"] = _finite_or_none(em.Q_hat)
                weather_rec[f"Q_interval_{key}"] = [_finite_or_none(v) for v in em.interval]
        noise = e.extra["interval_noise"]
        ds.attrs.update(Q_hat=e.Q_hat, Q_interval_lo=e.interval[0], Q_interval_hi=e.interval[1],
                        Q_interval_noise_lo=noise[0], Q_interval_noise_hi=noise[1],
                        loss_mean_rel_se=e.extra["loss_mean_rel_se"])
        from validation.driveby.store import write_drive

        progress(f"writing {out} (frame x reflector, chunked, compressed)")
        with atomic_path(out) as tmp:
            write_drive(ds, tmp)
        record = {
            "out": str(out),
            "frames": int(ds.sizes["frame"]),
            "reflectors": int(ds.sizes["reflector"]),
            "detections": int(ds["detected"].sum()),
            "Q_hat": e.Q_hat,
            "Q_interval": [v if math.isfinite(v) else None for v in e.interval],
            "Q_interval_noise": [v if math.isfinite(v) else None for v in noise],
            "loss_mean_rel_se": _finite_or_none(e.extra["loss_mean_rel_se"]),
            "Q_hat_thesis_model": e_thesis.Q_hat,
            "alarm_reflector": cus["alarm_reflector"],
            "seed": seed,
            "interp_error_db_max": ds.attrs.get("interp_error_db_max"),
            "rays_per_wavelength": ds.attrs.get("rays_per_wavelength"),
            "method": ds.attrs.get("method"),
            "rays_per_wavelength_rule": ds.attrs.get("rays_per_wavelength_rule"),
            **weather_rec,
            "seconds": time.perf_counter() - t0,
        }
        if json_out:
            typer.echo(json.dumps(record))
        else:
            lo, hi = e.interval
            typer.echo(f"{out}: {record['frames']} frames, {record['reflectors']} reflectors, "
                       f"{record['detections']} detections; Q_hat = {e.Q_hat:.4f} "
                       f"[{lo:.4f}, {hi:.4f}] (noise only [{noise[0]:.4f}, {noise[1]:.4f}]; "
                       f"thesis model: {e_thesis.Q_hat:.4f}); alarm: {cus['alarm_reflector']}")
            if weather_rec:
                w = weather_rec
                runs = ", ".join(f"{a}-{b}" for a, b in w["rain_frame_ranges"][:6]) + \
                    (", …" if len(w["rain_frame_ranges"]) > 6 else "")
                wl = w["wet_loss_db_true"]

                def fmt(v):
                    return "n/a" if v is None else f"{v:.4f}"

                loss_txt = "no sightings in rain" if wl["mean"] is None else \
                    f"true wet loss {wl['mean']:.2f} dB mean ({wl['min']:.2f} … " \
                    f"{wl['max']:.2f} dB)"
                typer.echo(f"rain {w['rain']}: {w['rain_frames']} of {record['frames']} frames "
                           f"in rain (frames {runs or 'none'}), {w['rain_sightings']} sightings; "
                           f"{loss_txt}, L_rad {w['radome_loss_db']:g} dB; Q_hat rain ignored "
                           f"{e.Q_hat:.4f}, rain frames dropped {fmt(w['Q_hat_rain_dropped'])}, "
                           f"weather corrected {fmt(w['Q_hat_weather_corrected'])}")
        sys.stderr.flush()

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

CONFIG_HELP = ("appendix-a, or a TOML file (validation / driveby / presets / appendix-a.toml has "
               "every key)")


#: Cost model of ``driveby`` (reports.commands.progress): seconds of a drive at the defaults
#: (rough, not calibrated per option; its stage lines follow on stderr).
DRIVEBY_SECONDS = 30.0


def _finite_or_none(v):
    return float(v) if v is not None and math.isfinite(v) else None


def overrides_from_options(km, q, propagation, leg, spacing_m, lane, method=None) -> dict:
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
                                                         lane, method))
        check_writable(out)
        from validation.driveby import health, simulate
        from validation.driveby.road import build_scene
        from validation.radar.config import load as load_radar

        build_scene(cfg, load_radar(cfg.radar_preset_path))  # geometry errors before solving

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
        sys.stderr.flush()

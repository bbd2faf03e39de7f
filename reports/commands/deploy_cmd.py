"""``cornercal deploy``: the table a road operator chooses from (leg × spacing × tolerance class).

Thin layer: parse the comma lists (leg in m, spacing in m, ISO 2768-1 class letters), check
them, run :func:`validation.driveby.deploy.design_table`, print / write.

``--json``: ``{"designs": [{"leg_m", "spacing_m", "tolerance_class", "reflectors_per_km",
"detection_km_mean", "detection_km_p95", "false_alarms_per_1e6_km", "q_se_after_1km", ...}]}``
(extra keys: miss_fraction, threshold_h, false_alarms_per_1e6_km_bound, n_cars, max_km,
q_degraded, usable_reflectors, seed, q_bias_after_1km, q_sd_over_cars_after_1km,
angular_tolerance_deg, linear_tolerance_mm, road_patterns, calibration_patterns,
false_alarm_target_met, rays_per_wavelength) and
``"notes"``: where classes share their ISO 2768-1 angular tolerance for a leg (also printed
under the text table). ``--out designs.csv``: the same rows as CSV (last column
``cornercal_version``, so only cornercal's own table is ever replaced).

``--workers N`` / ``--scheduler ADDRESS`` (:mod:`reports.commands.engine_options`): every
distinct pattern solve of the table, then every design, runs as a task on Dask
(:func:`validation.driveby.deploy.design_table`); neither option: all in this process, as
before. The rows are the same (to the solver's float round-off).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Annotated

import typer

from geometry.errors import InputError
from reports.commands.engine_options import SchedulerOpt, WorkersOpt, check_engine_options
from reports.commands.progress import QUIET_HELP

KEYS = ("leg_m", "spacing_m", "tolerance_class", "reflectors_per_km", "detection_km_mean",
        "detection_km_p95", "false_alarms_per_1e6_km", "q_se_after_1km", "miss_fraction",
        "threshold_h", "false_alarms_per_1e6_km_bound", "n_cars", "max_km", "q_degraded",
        "usable_reflectors", "seed", "q_bias_after_1km", "q_sd_over_cars_after_1km",
        "angular_tolerance_deg", "linear_tolerance_mm", "road_patterns", "calibration_patterns",
        "false_alarm_target_met", "rays_per_wavelength")


#: Cost model of ``deploy`` (reports.commands.progress): seconds per design at the defaults
#: (its reflector patterns, the calibration and the fleet of cars; rough, not calibrated per
#: option).
DEPLOY_SECONDS_PER_DESIGN = 20.0


def _floats(option: str, text: str, lo: float, hi: float, unit: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(option, f"comma-separated numbers in {unit}", text) from None
    if not vals or any(not (math.isfinite(v) and lo <= v <= hi) for v in vals):
        raise InputError(option, f"comma-separated values {lo:g} … {hi:g} {unit}", text)
    return vals


def _classes(text: str) -> list[str]:
    vals = [v.strip() for v in text.split(",") if v.strip()]
    if not vals or any(v not in ("none", "f", "m", "c", "v") for v in vals):
        raise InputError("--tolerance-class", "comma-separated ISO 2768-1 classes f, m, c, v "
                                              "(or none: the config's spreads)", text)
    return vals


def to_csv(rows: list[dict]) -> str:
    from rcs_solver.api import package_version
    from reports.atomic import CSV_MARK_COLUMN

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*KEYS, CSV_MARK_COLUMN])
    for r in rows:
        w.writerow([("" if r[k] is None else r[k]) for k in KEYS] + [package_version()])
    return buf.getvalue()


def register(app: typer.Typer) -> None:
    """Add the ``deploy`` command to ``app``."""

    @app.command("deploy")
    def deploy(
        config: Annotated[str, typer.Option("--config", help="appendix-a or a road TOML file")],
        q_alarm: Annotated[float, typer.Option("--q-alarm", help="alarm when Q <= this")] = 0.8,
        false_alarms: Annotated[float, typer.Option(
            "--false-alarms-per-1e6-km", help="false alarms allowed per million km")] = 1.0,
        leg: Annotated[str, typer.Option("--leg", help="legs in m, e.g. 0.1,0.2,0.3")] = "0.1",
        spacing_m: Annotated[str, typer.Option("--spacing-m", help="spacings in m")] = "66.243",
        tolerance_class: Annotated[str, typer.Option(
            "--tolerance-class", help="ISO 2768-1 classes, e.g. m,f")] = "m",
        q_degraded: Annotated[float | None, typer.Option(
            "--q-degraded", help="Q of the degraded drives (default: --q-alarm)")] = None,
        cars: Annotated[int, typer.Option("--cars", help="simulated cars per design")] = 200,
        max_km: Annotated[float, typer.Option("--max-km", help="road length per design")] = 20.0,
        patterns: Annotated[int | None, typer.Option(
            "--patterns", help="the road's manufactured reflectors solved per design "
                               "(default: config [reflectors].n_patterns)")
        ] = None,
        calibration_patterns: Annotated[int | None, typer.Option(
            "--calibration-patterns",
            help="manufactured reflectors of the loss model's own population, independent of "
                 "the road's (default: config [estimation].calibration_patterns)")] = None,
        seed: Annotated[int, typer.Option("--seed", help="seed of every random draw")] = 0,
        out: Annotated[Path | None, typer.Option("--out", help="designs.csv")] = None,
        method: Annotated[str | None, typer.Option(
            "--method", help="engine of the reflector patterns: auto (= beams, exact polygon "
            "beams: the reflectors are flat plates), beams or rays; default: the config's "
            "[reflectors].method")] = None,
        json_out: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
        no_progress: Annotated[bool, typer.Option("--quiet", "--no-progress",
                                                  help=QUIET_HELP)] = False,
        workers: WorkersOpt = None,
        scheduler: SchedulerOpt = None,
    ) -> None:
        """Simulate healthy and degraded drives per design; print the design table."""
        from reports.commands.driveby_cmd import load_config
        from reports.commands.engine_options import engine_for

        check_engine_options(workers, scheduler)

        legs = _floats("--leg", leg, 0.01, 2.0, "m")
        spacings = _floats("--spacing-m", spacing_m, 1.0, 1e5, "m")
        classes = _classes(tolerance_class)
        if not (0 < q_alarm < 1):
            raise InputError("--q-alarm", "must be in (0, 1) (Q = 1 is the healthy radar)",
                             q_alarm)
        if not (math.isfinite(false_alarms) and 1e-9 <= false_alarms <= 1e9):
            raise InputError("--false-alarms-per-1e6-km", "must be 1e-9 … 1e9", false_alarms)
        if q_degraded is not None and not (0 < q_degraded < 1):
            raise InputError("--q-degraded", "must be in (0, 1)", q_degraded)
        if not 2 <= cars <= 100_000:
            raise InputError("--cars", "must be 2 … 100000", cars)
        if not (math.isfinite(max_km) and 0.1 <= max_km <= 2000):
            raise InputError("--max-km", "must be 0.1 … 2000 km", max_km)
        if patterns is not None and not 1 <= patterns <= 256:
            raise InputError("--patterns", "must be 1 … 256", patterns)
        if calibration_patterns is not None and not 1 <= calibration_patterns <= 256:
            raise InputError("--calibration-patterns", "must be 1 … 256", calibration_patterns)
        if seed < 0:
            raise InputError("--seed", "must be >= 0", seed)
        if method is not None and method not in ("auto", "beams", "rays"):
            raise InputError("--method", "must be one of auto, beams, rays", method)
        cfg = load_config(config, {} if method is None else {("reflectors", "method"): method})
        for d in spacings:
            if d > max_km * 1e3:
                raise InputError("--spacing-m", f"at most --max-km ({max_km:g} km): else no "
                                                "reflector stands on the road", d)
        if out is not None:
            from reports.atomic import check_writable

            if out.suffix != ".csv":
                raise InputError("--out", "a CSV file name ending in .csv", str(out))
            check_writable(out)
        from reports.commands.progress import Reporter, StageBar
        from validation.driveby.deploy import design_table, shared_angular_notes

        reporter = Reporter(quiet=no_progress)
        n_designs = len(legs) * len(spacings) * len(classes)
        reporter.estimate(f"deploy: {n_designs} designs × {cars} cars × {max_km:g} km",
                          n_designs * DEPLOY_SECONDS_PER_DESIGN)
        stages = StageBar(reporter, n_designs, "deploy", "design")

        def progress(msg: str) -> None:
            if msg.startswith("design leg"):
                stages.update(msg.split(" done")[0], 0)
            else:
                stages.note(msg)

        with engine_for(workers, scheduler):
            rows = design_table(cfg, legs, spacings, classes, q_alarm=q_alarm,
                                false_alarms_per_1e6_km=false_alarms, seed=seed,
                                q_degraded=q_degraded, n_cars=cars, max_km=max_km,
                                n_patterns=patterns, calibration_patterns=calibration_patterns,
                                progress=progress)
        stages.close()
        notes = shared_angular_notes(rows)
        if out is not None:
            from reports.atomic import atomic_path

            with atomic_path(out) as tmp:
                tmp.write_text(to_csv(rows), encoding="utf-8")
        if json_out:
            typer.echo(json.dumps({"designs": rows, "notes": notes}))
            return

        def f(v, fmt):
            return "—" if v is None else format(v, fmt)

        typer.echo("leg_m  spacing_m  class  refl/km  det_km_mean  det_km_p95  FA/1e6km  "
                   "Q_se@1km")
        for r in rows:
            typer.echo(f"{r['leg_m']:<6g} {r['spacing_m']:<10g} {r['tolerance_class']:<6} "
                       f"{r['reflectors_per_km']:<8.2f} {f(r['detection_km_mean'], '<12.3f')} "
                       f"{f(r['detection_km_p95'], '<11.3f')} "
                       f"{r['false_alarms_per_1e6_km']:<9.3g} {f(r['q_se_after_1km'], '.4f')}")
        for note in notes:
            typer.echo(f"note: {note}")
        for r in rows:
            if not r["false_alarm_target_met"]:
                typer.echo(f"note: leg {r['leg_m']:g} m, class {r['tolerance_class']}, spacing "
                           f"{r['spacing_m']:g} m reaches {r['false_alarms_per_1e6_km']:.3g} "
                           f"false alarms per 10⁶ km, above the {false_alarms:g} requested: the "
                           "road's reflectors deviate from the population the threshold assumes")

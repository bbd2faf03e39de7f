"""``cornercal fleet``: many cars, many reflectors, many days (issue 20).

Two sub-commands on a Typer sub-app:

``cornercal fleet simulate --cars N --reflectors M --days D --seed S [--fault SPEC]…
[--rain-days K] [--passes-per-day P] [--config appendix-a] --out fleet.zarr
[--workers N | --scheduler ADDR] [--json] [--quiet]``
    :func:`validation.fleet.simulate.run_fleet`: the pass templates (drive-by physics, in this
    process), then one task per day on the engine, each written into its region of the Zarr
    store as it arrives. ``--fault`` (repeatable; :mod:`validation.fleet.faults`):
    ``car:ID:DB[@DAY[~DAYS]]``, ``reflector:ID:DB[@DAY[~DAYS]]``, ``reflector:ID:lost[@DAY]``,
    ``reflector:ID:tilt=DEG[@DAY]``. An existing ``--out`` is reopened only when it is a fleet
    store of the very same simulation (its fingerprint): the days it lacks are computed (resume
    after an interruption), a complete one is left as it is; anything else is refused (exit 2,
    nothing written). ``--json``: ``{"out", "passes", "passes_per_day", "days", "days_run",
    "cars", "reflectors", "seed", "faults", "rain_days", "complete", "seconds"}``.

``cornercal fleet estimate --input fleet.zarr [--q-alarm 0.8] [--reflector-alarm-db -3]
[--coverage 0.95] [--family-rate 0.01] [--json]``
    :func:`validation.fleet.estimator.estimate_store` on the store; ``--json`` prints its dict
    (``cars``, ``reflectors``, ``car_alarms``, ``reflector_alarms``, ``days``), else a short
    table of the alarms.

Both show a bar over days on stderr unless ``--quiet``.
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

#: Cost model (reports.commands.progress): the pass templates (6 drive-by passes, their
#: patterns solved) and the passes per second of the day tasks (2-vCPU AMD EPYC, in-process).
TEMPLATE_SECONDS = 8.0
PASSES_PER_S = 1.5e6

FAULT_HELP = ("a fault, repeatable: car:ID:DB[@DAY] (a step from DAY, default 0), "
              "car:ID:DB@DAY~DAYS (a drift over DAYS days), reflector:ID:DB[@DAY[~DAYS]] "
              "(dirt, damage), reflector:ID:lost[@DAY], reflector:ID:tilt=DEG[@DAY] "
              "(misaligned: the pattern at the new pose); IDs and days from 0, dB negative = "
              "worse")

fleet_app = typer.Typer(name="fleet", help="Fleet health: simulate many cars passing many "
                        "reflectors over days; estimate every car's Q and reflector's loss.",
                        no_args_is_help=True, add_completion=False, rich_markup_mode=None)


def _json_safe(value):
    """numpy scalars and arrays as Python numbers, non-finite numbers as null."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_json_safe(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@fleet_app.command("simulate")
def simulate_cmd(
    cars: Annotated[int, typer.Option("--cars", help="number of cars (IDs 0 … N-1)")],
    reflectors: Annotated[int, typer.Option("--reflectors", metavar="<int>",
                                            help="reflectors along the road (IDs 0 … M-1)")],
    days: Annotated[int, typer.Option("--days", metavar="<int>",
                                      help="days simulated (0 … D-1)")],
    seed: Annotated[int, typer.Option("--seed", help="seed of every random draw")],
    out: Annotated[Path, typer.Option("--out", help="the Zarr store (fleet.zarr)")],
    fault: Annotated[list[str] | None, typer.Option("--fault", metavar="<fault>",
                                                    help=FAULT_HELP)] = None,
    rain_days: Annotated[int, typer.Option(
        "--rain-days", metavar="<int>", help="days with a shower (wet reflectors and "
        "radomes), drawn from the seed")] = 0,
    passes_per_day: Annotated[int | None, typer.Option(
        "--passes-per-day", metavar="<int>", help="passes a day (the same every day); "
        "default: every car drives its stretch once a day (about N x M / 3)")] = None,
    config: Annotated[str, typer.Option(
        "--config", help="the drive-by scenario of the passes: appendix-a or a TOML file")
    ] = "appendix-a",
    json_out: Annotated[bool, typer.Option("--json", help="print the summary as JSON")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help=QUIET_HELP)] = False,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
) -> None:
    """Simulate a fleet's passes, day by day, into a Zarr store."""
    from reports.commands.engine_options import engine_for
    from reports.commands.progress import Reporter, about, count
    from validation import compute
    from validation.compute import store as chunked
    from validation.fleet import simulate

    check_engine_options(workers, scheduler)
    if Path(out).suffix.lower() != ".zarr":
        raise InputError("--out", "a Zarr store name ending in .zarr", str(out))
    setup = simulate.plan(cars, reflectors, days, seed, fault or [], rain_days, passes_per_day,
                          config)
    chunked.check_out(Path(out), "--out")
    if Path(out).exists():  # refused before any work unless it is this very simulation
        simulate.check_existing(setup)(chunked.zarr_attrs(out, "cornercal fleet", "--out"),
                                       Path(out))
    from validation.driveby.config import load as load_scenario

    cfg = load_scenario(config)
    pending = simulate.pending_days(out)
    n_todo = setup.n_days if pending is None else len(pending)
    reporter = Reporter(quiet=quiet)
    reporter.estimate(f"fleet simulate: {count(setup.passes_per_day * n_todo)} passes "
                      f"({n_todo} days x {count(setup.passes_per_day)})",
                      (TEMPLATE_SECONDS if n_todo else 0.0)
                      + setup.passes_per_day * n_todo / PASSES_PER_S)
    t0 = time.perf_counter()
    if n_todo:
        with compute.active(compute.InProcessEngine()):  # the same templates on every engine
            simulate.add_physics(setup, cfg, reporter.line if not quiet else None)
    bar = reporter.bar(setup.n_days, "fleet simulate", unit="day",
                       initial=setup.n_days - n_todo)
    try:
        with engine_for(workers, scheduler) as eng:
            summary = simulate.run_fleet(setup, out, engine=eng, cfg=cfg,
                                         on_day=lambda n: bar.update(n))
    finally:
        bar.close()
    summary["seconds"] = time.perf_counter() - t0
    if json_out:
        typer.echo(json.dumps(_json_safe(summary)))
    else:
        typer.echo(f"{summary['out']}: {summary['cars']} cars x {summary['reflectors']} "
                   f"reflectors x {summary['days']} days, {summary['passes']} passes "
                   f"({summary['passes_per_day']} a day; {summary['days_run']} days simulated "
                   f"now); faults: {', '.join(summary['faults']) or 'none'}; rain days: "
                   f"{summary['rain_days'] or 'none'}; {about(summary['seconds'])}")
    sys.stderr.flush()


def _check_estimate_options(q_alarm, reflector_alarm_db, coverage, family_rate) -> None:
    if not (math.isfinite(q_alarm) and 0.0 < q_alarm < 1.0):
        raise InputError("--q-alarm", "must be within (0, 1) (Q below it raises a car alarm)",
                         q_alarm)
    if not (math.isfinite(reflector_alarm_db) and -60.0 <= reflector_alarm_db < 0.0):
        raise InputError("--reflector-alarm-db", "must be within [-60, 0) dB", reflector_alarm_db)
    if not (math.isfinite(coverage) and 0.5 <= coverage < 1.0):
        raise InputError("--coverage", "must be within [0.5, 1)", coverage)
    if not (math.isfinite(family_rate) and 0.0 < family_rate < 0.5):
        raise InputError("--family-rate", "must be within (0, 0.5)", family_rate)


@fleet_app.command("estimate")
def estimate_cmd(
    input_path: Annotated[Path, typer.Option("--input", help="a store of cornercal fleet "
                                             "simulate (fleet.zarr)")],
    q_alarm: Annotated[float, typer.Option("--q-alarm", help="car alarm: Q below this")] = 0.8,
    reflector_alarm_db: Annotated[float, typer.Option(
        "--reflector-alarm-db", help="reflector alarm: its loss below this (dB)")] = -3.0,
    coverage: Annotated[float, typer.Option("--coverage", metavar="<probability>",
                                            help="coverage of the intervals")] = 0.95,
    family_rate: Annotated[float, typer.Option(
        "--family-rate", metavar="<probability>",
        help="fleet-wide false-alarm probability over the store's days")] = 0.01,
    json_out: Annotated[bool, typer.Option("--json", help="print the result as JSON")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help=QUIET_HELP)] = False,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
) -> None:
    """Estimate every car's Q and every reflector's loss jointly; raise the alarms."""
    from reports.commands.engine_options import engine_for
    from reports.commands.progress import Reporter
    from validation.fleet.store import open_fleet

    check_engine_options(workers, scheduler)
    _check_estimate_options(q_alarm, reflector_alarm_db, coverage, family_rate)
    ds = open_fleet(input_path, "--input")
    try:
        from validation.fleet.estimator import estimate_store
    except ImportError as exc:
        raise RuntimeError(f"the fleet estimator is not available ({exc})") from None
    reporter = Reporter(quiet=quiet)
    n_days = int(ds.attrs.get("n_days", ds.sizes.get("days", 0)))
    reporter.line(f"fleet estimate: {int(ds.sizes['pass'])} passes over {n_days} days")
    bar = reporter.bar(n_days, "fleet estimate", unit="day")

    def progress(*args, **_kw) -> None:
        if args and isinstance(args[0], int) and not isinstance(args[0], bool):
            bar.update(args[0] - bar.n)  # the estimator reports days done so far
        elif args:
            bar.set_postfix_str(str(args[0]), refresh=False)
        else:
            bar.update(1)

    t0 = time.perf_counter()
    try:
        with engine_for(workers, scheduler):
            result = estimate_store(ds, q_alarm=q_alarm, reflector_alarm_db=reflector_alarm_db,
                                    coverage=coverage, family_rate=family_rate,
                                    progress=progress)
    finally:
        bar.close()
    result = _json_safe(result)
    if json_out:
        typer.echo(json.dumps(result))
    else:
        typer.echo(_table(result, time.perf_counter() - t0))
    sys.stderr.flush()


def _table(result: dict, seconds: float) -> str:
    cars = {c["id"]: c for c in result.get("cars", [])}
    refl = {r["id"]: r for r in result.get("reflectors", [])}
    lines = [f"{len(cars)} cars, {len(refl)} reflectors; car alarms: "
             f"{result.get('car_alarms') or 'none'}; reflector alarms: "
             f"{result.get('reflector_alarms') or 'none'} ({seconds:.1f} s)"]

    def fmt(v):
        return "  n/a" if v is None else f"{v:6.3f}"

    for i in result.get("car_alarms", []):
        c = cars.get(i, {})
        lo, hi = (c.get("q_interval") or [None, None])[:2]
        lines.append(f"  car {i:>6}: Q_hat {fmt(c.get('q_hat'))} [{fmt(lo)}, {fmt(hi)}]")
    for j in result.get("reflector_alarms", []):
        r = refl.get(j, {})
        lo, hi = (r.get("loss_interval_db") or [None, None])[:2]
        lines.append(f"  reflector {j:>6}: loss {fmt(r.get('loss_db'))} dB "
                     f"[{fmt(lo)}, {fmt(hi)}]")
    return "\n".join(lines)


def register(app: typer.Typer) -> None:
    """Add the ``fleet`` group to ``app`` (as a command whose class is the sub-app's group, so
    that the command table of reports.cli names it like every other command)."""
    from typer.core import TyperCommand, TyperGroup
    from typer.main import get_group

    try:  # the word metavars and exit codes of every cornercal command
        from reports import cli

        words = cli._command_class()
        for info in fleet_app.registered_commands:
            if info.cls is None or info.cls is TyperCommand:
                info.cls = words
    except (ImportError, AttributeError):
        pass
    group = get_group(fleet_app)

    class FleetGroup(TyperGroup):
        def __init__(self, **kwargs):
            kwargs.pop("commands", None)
            kwargs["no_args_is_help"] = True
            super().__init__(commands=dict(group.commands), **kwargs)

    def fleet() -> None:
        """Fleet health: simulate many cars passing many reflectors; estimate them jointly."""

    app.command("fleet", cls=FleetGroup, help=group.help)(fleet)

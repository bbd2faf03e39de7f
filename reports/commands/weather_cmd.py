"""``cornercal weather``: loss tables of a wet, iced, snowed-on, dusty or painted trihedral.

L = σ_coated/σ_bare (dB, ≤ 0 usually) of the nominal trihedral (``--leg``, 0.1 m) with the same
layer on all three plates, at boresight (``--highway``: the worst over the highway's incidence
window of appendix A), for each scenario of ``--what``:

- ``water``: film thickness (``--water-um``) × temperature (``--temperatures-c``);
- ``ice``: thickness (``--ice-mm``) at ``--ice-temperature-c``;
- ``snow``: wet snow of ``--snow-density`` (kg/m³) × liquid fraction (``--snow-fraction``, 0–1)
  × thickness (``--snow-mm``), at 0 °C;
- ``dust``: thickness (``--dust-mm``);
- ``finish``: paints and powder coat (``--finish``, any material) × ``--finish-um``.

The physics is :mod:`validation.weather.losses` (beam engine, exact PO of the flat plates);
µm, mm, GHz and dB live here. Each table cell is the worst of VV and HH (and of the window's
directions). ``--json`` prints the records; ``--out FILE.nc`` writes every loss (both channels,
the triple bounce beside the total) as a netCDF Dataset, atomically. Progress on stderr.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import typer

from geometry.errors import InputError
from reports.commands.progress import QUIET_HELP

WHATS = ("water", "ice", "snow", "dust", "finish")
#: Seconds of one coated solve on one core (beam engine, 3 triangles; 2-vCPU AMD EPYC).
SECONDS_PER_SOLVE = 0.04


def _numbers(option: str, text: str, unit: str, lo: float, hi: float) -> list[float]:
    """A comma list of numbers in ``unit`` within [lo, hi] (in that unit)."""
    out = []
    for part in str(text).split(","):
        part = part.strip()
        try:
            v = float(part)
        except ValueError:
            raise InputError(option, f"a comma list of numbers in {unit}", text) from None
        if not (math.isfinite(v) and lo <= v <= hi):
            raise InputError(option, f"values within [{lo:g}, {hi:g}] {unit}", part)
        out.append(v)
    if not out:
        raise InputError(option, f"a comma list of numbers in {unit}", text)
    return out


def parse_freq(text: str, points: int) -> list[float]:
    """``LO-HI`` (GHz, ``points`` frequencies, edges included) or a comma list (GHz) -> Hz."""
    if isinstance(points, bool) or not 1 <= int(points) <= 1001:
        raise InputError("--freq-points", "a whole number in [1, 1001]", points)
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*-\s*([0-9]*\.?[0-9]+)\s*", str(text))
    if m:
        lo, hi = float(m.group(1)), float(m.group(2))
        if not (1.0 <= lo <= hi <= 300.0):
            raise InputError("--freq", "LO-HI in GHz with 1 <= LO <= HI <= 300", text)
        if hi == lo:
            return [lo * 1e9]
        import numpy as np

        return [float(f) * 1e9 for f in np.linspace(lo, hi, int(points))]
    return [f * 1e9 for f in _numbers("--freq", text, "GHz", 1.0, 300.0)]


def _whats(text: str) -> tuple[str, ...]:
    names = tuple(w.strip().lower() for w in str(text).split(",") if w.strip())
    bad = [n for n in names if n not in WHATS]
    if bad or not names:
        raise InputError("--what", f"a comma list of {', '.join(WHATS)}", text)
    return tuple(dict.fromkeys(names))


def _cells(lg, i: int) -> list[float]:
    """Worst L (dB) of VV, HH and the directions per frequency, thickness index ``i``."""
    x = lg.loss_db[i]  # (F, Θ, Φ, 2)
    return [float(v) for v in x.reshape(x.shape[0], -1).min(axis=1)]


def _record(scenario: str, lg, i: int, **extra) -> dict:
    x = lg.loss_db[i]
    t = lg.triple_loss_db[i]
    f = x.shape[0]
    return {"scenario": scenario, "material": lg.material, **extra,
            "temperature_c": lg.temperature_c,
            "thickness_um": round(float(lg.thickness_m[i] * 1e6), 9),
            "freq_ghz": [float(v) / 1e9 for v in lg.freq_hz],
            "loss_db": _cells(lg, i),
            "loss_db_vv": [float(v) for v in x[..., 0].reshape(f, -1).min(axis=1)],
            "loss_db_hh": [float(v) for v in x[..., 1].reshape(f, -1).min(axis=1)],
            "triple_loss_db": [float(v) for v in t.reshape(f, -1).min(axis=1)]}


def _dataset(results: dict, settings: dict):
    """One xarray Dataset of every scenario (dims per scenario; freq, theta, phi, pol shared)."""
    import numpy as np
    import xarray as xr

    from rcs_solver.api import git_commit, package_version

    data, coords = {}, {}
    first = next(iter(results.values()))
    lg0 = first[0][1] if isinstance(first, list) else first
    coords.update(freq=("freq", lg0.freq_hz, {"units": "Hz"}),
                  theta=("theta", lg0.theta_rad, {"units": "rad"}),
                  phi=("phi", lg0.phi_rad, {"units": "rad"}),
                  pol=("pol", ["VV", "HH"], {"long_name": "co-polar channel (rx = tx)"}))
    base = ("freq", "theta", "phi", "pol")

    def put(name, dims, loss, triple, what):
        data[f"{name}_loss_db"] = (dims + base, loss, {
            "units": "dB", "long_name": f"10 log10 σ_coated/σ_bare, total σ: {what}"})
        data[f"{name}_triple_loss_db"] = (dims + base, triple, {
            "units": "dB", "long_name": f"10 log10 of the triple-bounce σ ratio: {what}"})

    if "water" in results:
        grids = [lg for _, lg in results["water"]]
        coords["water_temperature"] = ("water_temperature", [t for t, _ in results["water"]],
                                       {"units": "degC"})
        coords["water_thickness"] = ("water_thickness", grids[0].thickness_m, {"units": "m"})
        put("water", ("water_temperature", "water_thickness"),
            np.stack([g.loss_db for g in grids]), np.stack([g.triple_loss_db for g in grids]),
            "water film (Liebe 1991)")
    for key, label in (("ice", "ice (Mätzler 2006)"), ("dust", "dry dust (rough value)")):
        if key in results:
            lg = results[key]
            coords[f"{key}_thickness"] = (f"{key}_thickness", lg.thickness_m, {"units": "m"})
            put(key, (f"{key}_thickness",), lg.loss_db, lg.triple_loss_db, label)
    if "snow" in results:
        rows = results["snow"]
        dens = sorted({r for r, _, _ in rows})
        fracs = sorted({w for _, w, _ in rows})
        by = {(r, w): lg for r, w, lg in rows}
        lg = rows[0][2]
        coords["snow_density"] = ("snow_density", dens, {"units": "kg m-3"})
        coords["snow_liquid_fraction"] = ("snow_liquid_fraction", fracs,
                                          {"units": "1", "long_name": "liquid water by volume"})
        coords["snow_thickness"] = ("snow_thickness", lg.thickness_m, {"units": "m"})
        put("snow", ("snow_density", "snow_liquid_fraction", "snow_thickness"),
            np.stack([np.stack([by[(r, w)].loss_db for w in fracs]) for r in dens]),
            np.stack([np.stack([by[(r, w)].triple_loss_db for w in fracs]) for r in dens]),
            "wet snow, Looyenga mix at 0 °C (rough value)")
    if "finish" in results:
        grids = results["finish"]
        coords["finish"] = ("finish", [g.material for g in grids])
        coords["finish_thickness"] = ("finish_thickness", grids[0].thickness_m, {"units": "m"})
        put("finish", ("finish", "finish_thickness"), np.stack([g.loss_db for g in grids]),
            np.stack([g.triple_loss_db for g in grids]), "paint / powder / other finish")
    attrs = {"title": "cornercal weather: loss factors of layered trihedral plates",
             "package_version": package_version(), "git_commit": git_commit(),
             "method": "beams", "definition": "L = sigma_coated / sigma_bare, same direction, "
             "frequency and channel; uniform layer on all three plates",
             **{k: (json.dumps(v) if isinstance(v, list | tuple | dict) else v)
                for k, v in settings.items()}}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _print_tables(results: dict, freqs_ghz: list[float], where: str) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    console = Console()
    heads = [f"{f:g} GHz" for f in freqs_ghz]

    def table(title, first_cols, rows):
        t = Table(title=escape(f"{title}: L = σ_coated/σ_bare [dB], {where}"))
        for col in first_cols + heads:
            t.add_column(col, justify="right")
        for cells, lg, i in rows:
            t.add_row(*cells, *[f"{v:.2f}" for v in _cells(lg, i)])
        console.print(t)

    if "water" in results:
        table("water film", ["T (°C)", "film (µm)"],
              [([f"{t:g}", f"{d * 1e6:g}"], lg, i) for t, lg in results["water"]
               for i, d in enumerate(lg.thickness_m)])
    if "ice" in results:
        lg = results["ice"]
        table(f"ice at {lg.temperature_c:g} °C", ["ice (mm)"],
              [([f"{d * 1e3:g}"], lg, i) for i, d in enumerate(lg.thickness_m)])
    if "snow" in results:
        table("wet snow at 0 °C", ["density (kg/m³)", "liquid (%)", "snow (mm)"],
              [([f"{r:g}", f"{100 * w:g}", f"{d * 1e3:g}"], lg, i)
               for r, w, lg in results["snow"] for i, d in enumerate(lg.thickness_m)])
    if "dust" in results:
        lg = results["dust"]
        table("dry dust (rough value)", ["dust (mm)"],
              [([f"{d * 1e3:g}"], lg, i) for i, d in enumerate(lg.thickness_m)])
    if "finish" in results:
        table("finishes", ["material", "coat (µm)"],
              [([lg.material, f"{d * 1e6:g}"], lg, i) for lg in results["finish"]
               for i, d in enumerate(lg.thickness_m)])


def weather(
    what: str = typer.Option(",".join(WHATS), "--what",
                             help="scenarios, comma list of: " + ", ".join(WHATS)),
    freq: str = typer.Option("76-81", "--freq", help="frequencies in GHz: LO-HI (with "
                             "--freq-points, edges included) or a comma list (GHz here, Hz "
                             "in rcs --freq)"),
    freq_points: int = typer.Option(6, "--freq-points", help="frequencies across a LO-HI "
                                    "range (default 6: 76, 77, ..., 81 GHz)"),
    leg: float = typer.Option(0.1, "--leg", help="leg length of the trihedral in m"),
    water_um: str = typer.Option("0,25,50,100,150,200,300,400,500", "--water-um",
                                 help="water-film thicknesses in µm (0-10000)"),
    temperatures_c: str = typer.Option("0,10,20,30,40", "--temperatures-c",
                                       help="water temperatures in °C (-10 to 60)"),
    ice_mm: str = typer.Option("0,0.25,0.5,1,2,3,4,5", "--ice-mm",
                               help="ice thicknesses in mm (0-10)"),
    ice_temperature_c: float = typer.Option(-5.0, "--ice-temperature-c",
                                            help="ice temperature in °C (-40 to 0)"),
    snow_fraction: str = typer.Option("0,0.02,0.05,0.1,0.15,0.2", "--snow-fraction",
                                      help="liquid water of wet snow by volume, 0-1 "
                                           "(0.2 = 20 %)"),
    snow_density: str = typer.Option("300,500", "--snow-density",
                                     help="bulk densities of wet snow in kg/m³"),
    snow_mm: str = typer.Option("1,2,5", "--snow-mm", help="snow thicknesses in mm (0-10)"),
    dust_mm: str = typer.Option("0,0.1,0.25,0.5,1,1.5,2", "--dust-mm",
                                help="dust thicknesses in mm (0-10)"),
    finish: str = typer.Option("paint,powder", "--finish",
                               help="finish materials, comma list (paint, powder, pc, ..., "
                                    "custom(EPS,TAND) with its parentheses quoted)"),
    finish_um: str = typer.Option("0,25,50,80,100,150,200,300,500", "--finish-um",
                                  help="finish thicknesses in µm (0-10000)"),
    highway: bool = typer.Option(False, "--highway", help="the worst over the highway's "
                                 "incidence window (appendix A, 5 × 5 directions) instead "
                                 "of boresight"),
    json_out: bool = typer.Option(False, "--json", help="print the records as JSON"),
    out: str = typer.Option(None, "--out", help="write every loss as netCDF (.nc; an "
                            "existing file is replaced only if cornercal wrote it)"),
    quiet: bool = typer.Option(False, "--quiet", "--no-progress", help=QUIET_HELP),
) -> None:
    """Loss of a wet, iced, snowed-on, dusty or painted trihedral against the layer."""
    from geometry.materials import get_material, split_layers, wet_snow
    from reports.atomic import atomic_path, check_writable
    from reports.commands.progress import Reporter
    from validation.weather import losses as W

    whats = _whats(what)
    freqs = parse_freq(freq, freq_points)
    if not (isinstance(leg, int | float) and math.isfinite(leg) and 0 < leg <= 10):
        raise InputError("--leg", "a leg length in (0, 10] m", leg)
    if out is not None:
        if Path(out).suffix.lower() != ".nc":
            raise InputError("--out", "must end in .nc (netCDF)", out)
        check_writable(Path(out))
    plan = {}
    if "water" in whats:
        temps = _numbers("--temperatures-c", temperatures_c, "°C", -10.0, 60.0)
        plan["water"] = (_numbers("--water-um", water_um, "µm", 0.0, 1e4), temps)
    if "ice" in whats:
        if not (math.isfinite(ice_temperature_c) and -40.0 <= ice_temperature_c <= 0.0):
            raise InputError("--ice-temperature-c", "within [-40, 0] °C", ice_temperature_c)
        plan["ice"] = _numbers("--ice-mm", ice_mm, "mm", 0.0, 10.0)
    if "snow" in whats:
        fr = _numbers("--snow-fraction", snow_fraction, "(volume fraction)", 0.0, 0.99)
        dens = _numbers("--snow-density", snow_density, "kg/m³", 1.0, 1000.0)
        for r in dens:  # every mix physically possible, before any solve
            for w in fr:
                wet_snow(r, w, "--snow-density/--snow-fraction")
        plan["snow"] = (fr, dens, _numbers("--snow-mm", snow_mm, "mm", 0.0, 10.0))
    if "dust" in whats:
        plan["dust"] = _numbers("--dust-mm", dust_mm, "mm", 0.0, 10.0)
    if "finish" in whats:
        mats = [get_material(m.strip(), "--finish").name for m in split_layers(finish)
                if m.strip()]
        if not mats:
            raise InputError("--finish", "a comma list of materials", finish)
        for m in mats:
            get_material(m, "--finish").evaluate(freqs, 20.0, "--finish")
        plan["finish"] = (mats, _numbers("--finish-um", finish_um, "µm", 0.0, 1e4))

    theta = phi = None
    if highway:
        theta, phi = W.highway_window(5)
        where = "worst over the highway window (5 × 5 directions), VV/HH"
    else:
        where = "boresight, worst of VV/HH"
    n_dirs = 25 if highway else 1
    count = {"water": lambda p: len(p[0]) * len(p[1]), "ice": len, "dust": len,
             "snow": lambda p: len(p[0]) * len(p[1]) * len(p[2]),
             "finish": lambda p: len(p[0]) * len(p[1])}
    n_solves = sum(count[k](v) for k, v in plan.items())
    reporter = Reporter(quiet)
    reporter.estimate(f"weather: {', '.join(plan)}: {n_solves} layer solves × {len(freqs)} "
                      f"frequencies × {n_dirs} direction{'s' if n_dirs > 1 else ''}",
                      n_solves * SECONDS_PER_SOLVE * n_dirs ** 0.5)
    bar = reporter.bar(n_solves, "weather", "solve")
    kw = dict(leg_m=float(leg), theta_rad=theta, phi_rad=phi, progress=bar.update)
    results: dict = {}
    try:
        if "water" in plan:
            d_um, temps = plan["water"]
            results["water"] = [(t, W.loss_grid("water", [d * 1e-6 for d in d_um], freqs,
                                                temperature_c=t, **kw)) for t in temps]
        if "ice" in plan:
            results["ice"] = W.loss_grid("ice", [d * 1e-3 for d in plan["ice"]], freqs,
                                         temperature_c=ice_temperature_c, **kw)
        if "snow" in plan:
            fr, dens, d_mm = plan["snow"]
            results["snow"] = [(r, w, W.loss_grid(W.snow_material(r, w),
                                                  [d * 1e-3 for d in d_mm], freqs,
                                                  temperature_c=0.0, **kw))
                               for r in dens for w in fr]
        if "dust" in plan:
            results["dust"] = W.loss_grid("dust", [d * 1e-3 for d in plan["dust"]], freqs,
                                          temperature_c=20.0, **kw)
        if "finish" in plan:
            mats, d_um = plan["finish"]
            results["finish"] = [W.loss_grid(m, [d * 1e-6 for d in d_um], freqs,
                                             temperature_c=20.0, **kw) for m in mats]
    finally:
        bar.close()
    settings = {"leg_m": float(leg), "freq_ghz": [f / 1e9 for f in freqs],
                "directions": "highway window 5 x 5" if highway else "boresight",
                "ice_temperature_c": float(ice_temperature_c), "snow_temperature_c": 0.0,
                "finish_temperature_c": 20.0, "dust_temperature_c": 20.0}
    if out is not None:
        from rcs_solver.dataset import write_netcdf

        ds = _dataset(results, settings)
        with atomic_path(Path(out)) as tmp:
            write_netcdf(ds, tmp)
        reporter.line(f"wrote {out} ({', '.join(results)})")
    if json_out:
        records = []
        for _t, lg in results.get("water", []):
            records += [_record("water", lg, i) for i in range(len(lg.thickness_m))]
        for key in ("ice", "dust"):
            if key in results:
                lg = results[key]
                records += [_record(key, lg, i) for i in range(len(lg.thickness_m))]
        for r, w, lg in results.get("snow", []):
            records += [_record("snow", lg, i, density_kg_m3=r, liquid_fraction=w)
                        for i in range(len(lg.thickness_m))]
        for lg in results.get("finish", []):
            records += [_record("finish", lg, i) for i in range(len(lg.thickness_m))]
        typer.echo(json.dumps({"settings": settings, "records": records}))
    elif out is None:
        _print_tables(results, [f / 1e9 for f in freqs], where)


def register(app: typer.Typer) -> None:
    """Add the ``weather`` command to ``app``."""
    app.command("weather")(weather)

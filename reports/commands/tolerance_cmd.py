"""``cornercal tolerance``: the manufacturing tolerance table (issue 6).

For each leg size, the largest spread of the dihedral-angle errors (independent per angle, and
the seed's common δ beside it), of the leg length and of the installation orientation
(σ_θ = σ_φ) for which the solver-computed RCS loss stays within ``--loss-budget-db`` at every
frequency of ``--band`` with probability ``--confidence``; beside it the seed's "second peak"
value of Table 3.1. The search is :mod:`validation.montecarlo.tolerance` (SI); degrees, mm, GHz
and dB live here. ``--json`` prints one record per leg with every field; ``--out table.csv`` or
``table.md`` writes the table atomically; otherwise a rich table. Progress goes to stderr.
``--workers N`` / ``--scheduler ADDRESS`` run every (leg, family) search at once on Dask, their
solves in chunks of realizations on the workers (:mod:`reports.commands.engine_options`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from pathlib import Path

import typer

from geometry.errors import InputError
from reports.atomic import CSV_MARK_COLUMN, MARKDOWN_MARK
from reports.commands.engine_options import (
    SCHEDULER_HELP,
    WORKERS_HELP,
    check_engine_options,
    engine_for,
)
from reports.commands.progress import QUIET_HELP

#: The columns of the CSV / markdown / terminal table: (record key, header, format).
COLUMNS = (
    ("leg_m", "leg (m)", "{:.3g}"),
    ("sigma_dihedral_deg", "σ_δ indep. (deg)", "{:.3f}"),
    ("dihedral_confidence", "conf.", "{:.4f}"),
    ("sigma_dihedral_common_deg", "σ_δ common (deg)", "{:.3f}"),
    ("sigma_leg_mm", "σ_l (mm)", "{:.3f}"),
    ("sigma_orientation_deg", "σ_θ = σ_φ (deg)", "{:.3f}"),
    ("thesis_second_peak_deg", "Table 3.1 second peak (deg)", "{:.2f}"),
    ("second_peak_sinc4_deg", "second peak, sinc⁴ MC (deg)", "{:.2f}"),
    ("realizations", "n", "{:d}"),
    ("seed", "seed", "{:d}"),
)
FAMILY_KEYS = {"dihedral": "sigma_dihedral_deg", "dihedral_common": "sigma_dihedral_common_deg",
               "leg": "sigma_leg_mm", "orientation": "sigma_orientation_deg"}


def parse_legs(text: str) -> tuple[float, ...]:
    legs = []
    for part in text.split(","):
        try:
            v = float(part.strip())
        except ValueError:
            raise InputError("--leg", "a comma list of leg lengths in m, e.g. 0.1,0.2,0.3",
                             text) from None
        if not (math.isfinite(v) and v > 0):
            raise InputError("--leg", "leg lengths must be positive (m)", part.strip())
        legs.append(v)
    return tuple(legs)


def parse_band(text: str) -> tuple[float, float]:
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*-\s*([0-9]*\.?[0-9]+)\s*", text)
    if not m:
        raise InputError("--band", "LO-HI in GHz, e.g. 76-77", text)
    lo, hi = float(m.group(1)), float(m.group(2))
    if not (1.0 <= lo <= 300.0 and 1.0 <= hi <= 300.0):
        raise InputError("--band", "both edges within 1-300 GHz", text)
    if hi < lo:
        raise InputError("--band", "LO-HI with LO <= HI (GHz)", text)
    return lo * 1e9, hi * 1e9


def _out_format(out: str | None) -> str | None:
    if out is None:
        return None
    suffix = Path(out).suffix.lower()
    if suffix not in (".csv", ".md"):
        raise InputError("--out", "a file ending in .csv or .md", out)
    return suffix[1:]


def _cell(rec: dict, key: str, fmt: str) -> str:
    v = rec.get(key)
    if v is None:
        return "-"
    text = fmt.format(v)
    fam = next((f for f, k in FAMILY_KEYS.items() if k == key), None)
    if fam is not None and rec.get(f"{fam}_at_limit"):
        text = "≥ " + text  # still within budget at the searched limit
    return text


def _columns(records: list[dict]):
    return [c for c in COLUMNS if any(r.get(c[0]) is not None for r in records)]


def to_csv(records: list[dict]) -> str:
    cols = _columns(records)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    extra = ["dihedral_confidence_se", "dihedral_confidence_cp_lower"]
    for fam in ("dihedral_common", "leg", "orientation"):
        extra += [f"{fam}_confidence", f"{fam}_confidence_cp_lower", f"{fam}_at_limit"]
    extra = [e for e in extra if any(e in r for r in records)]
    # The last column marks the table as cornercal's (reports.atomic: only such a file is
    # replaced); a column, not a comment line, so that every CSV reader still reads it.
    w.writerow([c[0] for c in cols] + extra + ["loss_budget_db", "confidence_target",
                                                 "band_ghz", "seconds", CSV_MARK_COLUMN])
    version = _version()
    for r in records:
        w.writerow([r.get(c[0]) for c in cols] + [r.get(e) for e in extra]
                   + [r["loss_budget_db"], r["confidence_target"],
                      "-".join(f"{b:g}" for b in r["band_ghz"]), f"{r['seconds']:.1f}",
                      version])
    return buf.getvalue()


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("cornercal")
    except PackageNotFoundError:
        return "unknown"


def to_markdown(records: list[dict]) -> str:
    r0 = records[0]
    cols = _columns(records)
    mode = "conservative (Clopper–Pearson lower bound ≥ target)" if r0["conservative"] \
        else "empirical fraction ≥ target"
    lines = [
        MARKDOWN_MARK,  # an HTML comment: not rendered; marks the file as cornercal's
        "# cornercal tolerance",
        "",
        f"Loss budget {r0['loss_budget_db']:g} dB at confidence {r0['confidence_target']:g} "
        f"({mode}) at every frequency of {r0['band_ghz'][0]:g}–{r0['band_ghz'][1]:g} GHz "
        f"({', '.join(f'{f:g}' for f in r0['freqs_ghz'])} GHz); seed {r0['seed']}, "
        f"{r0['realizations']} realizations per spread (common random numbers), "
        f"{r0['polarization']}, {r0['rays_per_wavelength']:g} rays/λ, PO-SBR all orders. "
        "σ_δ indep.: three independent dihedral errors; common: one δ on all three (seed 3.58); "
        f"σ_l: {r0['leg_mode']} leg error; orientation σ_θ = σ_φ. \"≥\": within budget at the "
        "searched limit. conf.: fraction within budget at σ_δ indep.",
        "",
        "| " + " | ".join(c[1] for c in cols) + " |",
        "|" + "|".join("---" for _ in cols) + "|",
    ]
    for r in records:
        lines.append("| " + " | ".join(_cell(r, k, f) for k, _, f in cols) + " |")
    lines.append("")
    lines.append("Achieved confidence at the reported tolerance (± binomial SE; one-sided "
                 f"{r0['cp_level']:g} Clopper–Pearson lower bound):")
    lines.append("")
    for r in records:
        parts = []
        for fam in FAMILY_KEYS:
            if f"{fam}_confidence" in r:
                parts.append(f"{fam} {r[f'{fam}_confidence']:.4f} ± "
                             f"{r[f'{fam}_confidence_se']:.4f} "
                             f"(≥ {r[f'{fam}_confidence_cp_lower']:.4f})")
        lines.append(f"- l = {r['leg_m']:g} m: " + "; ".join(parts)
                     + f"; {r['seconds']:.0f} s")
    return "\n".join(lines) + "\n"


def _print_table(records: list[dict]) -> None:
    from rich.console import Console
    from rich.table import Table

    r0 = records[0]
    table = Table(title=f"cornercal tolerance: {r0['loss_budget_db']:g} dB at "
                        f"{r0['confidence_target']:g} over {r0['band_ghz'][0]:g}-"
                        f"{r0['band_ghz'][1]:g} GHz (seed {r0['seed']}, "
                        f"n = {r0['realizations']})")
    cols = _columns(records)
    for _, head, _ in cols:
        table.add_column(head, overflow="fold")
    for r in records:
        table.add_row(*[_cell(r, k, f) for k, _, f in cols])
    Console().print(table)


def tolerance(
    leg: str = typer.Option(..., "--leg", help="leg lengths in m, comma list (e.g. 0.1,0.2)"),
    band: str = typer.Option(None, "--band", help="radar band LO-HI in GHz, e.g. 76-77 "
                             "(GHz here, Hz in rcs --freq); default 76-77, and 76-81 with "
                             "--defects coating alone"),
    loss_budget_db: float = typer.Option(1.0, "--loss-budget-db",
                                         help="largest allowed RCS loss in dB (> 0; 1 = "
                                              "1 dB below the ideal)"),
    confidence: float = typer.Option(0.99, "--confidence",
                                     help="probability of staying within budget, in (0, 1)"),
    realizations: int = typer.Option(
        None, "--realizations",
        help="realizations per spread (common random numbers); default 1000 with --families, "
             "and with --defects the least that proves the confidence (299 at 0.99; a smaller "
             "number is raised to it)"),
    seed: int = typer.Option(0, "--seed", help="random seed of the draws (recorded)"),
    rays_per_wavelength: float = typer.Option(
        10.0, "--rays-per-wavelength", help="solver ray density, ray tubes per wavelength at "
        "the highest frequency (rays only)"),
    band_points: int = typer.Option(3, "--band-points",
                                    help="frequencies across the band, edges included"),
    families: str = typer.Option(
        None, "--families",
        help="the legacy table of spreads σ: a comma list of these families: dihedral, "
             "dihedral_common, leg, orientation (--json then prints one record per leg)"),
    defects: str = typer.Option(
        None, "--defects",
        help="the drawing-units table (default when --families is not given): a comma list "
             "of these defects: dihedral, leg, orientation, flatness, roughness, seam (default "
             "all); limits in arcmin and degrees, mm, µm (Rq and Ra); and coating: the "
             "largest uniform thickness of --material on all three plates (exact, "
             "deterministic, in µm; not in the default)"),
    material: str = typer.Option(
        None, "--material", help="the finish of --defects coating: powder (default), paint, "
                                 "any registered material (ptfe, pc, abs, pmma, dust, ice, "
                                 "...) or custom(EPS,TAND)"),
    temperature_c: float = typer.Option(
        20.0, "--temperature-c", help="temperature of the coating in °C (default 20; each "
                                      "material's model has its range)"),
    corr_mm: float = typer.Option(5.0, "--corr-mm",
                                  help="correlation length LC of the roughness (mm)"),
    classes: bool = typer.Option(
        False, "--classes", help="which ISO 2768-1 angle classes (f, m, c, v) and ISO 2768-2 "
                                 "flatness classes (H, K, L) meet the budget, per leg"),
    combined: bool = typer.Option(
        True, "--combined/--no-combined",
        help="the combined row: all defects at their limits, on an independent sample"),
    leg_mode: str = typer.Option("common", "--leg-mode",
                                 help="common: one leg error for all three legs; independent"),
    conservative: bool = typer.Option(
        False, "--conservative",
        help="require the 95 % Clopper-Pearson lower bound of the confidence >= --confidence"),
    verify: bool = typer.Option(True, "--verify/--no-verify",
                                help="solve every realization at the reported tolerance"),
    json_out: bool = typer.Option(False, "--json", help="print a list of records (JSON)"),
    out: str = typer.Option(None, "--out", help="write the table to a .csv or .md file (an "
                            "existing file is replaced only if cornercal wrote it)"),
    no_progress: bool = typer.Option(False, "--quiet", "--no-progress", help=QUIET_HELP),
    method: str = typer.Option(
        "auto", "--method", help="engine of the flat-plate rows (orientation, legs, dihedral): "
        "rays, beams (exact polygon beams) or auto (= beams); bowed, rough or gapped plates "
        "are solved by rays whatever it says. Each record's 'method' says which ran."),
    workers: int | None = typer.Option(None, "--workers", help=WORKERS_HELP),
    scheduler: str | None = typer.Option(None, "--scheduler", help=SCHEDULER_HELP),
) -> None:
    """Manufacturing tolerance table: largest error spreads within an RCS loss budget."""
    from reports.atomic import atomic_path, check_writable
    from validation.montecarlo.tolerance import ToleranceConfig, tolerance_table

    check_engine_options(workers, scheduler)
    if families is None:  # the drawing-units table (issue 13)
        from reports.commands.defect_table import run_defect_table

        run_defect_table(leg=leg, band=band, loss_budget_db=loss_budget_db,
                         confidence=confidence, realizations=realizations, seed=seed,
                         rays_per_wavelength=rays_per_wavelength, band_points=band_points,
                         defects=defects, corr_mm=corr_mm, classes=classes, combined=combined,
                         json_out=json_out, out=out, no_progress=no_progress,
                         leg_mode=leg_mode, conservative=conservative,
                         engine=lambda: engine_for(workers, scheduler), method=method,
                         material=material, temperature_c=temperature_c)
        return
    if material is not None:
        raise InputError("--material", "applies to --defects coating, not to --families",
                         material)
    band = "76-77" if band is None else band
    if defects is not None:
        raise InputError("--defects", "cannot be combined with --families (the legacy table)",
                         defects)
    realizations = 1000 if realizations is None else realizations
    fmt = _out_format(out)
    if out is not None:
        check_writable(Path(out))
    config = ToleranceConfig(
        legs_m=parse_legs(leg), band_hz=parse_band(band), loss_budget_db=loss_budget_db,
        confidence=confidence, realizations=realizations, seed=seed,
        band_points=band_points,
        families=tuple(f.strip() for f in families.split(",") if f.strip()),
        leg_mode=leg_mode, conservative=conservative, verify=verify,
        rays_per_wavelength=rays_per_wavelength, method=method).validate()

    from reports.commands.progress import Reporter, StageBar

    reporter = Reporter(quiet=no_progress)
    stages = len(config.legs_m) * len(config.families)
    reporter.estimate(f"tolerance: {len(config.legs_m)} legs × {len(config.families)} "
                      f"families ({stages} searches), {config.realizations} realizations × "
                      f"{config.band_points} frequencies per solve step",
                      estimate_seconds(stages, config.realizations, config.band_points))
    bars = StageBar(reporter, stages, "tolerance")
    try:
        with engine_for(workers, scheduler):
            records = tolerance_table(config, progress=bars.update)
    finally:
        bars.close()
    if out is not None:
        text = to_csv(records) if fmt == "csv" else to_markdown(records)
        with atomic_path(Path(out)) as tmp:
            tmp.write_text(text, encoding="utf-8")
    if json_out:
        typer.echo(json.dumps(records, indent=2))
    elif out is None:
        _print_table(records)
    else:
        reporter.line(f"{out}: {len(records)} legs, "
                      f"{sum(r['seconds'] for r in records):.0f} s")


#: Cost model of a tolerance search (:mod:`reports.commands.progress`): solves of one search,
#: in units of the realizations (the bracket and bisection evaluate the undecided ones again
#: and again; 2 measured for dihedral and orientation at 299 realizations), and seconds per
#: solve and frequency (beams, one direction; rows solved by rays, flatness and roughness,
#: take longer than this model says).
SOLVES_PER_REALIZATION = 2.0
SECONDS_PER_SOLVE_FREQUENCY = 6e-4


def estimate_seconds(searches: int, realizations: int, band_points: int) -> float:
    """The cost model's seconds of ``searches`` searches (about; they are adaptive)."""
    return (searches * realizations * SOLVES_PER_REALIZATION * max(band_points, 1)
            * SECONDS_PER_SOLVE_FREQUENCY)


def register(app: typer.Typer) -> None:
    """Add the ``tolerance`` command to ``app``."""
    app.command("tolerance")(tolerance)

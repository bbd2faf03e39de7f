"""The drawing-units tolerance table of ``cornercal tolerance --defects`` as markdown, CSV, JSON.

Input: the dict of :func:`validation.montecarlo.defect_tolerance.defect_tolerance_table`. Each
format carries cornercal's mark (reports/atomic.py): markdown a first-line HTML comment, CSV a
last column ``cornercal_version``, JSON a first key ``written_by``.
"""

from __future__ import annotations

import csv
import io
import json

from reports.atomic import CSV_MARK_COLUMN, MARKDOWN_MARK

UNIT_TEXT = {"arcmin": "arcmin", "mm": "mm", "deg": "deg", "um": "µm"}


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("cornercal")
    except PackageNotFoundError:
        return "unknown"


def limit_text(row: dict) -> str:
    text = f"{row['limit']:.3g} {UNIT_TEXT[row['unit']]}"
    if row["defect"] == "coating":
        text = f"{row['material']} {row['limit']:.4g} µm"
    if row["defect"] == "dihedral":
        text += f" ({row['limit_deg']:.3f}°)"
    if row["defect"] == "roughness":
        text = f"Rq {text} (Ra {row['limit_ra_um']:.3g} µm, LC {row['corr_mm']:g} mm)"
    if row["defect"] == "flatness" and "limit_any_surface" in row:
        text = (f"smooth-shape T {text} (decided by {row['deciding_shape']}); any surface "
                f"T {row['limit_any_surface']:.3g} mm; random shapes T "
                f"{row['limit_random']:.3g} mm")
    if row.get("at_limit"):
        text = "≥ " + text
    return text


def to_json(table: dict) -> str:
    return json.dumps({"written_by": f"cornercal {_version()}", **table}, indent=2)


def to_csv(table: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = ["leg_m", "defect", "limit", "unit", "limit_deg", "limit_ra_um", "corr_mm",
            "worst_loss_db", "confidence", "confidence_kind", "confidence_target",
            "fraction_within", "passes", "realizations", "at_limit", "statistic",
            "limit_any_surface", "limit_random", "deciding_shape", "deciding_loss_db",
            "material", "temperature_c", "grid_step_um"]
    w.writerow(["section"] + cols + [CSV_MARK_COLUMN])
    version = _version()
    for r in table["rows"]:
        w.writerow(["limit"] + [r.get(c) for c in cols] + [version])
    for c in table.get("combined", []):
        w.writerow(["combined", c["leg_m"], "+".join(c["defects"]), 1.0, "x table limits",
                    None, None, None, c["loss_db_at_confidence"], c["confidence"],
                    "one-sided Clopper-Pearson lower bound, independent sample",
                    table["settings"]["confidence"], c["fraction_within"], None,
                    c["realizations"], None, "all defects at their limits", None, None, None,
                    None, None, None, None, version])
        w.writerow(["combined_scaled", c["leg_m"], "+".join(c["defects"]), c["scale"],
                    "x table limits", None, None, None, c["scaled_loss_db_at_confidence"],
                    c["scaled_confidence"], "one-sided Clopper-Pearson lower bound",
                    table["settings"]["confidence"], None, None, c["realizations"], None,
                    "the common scale of all limits that meets the budget", None, None, None,
                    None, None, None, None, version])
    for c in table.get("classes", []):
        w.writerow([f"class {c['standard']}", c["leg_m"], f"{c['quantity']} {c['class']}",
                    c["value"], c["unit"], None, None, None, c["worst_loss_db"],
                    c.get("confidence"), c["basis"], table["settings"]["confidence"], None,
                    None, None, None, "meets" if c["meets_budget"] else "fails", None, None,
                    None, None, None, None, None, version])
    return buf.getvalue()


def to_markdown(table: dict) -> str:
    s = table["settings"]
    n_note = (f"{s['realizations']} realizations per limit (the least that can prove "
              f"{s['confidence']:g} at {s['cp_level']:g} is {s['realizations_minimum']}"
              + (f"; raised from the {s['realizations_asked']} asked" if
                 0 < s["realizations_asked"] < s["realizations"] else "") + ")")
    if table["rows"] and all(r["defect"] == "coating" for r in table["rows"]):
        head = (f"Loss budget {s['loss_budget_db']:g} dB at every frequency of "
                f"{s['band_ghz'][0]:g}–{s['band_ghz'][1]:g} GHz, VV and HH, boresight: "
                "uniform coatings, solved exactly (beam engine), no Monte Carlo and no "
                "confidence level.")
        lines = [MARKDOWN_MARK, "# cornercal tolerance: limits in a drawing's units", "", head,
                 "", "| leg (m) | defect | limit | what the limit is | worst loss (dB) "
                 "| confidence |", "|---|---|---|---|---|---|"]
        lines += [f"| {r['leg_m']:g} | coating | {limit_text(r)} | {r['statistic']} | "
                  f"{r['worst_loss_db']:.2f} | deterministic |" for r in table["rows"]]
        return "\n".join(lines + _coating_lines(table["rows"])) + "\n"
    lines = [
        MARKDOWN_MARK,
        "# cornercal tolerance: limits in a drawing's units",
        "",
        f"Loss budget {s['loss_budget_db']:g} dB at every frequency of "
        f"{s['band_ghz'][0]:g}–{s['band_ghz'][1]:g} GHz "
        f"({', '.join(f'{f:g}' for f in s['freqs_ghz'])} GHz), confidence "
        f"{s['confidence']:g} as a guarantee: a limit holds when the one-sided "
        f"{s['cp_level']:g} Clopper–Pearson lower bound of the fraction within budget reaches "
        f"it; {n_note}; seed {s['seed']}; {s['polarization']}, {s['rays_per_wavelength']:g} "
        f"rays/λ, orders {s['orders']}. Each defect alone, the others nominal. "
        f"{s['ra_rq']}.",
        "",
        "| leg (m) | defect | limit | what the limit is | worst loss at the confidence (dB) "
        "| confidence (guaranteed) |",
        "|---|---|---|---|---|---|",
    ]
    for r in table["rows"]:
        conf = ("deterministic" if r["confidence_kind"].startswith("deterministic")
                else f"≥ {r['confidence']:.4f} ({r['passes']}/{r['realizations']})")
        lines.append(f"| {r['leg_m']:g} | {r['defect']} | {limit_text(r)} | {r['statistic']} "
                     f"| {r['worst_loss_db']:.2f} | {conf} |")
    flat = [r for r in table["rows"] if r["defect"] == "flatness" and "limit_any_surface" in r]
    if flat:
        lines += ["", "## Flatness: three limits, each for its own set of parts", "",
                  "| leg (m) | smooth-shape limit | decided by (loss at the limit) "
                  "| any-surface bound | random-shape quantile |", "|---|---|---|---|---|"]
        for r in flat:
            lines.append(f"| {r['leg_m']:g} | T {r['limit']:.3g} mm | {r['deciding_shape']} "
                         f"({r['deciding_loss_db']:.2f} dB) | T {r['limit_any_surface']:.3g} mm "
                         f"| T {r['limit_random']:.3g} mm at ≥ {r['confidence']:.4f} |")
        lines += ["", "- **smooth-shape limit** (the table's limit, used by the ISO 2768-2 "
                  "verdicts): every plate filling a zone ≤ T with any shape of the named family "
                  "(pillow bow, cylindrical bends about each plate edge, saddle, twist, lifted "
                  "edge, lifted corner, each inward and outward) stays within budget across the "
                  "band, and the random six-mode shapes do at the confidence;",
                  "- **any-surface bound**: any surface inside the zone (smooth or not) keeps "
                  "at least cos(Δ/2) of the triple-bounce amplitude, Δ = 2kT·Σcos θᵢ (a phase "
                  "screen: rays not steered by slopes; see docs/defects.md);",
                  "- **random-shape quantile**: the random six-mode shapes alone, at the "
                  "confidence (Clopper–Pearson)."]
        for r in flat:
            for f in r.get("findings", []):
                lines.append(f"- finding (l = {r['leg_m']:g} m): {f}")
    lines += _coating_lines(table["rows"])
    if table.get("combined"):
        lines += ["", "## Combined: all defects at their limits (independent sample, seed "
                  f"{s['combined_seed']})", ""]
        for c in table["combined"]:
            scaled = ", ".join(f"{d} {v:.3g} {UNIT_TEXT[c['units'][d]]}"
                               for d, v in c["scaled_limits"].items())
            lines.append(
                f"- l = {c['leg_m']:g} m: loss at the confidence "
                f"{c['loss_db_at_confidence']:.2f} dB, exceeding the budget by "
                f"{c['exceeds_budget_by_db']:.2f} dB (guaranteed fraction within budget "
                f"≥ {c['confidence']:.4f}); the scaled-down set × {c['scale']:.3f} meets it "
                f"({c['scaled_loss_db_at_confidence']:.2f} dB, ≥ "
                f"{c['scaled_confidence']:.4f}): {scaled}")
    if table.get("classes"):
        lines += ["", "## ISO 2768 general-tolerance classes", "",
                  "| leg (m) | standard | class | value | worst loss (dB) | meets the budget "
                  "| basis |", "|---|---|---|---|---|---|---|"]
        for c in table["classes"]:
            lines.append(f"| {c['leg_m']:g} | {c['standard']} | {c['class']} | "
                         f"{c['value']:.3g} {UNIT_TEXT[c['unit']]} | {c['worst_loss_db']:.2f} | "
                         f"{'yes' if c['meets_budget'] else 'no'} | {c['basis']} |")
        lines += ["", "ISO 2768-1:1989 Table 3 (angular dimensions, by the shorter side: the "
                  "leg); ISO 2768-2:1989 Table 1 (flatness, by the longer side: the "
                  "hypotenuse l√2). The ISO 2768-2 verdicts use the smooth-shape flatness limit: a "
                  "class meets when its zone is within it and, solved at the class's zone, "
                  "every family shape and the random shapes stay within budget."]
    return "\n".join(lines) + "\n"


def _coating_lines(rows) -> list[str]:
    """The markdown section of the coating rows: the set of parts each limit holds for, the
    first crossing, and the grid."""
    coats = [r for r in rows if r["defect"] == "coating"]
    if not coats:
        return []
    lines = ["", "## Coatings: exact, deterministic (uniform finish, no Monte Carlo)", ""]
    for r in coats:
        lines.append(
            f"- l = {r['leg_m']:g} m, {r['material']}: {'≥ ' if r['at_limit'] else ''}"
            f"{r['limit']:.4g} µm (worst loss there {r['worst_loss_db']:.3f} dB at "
            f"{r['worst_freq_ghz']:.2f} GHz). Holds for {r['holds_for']}. The loss is not "
            "monotonic in thickness (the layer resonates every half wavelength in it): "
            "the limit is the first crossing of the budget, and thicker coatings that "
            f"pass again are not offered. Grid: {r['thickness_points']} thicknesses "
            f"{r['grid_step_um']:.3g} µm apart (the standing-wave period in the layer at "
            f"{r['band_ghz'][1]:g} GHz, normal incidence, / {r['points_per_period']}), "
            f"the crossing bisected; largest change between neighbours "
            f"{r['grid_largest_step_db']:.3f} dB, smallest margin below the limit "
            f"{r['grid_smallest_margin_db']:.3f} dB; {len(r['freqs_ghz'])} frequencies."
            + (" The material's values are rough (typical, no single source)."
               if r.get("rough_value") else ""))
    return lines


def print_table(table: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title="cornercal tolerance (drawing units)")
    for col in ("leg (m)", "defect", "limit", "worst loss dB", "confidence"):
        t.add_column(col, overflow="fold")
    for r in table["rows"]:
        t.add_row(f"{r['leg_m']:g}", r["defect"], limit_text(r), f"{r['worst_loss_db']:.2f}",
                  "deterministic" if r["confidence_kind"].startswith("deterministic")
                  else f"≥ {r['confidence']:.4f}")
    for c in table.get("combined", []):
        t.add_row(f"{c['leg_m']:g}", "combined", "table limits",
                  f"{c['loss_db_at_confidence']:.2f}", f"≥ {c['confidence']:.4f}")
        t.add_row(f"{c['leg_m']:g}", "combined, scaled", f"× {c['scale']:.3f}",
                  f"{c['scaled_loss_db_at_confidence']:.2f}",
                  f"≥ {c['scaled_confidence']:.4f}")
    for c in table.get("classes", []):
        t.add_row(f"{c['leg_m']:g}", f"{c['standard']} {c['class']}",
                  f"{c['value']:.3g} {UNIT_TEXT[c['unit']]}", f"{c['worst_loss_db']:.2f}",
                  "meets" if c["meets_budget"] else "fails")
    Console().print(t)


def _out_format(out: str | None) -> str | None:
    from pathlib import Path

    from geometry.errors import InputError

    if out is None:
        return None
    suffix = Path(out).suffix.lower()
    if suffix not in (".csv", ".md", ".json"):
        raise InputError("--out", "a file ending in .md, .csv or .json", out)
    return suffix[1:]


def run_defect_table(*, leg, band, loss_budget_db, confidence, realizations, seed,
                     rays_per_wavelength, band_points, defects, corr_mm, classes, combined,
                     json_out, out, no_progress, leg_mode, conservative,
                     engine=None, method="auto", material=None, temperature_c=20.0) -> None:
    """``cornercal tolerance`` without ``--families``: parse, run, print and write.

    ``engine``: a context-manager factory (``engine_for(workers, scheduler)``) around the
    table's solves; ``None``: in-process. The ``coating`` family (``material``, default
    powder, at ``temperature_c``) is exact and deterministic: its rows come from
    :func:`validation.weather.finish_limit`, one per leg, after the other defects' rows (the
    combined row and the classes do not include it). ``band`` None: 76-81 GHz when coating is
    the only family, else 76-77 GHz."""
    import math
    from pathlib import Path

    from geometry.errors import InputError
    from reports.atomic import check_writable
    from reports.commands.tolerance_cmd import parse_band, parse_legs
    from validation.montecarlo.defect_tolerance import (
        DEFECTS,
        DefectToleranceConfig,
        defect_tolerance_table,
    )

    if leg_mode != "common":
        raise InputError("--leg-mode", "applies to the legacy --families table only", leg_mode)
    # the drawing-units table always guarantees the confidence (Clopper-Pearson) and raises a
    # small --realizations to the least that can prove it; with --conservative (the legacy
    # flag) a number too small to prove it is refused instead
    if realizations is not None and (isinstance(realizations, bool) or realizations < 1):
        raise InputError("--realizations", "must be a whole number >= 1 (omit it for the "
                         "least that proves the confidence)", realizations)
    if conservative and realizations is not None and 0 < confidence < 1:
        from validation.montecarlo.defect_tolerance import min_realizations

        need = min_realizations(confidence)
        if realizations < need:
            raise InputError("--realizations", f"--conservative needs at least {need} "
                             "realizations at this confidence", realizations)
    fmt = _out_format(out)
    if out is not None:
        check_writable(Path(out))
    if not (isinstance(corr_mm, (int, float)) and math.isfinite(corr_mm) and corr_mm > 0):
        raise InputError("--corr-mm", "must be a correlation length > 0 mm", corr_mm)
    names = DEFECTS if defects is None else tuple(d.strip() for d in defects.split(",")
                                                   if d.strip())
    coated = COATING in names
    names = tuple(n for n in names if n != COATING)
    if material is not None and not coated:
        raise InputError("--material", "applies to --defects coating (the finish's material)",
                         material)
    if band is None:
        band = "76-81" if coated and not names else "76-77"
    if coated:
        from geometry.materials import get_material
        from reports.commands.coating_options import check_temperature

        material = get_material("powder" if material is None else material, "--material").name
        temperature_c = check_temperature(temperature_c)
        get_material(material, "--material").evaluate(parse_band(band), temperature_c)
        if not (isinstance(loss_budget_db, int | float) and math.isfinite(loss_budget_db)
                and loss_budget_db > 0):
            raise InputError("--loss-budget-db", "must be > 0 dB", loss_budget_db)
    if not names:
        _coating_only(leg=leg, band=band, loss_budget_db=loss_budget_db, material=material,
                      temperature_c=temperature_c, json_out=json_out, out=out, fmt=fmt,
                      no_progress=no_progress, confidence=confidence, seed=seed)
        return
    config = DefectToleranceConfig(
        legs_m=parse_legs(leg), band_hz=parse_band(band), loss_budget_db=loss_budget_db,
        confidence=confidence, realizations=0 if realizations is None else realizations,
        seed=seed, band_points=band_points, defects=names, corr_m=corr_mm * 1e-3,
        classes=classes, combined=combined,
        rays_per_wavelength=rays_per_wavelength, method=method).validate()
    import contextlib

    from reports.commands.progress import Reporter, StageBar
    from reports.commands.tolerance_cmd import estimate_seconds

    reporter = Reporter(quiet=no_progress)
    n_legs, n_def = len(config.legs_m), len(config.defects)
    stages = n_legs * (n_def + ("flatness" in config.defects)
                       + (bool(config.combined) and n_def > 1)
                       + (3 + 2 * ("flatness" not in config.defects) if config.classes else 0))
    n = config.n_realizations()
    reporter.estimate(f"tolerance: {n_legs} leg{'s' if n_legs != 1 else ''} × {n_def} defects "
                      f"({stages} searches), {n} realizations × {config.band_points} "
                      "frequencies per solve step", estimate_seconds(stages, n,
                                                                     config.band_points))
    bars = StageBar(reporter, stages, "tolerance")
    try:
        with (engine() if engine is not None else contextlib.nullcontext()):
            table = defect_tolerance_table(config, progress=bars.update)
    finally:
        bars.close()
    if coated:
        table["rows"] += coating_rows(config.legs_m, config.band_hz, loss_budget_db, material,
                                      temperature_c, Reporter(quiet=no_progress))
    _emit(table, json_out, out, fmt, reporter)


def _emit(table: dict, json_out: bool, out, fmt, reporter) -> None:
    from pathlib import Path

    import typer

    from reports.atomic import atomic_path

    if out is not None:
        text = {"csv": to_csv, "md": to_markdown, "json": to_json}[fmt](table)
        with atomic_path(Path(out)) as tmp:
            tmp.write_text(text, encoding="utf-8")
        reporter.line(f"wrote {out}")
    if json_out:
        typer.echo(json.dumps(table))
    elif out is None:
        print_table(table)


#: The finish family of ``--defects`` (exact, deterministic; :mod:`validation.weather`).
COATING = "coating"


def coating_rows(legs_m, band_hz, loss_budget_db, material, temperature_c, reporter) -> list:
    """One :func:`validation.weather.finish_limit` record per leg (a bar over the legs)."""
    from reports.commands.progress import StageBar
    from validation.weather import finish_limit

    bars = StageBar(reporter, len(legs_m), "tolerance coating")
    rows = []
    try:
        for leg in legs_m:
            label = f"l={leg:g} m {material}"
            rows.append(finish_limit(material, loss_budget_db, band_hz=band_hz, leg_m=leg,
                                     temperature_c=temperature_c,
                                     progress=lambda k, label=label: bars.update(label, k)))
    finally:
        bars.close()
    return rows


def _coating_only(*, leg, band, loss_budget_db, material, temperature_c, json_out, out, fmt,
                  no_progress, confidence, seed) -> None:
    """``--defects coating`` alone: the finish rows, no Monte Carlo."""
    from reports.commands.progress import Reporter
    from reports.commands.tolerance_cmd import parse_band, parse_legs

    legs, band_hz = parse_legs(leg), parse_band(band)
    reporter = Reporter(quiet=no_progress)
    reporter.estimate(f"tolerance: {len(legs)} leg{'s' if len(legs) != 1 else ''} × coating "
                      f"({material}), exact beam solves of a thickness grid",
                      COATING_SECONDS * len(legs))
    rows = coating_rows(legs, band_hz, loss_budget_db, material, temperature_c, reporter)
    table = {"rows": rows, "combined": [], "classes": [],
             "settings": {"legs_m": list(legs), "band_ghz": [b / 1e9 for b in band_hz],
                          "freqs_ghz": rows[0]["freqs_ghz"], "loss_budget_db": loss_budget_db,
                          "confidence": confidence, "cp_level": 0.95, "realizations": 1,
                          "realizations_asked": 0, "realizations_minimum": 1,
                          "required_within_budget": 1, "seed": seed, "combined_seed": seed + 1,
                          "polarization": "VV and HH", "orders": "1,2,3,4",
                          "rays_per_wavelength": 0.0, "method": "beams",
                          "material": material, "temperature_c": temperature_c,
                          "ra_rq": "coating only: deterministic, no Monte Carlo"}}
    _emit(table, json_out, out, fmt, reporter)


#: Cost model of one coating row (s): about 45 beam solves of a 3-triangle trihedral, each
#: with about 120 frequencies (0.07 s each on one core of a 2-vCPU AMD EPYC).
COATING_SECONDS = 3.0

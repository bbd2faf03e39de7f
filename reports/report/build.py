"""Build the validation report of a profile into a folder, all or nothing.

``build_report("quick", Path("build/report"))`` runs the report-side sections
(:data:`reports.report.sections.SECTIONS`, sizing first) and the validation suites of the profile
(:mod:`validation.checks`), then writes::

    DIR/index.html         the page: summary at the top, one part per suite, provenance at the foot
    DIR/checks.json        every check: {"name", "value", "expected", "tolerance", "passed", ...}
    DIR/provenance.json    versions, git commit, Mitsuba variant, seeds, settings, timings
    DIR/tables/*.csv       checks.csv (all checks), <part>_checks.csv, and the parts' tables
    DIR/figures/*.png      one figure per dataset (reports.report.figures)
    DIR/data/*.nc          the datasets behind the figures (netCDF; small ones also as CSV)

Everything is written into a temporary folder beside DIR and moved into place at the end, so a
failed or interrupted build leaves DIR as it was. A suite that raises is reported as a failed
check ("<suite> ran to completion") with its traceback, and the others still run; Ctrl-C stops
the build and writes nothing.
"""

from __future__ import annotations

import csv
import datetime as dt
import json
import math
import os
import re
import shutil
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from geometry.errors import InputError
from reports.atomic import current_umask
from reports.report import figures as figs
from reports.report import provenance as prov
from reports.report.sections import SECTIONS, Table
from validation.checks import PROFILES, Check, crashed, tally

MARKER = ".cornercal-report"
#: Datasets up to this many cells (and at most 2 dimensions) are also written as CSV.
MAX_CSV_CELLS = 200_000
#: Rows of a table shown in the page (the CSV has all of them).
MAX_HTML_ROWS = 200


@dataclass
class Part:
    """One suite or section, run: what the page shows for it."""

    name: str
    title: str
    kind: str  # "section" or "suite"
    checks: list[Check] = field(default_factory=list)
    datasets: dict = field(default_factory=dict)
    tables: list[Table] = field(default_factory=list)
    seconds: float = 0.0
    error: str = ""


# -- progress ----------------------------------------------------------------------------------

class Progress:
    """Progress of the build on stderr: a rich bar on a terminal, plain lines otherwise."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self._bar = None
        self._task = None
        self._phase = ""
        self._total = 0
        self._done = 0
        if not enabled:
            return
        from rich.console import Console

        self._console = Console(stderr=True)
        if self._console.is_terminal:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            from rich.progress import Progress as RichProgress

            # elapsed and remaining (rich's estimate from the items done so far: suites differ
            # in length, so it is rough until a few are done)
            self._bar = RichProgress(TextColumn("[bold]{task.fields[phase]}"), BarColumn(),
                                     MofNCompleteColumn(), TextColumn("{task.description}"),
                                     TimeElapsedColumn(), TimeRemainingColumn(),
                                     console=self._console, transient=True)
            self._bar.start()

    def phase(self, name: str, total: int) -> None:
        self._phase, self._total, self._done = name, total, 0
        if self._bar is not None:
            if self._task is not None:
                self._bar.remove_task(self._task)
            self._task = self._bar.add_task("", total=max(total, 1), phase=name)

    def step(self, label: str) -> None:
        """Announce the next item of the current phase (the previous one is done)."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(self._task, completed=self._done, description=label)
        else:
            print(f"report: {self._phase} {self._done + 1}/{self._total}: {label}",
                  file=sys.stderr, flush=True)
        self._done += 1

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


# -- selection and running ---------------------------------------------------------------------

def available(profile: str) -> list[tuple[str, str, str, Callable]]:
    """(name, title, kind, run) of the sections and suites of ``profile``, in report order."""
    from validation.suites.registry import suites

    if profile not in PROFILES:
        raise InputError("--profile", f"must be one of {', '.join(PROFILES)}", profile)
    out = [(s.name, s.title, "section", s.run) for s in SECTIONS if profile in s.profiles]
    out += [(s.name, s.title, "suite", s.run) for s in suites(profile)]
    return out


def select(profile: str, only: list[str] | None) -> list[tuple[str, str, str, Callable]]:
    parts = available(profile)
    if not only:
        return parts
    names = [p[0] for p in parts]
    for name in only:
        if name not in names:
            raise InputError("--suite", f"must be a suite of profile {profile}: "
                             + ", ".join(names), name)
    return [p for p in parts if p[0] in only]


def _run_part(profile: str, name: str, title: str, kind: str, run: Callable) -> Part:
    part = Part(name, title, kind)
    t0 = time.perf_counter()
    try:
        result = run(profile)
    except Exception as exc:  # noqa: BLE001 - one broken suite must not hide the others
        part.error = traceback.format_exc()
        part.checks = [crashed(name, exc)]  # the failed check of validation.checks.run_one
    else:
        part.checks = [c if c.suite else Check(**{**c.__dict__, "suite": name})
                       for c in result.checks]
        part.datasets = dict(result.datasets or {})
        part.error = getattr(result, "error", "") or ""  # a suite that ran run_one itself
        part.tables = list(getattr(result, "tables", []) or [])
    part.seconds = time.perf_counter() - t0
    return part


# -- writing -----------------------------------------------------------------------------------

def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "x"


def _attr(value):
    if isinstance(value, bool | np.bool_):
        return int(value)
    if value is None:
        return ""
    if isinstance(value, str | int | float | np.integer | np.floating):
        return value
    if isinstance(value, list | tuple | np.ndarray):
        arr = np.asarray(value)
        if arr.dtype.kind in "iuf" and arr.ndim == 1:
            return arr
    return str(value)


def write_dataset(ds, path: Path) -> None:
    """netCDF with complex variables split (``<name>_real``/``<name>_imag``), attrs made plain."""
    from rcs_solver.dataset import netcdf_engine

    out = ds.copy()
    for name in list(out.variables):
        var = out[name]
        if np.iscomplexobj(var.values) and name in out.data_vars:
            out[name + "_real"] = var.real.assign_attrs(var.attrs)
            out[name + "_imag"] = var.imag.assign_attrs(var.attrs)
            out = out.drop_vars(name)
    for name in out.variables:
        out[name].attrs = {k: _attr(v) for k, v in out[name].attrs.items()}
        if out[name].dtype.kind == "b":
            out[name] = out[name].astype("i1").assign_attrs(out[name].attrs)
    out.attrs = {k: _attr(v) for k, v in out.attrs.items()}
    out.to_netcdf(path, engine=netcdf_engine())


def _dataset_frame(ds):
    """A pandas DataFrame of ``ds`` when it is small and at most 2-D, else None."""
    if len(ds.dims) > 2 or not ds.data_vars:
        return None
    cells = int(np.prod([ds.sizes[d] for d in ds.dims])) * max(len(ds.data_vars), 1)
    if cells > MAX_CSV_CELLS:
        return None
    flat = ds.copy()
    for name in list(flat.data_vars):
        if np.iscomplexobj(flat[name].values):
            flat[name + "_real"] = flat[name].real
            flat[name + "_imag"] = flat[name].imag
            flat = flat.drop_vars(name)
    return flat.to_dataframe().reset_index() if ds.dims else flat.to_dataframe()


def _write_csv(path: Path, header: list[str], rows) -> None:
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)


CHECK_COLUMNS = ["suite", "kind", "name", "value", "expected", "tolerance", "unit", "passed",
                 "source", "note"]


def _check_rows(checks: list[Check]):
    for c in checks:
        j = c.to_json()
        yield ["" if j[k] is None else j[k] for k in CHECK_COLUMNS]


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—" if v is None else str(v)
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _cell(v) -> str:
    if isinstance(v, float | np.floating):
        return _fmt(float(v))
    return str(v)


def _table_from_dataset(name: str, ds) -> Table | None:
    frame = _dataset_frame(ds)
    if frame is None:
        return None
    rows = [[_cell(v) for v in row] for row in frame.itertuples(index=False)]
    return Table(name, figs.caption_of(ds) or name, [str(c) for c in frame.columns], rows)


def _write_page(tmp: Path, context: dict) -> None:
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(Path(__file__).parent / "templates"),
                             autoescape=True, undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True)
    html = env.get_template("index.html.j2").render(**context)
    (tmp / "index.html").write_text(html, encoding="utf-8")


def _check_view(c: Check, anchor: str) -> dict:
    """A check or finding as the page shows it (numbers formatted, anchor for links)."""
    j = c.to_json()
    return {**j, "anchor": anchor, "value_s": _fmt(j["value"]), "expected_s": _fmt(j["expected"]),
            "tolerance_s": _fmt(j["tolerance"]), "failed": c.failed}


def _part_view(tmp: Path, p: Part, warnings: list[str], progress: Progress) -> dict:
    """Write the CSVs, data and figures of one part; return what the page shows for it."""
    stem = _safe(p.name)
    view = {"name": p.name, "title": p.title, "kind": p.kind, "anchor": f"part-{stem}",
            "seconds": p.seconds, "error": p.error, **tally(p.checks), "figures": [],
            "tables": [], "data": [], "checks_csv": f"tables/{stem}_checks.csv"}
    _write_csv(tmp / view["checks_csv"], CHECK_COLUMNS, _check_rows(p.checks))
    views = [_check_view(c, f"check-{stem}-{k}") for k, c in enumerate(p.checks)]
    view["checks"] = [v for v in views if v["kind"] != "finding"]
    view["findings"] = [v for v in views if v["kind"] == "finding"]
    tables = list(p.tables)
    for ds_name, ds in p.datasets.items():
        progress.step(f"{p.name}/{ds_name}")
        file = _safe(f"{p.name}_{ds_name}")
        entry = {"nc": f"data/{file}.nc", "csv": ""}
        write_dataset(ds, tmp / entry["nc"])
        frame = _dataset_frame(ds)
        if frame is not None:
            entry["csv"] = f"data/{file}.csv"
            frame.to_csv(tmp / entry["csv"], index=False)
        view["data"].append(entry)
        fig = figs.render(ds, tmp / "figures" / f"{file}.png")
        if fig.kind == "table":
            table = _table_from_dataset(ds_name, ds)
            if table is not None:
                tables.append(table)
            else:
                warnings.append(f"{p.name}/{ds_name}: figure_kind table, but the dataset is "
                                "too large or has more than 2 dimensions: no table")
        if fig.path is not None:
            view["figures"].append({"name": ds_name, "src": f"figures/{file}.png",
                                    "caption": fig.caption})
        elif fig.error:
            warnings.append(f"{p.name}/{ds_name}: no figure ({fig.error})")
        warnings.extend(f"{p.name}/{ds_name}: {w}" for w in fig.warnings)
    for t in tables:
        csv_name = f"tables/{_safe(f'{p.name}_{t.name}')}.csv"
        _write_csv(tmp / csv_name, t.header, t.rows)
        view["tables"].append({"title": t.title, "note": t.note, "header": t.header,
                               "rows": t.rows[:MAX_HTML_ROWS], "csv": csv_name,
                               "truncated": len(t.rows) > MAX_HTML_ROWS})
    return view


def _write_all(tmp: Path, parts: list[Part], profile: str, only: list[str] | None,
               started: dt.datetime, t_start: float, progress: Progress) -> dict:
    """Write every file of the report into ``tmp``; return the summary counts (``tally``).

    Summary: {"profile", "selected", "n_checks", "n_passed", "n_failed", "n_findings",
    "warnings"}: findings (kind "finding") count apart, never as passed or failed.
    """
    for sub in ("data", "figures", "tables"):
        (tmp / sub).mkdir()
    all_checks = [c for p in parts for c in p.checks]
    warnings: list[str] = []
    progress.phase("figures", sum(len(p.datasets) for p in parts))
    views = [_part_view(tmp, p, warnings, progress) for p in parts]

    progress.phase("page", 1)
    progress.step("checks.json, provenance, index.html")
    checks_json = [c.to_json() for c in all_checks]
    (tmp / "checks.json").write_text(json.dumps(checks_json, indent=2, ensure_ascii=False),
                                     encoding="utf-8")
    _write_csv(tmp / "tables" / "checks.csv", CHECK_COLUMNS, _check_rows(all_checks))
    summary = {"profile": profile, "selected": only or [], **tally(all_checks),
               "warnings": warnings}
    record = prov.collect(profile=profile, selected=only or None,
                          suite_seconds={p.name: p.seconds for p in parts},
                          datasets={p.name: p.datasets for p in parts}, started_utc=started,
                          wall_s=time.perf_counter() - t_start)
    record["engine"] = _engine_record()
    (tmp / "provenance.json").write_text(json.dumps(record, indent=2, default=str),
                                         encoding="utf-8")
    failed = [c for v in views for c in v["checks"] if c["failed"]]
    head = _headline(tmp, parts, all_checks, warnings)
    _write_page(tmp, {"summary": summary, "parts": reading_order(views), "failed": failed,
                      "warnings": warnings, "provenance": record, "headline": head,
                      "by_suite": sorted(views, key=lambda v: (-v["n_failed"],
                                                               _read_rank(v["name"])))})
    (tmp / MARKER).write_text(json.dumps({"profile": profile,
                                          "started_utc": record["started_utc"]}) + "\n")
    return summary


# -- the first screen --------------------------------------------------------------------------

#: The order of the parts in the page: what a radar engineer reads first (the reflector against
#: eq. 2.2, the reference targets, the defects and tolerances), the supporting studies after,
#: the arithmetic of the sizing and the geometry round trips last. Parts not named keep their
#: run order after these.
READ_ORDER = ("ruck", "reference_targets", "defects", "non_orth", "chapter3", "montecarlo",
              "driveby", "estimators", "sizing", "taylor", "geometry")


def _read_rank(name: str) -> int:
    return READ_ORDER.index(name) if name in READ_ORDER else len(READ_ORDER)


def reading_order(views: list[dict]) -> list[dict]:
    """The parts as the page shows them (:data:`READ_ORDER`; stable for the others)."""
    return sorted(views, key=lambda v: _read_rank(v["name"]))


def _boresight_rows(parts: list[Part]) -> list[dict]:
    """The headline's boresight σ: solver ± uncertainty against eq. 2.2 per leg and frequency
    (the ruck suite's ``ruck_boresight`` dataset), the 0.1 m leg at 77 GHz first."""
    ds = next((p.datasets["ruck_boresight"] for p in parts
               if "ruck_boresight" in p.datasets), None)
    if ds is None:
        return []
    rows = []
    for leg in ds["leg"].values:
        for f in ds["freq"].values:
            cell = ds.sel(leg=leg, freq=f)
            solver = float(cell["sigma_solver3_dbsm"])
            eq22 = float(cell["sigma_eq22_dbsm"])
            unc = float(cell["uncertainty_db"])
            rows.append({"leg_mm": float(leg) * 1e3, "freq_ghz": float(f) / 1e9,
                         "solver": solver, "unc": unc, "eq22": eq22, "delta": solver - eq22,
                         "within": abs(solver - eq22) <= unc})
    rows.sort(key=lambda r: (abs(r["leg_mm"] - 100) > 1e-6, abs(r["freq_ghz"] - 77) > 1e-6))
    return rows


def _rows(ds) -> list[dict]:
    """The rows of a table dataset (dimension ``row``), each a dict of its variables."""
    return [{v: ds[v].values[k] for v in ds.data_vars} for k in range(ds.sizes.get("row", 0))]


def _tolerance_rows(parts: list[Part]) -> dict:
    """The tolerance verdicts: the drawing-units limits and the ISO 2768 classes of the defects
    suite (full profile), as the headline's short lists."""
    out = {"limits": [], "classes": [], "caption": ""}
    for p in parts:
        limits = p.datasets.get("defects_tolerance")
        if limits is not None:
            out["caption"] = figs.caption_of(limits)
            for r in _rows(limits):
                out["limits"].append({"defect": str(r.get("defect", "")),
                                      "statistic": str(r.get("statistic", "")),
                                      "limit": _cell(r.get("limit", "")),
                                      "unit": str(r.get("unit", "")),
                                      "worst_loss_db": _cell(r.get("worst_loss_db", ""))})
        classes = p.datasets.get("defects_tolerance_classes")
        if classes is not None:
            for r in _rows(classes):
                out["classes"].append({"standard": str(r.get("standard", "")),
                                       "cls": str(r.get("class", "")),
                                       "quantity": str(r.get("quantity", "")),
                                       "tolerance": _cell(r.get("tolerance", "")),
                                       "worst_loss_db": _cell(r.get("worst_loss_db", "")),
                                       "meets": str(r.get("meets_budget", "")) == "yes"})
    return out


def _headline(tmp: Path, parts: list[Part], checks: list[Check], warnings: list[str]) -> dict:
    """What the first screen shows: the boresight σ against eq. 2.2, the solver against the
    closed forms as one figure, the tolerance verdicts; the counts by suite come from the
    parts' views."""
    head = {"boresight": _boresight_rows(parts), "figure": None, "caption": "",
            "tolerance": _tolerance_rows(parts)}
    try:
        fig, caption = figs.summary_figure(checks)
        if fig is not None:
            src = "figures/summary_solver_vs_closed_forms.png"
            fig.savefig(tmp / src, dpi=100)
            head["figure"], head["caption"] = src, caption
            head["n_closed_form"] = len(figs.closed_form_checks(checks))
    except Exception as exc:  # noqa: BLE001 - the headline figure must not sink the report
        warnings.append(f"headline: no summary figure ({type(exc).__name__}: {exc})")
    return head


# -- the output folder -------------------------------------------------------------------------

def check_out_dir(out: Path) -> Path:
    """Resolve ``--out``; refuse anything but a new or empty folder or a pure earlier report.

    The rule (the folder's marker lists every file in it) is
    :func:`reports.atomic.check_out_dir`.
    """
    from reports.atomic import check_out_dir as check

    return check(out)


def _move_into_place(tmp: Path, out: Path) -> None:
    """List the report's files in its marker and rename it into place (reports.atomic)."""
    from reports.atomic import replace_dir

    replace_dir(tmp, out)


def _engine_record() -> dict:
    """Where the campaigns ran: the engine ``report --workers/--scheduler`` made current."""
    from validation.compute import current

    return current().describe()


def build_report(profile: str, out: Path, only: list[str] | None = None,
                 progress: Progress | None = None) -> dict:
    """Run the profile's sections and suites (or those named in ``only``) and write the report.

    Returns {"profile", "out", "n_checks", "n_passed", "n_failed", "n_findings", "n_consistency",
    "checks_json"} (findings count apart: never passed, never failed).
    Raises :class:`InputError` for a bad profile, suite name or output folder, before any work.
    """
    progress = progress or Progress(enabled=False)
    started = dt.datetime.now(dt.UTC)
    t_start = time.perf_counter()
    chosen = select(profile, only)
    out = check_out_dir(out)
    tmp = None
    try:
        progress.phase("suites", len(chosen))
        parts = []
        for name, title, kind, run in chosen:
            progress.step(name)
            parts.append(_run_part(profile, name, title, kind, run))
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
        os.chmod(tmp, 0o777 & ~current_umask())
        summary = _write_all(tmp, parts, profile, only, started, t_start, progress)
        _move_into_place(tmp, out)
        tmp = None
    finally:
        progress.close()
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return {"profile": profile, "out": str(out), "n_checks": summary["n_checks"],
            "n_passed": summary["n_passed"], "n_failed": summary["n_failed"],
            "n_findings": summary["n_findings"],
            "n_consistency": summary.get("n_consistency", 0),
            "checks_json": str(out / "checks.json")}



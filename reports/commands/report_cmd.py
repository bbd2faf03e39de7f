"""``cornercal report``: regenerate the validation report of a profile into a folder.

``cornercal report --profile quick|full --out DIR [--suite NAME ...] [--json]`` runs the
report-side sections and the validation suites of the profile (``--suite`` picks some of them;
repeat it) and writes DIR/index.html, DIR/checks.json, DIR/provenance.json, DIR/tables/*.csv,
DIR/figures/*.png and DIR/data/*.nc, all at once at the end (see reports/report/build.py).
Progress goes to stderr. ``--workers N`` / ``--scheduler ADDRESS`` run the suites' campaigns on
Dask (the current engine, :func:`validation.compute.active`). ``--json`` prints
{"profile", "out", "n_checks", "n_passed", "n_failed", "n_findings", "checks_json"}: a finding
(a thesis number beside cornercal's value, kind "finding") counts neither as passed nor as
failed. Exit code 0 when every check passes,
1 when any fails, 2 on bad input.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from reports.commands.engine_options import (
    SchedulerOpt,
    WorkersOpt,
    check_engine_options,
    engine_for,
)
from reports.commands.progress import QuietOpt

#: Cost model of ``report`` (reports.commands.progress): seconds of a whole profile on 2
#: cores (README: quick under 5 min, full about 25 min); a --suite selection: a fifth.
REPORT_SECONDS = {"quick": 240.0, "full": 1500.0}


def register(app: typer.Typer) -> None:
    """Add the ``report`` command to ``app``."""

    @app.command("report")
    def report(
        profile: Annotated[str, typer.Option("--profile", help="quick | full")] = "quick",
        out: Annotated[Path, typer.Option(
            "--out", help="the report folder (created; an earlier report there is replaced)")
        ] = Path("build/report"),
        suite: Annotated[list[str] | None, typer.Option(
            "--suite", help="run only this suite or section (repeatable); default: all of "
            "the profile")] = None,
        list_suites: Annotated[bool, typer.Option(
            "--list", help="list the suites of the profile and exit")] = False,
        json_out: Annotated[bool, typer.Option(
            "--json", help="print a JSON summary on stdout")] = False,
        workers: WorkersOpt = None,
        scheduler: SchedulerOpt = None,
        quiet: QuietOpt = False,
    ) -> None:
        """Regenerate the validation report (HTML, checks.json, tables, figures, data)."""
        from reports.report.build import Progress, available, build_report, check_out_dir, select

        if list_suites:
            rows = [{"name": n, "title": t, "kind": k} for n, t, k, _ in available(profile)]
            if json_out:
                typer.echo(json.dumps(rows, indent=2))
            else:
                for r in rows:
                    typer.echo(f"{r['name']:<24} {r['kind']:<8} {r['title']}")
            return
        only = list(suite or []) or None
        check_engine_options(workers, scheduler)
        if workers is not None or scheduler is not None:
            select(profile, only)  # bad input before any cluster starts
            check_out_dir(out)
        from reports.commands.progress import Reporter

        reporter = Reporter(quiet)
        if profile in REPORT_SECONDS and not reporter.quiet:
            select(profile, only)  # bad input first: an error is then the only line
            check_out_dir(out)
            reporter.estimate(f"report --profile {profile}"
                              + (f" ({len(only)} of its suites and sections)" if only else ""),
                              REPORT_SECONDS[profile] * (0.2 if only else 1.0))
        with engine_for(workers, scheduler):  # the suites' campaigns run on it
            summary = build_report(profile, out, only=only,
                                   progress=Progress(enabled=not reporter.quiet))
        if json_out:
            typer.echo(json.dumps(summary, indent=2))
        else:
            findings = summary.get("n_findings", 0)
            typer.echo(f"{summary['n_passed']}/{summary['n_checks']} checks passed "
                       f"({summary['n_failed']} failed"
                       + (f", {findings} finding{'s' if findings != 1 else ''} beside them"
                          if findings else "")
                       + f"); report: {summary['out']}/index.html")
            if summary["n_failed"]:
                checks = json.loads(Path(summary["checks_json"]).read_text(encoding="utf-8"))
                for c in checks:
                    if c.get("kind", "check") == "check" and not c["passed"]:
                        typer.echo(f"FAIL  {c.get('suite', '')}: {c['name']}: value "
                                   f"{c['value']}, expected {c['expected']} ± {c['tolerance']}")
        if summary["n_failed"]:
            raise typer.Exit(code=1)

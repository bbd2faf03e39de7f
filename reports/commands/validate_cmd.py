"""``cornercal validate``: run the validation suites of a profile and report their checks.

``--profile quick`` (default) or ``full``; ``--json`` prints a list of records
``{"name", "value", "expected", "tolerance", "passed", "kind", ...}``
(validation.checks.Check.to_json); otherwise a table and a summary line. Two kinds of record:
a *check* (PASS or FAIL) and a *finding* (FINDING: a number printed in the thesis beside
cornercal's checked value; never a pass or a fail, see validation.checks.finding). A suite that
raises is one failed check "<suite> ran to completion" and the other suites still run
(validation.checks.run_one). An estimate line and a bar over the suites go to stderr
(``--quiet``: neither). Exit code 0 when every check passes, 1
when any check fails (findings never change it), 2 on bad input.
"""

from __future__ import annotations

import json
import time

import typer

from geometry.errors import InputError
from reports.commands.progress import QuietOpt


def run_validate(profile: str, progress=None) -> list:
    """All records of ``profile`` (a flat list of validation.checks.Check, findings included)."""
    from validation.checks import PROFILES

    if profile not in PROFILES:
        raise InputError("--profile", f"one of {'|'.join(PROFILES)}", profile)
    from validation.suites.registry import run_suites  # imports (registers) every suite

    results = run_suites(profile, progress=progress)
    return [c for r in results.values() for c in r.checks]


def status_of(c) -> str:
    """PASS, FAIL or FINDING."""
    if c.kind == "finding":
        return "FINDING"
    return "PASS" if c.passed else "FAIL"


def _num(v, fmt: str = ".6g") -> str:
    return "—" if v is None else format(v, fmt)


def _print_table(checks) -> None:
    try:
        from rich.console import Console
        from rich.table import Table
    except ImportError:  # pragma: no cover
        for c in checks:
            tol = "" if c.tolerance is None else f" ± {_num(c.tolerance, '.3g')}"
            typer.echo(f"{status_of(c):<8} {c.suite}: {c.name}  {_num(c.value)} "
                       f"(expected {_num(c.expected)}{tol} {c.unit})")
        return
    colour = {"PASS": "green", "FAIL": "red", "FINDING": "yellow"}
    table = Table(title="cornercal validate", show_lines=False)
    for col in ("suite", "check", "value", "expected / thesis", "tol", "unit", ""):
        table.add_column(col, overflow="fold")
    for c in checks:
        s = status_of(c)
        table.add_row(c.suite, c.name, _num(c.value), _num(c.expected),
                      _num(c.tolerance, ".3g"), c.unit, f"[{colour[s]}]{s}[/{colour[s]}]")
    Console().print(table)


def summary_line(checks, seconds: float, profile: str) -> str:
    """'PASS: 60/60 checks passed, 9 findings (12.3 s, profile quick)'."""
    from validation.checks import tally

    t = tally(checks)
    findings = (f", {t['n_findings']} finding{'s' if t['n_findings'] != 1 else ''} beside "
                "them" if t["n_findings"] else "")
    status = "PASS" if t["n_failed"] == 0 else "FAIL"
    return (f"{status}: {t['n_passed']}/{t['n_checks']} checks passed{findings} "
            f"({seconds:.1f} s, profile {profile})")


def register(app: typer.Typer) -> None:
    """Add the ``validate`` command to ``app``."""

    @app.command("validate")
    def validate(
        profile: str = typer.Option("quick", "--profile", help="quick | full"),
        json_out: bool = typer.Option(False, "--json", help="print the checks as a JSON list"),
        quiet: QuietOpt = False,
    ) -> None:
        """Run the validation checks (solver vs closed forms and the thesis's laws)."""
        from reports.commands.progress import Reporter
        from reports.commands.report_cmd import REPORT_SECONDS
        from validation.suites.registry import suites

        t0 = time.perf_counter()
        n_suites = len(suites(profile))  # a bad --profile is refused here, the only line
        reporter = Reporter(quiet)
        # the report's cost model: its suites are the bulk of a report's time
        if profile in REPORT_SECONDS:
            reporter.estimate(f"validate --profile {profile}", REPORT_SECONDS[profile])
        with reporter.bar(n_suites, "validate", "suite") as bar:
            started = []

            def progress(name: str) -> None:  # called before each suite: the last one is done
                if started:
                    bar.update(1)
                started.append(name)
                bar.set_postfix_str(name)

            checks = run_validate(profile, progress)
            if started:
                bar.update(1)
        if json_out:
            typer.echo(json.dumps([c.to_json() for c in checks], ensure_ascii=False))
        else:
            _print_table(checks)
            typer.echo(summary_line(checks, time.perf_counter() - t0, profile))
        if any(c.failed for c in checks):
            raise typer.Exit(1)

"""Shared test settings: hypothesis profiles, the repository root, and the validation gate.

The gate (issue 19 §5): the session fixtures ``quick_report`` and ``full_report`` run
``cornercal report --profile quick|full`` once per test session (every test that needs a
profile's report shares that one run), and ``pytest_terminal_summary`` prints, just above
pytest's own result line, how many checks of each profile passed, e.g.
``validation checks: quick 99/99 passed, full 180/180 passed``. The tests in
tests/test_gate_profiles.py fail, and with them the run and CI, when any check of a profile fails.
``--gate-reports DIR`` gates on reports already built (DIR/quick, DIR/full) instead.

Both reports start as background processes as soon as the tests are collected (only the
profiles some selected test needs), and the tests that need them run last: the profiles then
build while every other test runs (on CI's 2 cores the full profile's single-threaded suites,
the estimators above all, overlap the test suite), and a gate test waits for its report only
at the end. The full profile runs as two such processes started together, its estimators
suite (long single-threaded numpy work) in one and every other part of the profile in the
other (:class:`SplitReport`), and the gate reads the checks of both. The checks are those of
``cornercal report``: every suite runs in a ``cornercal report`` process of its own profile.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

ROOT = Path(__file__).resolve().parents[1]

# The default run is derandomized: the same examples every time, so CI cannot turn red on a
# new random draw. `pytest --hypothesis-profile=stress` explores 20x more, randomly.
settings.register_profile("default", deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("stress", deadline=None, max_examples=2000,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("default")


def isolated_cli(monkeypatch, capsys, command_module, *prefix: str):
    """The real ``reports.cli.main`` on an app that holds only ``command_module``'s commands.

    Returns ``run(*args) -> (exit code, stdout, stderr)``; ``prefix`` (e.g. the sub-command's
    name) goes before ``args``. Other commands' modules cannot break such a test.
    """
    import typer

    from reports import cli

    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)

    @app.callback()
    def _root() -> None:
        """test app"""

    monkeypatch.setattr(cli, "app", app)
    monkeypatch.setattr(cli, "_register_commands", lambda *_: command_module.register(app))

    def run(*args):
        with pytest.raises(SystemExit) as exc:
            cli.main([*prefix, *map(str, args)])
        out = capsys.readouterr()
        return exc.value.code, out.out, out.err

    return run


# -- the validation gate -----------------------------------------------------------------------

GATE_PROFILES = ("quick", "full")
#: Wall-clock limits of one profile's report from its start: hang guards only (quick ~5 min,
#: full ~30 min on 2 cores beside the other tests), far above the normal run, never a measure
#: of speed.
GATE_TIMEOUT_S = {"quick": 2400, "full": 4800}
_GATE = pytest.StashKey[dict]()


@dataclass
class GateReport:
    """One profile's report as the gate sees it: checks.json's records and the exit code."""

    profile: str
    records: list[dict] = field(default_factory=list)
    returncode: int | None = None  # None: a report built earlier (--gate-reports)
    stderr: str = ""
    out: Path | None = None


class BackgroundReport:
    """``cornercal report --profile PROFILE --out OUT --json [--suite S ...]`` started in a
    subprocess now; :meth:`result` waits for it (at most ``timeout_s`` from the start) and reads
    its checks."""

    def __init__(self, profile: str, out: Path, timeout_s: float,
                 suites: list[str] | None = None):
        import tempfile
        import time

        self.profile, self.out, self.timeout_s = profile, out, timeout_s
        self.started = time.monotonic()
        self._stderr = tempfile.TemporaryFile(mode="w+", encoding="utf-8")
        cmd = [sys.executable, "-m", "reports.cli", "report", "--profile", profile, "--out",
               str(out), "--json"]
        for name in suites or []:
            cmd += ["--suite", name]
        self.proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL,
                                     stderr=self._stderr, text=True,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})

    def result(self) -> GateReport:
        import time

        left = max(1.0, self.timeout_s - (time.monotonic() - self.started))
        try:
            code = self.proc.wait(timeout=left)
        except subprocess.TimeoutExpired:  # a hang: no checks, and the headline says so
            self.proc.kill()
            self.proc.wait()
            return GateReport(self.profile, stderr=f"report --profile {self.profile} hung: "
                              f"killed after {self.timeout_s:g} s", out=self.out)
        self._stderr.seek(0)
        rep = load_report(self.profile, self.out)
        rep.returncode, rep.stderr = code, self._stderr.read()
        return rep

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


class SplitReport:
    """One profile's report as two processes started together: the suites of
    :data:`OWN_PROCESS` (long single-threaded numpy work: the estimators' Monte Carlo) in one,
    every other suite and section of the profile in the other, so that on 2 cores the first
    runs beside the second instead of after it. Between them they run exactly the profile's
    parts (:func:`reports.report.build.select`); :meth:`result` merges their checks (the
    exit code: the larger of the two), and ``out`` is the second one's folder."""

    def __init__(self, profile: str, out: Path, timeout_s: float):
        from reports.report.build import select

        names = [name for name, *_ in select(profile, None)]
        alone = [n for n in names if n in OWN_PROCESS]
        rest = [n for n in names if n not in OWN_PROCESS]
        self.profile = profile
        self.parts = [BackgroundReport(profile, out, timeout_s, rest)]
        if alone:
            self.parts.append(BackgroundReport(profile, out.parent / f"{out.name}-own",
                                               timeout_s, alone))

    def result(self) -> GateReport:
        reps = [part.result() for part in self.parts]
        codes = [r.returncode for r in reps]
        merged = GateReport(self.profile, [rec for r in reps for rec in r.records],
                            None if None in codes else max(codes),
                            "\n".join(r.stderr for r in reps), reps[0].out)
        if any(not r.records for r in reps):  # one part wrote nothing: no partial gate
            merged.records = []
        return merged

    def stop(self) -> None:
        for part in self.parts:
            part.stop()


#: Suites the gate runs in a process of their own, beside the rest of their profile.
OWN_PROCESS = ("estimators", "fleet")


def run_report(profile: str, out: Path, timeout_s: float) -> GateReport:
    """``cornercal report --profile PROFILE --out OUT --json`` in a subprocess, waited for."""
    return BackgroundReport(profile, out, timeout_s).result()


def load_report(profile: str, out: Path) -> GateReport:
    """The records of OUT/checks.json (none when the report was not written)."""
    path = out / "checks.json"
    records = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else []
    return GateReport(profile, records, out=out)


def gate_tally(records: list[dict]) -> dict:
    """Counts the headline shows, from checks.json alone (kind "check" counts; "finding" and
    "consistency" records apart), independent of validation.checks.tally."""
    checks = [r for r in records if r.get("kind", "check") == "check"]
    same = [r for r in records if r.get("kind") == "consistency"]
    return {"n_checks": len(checks), "n_passed": sum(r.get("passed") is True for r in checks),
            "n_consistency": len(same),
            "n_consistency_failed": sum(r.get("passed") is not True for r in same)}


def gate_failures(rep: GateReport) -> list[str]:
    """Why ``rep`` must fail the run: one line per failing check or broken contract; [] when
    every check and consistency record passed and the exit code says so."""
    name = f"report --profile {rep.profile}"
    if not rep.records:
        return [f"{name} wrote no checks (exit {rep.returncode}); stderr:\n"
                f"{rep.stderr[-2000:]}"]
    out = []
    for r in rep.records:
        label = f"{r.get('suite', '')}: {r.get('name')}"
        missing = {"name", "value", "expected", "tolerance", "passed", "kind"} - set(r)
        if missing:  # the contract keys of a record (README, issue 9)
            out.append(f"{label}: record without {sorted(missing)}")
            continue
        if r["kind"] in ("check", "consistency") and r["passed"] is not True:
            out.append(f"{r['kind']} FAILED {label} = {r['value']} (expected {r['expected']}"
                       f" ± {r['tolerance']} {r.get('unit', '')})")
        elif r["kind"] == "finding" and (r["passed"] is not None or r["tolerance"] is not None):
            out.append(f"{label}: a finding with passed/tolerance set (findings never count)")
        elif r["kind"] not in ("check", "consistency", "finding"):
            out.append(f"{label}: unknown kind {r['kind']!r}")
        # every record says where its expectation comes from and how its tolerance was fixed
        # (a finding: why the thesis differs)
        if not r.get("source") or not r.get("note"):
            out.append(f"{label}: record without source or note")
    t = gate_tally(rep.records)
    if t["n_checks"] == 0:
        out.append(f"{name} has no record of kind 'check'")
    if rep.returncode is not None:  # the exit code agrees: 0 all checks pass, 1 one fails
        want = 0 if t["n_passed"] == t["n_checks"] else 1
        if rep.returncode != want:
            out.append(f"{name} exited {rep.returncode}, its checks say {want}; stderr:\n"
                       f"{rep.stderr[-2000:]}")
    return out


def headline(reports: dict) -> str:
    """'validation checks: quick 99/99 passed, full 180/180 passed' (a profile whose gate did
    not run this session: 'full not run')."""
    parts = []
    for profile in GATE_PROFILES:
        rep = reports.get(profile)
        if rep is None:
            parts.append(f"{profile} not run")
            continue
        t = gate_tally(rep.records)
        text = f"{profile} {t['n_passed']}/{t['n_checks']} passed"
        if t["n_passed"] != t["n_checks"]:
            text += f", {t['n_checks'] - t['n_passed']} FAILED"
        if t["n_consistency_failed"]:
            text += f", {t['n_consistency_failed']} consistency record(s) FAILED"
        if not rep.records:
            text = f"{profile}: no checks (report exited {rep.returncode})"
        parts.append(text)
    return "validation checks: " + ", ".join(parts)


def pytest_configure(config):
    """The tests' own cache of verify's advice limits (reports/commands/limit_cache.py): a
    fresh folder per run, so no test reads a limit another run left, and none writes to the
    user's ~/.cache (subprocesses inherit it)."""
    import tempfile

    os.environ["CORNERCAL_CACHE_DIR"] = tempfile.mkdtemp(prefix="cornercal-test-cache-")


def pytest_addoption(parser):
    parser.addoption("--gate-reports", metavar="DIR", default=None,
                     help="gate on the reports in DIR/quick and DIR/full (their checks.json) "
                          "instead of regenerating them")


_BACKGROUND = pytest.StashKey[dict]()
GATE_FIXTURES = {"quick_report": "quick", "full_report": "full"}


def _gate_profiles(item) -> set[str]:
    return {GATE_FIXTURES[f] for f in getattr(item, "fixturenames", ()) if f in GATE_FIXTURES}


@pytest.hookimpl(trylast=True)  # after -m/-k deselection: the items that will run
def pytest_collection_modifyitems(session, config, items):
    """The tests that need a profile's report run last (their order kept), so that the report,
    started in the background when collection ends, builds while the others run."""
    items[:] = [i for i in items if not _gate_profiles(i)] + \
        [i for i in items if _gate_profiles(i)]


def pytest_collection_finish(session):
    """Start the report of every profile a selected test needs (not with --gate-reports)."""
    config = session.config
    if config.getoption("--gate-reports") or config.getoption("collectonly"):
        return
    wanted = set().union(*(_gate_profiles(i) for i in session.items)) if session.items else set()
    if not wanted:
        return
    started = config.stash.setdefault(_BACKGROUND, {})
    for profile in GATE_PROFILES:
        if profile in wanted:  # pytest's own temporary folders (the last three runs are kept)
            out = config._tmp_path_factory.mktemp(f"report-{profile}") / "report"
            kind = SplitReport if profile == "full" else BackgroundReport
            started[profile] = kind(profile, out, GATE_TIMEOUT_S[profile])


def pytest_unconfigure(config):
    for bg in config.stash.get(_BACKGROUND, {}).values():
        bg.stop()


def _gate_report(request, tmp_path_factory, profile: str) -> GateReport:
    folder = request.config.getoption("--gate-reports")
    background = request.config.stash.get(_BACKGROUND, {}).get(profile)
    if folder:
        rep = load_report(profile, Path(folder) / profile)
    elif background is not None:
        rep = background.result()
    else:
        out = tmp_path_factory.mktemp(f"report-{profile}") / "report"
        rep = run_report(profile, out, GATE_TIMEOUT_S[profile])
    request.config.stash.setdefault(_GATE, {})[profile] = rep
    return rep


@pytest.fixture(scope="session")
def quick_report(request, tmp_path_factory) -> GateReport:
    """``report --profile quick``, once per session (README's command A)."""
    return _gate_report(request, tmp_path_factory, "quick")


@pytest.fixture(scope="session")
def full_report(request, tmp_path_factory) -> GateReport:
    """``report --profile full``, once per session."""
    return _gate_report(request, tmp_path_factory, "full")


@pytest.hookimpl(trylast=True)  # last: just above pytest's own result line
def pytest_terminal_summary(terminalreporter, exitstatus, config):
    reports = config.stash.get(_GATE, {})
    if reports:
        terminalreporter.write_sep("=", headline(reports), bold=True,
                                   red=any(gate_failures(r) for r in reports.values()))

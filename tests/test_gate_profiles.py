"""The project's own checks gate the test run: a failing check of a profile fails CI.

README's test command (`./run.sh test`, all that `.ci/run` calls) runs every test, the slow ones
too, so both profiles gate: ``report --profile quick`` (not slow: also in `./run.sh quick`) and
``report --profile full`` (slow). Each runs once per session (the ``quick_report`` and
``full_report`` fixtures of tests/conftest.py, which other tests may share); each test fails
with the list of failing checks, so a broken law shows up by name in CI's log, and the run's
headline says how many checks of each profile passed. The gate's logic is tested on doctored
checks.json files, end to end through pytest's exit code, not by breaking physics.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from tests.conftest import ROOT, GateReport, gate_failures, headline, load_report


def _assert_gate(rep: GateReport) -> None:
    failures = gate_failures(rep)
    assert not failures, f"{len(failures)} gate failure(s):\n" + "\n".join(failures)


def test_every_quick_check_passes(quick_report):
    _assert_gate(quick_report)


@pytest.mark.slow
def test_every_full_check_passes(full_report):
    _assert_gate(full_report)


def test_a_crashing_suite_is_one_failed_check_and_the_others_still_run(monkeypatch):
    """`validate` isolates suites: one that raises becomes '<suite> ran to completion' = FAIL
    and the rest of the profile still runs (issue 9 §4)."""
    from validation import checks as vc
    from validation.suites import registry

    registry.suites("quick")  # registers the suites
    boom = vc.Suite("boom", "raises", ("quick",), lambda profile: 1 / 0)
    fine = vc.Suite("fine", "one check", ("quick",),
                    lambda profile: vc.SuiteResult([vc.check_close("x", 1.0, 1.0, 0.0,
                                                                   source="s", note="n")]))
    monkeypatch.setattr(registry, "suites", lambda profile: [boom, fine])
    out = registry.run_suites("quick")
    assert [c.name for c in out["boom"].checks] == ["boom ran to completion"]
    assert out["boom"].checks[0].failed and "ZeroDivisionError" in out["boom"].checks[0].note
    assert "ZeroDivisionError" in out["boom"].error
    assert [c.passed for c in out["fine"].checks] == [True]


# -- the gate's own logic, on doctored reports ---------------------------------------------------

def _record(name, passed, kind="check", suite="chapter3"):
    tol = None if kind == "finding" else 0.1
    return {"suite": suite, "name": name, "value": 1.0 if passed else 2.0, "expected": 1.0,
            "tolerance": tol, "unit": "dB", "passed": None if kind == "finding" else passed,
            "kind": kind, "source": "doctored", "note": "a gate test's record"}


def _doctored(folder, profile, records):
    out = folder / profile
    out.mkdir(parents=True)
    (out / "checks.json").write_text(json.dumps(records))
    return out


GOOD = [_record("law a", True), _record("law b", True), _record("thesis 3.2", None, "finding"),
        _record("link budget round trip", True, "consistency", "sizing")]


def test_gate_names_a_failing_full_check_and_the_headline_counts_it(tmp_path):
    bad = [*GOOD[:1], _record("direct Monte Carlo confirms Clopper-Pearson", False), *GOOD[2:]]
    rep = load_report("full", _doctored(tmp_path, "full", bad))
    rep.returncode = 1
    failures = gate_failures(rep)
    assert len(failures) == 1 and "Clopper-Pearson" in failures[0], failures
    with pytest.raises(AssertionError, match="Clopper-Pearson"):
        _assert_gate(rep)
    good = load_report("quick", _doctored(tmp_path, "quick", GOOD))
    good.returncode = 0
    assert gate_failures(good) == []
    # findings and consistency records are not counted as checks
    assert headline({"quick": good, "full": rep}) == (
        "validation checks: quick 2/2 passed, full 1/2 passed, 1 FAILED")
    assert headline({"quick": good}) == "validation checks: quick 2/2 passed, full not run"


def test_gate_fails_on_a_wrong_exit_code_a_failing_consistency_record_or_no_checks(tmp_path):
    rep = load_report("full", _doctored(tmp_path, "a", GOOD))
    rep.returncode = 1  # every check passed: the report must exit 0
    assert len(gate_failures(rep)) == 1 and "exited 1" in gate_failures(rep)[0]
    rep = load_report("full", _doctored(tmp_path, "b", [
        *GOOD[:3], _record("link budget round trip", False, "consistency", "sizing")]))
    rep.returncode = 0  # consistency records do not change the exit code, but fail the gate
    assert len(gate_failures(rep)) == 1 and "consistency FAILED" in gate_failures(rep)[0]
    assert "1 consistency record(s) FAILED" in headline({"full": rep})
    crashed = load_report("full", tmp_path / "never-written")
    crashed.returncode = 3
    assert len(gate_failures(crashed)) == 1 and "no checks" in gate_failures(crashed)[0]
    unsourced = {**_record("law c", True), "source": ""}
    assert "without source" in gate_failures(
        load_report("full", _doctored(tmp_path, "c", [unsourced])))[0]


@pytest.mark.parametrize("passes", [True, False])
def test_a_failing_full_check_fails_the_pytest_run(tmp_path, passes):
    """End to end: pytest on the full gate test, fed a doctored full report: exit code 1 (CI
    fails) and the headline line when one check fails, exit 0 when all pass."""
    records = [*GOOD[:1], _record("law b", passes), *GOOD[2:]]
    _doctored(tmp_path, "full", records)
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "tests/test_gate_profiles.py::test_every_full_check_passes",
                          "--gate-reports", str(tmp_path)], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    want = "full 2/2 passed" if passes else "full 1/2 passed, 1 FAILED"
    assert run.returncode == (0 if passes else 1), run.stdout[-3000:] + run.stderr[-3000:]
    assert re.search(rf"validation checks: quick not run, {want}\b", run.stdout), run.stdout


def test_ci_runs_only_the_readme_test_command_and_it_runs_every_test():
    """`.ci/run` runs `./run.sh test` and nothing else, and `test` deselects no marker: the slow
    tests and the full profile's gate run in CI (issue 19 §5); `quick` is the one that leaves
    the slow tests out."""
    ci = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()
          if ln.strip() and not ln.lstrip().startswith("#")]
    assert ci[-1] == "./run.sh test" and all("pytest" not in ln for ln in ci), ci
    jobs = {}
    for names, body in re.findall(r"^\s*([\w|]+)\)\n\s*(.*?);;", (ROOT / "run.sh").read_text(),
                                  re.M | re.S):
        for name in names.split("|"):
            jobs[name] = body
    for job in ("test", "nightly"):
        assert " -m " not in jobs[job].split(" -m pytest", 1)[1], jobs[job]  # no marker
    assert '-m "not slow"' in jobs["quick"], jobs["quick"]
    readme = (ROOT / "README.md").read_text()
    assert "./run.sh test" in readme.split("```")[1]  # the second of the two top commands

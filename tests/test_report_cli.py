"""`cornercal report`: the JSON and checks.json contracts, exit codes (0 all pass, 1 a check
fails, 2 bad input, one line), the files of the report, and all-or-nothing output."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import xarray as xr

from reports.commands import report_cmd, validate_cmd
from reports.report import build as report_build
from tests.conftest import ROOT, isolated_cli
from tests.test_report_browser import _demo_suite
from validation import checks as vchecks
from validation.checks import Suite, SuiteResult, check_close, finding

CHECK_KEYS = {"name", "value", "expected", "tolerance", "passed"}


def cornercal(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "reports.cli", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)


@pytest.fixture
def run(monkeypatch, capsys):
    """The real cli.main on an app holding only the report command (tests/conftest.py)."""
    return isolated_cli(monkeypatch, capsys, report_cmd)


@pytest.fixture
def suites(monkeypatch):
    """Register test-only suites: demo (every figure kind), failing, crashing, interrupted."""
    import validation.suites  # noqa: F401 - the real ones first

    def failing(profile):
        return SuiteResult([check_close("off by two", 3.0, 1.0, 0.5, unit="m"),
                            check_close("fine", 1.0, 1.0, 0.0)], {})

    def crashing(profile):
        raise ZeroDivisionError("a suite bug")

    def thesis(profile):  # checks that pass and a finding whose numbers disagree
        return SuiteResult([check_close("ours", 2.0, 2.0, 1e-9, unit="m"),
                            finding("printed", 2.0, 7.0, unit="m", source="thesis",
                                    note="a slip in the thesis")], {})

    def interrupted(profile):
        raise KeyboardInterrupt

    for name, fn in (("demo", _demo_suite), ("failing", failing), ("crashing", crashing),
                     ("interrupted", interrupted), ("thesis", thesis)):
        monkeypatch.setitem(vchecks._SUITES, name, Suite(name, name.title(), ("quick",), fn))


def test_json_summary_checks_json_and_files(tmp_path):
    out = tmp_path / "report"
    res = cornercal("report", "--profile", "quick", "--suite", "sizing", "--out", str(out),
                    "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert set(summary) == {"profile", "out", "n_checks", "n_passed", "n_failed", "n_findings",
                            "n_consistency", "checks_json"}
    assert summary["profile"] == "quick" and summary["n_failed"] == 0
    records = json.loads((out / "checks.json").read_text())
    checks = [c for c in records if c["kind"] == "check"]
    assert isinstance(records, list) and len(checks) == summary["n_checks"] > 0
    # consistency records (the same model by another route) count apart from checks and findings
    assert len(records) - len(checks) == summary["n_findings"] + summary["n_consistency"]
    for c in records:
        assert CHECK_KEYS | {"kind"} <= set(c) and c["kind"] in ("check", "finding", "consistency")
        assert isinstance(c["name"], str)
        # a check or a consistency record passes or fails; a finding does neither
        assert (c["passed"] is None) if c["kind"] == "finding" else isinstance(c["passed"], bool)
    assert summary["checks_json"] == str(out / "checks.json")
    assert "report: suites" in res.stderr  # progress on stderr, not stdout
    # Sizing table 2.4 as CSV, the dataset as netCDF, the figure as PNG.
    for rel in ("index.html", "provenance.json", "tables/checks.csv", "tables/sizing_table24.csv",
                "tables/sizing_table24_grid.csv", "data/sizing_table24.nc",
                "figures/sizing_table24.png"):
        assert (out / rel).is_file(), rel
    ds = xr.load_dataset(out / "data/sizing_table24.nc")
    assert {"leg_cornercal_m", "leg_thesis_m"} <= set(ds.data_vars)
    prov = json.loads((out / "provenance.json").read_text())
    for key in ("versions", "git", "mitsuba", "platform", "seeds", "settings", "suite_seconds"):
        assert key in prov
    assert {"cornercal", "mitsuba", "drjit", "numpy", "scipy", "cadquery", "trimesh"} <= set(
        prov["versions"])
    assert {"commit", "dirty"} <= set(prov["git"]) and prov["mitsuba"]["variant"]


def test_every_dataset_gets_data_and_a_figure(tmp_path, suites):
    out = tmp_path / "r"
    summary = report_build.build_report("quick", out, only=["demo"])
    assert summary["n_failed"] == 0
    for name in ("line", "image", "hist", "cube"):  # "cube": complex, cut to 2-D
        assert (out / f"figures/demo_{name}.png").stat().st_size > 1000, name
        assert (out / f"data/demo_{name}.nc").is_file()
    assert not (out / "figures/demo_table.png").exists()  # figure_kind "table": a table
    assert (out / "tables/demo_table.csv").read_text().startswith("case,L_pro_db")
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["seeds"]["demo/line"] == {"seed": 20240611}
    html = (out / "index.html").read_text()
    assert "&lt;b&gt;escaped&lt;/b&gt;" in html and "<b>escaped</b>" not in html


def test_a_failing_check_gives_exit_code_1(tmp_path, run, suites):
    code, out, err = run("report", "--profile", "quick", "--suite", "failing", "--out",
                         str(tmp_path / "r"), "--json")
    assert code == 1
    summary = json.loads(out)
    assert (summary["n_checks"], summary["n_passed"], summary["n_failed"]) == (2, 1, 1)
    checks = json.loads((tmp_path / "r/checks.json").read_text())
    assert [c["passed"] for c in checks] == [False, True]


def test_all_passing_gives_exit_code_0(tmp_path, run, suites):
    code, out, _ = run("report", "--suite", "demo", "--out", str(tmp_path / "r"))
    assert code == 0
    assert "checks passed" in out


def test_a_crashing_suite_is_a_failed_check_and_the_others_still_run(tmp_path, run, suites):
    code, out, _ = run("report", "--suite", "crashing", "--suite", "demo", "--out",
                       str(tmp_path / "r"), "--json")
    assert code == 1
    checks = json.loads((tmp_path / "r/checks.json").read_text())
    crashed = [c for c in checks if c["suite"] == "crashing"]
    assert len(crashed) == 1 and not crashed[0]["passed"]
    assert "ZeroDivisionError: a suite bug" in crashed[0]["note"]
    assert any(c["suite"] == "demo" for c in checks)
    assert "ZeroDivisionError" in (tmp_path / "r/index.html").read_text()


@pytest.mark.parametrize("args", [
    ("--profile", "nightly"),
    ("--profile", "quick", "--suite", "no-such-suite"),
])
def test_bad_input_is_one_line_and_exit_code_2(tmp_path, args):
    out = tmp_path / "r"
    res = cornercal("report", *args, "--out", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert args[-1] in lines[0] and "Traceback" not in res.stderr
    assert not out.exists()


def test_out_must_not_be_a_foreign_folder_or_a_file(tmp_path, run):
    foreign = tmp_path / "photos"
    foreign.mkdir()
    (foreign / "holiday.jpg").write_bytes(b"x")
    code, _, err = run("report", "--suite", "sizing", "--out", str(foreign))
    assert code == 2 and "--out" in err and len(err.strip().splitlines()) == 1
    assert [p.name for p in foreign.iterdir()] == ["holiday.jpg"]
    a_file = tmp_path / "file.txt"
    a_file.write_text("keep")
    code, _, err = run("report", "--suite", "sizing", "--out", str(a_file))
    assert code == 2 and a_file.read_text() == "keep"


def _snapshot(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize("failure", ["page", "interrupted-suite"])
def test_a_failed_build_leaves_the_old_report_untouched(tmp_path, monkeypatch, suites, failure):
    out = tmp_path / "report"
    report_build.build_report("quick", out, only=["sizing"])
    before = _snapshot(out)
    if failure == "page":
        def broken(tmp, context):
            (tmp / "index.html").write_text("half")
            raise RuntimeError("disk full")

        monkeypatch.setattr(report_build, "_write_page", broken)
        with pytest.raises(RuntimeError, match="disk full"):
            report_build.build_report("quick", out, only=["demo"])
    else:
        with pytest.raises(KeyboardInterrupt):
            report_build.build_report("quick", out, only=["demo", "interrupted"])
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]  # no temporaries left


def test_a_new_report_replaces_the_old_one(tmp_path, suites):
    out = tmp_path / "report"
    report_build.build_report("quick", out, only=["demo"])
    report_build.build_report("quick", out, only=["sizing"])
    assert not (out / "figures/demo_line.png").exists()
    assert (out / "figures/sizing_table24.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_list_shows_the_suites_of_the_profile(run):
    code, out, _ = run("report", "--profile", "full", "--list", "--json")
    assert code == 0
    names = [r["name"] for r in json.loads(out)]
    assert names[0] == "sizing" and "geometry" in names


def test_a_figure_that_cannot_be_drawn_is_a_warning_on_the_first_screen(tmp_path, monkeypatch):
    """No generic fallback: an unknown figure_kind or a plotter that raises is named at the top
    of the page (and tests/test_report_figures.py fails the run on any such warning)."""
    import numpy as np

    import validation.suites  # noqa: F401

    def broken(profile):
        ds = xr.Dataset({"x": ("n", np.arange(3.0), {"label": "x"})},
                        attrs={"figure_kind": "no such kind"})
        return SuiteResult([check_close("fine", 1.0, 1.0, 0.0)], {"odd": ds})

    monkeypatch.setitem(vchecks._SUITES, "broken", Suite("broken", "Broken", ("quick",), broken))
    report_build.build_report("quick", tmp_path / "r", only=["broken"])
    html = (tmp_path / "r/index.html").read_text()
    assert 'id="warnings"' in html and "broken/odd: no figure (unknown figure_kind" in html
    assert not (tmp_path / "r/figures/broken_odd.png").exists()


def test_findings_count_neither_way_and_have_their_own_table(tmp_path, run, suites):
    code, out, _ = run("report", "--suite", "thesis", "--out", str(tmp_path / "r"), "--json")
    assert code == 0  # the finding disagrees by 5 m, but it is not a check
    summary = json.loads(out)
    assert (summary["n_checks"], summary["n_passed"], summary["n_failed"],
            summary["n_findings"]) == (1, 1, 0, 1)
    html = (tmp_path / "r/index.html").read_text()
    assert 'id="n-findings" data-value="1"' in html
    table = html.split('<table class="findings">')[1].split("</table>")[0]
    assert "printed" in table and "FINDING" in table and "a slip in the thesis" in table
    checks_table = html.split('<table class="checks">')[1].split("</table>")[0]
    assert "printed" not in checks_table
    rows = (tmp_path / "r/tables/checks.csv").read_text().splitlines()
    assert rows[0].split(",")[:2] == ["suite", "kind"]
    assert [r.split(",")[1] for r in rows[1:]] == ["check", "finding"]


@pytest.fixture
def validate(monkeypatch, capsys):
    return isolated_cli(monkeypatch, capsys, validate_cmd)


def _only(monkeypatch, *names):
    """Make the quick profile hold only the named (test) suites."""
    kept = {n: vchecks._SUITES[n] for n in names}
    monkeypatch.setattr(vchecks, "_SUITES", kept)


def test_validate_shows_findings_apart_and_exits_0(validate, suites, monkeypatch):
    _only(monkeypatch, "thesis")
    code, out, _ = validate("validate")
    assert code == 0
    assert "FINDING" in out and "PASS: 1/1 checks passed, 1 finding beside them" in out
    code, out, _ = validate("validate", "--json")
    records = json.loads(out)
    assert code == 0 and [r["kind"] for r in records] == ["check", "finding"]
    assert records[1]["passed"] is None and records[1]["tolerance"] is None


def test_validate_a_crashing_suite_is_one_failed_check_and_exit_1(validate, suites, monkeypatch):
    _only(monkeypatch, "crashing", "thesis")
    code, out, err = validate("validate")
    assert code == 1 and "FAIL: 1/2 checks passed" in out  # the thesis suite still ran
    assert "Traceback" not in out + err
    code, out, _ = validate("validate", "--json")
    crashed = [r for r in json.loads(out) if r["suite"] == "crashing"]
    assert code == 1 and [r["name"] for r in crashed] == ["crashing ran to completion"]
    assert not crashed[0]["passed"] and "ZeroDivisionError: a suite bug" in crashed[0]["note"]

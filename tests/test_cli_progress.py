"""Issue 23 §3: progress and time on stderr, JSON on stdout intact, ``--quiet`` silent.

The real ``reports.cli.main`` on apps holding one command module (tests/conftest.py
``isolated_cli``); small requests on the beam engine, with ``CORNERCAL_PROGRESS_FROM_S=0`` so
that a request of a few directions shows what a long one shows.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from reports.commands import montecarlo_cmd, progress, rcs_cmd, tolerance_cmd
from tests.conftest import isolated_cli

SMALL = ("--method", "beams", "--theta-deg", "50:60:5", "--phi-deg", "45", "--json")


@pytest.fixture
def rcs(monkeypatch, capsys):
    return isolated_cli(monkeypatch, capsys, rcs_cmd, "rcs")


def test_rcs_shows_an_estimate_and_a_bar_with_a_total_on_stderr(rcs, monkeypatch):
    monkeypatch.setenv(progress.SHOW_FROM_ENV, "0")
    code, out, err = rcs(*SMALL)
    assert code in (0, None), err
    records = json.loads(out)  # stdout is the JSON and nothing else
    assert len(records) == 3
    lines = err.replace("\r", "\n").splitlines()
    assert re.fullmatch(r"rcs: 3 directions × 5 bounce orders \(beams\): (about|under) .* s",
                        lines[0]), err
    assert "3/3" in err and "dir" in err  # the bar's total


def test_quiet_leaves_stderr_empty_and_the_json_unchanged(rcs, monkeypatch):
    monkeypatch.setenv(progress.SHOW_FROM_ENV, "0")
    code, loud, _ = rcs(*SMALL)
    code, quiet, err = rcs(*SMALL, "--quiet")
    assert code in (0, None) and err == ""
    assert json.loads(quiet) == json.loads(loud)


def test_a_short_request_prints_nothing_on_stderr_by_default(rcs, monkeypatch):
    monkeypatch.delenv(progress.SHOW_FROM_ENV, raising=False)
    code, out, err = rcs(*SMALL)
    assert code in (0, None) and err == "" and len(json.loads(out)) == 3


def test_chunks_of_directions_join_into_the_whole_solve():
    from geometry import Trihedral
    from geometry.fast_mesh import plate_arrays
    from rcs_solver.beams import solve_beams
    from rcs_solver.scene import MeshArrays

    mesh = MeshArrays(*plate_arrays(Trihedral((0.1,) * 3).plates()))
    theta, phi = np.radians([50.0, 52.0, 54.0, 56.0]), np.radians([40.0, 45.0])

    def solve(th, ph):
        return solve_beams(mesh, np.array([76e9, 77e9]), th, ph)

    whole = solve(theta, phi)
    shown = progress.Reporter(quiet=True)
    for dirs in (1, 2, 3):  # rows of θ (the longer axis), 1, 1 and 1 row per chunk
        joined = rcs_cmd._chunked(solve, theta, phi, 1e9, "x", shown, "rcs", dirs)
        assert joined.s_order.shape == whole.s_order.shape
        np.testing.assert_allclose(joined.s_order, whole.s_order, rtol=1e-12, atol=1e-18)
        got, want = joined.records(), whole.records()
        assert [(r["freq_hz"], r["theta_deg"], r["phi_deg"]) for r in got] == \
            [(r["freq_hz"], r["theta_deg"], r["phi_deg"]) for r in want]
        assert [r["VV_m2"] for r in got] == pytest.approx([r["VV_m2"] for r in want], rel=1e-12)


def test_stage_bar_has_a_total_and_never_passes_it(capsys):
    bar = progress.StageBar(progress.Reporter(), 2, "tolerance")
    for label, k in (("l=0.1 m dihedral", 300), ("l=0.1 m dihedral", 306),
                     ("l=0.1 m leg", 600), ("l=0.1 m combined", 5)):
        bar.update(label, k)
    bar.close()
    err = capsys.readouterr().err
    assert "3/3" in err and "4/" not in err  # grew from 2 to the 3 stages seen


def test_quiet_stage_bar_prints_nothing(capsys):
    bar = progress.StageBar(progress.Reporter(quiet=True), 2, "tolerance")
    bar.update("a", 1)
    bar.close()
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("flag", ["--quiet", "--no-progress"])
def test_quiet_and_its_old_name_are_one_option(monkeypatch, capsys, flag, tmp_path):
    run = isolated_cli(monkeypatch, capsys, montecarlo_cmd, "montecarlo")
    code, out, err = run("--realizations", "10", "--seed", "1", "--out", tmp_path / "mc.nc",
                         "--chunk-size", "0", flag)
    assert code == 2 and "--chunk-size" in err and "No such option" not in err
    run = isolated_cli(monkeypatch, capsys, tolerance_cmd, "tolerance")
    code, out, err = run("--leg", "-1", flag)
    assert code == 2 and "--leg" in err and "No such option" not in err


def test_estimates_say_about():
    assert progress.about(0.3) == "about 0.3 s"
    assert progress.about(12) == "about 12 s"
    assert progress.about(240) == "about 4 min"
    assert progress.about(0.001) == "under 0.01 s"
    assert progress.count(5.06e6) == "5.1 M"
    assert math.isclose(progress.beams_seconds(100, 5) * progress.usable_cores(),
                        100 * 5 * progress.BEAM_S_PER_DIRECTION_BOUNCE)


def test_verify_shows_its_engine_estimate_and_a_bar_over_part_and_reference(tmp_path, capsys):
    """``verify``'s solves: one estimate line naming the engine that takes the part, then a bar
    over the part's and the perfect reference's directions (the window's offsets, each),
    on stderr; the record is the same as without a reporter."""
    from geometry.fast_mesh import trihedral_mesh
    from geometry.io import write_mesh
    from reports.commands import verify_cmd

    part = tmp_path / "perfect.stl"
    write_mesh(trihedral_mesh((0.1,) * 3), part)
    args = (part, "m", 0.1, (77e9, 77e9), 1.0, 2.0, 1, 8.0)
    quiet = verify_cmd.verify_part(*args, advice_limits="laws")
    capsys.readouterr()
    shown = verify_cmd.verify_part(*args, advice_limits="laws",
                                   reporter=progress.Reporter(quiet=False))
    err = capsys.readouterr().err
    n = 2 * len(verify_cmd.window_offsets(2.0))
    assert re.search(r"verify: \d+ directions × 1 frequencies, part and perfect reference "
                     r"\(beams\): (about|under)", err), err
    assert f"{n}/{n}" in err, err
    assert shown["worst_loss_db"] == quiet["worst_loss_db"]


def test_validate_shows_an_estimate_and_a_bar_over_its_suites(monkeypatch, capsys):
    """``validate``: the estimate line, then a bar whose total is the profile's suite count
    (two test suites here), on stderr; ``--quiet`` prints neither and the JSON is the same."""
    from reports.commands import validate_cmd
    from validation import checks as vchecks

    def one(profile):
        return vchecks.SuiteResult([vchecks.Check("a check", 1.0, 1.0, 0.1, True, "m")], {})

    import validation.suites  # noqa: F401 - the real suites register first, then are replaced

    suites = {n: vchecks.Suite(n, n, ("quick",), one) for n in ("first", "second")}
    monkeypatch.setattr(vchecks, "_SUITES", suites)
    run = isolated_cli(monkeypatch, capsys, validate_cmd)
    code, out, err = run("validate", "--json")
    assert code in (0, None) and "validate --profile quick: about" in err, err
    assert "2/2" in err, err
    code, quiet_out, quiet_err = run("validate", "--json", "--quiet")
    assert code in (0, None) and quiet_err == ""
    assert [r["name"] for r in json.loads(quiet_out)] == [r["name"] for r in json.loads(out)]

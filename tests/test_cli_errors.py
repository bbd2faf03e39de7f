"""Issue 9 §4: no traceback, whatever is typed.

Every command ends an error with exactly one line on stderr naming the cause: exit 2 for bad
input, 1 for a failure inside (OSError, MemoryError, any other exception); ``cornercal --debug``
shows the traceback instead. The real console script runs in a subprocess (with a timeout, so
no case can hang the suite); the folder the command ran in is listed before and after: nothing
is left on disk.
"""

from __future__ import annotations

import errno
import subprocess
import sys

import numpy as np
import pytest
import typer
import xarray as xr

from reports import cli
from reports.commands import geometry_cmd
from tests.conftest import ROOT, isolated_cli

CORNERCAL = ROOT / ".venv" / "bin" / "cornercal"


def cornercal(cwd, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    command = [str(CORNERCAL)] if CORNERCAL.exists() else [sys.executable, "-m", "reports.cli"]
    return subprocess.run([*command, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout)


def _listing(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _one_line(res, code, needle):
    """Exactly one non-empty stderr line, starting "error:" and naming ``needle``."""
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert res.returncode == code, res.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], res.stderr
    assert "Traceback" not in res.stderr and "Traceback" not in res.stdout
    return lines[0]


# -- bad input files: exit 2 -------------------------------------------------------------------

CSV_CASES = {
    "random bytes": bytes(np.random.default_rng(9).integers(0, 256, 4000, dtype=np.uint8)),
    "latin-1 text": "sigma_norm\n0.9\ncaf\xe9\n".encode("latin-1"),
    "NUL bytes": b"sigma_norm\n0.9\x00\n0.8\n",
}


@pytest.mark.parametrize("case", sorted(CSV_CASES))
def test_estimate_binary_or_non_utf8_csv(tmp_path, case):
    (tmp_path / "in.csv").write_bytes(CSV_CASES[case])
    before = _listing(tmp_path)
    res = cornercal(tmp_path, "estimate", "--method", "mom-mean", "--input", "in.csv",
                    "--loss", "beta:10,1")
    _one_line(res, 2, "--input")
    assert _listing(tmp_path) == before


@pytest.mark.parametrize("content", [b"not netCDF at all\n", b"\x89HDF\r\n\x1a\n" + b"\0" * 600])
def test_estimate_garbage_loss_samples(tmp_path, content):
    (tmp_path / "in.csv").write_text("sigma_norm\n0.9\n0.8\n")
    (tmp_path / "mc.nc").write_bytes(content)
    before = _listing(tmp_path)
    res = cornercal(tmp_path, "estimate", "--method", "mom-mean", "--input", "in.csv",
                    "--loss-samples", "mc.nc")
    _one_line(res, 2, "--loss-samples")
    assert _listing(tmp_path) == before


BAD_STEP = ("ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION((''),'2;1');\nENDSEC;\nDATA;\n"
            "#1 = CARTESIAN_POINT('',(0.,0.,;\nENDSEC;\nEND-ISO-10303-21;\n")


def test_bad_step_file_one_line_and_opencascade_silenced(tmp_path):
    (tmp_path / "bad.step").write_text(BAD_STEP)
    before = _listing(tmp_path)
    res = cornercal(tmp_path, "geometry", "--mesh", "bad.step", "--inspect")
    _one_line(res, 2, "--mesh")
    assert res.stdout == ""  # OpenCascade's own "**** ERR StepFile" lines are gone
    assert _listing(tmp_path) == before


def test_debug_shows_the_traceback_instead(tmp_path):
    (tmp_path / "bad.step").write_text(BAD_STEP)
    res = cornercal(tmp_path, "--debug", "geometry", "--mesh", "bad.step", "--inspect")
    assert res.returncode == 2
    assert "Traceback" in res.stderr and "InputError" in res.stderr


def test_rcs_request_too_large_for_memory_ends_in_seconds(tmp_path):
    """8.1e9 directions (tens of GiB): refused up front (2) or a MemoryError (3), never a trace.

    No assert on wall-clock time (issue 19 §6): the subprocess's timeout is only a hang guard."""
    res = cornercal(tmp_path, "rcs", "--theta-deg", "0:90:0.001", "--phi-deg", "0:90:0.001",
                    timeout=120)
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert res.returncode in (2, 3), res.stderr  # refused (2) or out of memory inside (3)
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in res.stderr
    assert list(tmp_path.iterdir()) == []


def test_unwritable_output_folder(tmp_path):
    """/sys is read-only even for root: one line naming the --out path, exit 3 (or 2)."""
    res = cornercal(tmp_path, "geometry", "--leg", "0.1", "--out", "/sys/cornercal-t.stl")
    line = _one_line(res, res.returncode, "/sys/cornercal-t.stl")
    assert res.returncode in (2, 3) and ".stl" in line


# -- failures inside: exit 3, never 1 (a FAIL verdict) (in-process, a test command raises) -----

class _Failing:
    """A command module whose ``boom KIND`` raises the failure named KIND."""

    FAILURES = {
        "runtime": (RuntimeError("the solver lost its scene"), "the solver lost its scene"),
        "disk-full": (OSError(errno.ENOSPC, "No space left on device", "out.nc"),
                      "No space left on device: out.nc"),
        "memory": (MemoryError("Unable to allocate 60.3 GiB for an array"), "out of memory"),
        "bug": (ZeroDivisionError("float division by zero"), "ZeroDivisionError"),
        "multi-line": (RuntimeError("first\n  second\n\nthird"), "first second third"),
    }

    @staticmethod
    def register(app: typer.Typer) -> None:
        @app.command("boom")
        def boom(kind: str) -> None:
            raise _Failing.FAILURES[kind][0]


@pytest.mark.parametrize("kind", sorted(_Failing.FAILURES))
def test_failure_inside_is_one_line_exit_3(monkeypatch, capsys, kind):
    run = isolated_cli(monkeypatch, capsys, _Failing, "boom")
    code, out, err = run(kind)
    assert code == 3, err  # internal error: 3, told apart from a FAIL verdict (1)
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err, err
    assert _Failing.FAILURES[kind][1] in err


@pytest.mark.parametrize("kind", ["runtime", "memory"])
def test_debug_option_of_the_root_shows_the_traceback(monkeypatch, capsys, kind):
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    app.callback()(cli._root)  # the real root callback, with its --debug option
    monkeypatch.setattr(cli, "app", app)
    monkeypatch.setattr(cli, "_register_commands", lambda *_: _Failing.register(app))
    with pytest.raises(SystemExit) as exc:
        cli.main(["--debug", "boom", kind])
    err = capsys.readouterr().err
    assert exc.value.code == 3 and "Traceback" in err
    with pytest.raises(SystemExit) as exc:  # and the next call is back to one line
        cli.main(["boom", kind])
    err = capsys.readouterr().err
    assert exc.value.code == 3 and err.count("\n") == 1 and "Traceback" not in err


def test_full_disk_while_writing_leaves_the_earlier_file(monkeypatch, capsys, tmp_path):
    """ENOSPC in the middle of a write: exit 3, one line, the earlier output intact."""
    import geometry.io

    run = isolated_cli(monkeypatch, capsys, geometry_cmd, "geometry")
    target = tmp_path / "t.stl"
    code, _, err = run("--leg", "0.1", "--out", target)
    assert code in (0, None), err
    before = _listing(tmp_path)

    def half_write(mesh, path):
        path.write_bytes(b"half")
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(geometry.io, "write_mesh", half_write)
    code, _, err = run("--leg", "0.2", "--out", target)
    assert code == 3 and err.count("\n") == 1 and "No space left on device" in err, err
    assert _listing(tmp_path) == before  # no temporary, the earlier file byte-identical


def test_netcdf_user_file_is_not_taken_for_cornercal(tmp_path):
    """A netCDF file is cornercal's only by its title attribute, not by being netCDF."""
    from reports.atomic import written_by_cornercal

    xr.Dataset(attrs={"title": "field campaign"}).to_netcdf(tmp_path / "a.nc", engine="h5netcdf")
    xr.Dataset(attrs={"title": "cornercal PO-SBR monostatic RCS"}).to_netcdf(
        tmp_path / "b.nc", engine="h5netcdf")
    assert not written_by_cornercal(tmp_path / "a.nc")
    assert written_by_cornercal(tmp_path / "b.nc")

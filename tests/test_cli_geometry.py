"""The `cornercal geometry` contract: options and JSON keys as written in the issue, one-line
errors with exit code 2, no traceback and no output file left behind on bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from tests.conftest import ROOT


def cornercal(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "reports.cli", *args], capture_output=True,
                          text=True, cwd=cwd or ROOT, timeout=120)


def test_inspect_json_has_the_contract_keys_and_the_requested_values():
    res = cornercal("geometry", "--target", "trihedral", "--leg", "0.1",
                    "--legs", "0.1,0.101,0.099", "--skew-deg", "0.5,-0.2,0.1",
                    "--inspect", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("legs_m", "dihedral_angles_deg", "dihedral_errors_deg", "plate_areas_m2",
                "boresight"):
        assert key in out
    assert set(out["boresight"]) >= {"theta_deg", "phi_deg"}
    # The requested values come back (1e-9 m, 1e-7 degrees: the mesh is exact).
    assert out["legs_m"] == pytest.approx([0.1, 0.101, 0.099], abs=1e-9)
    assert out["dihedral_errors_deg"] == pytest.approx([0.5, -0.2, 0.1], abs=1e-7)
    assert out["dihedral_angles_deg"] == pytest.approx([90.5, 89.8, 90.1], abs=1e-7)


def test_pose_shows_in_the_boresight():
    res = cornercal("geometry", "--pose-deg", "2,-3,10", "--inspect", "--json")
    out = json.loads(res.stdout)
    assert out["boresight"]["theta_deg"] == pytest.approx(math.degrees(
        math.acos(1 / math.sqrt(3))) + 2, abs=1e-7)
    assert out["boresight"]["phi_deg"] == pytest.approx(42.0, abs=1e-7)


@pytest.mark.parametrize("suffix", ["step", "stl", "ply", "obj"])
def test_export_then_import_inspects_the_same(tmp_path, suffix):
    out = tmp_path / f"model.{suffix}"
    res = cornercal("geometry", "--target", "square-trihedral", "--leg", "0.2",
                    "--skew-deg", "1,0,-1", "--thickness", "0.002", "--out", str(out))
    assert res.returncode == 0, res.stderr
    # STL/PLY/OBJ carry no unit (cornercal writes m); a STEP declares its own (mm), and a
    # conflicting --unit would be refused (issue 23), so it gets none.
    unit = [] if suffix == "step" else ["--unit", "m"]
    back = cornercal("geometry", "--mesh", str(out), *unit, "--target",
                     "square-trihedral", "--inspect", "--json")
    assert back.returncode == 0, back.stderr
    out_json = json.loads(back.stdout)
    # STL stores float32: 1e-7 relative on legs, 1e-5 degrees on angles.
    assert out_json["legs_m"] == pytest.approx([0.2] * 3, rel=1e-6)
    assert out_json["dihedral_errors_deg"] == pytest.approx([1, 0, -1], abs=1e-4)


@pytest.mark.parametrize("args, parameter", [
    (["--leg", "0"], "--leg"),
    (["--leg", "-0.1"], "--leg"),
    (["--leg", "nan"], "--leg"),
    (["--legs", "0.1,nan,0.1"], "--legs"),
    (["--legs", "0.1,-0.1,0.1"], "--leg"),
    (["--skew-deg", "10.5,0,0"], "--skew-deg"),
    (["--skew-deg", "0,0,-12"], "--skew-deg"),
    (["--thickness", "0.025"], "--thickness"),
    (["--target", "cone"], "--target"),
    (["--target", "plate", "--size", "0.1"], "--size"),
    (["--size", "0.1,0.1"], "--size"),
    (["--target", "sphere", "--thickness", "0.001"], "--thickness"),
    (["--target", "dihedral", "--fold-deg", "200"], "--fold-deg"),
    (["--target", "sphere", "--radius", "-1"], "--radius"),
    (["--pose-deg", "100,0,0"], "--pose-deg"),
    (["--mesh", "/nonexistent/model.stl", "--unit", "mm"], "--mesh"),
    (["--mesh", "MODEL", "--unit", "furlong"], "--unit"),
    (["--mesh", "EMPTY"], "--unit"),
    (["--mesh", "EMPTY", "--unit", "mm"], "--mesh"),
    (["--mesh", "GARBAGE", "--unit", "mm"], "--mesh"),
    (["--mesh", "MODEL", "--unit", "um"], "--unit"),
    (["--leg", "10cm", "--legs", "0.1,0.1,1deg"], "--legs"),
    (["--thickness", "30mm"], "--thickness"),
    (["--target", "sphere", "--radius", "5GHz"], "--radius"),
])
def test_bad_input_is_one_line_exit_2_and_leaves_no_file(tmp_path, args, parameter):
    model = tmp_path / "model.stl"
    cornercal("geometry", "--out", str(model))
    (tmp_path / "empty.stl").write_bytes(b"")
    (tmp_path / "garbage.stl").write_text("solid nonsense\n this is not a mesh\n")
    subst = {"MODEL": str(model), "EMPTY": str(tmp_path / "empty.stl"),
             "GARBAGE": str(tmp_path / "garbage.stl")}
    args = [subst.get(a, a) for a in args]
    out = tmp_path / "out.step"
    res = cornercal("geometry", *args, "--out", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert parameter in lines[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.stl", "garbage.stl",
                                                           "model.stl"]


def test_unwritable_output_is_refused_before_any_work(tmp_path):
    res = cornercal("geometry", "--out", str(tmp_path / "missing" / "model.step"))
    assert res.returncode == 2 and "--out" in res.stderr
    res = cornercal("geometry", "--out", str(tmp_path / "model.dxf"))
    assert res.returncode == 2 and "--out" in res.stderr


def test_output_files_get_the_usual_permissions(tmp_path):
    # Written through a temporary (mkstemp makes 0600) but delivered like any new file:
    # readable by group and others under the usual umask 022.
    import os
    import stat

    old = os.umask(0o022)
    try:
        out = tmp_path / "model.stl"
        assert cornercal("geometry", "--out", str(out)).returncode == 0
        assert stat.S_IMODE(out.stat().st_mode) == 0o644
    finally:
        os.umask(old)

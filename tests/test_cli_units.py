"""Issue 23 §1, §2, §6: units at the command line, refusals that say what is wrong, datasets
selectable by degrees.

Expected values are worked out here from the definitions (1 GHz = 1e9 Hz, 1 in = 25.4 mm, λ =
c/f, a binary STL is 84 + 50·n bytes), never copied from a run. Solver results of two spellings
of one request are compared with the tolerance of tests/test_rcs_batch.py (the solver is not
bitwise deterministic: float64 sums in a varying thread order; measured spread < 1e-13 m in
|S|, allowed 1e-12 m + 1e-9·|S|).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.constants import c

from reports.commands import geometry_cmd, rcs_cmd
from reports.commands.quantities import ANGLE, FREQUENCY, LENGTH, quantity, value_list
from tests.conftest import ROOT, isolated_cli

BORESIGHT_DEG = math.degrees(math.acos(1 / math.sqrt(3)))


@pytest.fixture()
def rcs(monkeypatch, capsys):
    return isolated_cli(monkeypatch, capsys, rcs_cmd, "rcs")


@pytest.fixture()
def pattern(monkeypatch, capsys):
    return isolated_cli(monkeypatch, capsys, rcs_cmd, "pattern")


@pytest.fixture()
def geometry(monkeypatch, capsys):
    return isolated_cli(monkeypatch, capsys, geometry_cmd, "geometry")


def one_line_error(code, out, err, *fragments):
    """Exit 2, nothing on stdout, exactly one line on stderr holding every fragment."""
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "Warning" not in err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def same_records(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for g, w in zip(a, b, strict=True):
        for key in ("freq_hz", "theta_deg", "phi_deg"):
            assert g[key] == pytest.approx(w[key], rel=1e-12, abs=1e-12)
        for ch in ("VV", "HH", "VH", "HV"):
            x, y = math.sqrt(g[ch + "_m2"]), math.sqrt(w[ch + "_m2"])
            assert abs(x - y) <= 1e-12 + 1e-9 * y, (ch, g, w)


# ---- the parser: definitions of the units -------------------------------------------------

@pytest.mark.parametrize("text, dim, bare, want", [
    ("77GHz", FREQUENCY, "Hz", 77e9),
    ("77 GHz", FREQUENCY, "Hz", 77e9),
    ("77e9", FREQUENCY, "Hz", 77e9),      # bare: the option's own unit, as before
    ("76500MHz", FREQUENCY, "Hz", 76.5e9),
    ("100um", LENGTH, "m", 1e-4),
    ("100µm", LENGTH, "m", 1e-4),
    ("2mm", LENGTH, "m", 2e-3),
    ("0.1m", LENGTH, "m", 0.1),
    ("0.1m", LENGTH, "mm", 100.0),        # --bow-mm 0.1m: 100 mm
    ("4in", LENGTH, "m", 4 * 0.0254),
    ("0.3", LENGTH, "mm", 0.3),
    ("5deg", ANGLE, "deg", 5.0),
    ("1rad", ANGLE, "deg", 180 / math.pi),
    ("30arcmin", ANGLE, "deg", 0.5),
])
def test_a_value_with_a_unit_is_the_same_as_the_bare_number_in_the_options_unit(
        text, dim, bare, want):
    # 1e-15 relative: one multiplication and one division of exact decimal factors
    assert quantity("--x", text, dim, bare)[0] == pytest.approx(want, rel=1e-15)


def test_a_range_with_units_gives_every_value():
    got = value_list("--freq", "76.5GHz:81GHz:0.5GHz", FREQUENCY, "Hz")
    want = [76.5e9 + 0.5e9 * i for i in range(10)]  # (81 - 76.5) / 0.5 + 1 = 10 values
    assert got == pytest.approx(want, rel=1e-15)


def test_rcs_with_units_is_the_same_request_as_with_bare_numbers(rcs):
    code, out_units, err = rcs("--leg", "50mm", "--freq", "76GHz,77GHz", "--theta-deg",
                               "50deg:60deg:5deg", "--phi-deg", "45deg", "--json")
    assert code in (0, None), err
    code, out_bare, err = rcs("--leg", "0.05", "--freq", "76e9,77e9", "--theta-deg",
                              "50:60:5", "--phi-deg", "45", "--json")
    assert code in (0, None), err
    same_records(json.loads(out_units), json.loads(out_bare))


@pytest.mark.parametrize("args, fragments", [
    (("--freq", "2mm"), ("--freq", "frequency (Hz, kHz, MHz, GHz)", "2mm is a length")),
    (("--freq", "77furlongs"), ("--freq", "frequency", "77furlongs")),
    (("--leg", "5deg"), ("--leg", "length", "5deg is an angle")),
    (("--theta-deg", "2GHz"), ("--theta-deg", "angle", "2GHz is a frequency")),
    (("--freq", "76.5:81GHz:0.5"), ("--freq", "unit on every value", "76.5:81GHz:0.5")),
    (("--legs", "100mm,0.1,0.1"), ("--legs", "unit on every value")),
    (("--skew-deg", "1,2"), ("--skew-deg", "3 comma-separated", "1,2")),
    (("--thickness", "thick"), ("--thickness", "length", "thick")),
])
def test_a_wrong_dimension_or_spelling_is_refused_naming_option_and_units(rcs, args, fragments):
    one_line_error(*rcs(*args), *fragments)


# ---- the target must be large against the wavelength (PO) ---------------------------------

def test_a_target_far_below_the_wavelength_is_refused_with_the_unit_hint(rcs):
    # --freq 77 is 77 Hz: λ = c / 77 = 3.89e6 m, printed with 2 digits as 3.9e6 m
    assert f"{c / 77:.2g}" == "3.9e+06"
    line = one_line_error(*rcs("--freq", "77"), "--freq", "λ = 3.9e6 m", "did you mean 77GHz?")
    assert "77 Hz" in line


def test_a_pattern_on_dask_is_refused_below_two_wavelengths_before_any_cluster(pattern,
                                                                                tmp_path):
    """``pattern --workers N`` makes the same refusal as the in-process command, on the client
    before a cluster starts (an unreachable scheduler address proves none was asked for)."""
    out = tmp_path / "p.nc"
    for engine in (("--workers", "2"), ("--scheduler", "tcp://127.0.0.1:9")):
        one_line_error(*pattern("--freq", "77", "--out", str(out), *engine), "--freq",
                       "λ = 3.9e6 m", "did you mean 77GHz?")
        assert not out.exists()


def test_the_size_limit_is_two_wavelengths_of_the_lowest_frequency(rcs):
    # The 0.1 m trihedral's bounding sphere (centre of its 0.1 m cube, through the apex) is
    # √3·0.1 m = 0.1732 m across: 2 λ at f = 2c / 0.1732 m = 3.46 GHz. 4 GHz passes (2.3 λ),
    # 3 GHz (1.73 λ) and a list reaching down to 3 GHz are refused, without the GHz hint.
    f_limit = 2 * c / (math.sqrt(3) * 0.1)
    assert 3e9 < f_limit < 4e9
    code, out, err = rcs("--freq", "4GHz", "--orders", "3", "--json")
    assert code in (0, None), err
    assert json.loads(out)[0]["freq_hz"] == 4e9
    for freq in ("3GHz", "77GHz,3GHz"):
        line = one_line_error(*rcs("--freq", freq), "--freq", "2 wavelengths")
        assert "did you mean" not in line


# ---- every range refusal names the option, the value and the rule -------------------------

@pytest.mark.parametrize("option", ["--theta-deg", "--phi-deg", "--freq"])
@pytest.mark.parametrize("value, rule", [
    ("0:90:0", "STEP must be > 0"),
    ("0:90:-1", "STEP must be > 0"),
    ("90:0:1", "STOP >= START"),
    ("0:90:1e-5", "gives 9000001 values"),  # 90 / 1e-5 + 1, beyond the 1e6 allowed
    ("0:90", "START:STOP:STEP (3 parts, not 2)"),
    ("0:inf:1", "finite"),
    ("0:x:1", "a number with or without a unit"),
    ("", "needs a value"),
])
def test_each_range_refusal_says_which_rule_it_broke(rcs, option, value, rule):
    fragments = (option, rule) + ((value,) if value else ())
    one_line_error(*rcs(option, value), *fragments)


def test_the_million_value_limit_is_named(rcs):
    line = one_line_error(*rcs("--theta-deg", "0:90:1e-5"), "--theta-deg")
    assert "1000000" in line and "0:90:1e-5" in line


# ---- bad files: one line, no library noise ------------------------------------------------

POINT_STEP = ("ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION((''),'2;1');\n"
              "FILE_NAME('','',(''),(''),'','','');\nFILE_SCHEMA(('AUTOMOTIVE_DESIGN'));\n"
              "ENDSEC;\nDATA;\n#1=CARTESIAN_POINT('',(0.,0.,0.));\nENDSEC;\nEND-ISO-10303-21;\n")


def test_a_step_holding_only_a_point_is_bad_input(geometry, tmp_path):
    path = tmp_path / "point.step"
    path.write_text(POINT_STEP)
    one_line_error(*geometry("--mesh", path, "--inspect"), "--mesh", "surface", "point.step")


def _cornercal(*args):
    """The console script in a subprocess: what a terminal shows (warnings included)."""
    exe = ROOT / ".venv" / "bin" / "cornercal"
    command = [str(exe)] if exe.exists() else [sys.executable, "-m", "reports.cli"]
    return subprocess.run([*command, *map(str, args)], capture_output=True, text=True,
                          timeout=120)


def test_an_stl_with_a_1e30_vertex_shows_no_library_warning(tmp_path):
    import trimesh

    box = trimesh.creation.box()
    box.vertices[0] = [1e30, 0.0, 0.0]
    path = tmp_path / "huge.stl"
    path.write_bytes(bytes(box.export(file_type="stl")))
    res = _cornercal("geometry", "--mesh", path, "--unit", "mm", "--inspect")
    one_line_error(res.returncode, res.stdout, res.stderr, "--unit", "across")


def test_a_truncated_binary_stl_says_what_is_wrong(geometry, tmp_path):
    import trimesh

    data = bytes(trimesh.creation.box().export(file_type="stl"))  # 12 triangles
    path = tmp_path / "cut.stl"
    path.write_bytes(data[:-30])
    want = 84 + 50 * 12  # a binary STL: 80-byte header, uint32 count, 50 bytes per triangle
    line = one_line_error(*geometry("--mesh", path, "--unit", "mm", "--inspect"), "--mesh",
                          "12 triangles", f"({want} bytes)", f"has {want - 30} bytes")
    assert "ModuleNotFoundError" not in line


# ---- STEP length units --------------------------------------------------------------------

@pytest.fixture(scope="module")
def step_text(tmp_path_factory) -> str:
    """A perfect 0.1 m trihedral as cornercal writes it: numbers in mm, unit declared."""
    from geometry.cad import target_shape
    from geometry.io import write_step
    from geometry.targets import Trihedral

    path = tmp_path_factory.mktemp("step") / "t.step"
    write_step(target_shape(Trihedral((0.1, 0.1, 0.1))), path)
    text = path.read_text(encoding="latin-1")
    assert text.count("SI_UNIT(.MILLI.,.METRE.)") == 1  # the one length unit (mm)
    return text


def _without_length_unit(text: str) -> str:
    """The STEP with its length unit entity removed and no reference to it left."""
    import re

    entity = re.search(r"#(\d+) = \( LENGTH_UNIT\(\) NAMED_UNIT\(\*\) "
                       r"SI_UNIT\(\.MILLI\.,\.METRE\.\) \);\n", text)
    ref = f"#{entity.group(1)}"
    angle = re.search(r"#(\d+) = \( NAMED_UNIT\(\*\) PLANE_ANGLE_UNIT\(\)", text).group(1)
    text = text.replace(entity.group(0), "")
    text = re.sub(rf"\(\({ref},", "((", text)  # GLOBAL_UNIT_ASSIGNED_CONTEXT((#l,#a,#s))
    text = re.sub(rf"(LENGTH_MEASURE\([^)]*\)),{ref}\b", rf"\1,#{angle}", text)
    assert not re.search(rf"{ref}\b", text)
    return text


def _in_inches(text: str) -> str:
    """The STEP with its length unit declared as the inch (a conversion-based unit)."""
    return text.replace(
        "( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) );",
        "( CONVERSION_BASED_UNIT('INCH',#9001) LENGTH_UNIT() NAMED_UNIT(#9002) );\n"
        "#9001 = LENGTH_MEASURE_WITH_UNIT(LENGTH_MEASURE(25.4),#9003);\n"
        "#9002 = DIMENSIONAL_EXPONENTS(1.,0.,0.,0.,0.,0.,0.);\n"
        "#9003 = ( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) );")


def test_a_step_without_a_unit_warns_once_or_takes_the_given_unit(geometry, step_text, tmp_path):
    path = tmp_path / "bare.step"
    path.write_text(_without_length_unit(step_text), encoding="latin-1")
    code, out, err = geometry("--mesh", path, "--inspect", "--json")
    assert code in (0, None), err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning:") and "mm" in lines[0]
    assert "no length unit" in lines[0] and "--unit" in lines[0]
    # numbers 100 read as mm: 0.1 m legs (OpenCascade reads to 1e-7 mm; 1e-9 m allowed)
    assert json.loads(out)["legs_m"] == pytest.approx([0.1] * 3, abs=1e-9)
    code, out, err = geometry("--mesh", path, "--unit", "cm", "--inspect", "--json")
    assert code in (0, None) and err == ""
    assert json.loads(out)["legs_m"] == pytest.approx([1.0] * 3, abs=1e-8)  # 100 cm


def test_a_step_unit_is_honoured_and_a_conflicting_unit_refused(geometry, step_text, tmp_path):
    path = tmp_path / "inch.step"
    path.write_text(_in_inches(step_text), encoding="latin-1")
    code, out, err = geometry("--mesh", path, "--inspect", "--json")
    assert code in (0, None) and err == "", err
    assert json.loads(out)["legs_m"] == pytest.approx([100 * 0.0254] * 3, abs=1e-8)
    code, out, err = geometry("--mesh", path, "--unit", "in", "--inspect", "--json")
    assert code in (0, None), err  # the same unit: no conflict
    one_line_error(*geometry("--mesh", path, "--unit", "mm", "--inspect"), "--unit",
                   "conflicts", "(in)", "mm")
    mm = tmp_path / "mm.step"
    mm.write_text(step_text, encoding="latin-1")
    one_line_error(*geometry("--mesh", mm, "--unit", "m", "--inspect"), "--unit", "(mm)")


# ---- datasets: select by degrees ----------------------------------------------------------

def test_a_pattern_selects_by_degrees_in_memory_and_after_netcdf(pattern, tmp_path):
    from rcs_solver.dataset import read_netcdf

    out = tmp_path / "p.nc"
    code, _, err = pattern("--leg", "0.05", "--theta-deg", "50:60:5", "--phi-deg", "40:50:5",
                           "--orders", "3", "--out", out)
    assert code in (0, None), err
    ds = read_netcdf(out)
    assert {"theta_deg", "phi_deg"} <= set(ds.xindexes)
    assert ds.theta.attrs["units"] == "rad"  # the dimension coordinates stay radians
    # the grid is 50, 55, 60 and 40, 45, 50 degrees: boresight's nearest point is (55, 45)
    cut = ds.sel(theta_deg=BORESIGHT_DEG, phi_deg=45.0, method="nearest")
    assert float(cut.theta_deg) == pytest.approx(55.0, abs=1e-12)
    assert float(cut.theta) == pytest.approx(math.radians(55.0), abs=1e-15)
    by_rad = ds.sel(theta=math.radians(55.0), phi=math.radians(45.0), method="nearest")
    assert np.array_equal(cut.sigma_m2.values, by_rad.sigma_m2.values)
    # the φ cut at θ = 55°: three values, one per φ
    assert ds.sigma_dbsm.sel(theta_deg=55.0, rx="V", tx="V").squeeze("freq").shape == (3,)

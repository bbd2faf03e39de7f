"""``cornercal verify``: the verdict is the worst loss against the budget, and nothing else.

Every part here is made independently of verify's reference mesh (the fan-triangulated
zero-thickness trihedral of geometry.fast_mesh): gridded plates of geometry.defects at other
subdivisions, moved by a rigid motion, or CadQuery solids. Expected values come from
computations that share no code with the solver (validation.laws.bowed_po: rays on the
analytic bowed surfaces; validation.laws.aperture: exit-aperture PO of flat plates; σ ∝ l⁴).
One frequency at boresight (window 0) keeps each solve to seconds; ``--advice-limits laws``
keeps the solver-derived advice searches (the tolerance table's) out of the fast tests.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from geometry.defects import Defects, defect_mesh
from geometry.targets import Trihedral
from tests.conftest import isolated_cli

FREQ_HZ = 77e9
#: One frequency, boresight only, modest rays/λ; closed-law advice (no table searches).
FAST = ("--leg", "0.1", "--window-deg", "0", "--band-points", "1", "--band", "77-77",
        "--rays-per-wavelength", "8", "--advice-limits", "laws", "--json")


@pytest.fixture
def verify_run(monkeypatch, capsys):
    from reports.commands import verify_cmd

    return isolated_cli(monkeypatch, capsys, verify_cmd, "verify")


def _write(mesh, path):
    from geometry.io import write_mesh

    write_mesh(mesh, path)
    return path


def _rigid(mesh, seed: int = 7):
    """The same part in another pose: a random rotation (seeded) and a shift of 0.2 m."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    rot = Rotation.from_rotvec(rng.normal(size=3) * 0.15).as_matrix()
    out = mesh.copy()
    out.vertices = mesh.vertices @ rot.T + np.array([0.2, -0.1, 0.05])
    return out


def _bowed(h_m: float, subdivisions: int = 24):
    return defect_mesh(Trihedral((0.1,) * 3), Defects(bow_m=(h_m,) * 3), subdivisions)


def test_an_inward_bow_of_half_a_millimetre_fails_by_its_loss(verify_run, tmp_path):
    """H = +0.5 mm: fails; its loss within ±0.2 dB of rays traced on the analytic surfaces.

    Independent value: validation.laws.bowed_po (GO on the exact cubic plates, PO on the last,
    numpy only: no mesher, no solver), mean of its two launch grids. ±0.2 dB (issue 19) holds the
    solver's ray-grid noise at 8 rays/λ (~0.05 dB), the facets of a 24-step grid (sagitta error
    H (π/24)²/8 ≈ 2e-3 H) and the bounce orders other than three, which bowed_po leaves out."""
    from validation.laws import bowed_po

    part = _write(_rigid(_bowed(5e-4)), tmp_path / "bow_in.stl")
    code, out, err = verify_run("--mesh", part, "--unit", "m", *FAST)
    assert code == 1, err
    r = json.loads(out)
    assert not r["passed"] and not r["rcs_passed"] and r["decided_by"] == "worst_loss"
    expected_db = 10 * math.log10(np.mean(bowed_po.bow_loss(5e-4, leg_m=0.1, freq_hz=FREQ_HZ)))
    assert abs(r["worst_loss_db"] - expected_db) <= 0.2, (r["worst_loss_db"], expected_db)
    # the verdict list holds the loss alone; the bow appears as advice, measured as its zone
    assert [c["name"] for c in r["criteria"]] == \
        ["worst loss across the band and the incidence window"]
    flat = next(a for a in r["advice"] if a["key"] == "flatness")
    assert abs(flat["value"] - 0.5) < 0.01  # zone of a pillow bow = its sagitta (facets 2e-3)


def test_an_outward_bow_is_decided_by_its_loss(verify_run, tmp_path):
    """H = −0.45 mm loses less than the 1 dB budget (bowed_po: about −0.73 dB; the solver is
    within 0.2 dB of it, see above): PASS, exit 0, whatever the flatness advice says."""
    part = _write(_rigid(_bowed(-4.5e-4, subdivisions=20), seed=3), tmp_path / "bow_out.stl")
    code, out, err = verify_run("--mesh", part, "--unit", "m", *FAST, "--loss-budget-db", "1")
    r = json.loads(out)
    assert code == 0 and r["passed"] and r["worst_loss_db"] >= -1.0, (code, err, out[:300])
    assert abs(max(r["measured"]["flatness_mm"]) - 0.45) < 0.01  # the defect was measured


def test_a_posed_perfect_part_passes_near_zero_loss(verify_run, tmp_path):
    """The perfect corner on a 16-step grid in another pose: loss 0 dB up to the ray-grid noise
    of two different triangulations at 8 rays/λ (< 0.25 dB: the aperture rim sampled anew)."""
    part = _write(_rigid(defect_mesh(Trihedral(), Defects(), 16), seed=11), tmp_path / "p.stl")
    code, out, err = verify_run("--mesh", part, "--unit", "m", *FAST)
    r = json.loads(out)
    assert code == 0 and r["passed"], err
    assert abs(r["worst_loss_db"]) < 0.25
    assert r["reference"]["kind"] == "trihedral" and r["reference"]["detected_kind"] == "trihedral"


def test_longer_legs_gain_and_pass_but_a_drawing_tolerance_fails_them(verify_run, tmp_path):
    """Legs 6 mm longer gain 40 log10(1.06) = +1.01 dB (σ ∝ l⁴ of a uniformly scaled corner,
    eq. 2.2): PASS by the loss (±0.25 dB: ray-grid noise of two triangulations); the leg
    advice is a shortfall, 0 here. Against ``--drawing-tolerance leg=0.5mm`` the same part is
    out of drawing: its own FAIL verdict (exit 1), the RCS verdict still PASS."""
    part = _write(_rigid(defect_mesh(Trihedral((0.106,) * 3), Defects(), 20), seed=5),
                  tmp_path / "long.stl")
    code, out, err = verify_run("--mesh", part, "--unit", "m", *FAST)
    r = json.loads(out)
    assert code == 0 and r["passed"], err
    assert abs(r["worst_loss_db"] - 40 * math.log10(1.06)) < 0.25
    leg = next(a for a in r["advice"] if a["key"] == "leg")
    assert leg["value"] == 0.0 and leg["within"]
    code, out, err = verify_run("--mesh", part, "--unit", "m", *FAST,
                                "--drawing-tolerance", "leg=0.5mm",
                                "--drawing-tolerance", "dihedral=5arcmin")
    r = json.loads(out)
    assert code == 1 and r["rcs_passed"] and r["drawing_passed"] is False and not r["passed"]
    d = {v["key"]: v for v in r["drawing"]}
    assert abs(d["leg"]["value"] - 6.0) < 0.01 and not d["leg"]["within"]
    assert d["dihedral"]["within"]


def test_square_part_is_referenced_to_the_square_trihedral(verify_run, tmp_path):
    """A square trihedral with three 1.5° obtuse errors: referenced to the perfect square
    trihedral (detected from its plates), its loss is that of exit-aperture PO
    (validation.laws.aperture, polygon clipping, no solver) within 1 dB: at a loss near −10 dB
    the bounce orders other than three (absent from that model, ~−30 dB of the perfect
    return) move it by up to ~0.5 dB, the ray-grid noise by ~0.1 dB. It fails a 1 dB budget;
    ``--target trihedral`` contradicts its plates and is refused (exit 2)."""
    from geometry.inspect import inspect_mesh
    from reports.commands.verify_cmd import _directions
    from validation.laws import aperture

    delta = math.radians(1.5)
    bad = Trihedral(dihedral_errors_rad=(delta,) * 3, square=True)
    mesh = defect_mesh(bad, Defects(), 12)
    part = _write(mesh, tmp_path / "square.stl")
    code, out, err = verify_run("--mesh", part, "--unit", "m", *FAST)
    r = json.loads(out)
    assert code == 1 and not r["passed"], err
    assert r["reference"]["kind"] == "square-trihedral"
    th, ph = _directions(inspect_mesh(mesh, "square-trihedral")["edges"], [(0.0, 0.0)])
    perfect = Trihedral(square=True)
    th0, ph0 = perfect.boresight_rad
    expected = aperture.triple_bounce_sigma_m2(bad, FREQ_HZ, float(th[0]), float(ph[0])) / \
        aperture.triple_bounce_sigma_m2(perfect, FREQ_HZ, th0, ph0)
    expected_db = 10 * math.log10(float(np.ravel(expected)[0]))
    assert expected_db < -5.0  # the case the issue names: far outside a 1 dB budget
    assert abs(r["worst_loss_db"] - expected_db) <= 1.0, (r["worst_loss_db"], expected_db)
    code, out, err = verify_run("--mesh", part, "--unit", "m", *FAST, "--target", "trihedral")
    assert code == 2 and "--target" in err and err.count("\n") == 1


@pytest.mark.parametrize("maker", ["cornercal", "cadquery"])
def test_a_good_thick_plate_stl_passes(verify_run, tmp_path, maker):
    """2 mm plates from STL: cornercal's own slabs (``geometry --thickness``) and three boxes
    built directly with CadQuery (a square trihedral, its kind read from the plates). Both are
    the perfect reflector on their inner faces (tests/test_geometry_inspect.py measures them),
    so they pass a 1 dB budget; before issue 19 the STL was misread and failed by ~67 dB. The
    rims of thick plates add their own small return (|Δσ| < 1 dB at l = 0.1 m, 77 GHz)."""
    import cadquery as cq

    path = tmp_path / "thick.stl"
    if maker == "cornercal":
        from geometry.cad import cad_mesh

        _write(cad_mesh(Trihedral(thickness_m=2e-3)), path)
        unit, kind = "m", "trihedral"
    else:
        t, L = 2.0, 100.0
        boxes = [(0, L, 0, L, -t, 0), (-t, 0, 0, L, 0, L), (0, L, -t, 0, 0, L)]
        solids = [cq.Workplane().box(x1 - x0, y1 - y0, z1 - z0, centered=False)
                  .translate((x0, y0, z0)).val() for x0, x1, y0, y1, z0, z1 in boxes]
        cq.exporters.export(cq.Workplane().add(cq.Compound.makeCompound(solids)), str(path))
        unit, kind = "mm", "square-trihedral"
    code, out, err = verify_run("--mesh", path, "--unit", unit, *FAST)
    r = json.loads(out)
    assert code == 0 and r["passed"], (err, out[:400])
    assert r["reference"]["kind"] == kind
    assert np.allclose(r["measured"]["legs_m"], 0.1, rtol=0, atol=1e-4)


def test_fail_and_internal_error_have_different_exit_codes(verify_run, tmp_path, monkeypatch):
    """A FAIL verdict exits 1; a failure inside the command exits 3 with one line (a CI can
    tell a bad part from a broken run)."""
    from reports.commands import verify_cmd

    part = _write(defect_mesh(Trihedral(), Defects(seam_gap_m=5e-3), 8), tmp_path / "cut.stl")
    code, out, err = verify_run("--mesh", part, "--unit", "m", *FAST)
    assert code == 1 and not json.loads(out)["passed"]

    def broken(*_a, **_k):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(verify_cmd, "_solve_dirs", broken)
    code, out, err = verify_run("--mesh", part, "--unit", "m", *FAST)
    assert code == 3 and err.count("\n") == 1 and "solver exploded" in err


@pytest.mark.parametrize("bad", ["leg", "leg=0.5", "leg=-1mm", "size=1mm", "dihedral=2mm",
                                 "flatness=abcmm"])
def test_bad_drawing_tolerance_is_one_line_exit_2(verify_run, tmp_path, bad):
    from geometry.fast_mesh import trihedral_mesh

    part = _write(trihedral_mesh(), tmp_path / "p.stl")
    code, out, err = verify_run("--mesh", part, "--unit", "m", *FAST,
                                "--drawing-tolerance", bad)
    assert code == 2 and "--drawing-tolerance" in err and err.count("\n") == 1
    assert out == ""


@pytest.mark.slow
def test_advice_limits_are_the_tolerance_tables(tmp_path, monkeypatch):
    """``--advice-limits table``: the flatness, seam and dihedral advice limits are the
    numbers ``cornercal tolerance`` computes for that leg and band (the same functions and
    settings), so the two commands cannot disagree.

    Each search runs once (minutes): verify's calls into the tolerance table's functions are
    recorded, their settings compared with the table's defaults (``DefectToleranceConfig``),
    and the advice compared with what those calls returned; an empty limit cache makes verify
    compute them rather than read a stored file."""
    from reports.commands import verify_cmd
    from validation.montecarlo import defect_tolerance as dt

    monkeypatch.setenv("CORNERCAL_CACHE_DIR", str(tmp_path / "cache"))
    verify_cmd._flatness_limits.cache_clear()
    verify_cmd._table_row.cache_clear()
    calls = {"flatness": [], "table": []}
    real_flatness, real_table = dt.flatness_limits, dt.defect_tolerance_table

    def flatness_spy(*args, **kwargs):
        out = real_flatness(*args, **kwargs)
        calls["flatness"].append((args, kwargs, out))
        return out

    def table_spy(cfg, *args, **kwargs):
        out = real_table(cfg, *args, **kwargs)
        calls["table"].append((cfg, out))
        return out

    monkeypatch.setattr(dt, "flatness_limits", flatness_spy)
    monkeypatch.setattr(dt, "defect_tolerance_table", table_spy)
    freqs = np.array([FREQ_HZ])
    part = _write(_bowed(3e-4, 16), tmp_path / "b.stl")
    r = verify_cmd.verify_part(part, "m", 0.1, (FREQ_HZ, FREQ_HZ), 1.0, 0.0, 1, 8.0,
                               advice_limits="table")
    verify_cmd._flatness_limits.cache_clear()
    verify_cmd._table_row.cache_clear()
    adv = {a["key"]: a for a in r["advice"]}
    table = dt.DefectToleranceConfig(legs_m=(0.1,))  # the tolerance command's defaults

    (args, kwargs, fl), = calls["flatness"]
    assert args[0] == 0.1 and np.array_equal(args[1], freqs) and args[2] == 1.0
    assert kwargs == {"confidence": table.confidence, "seed": table.seed,
                      "rays_per_wavelength": 8.0}
    assert adv["flatness"]["limit"] == pytest.approx(fl["limit"] * 1e3, rel=1e-12)
    want_seam = dt.DefectToleranceConfig(legs_m=(0.1,), band_hz=(FREQ_HZ, FREQ_HZ),
                                         band_points=1, defects=("seam",), combined=False,
                                         rays_per_wavelength=8.0)
    seam = [out for cfg, out in calls["table"] if cfg.defects == ("seam",)]
    assert [cfg for cfg, _ in calls["table"] if cfg.defects == ("seam",)] == [want_seam]
    assert adv["seam"]["limit"] == pytest.approx(seam[0]["rows"][0]["limit"], rel=1e-12)

"""Issue 21 item 2: ``--method rays|beams|auto`` on ``rcs``, ``rcs --batch`` and ``pattern``.

``auto`` (the default) runs the exact polygon-beam engine (:mod:`rcs_solver.beams`) on targets
made of a few flat plates and the ray engine on curved ones (bowed plates, a sphere); both
engines must give the trihedral's boresight triple bounce 4πl⁴/(3λ²) (Knott, Shaeffer & Tuley,
Radar Cross Section, ch. 5; the thesis' eq. for the triangular corner), the beams to float64
round-off, the rays within their grid's staircase bound. Every answer says which engine ran.
"""

from __future__ import annotations

import json
import math

import pytest

from reports.commands import rcs_cmd
from tests.conftest import isolated_cli
from validation.laws import ruck

C0 = 299_792_458.0
F_HZ = 77e9
LAM = C0 / F_HZ
LEG = 0.1
TH0 = math.degrees(math.acos(1.0 / math.sqrt(3.0)))  # boresight θ of the (1,1,1) axis
#: Triple-bounce boresight σ of the triangular trihedral (exact PO of its exit aperture, area
#: l²/√3): 4πl⁴/(3λ²) = 27.63 m² at l = 0.1 m, 77 GHz.
SIGMA3_M2 = 4 * math.pi * LEG**4 / (3 * LAM**2)
#: Beams against the closed form: the polygon clipping and Gordon's integral are exact, so only
#: float64 rounding of phases ~k·l ≈ 1.6e2 rad (≈ 1e-13 relative) remains; 1e-9 is far above
#: it and far below any physical error.
BEAMS_RTOL = 1e-9


@pytest.fixture
def run(monkeypatch, capsys):
    return isolated_cli(monkeypatch, capsys, rcs_cmd)


def _records(run, *args):
    code, out, err = run("rcs", "--json", "--freq", str(F_HZ), *args)
    assert code == 0, err
    return json.loads(out)


@pytest.mark.parametrize("target", ["trihedral", "plate", "dihedral"])
def test_auto_picks_beams_for_flat_plate_targets(run, target):
    recs = _records(run, "--target", target, "--theta-deg", "30", "--phi-deg", "40")
    assert [r["method"] for r in recs] == ["beams"]


@pytest.mark.parametrize("args", [("--bow-mm", "0.5"), ("--target", "sphere")])
def test_auto_picks_rays_for_curved_targets(run, args):
    recs = _records(run, *args, "--rays-per-wavelength", "2")
    assert [r["method"] for r in recs] == ["rays"]


def test_seam_gap_stays_flat_so_auto_picks_beams(run):
    """A seam gap trims the plates but leaves them flat: the beams apply."""
    recs = _records(run, "--seam-gap-mm", "1")
    assert recs[0]["method"] == "beams"


def test_both_engines_match_the_boresight_closed_form(run):
    """Order 3 at boresight, l = 0.1 m, 77 GHz.

    Beams: σ₃ = 4πl⁴/(3λ²) to :data:`BEAMS_RTOL`. Rays at 10 rays/λ count the aperture A in
    whole tubes of side Δ = λ/10: |A_rays − A| ≤ ΔA = the staircase bound of the aperture
    hexagon's perimeter (:func:`validation.laws.ruck.staircase_area_bound_m2`, P·Δ/√2 + 6Δ²),
    so σ_rays/σ ∈ [(1 − ΔA/A)², (1 + ΔA/A)²] (here ΔA/A ≈ 1.4 %). The two engines then differ
    by no more than that band, both in m²."""
    common = ("--theta-deg", repr(TH0), "--phi-deg", "45", "--orders", "3")
    beams = _records(run, *common, "--method", "beams")[0]
    rays = _records(run, *common, "--method", "rays", "--rays-per-wavelength", "10")[0]
    assert beams["method"] == "beams" and rays["method"] == "rays"
    area = LEG**2 / math.sqrt(3.0)
    rel = ruck.staircase_area_bound_m2(ruck.overlap_perimeter_m(LEG, math.radians(TH0),
                                                                math.pi / 4), LAM / 10) / area
    for ch in ("VV_m2", "HH_m2"):
        assert beams[ch] == pytest.approx(SIGMA3_M2, rel=BEAMS_RTOL)
        assert (1 - rel) ** 2 <= rays[ch] / SIGMA3_M2 <= (1 + rel) ** 2
        assert abs(rays[ch] - beams[ch]) <= ((1 + rel) ** 2 - 1) * SIGMA3_M2


def test_beams_on_a_sphere_is_refused_in_one_line(run):
    code, out, err = run("rcs", "--json", "--method", "beams", "--target", "sphere")
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and out == ""
    assert len(lines) == 1 and "--method" in lines[0] and "Traceback" not in err


def test_beams_on_a_bowed_trihedral_is_refused(run):
    code, _, err = run("rcs", "--json", "--method", "beams", "--bow-mm", "0.5")
    assert code == 2 and "--method" in err and "free-form" in err


def test_unknown_method_is_refused(run):
    code, _, err = run("rcs", "--json", "--method", "exact")
    assert code == 2 and "--method" in err and "rays, beams, auto" in err


def test_batch_records_carry_the_method(run, tmp_path):
    req = tmp_path / "req.jsonl"
    req.write_text(json.dumps({"theta_deg": "50"}) + "\n"
                   + json.dumps({"theta_deg": "50", "method": "rays",
                                 "rays_per_wavelength": 2}) + "\n"
                   + json.dumps({"target": "sphere", "method": "beams"}) + "\n")
    code, out, _ = run("rcs", "--batch", str(req))
    answers = [json.loads(line) for line in out.splitlines()]
    assert code == 2  # the third line is refused, the others answered
    assert answers[0][0]["method"] == "beams" and answers[1][0]["method"] == "rays"
    assert "--method" in answers[2]["error"]


@pytest.mark.parametrize("method", ["auto", "rays"])
def test_pattern_dataset_says_the_method(run, tmp_path, method):
    import xarray as xr

    out = tmp_path / f"{method}.nc"
    code, _, err = run("pattern", "--out", out, "--theta-deg", "40,50", "--phi-deg", "45",
                       "--method", method, "--rays-per-wavelength", "2")
    assert code == 0, err
    with xr.open_dataset(out) as ds:
        assert ds.attrs["method"] == ("beams" if method == "auto" else "rays")
        assert "method_description" in ds.attrs


def test_pattern_beams_on_a_sphere_writes_nothing(run, tmp_path):
    out = tmp_path / "s.nc"
    code, _, err = run("pattern", "--out", out, "--target", "sphere", "--method", "beams",
                       "--theta-deg", "40", "--phi-deg", "45")
    assert code == 2 and "--method" in err and not out.exists()


def test_beams_rcs_json_loads_no_ray_tracer():
    """The beam engine is numpy only: ``rcs --json`` on a flat-plate target under ``auto``
    imports neither Mitsuba nor Dr.Jit (nor the packages ``rcs`` never needs)."""
    from tests.test_startup_imports import NOT_FOR_RCS, imported_after, run_main

    loaded = imported_after(run_main("rcs", "--json", "--leg", "0.03"))
    assert not loaded & ({"mitsuba", "drjit"} | set(NOT_FOR_RCS))


def test_solve_method_api_picks_and_refuses():
    """The library's selector: a trihedral cut into 300 coplanar triangles is still 3 flat
    plates (beams); a prebuilt ray-tracing scene has no polygons to follow (rays under auto,
    refused under beams); and both engines say which ran."""
    import numpy as np

    from geometry.errors import InputError
    from rcs_solver import variant
    from rcs_solver.api import resolve_method, solve_method
    from rcs_solver.bench import subdivided_trihedral
    from rcs_solver.scene import build_scene

    mesh = subdivided_trihedral(LEG, 10)
    engine, parts = resolve_method(mesh, "auto")
    assert engine == "beams" and parts.n_parts == 3
    th, ph = np.radians([TH0]), np.radians([45.0])
    sol = solve_method(mesh, F_HZ, th, ph, orders=[3])
    assert sol.attrs["method"] == "beams"
    assert float(np.abs(sol.s_order[2, 0, 0, 0, 0, 0]) ** 2) == pytest.approx(SIGMA3_M2,
                                                                                rel=BEAMS_RTOL)
    variant.select_variant(None)
    scene = build_scene(mesh)
    assert resolve_method(scene, "auto") == ("rays", None)
    with pytest.raises(InputError, match="--method"):
        resolve_method(scene, "beams")
    with pytest.raises(InputError, match="--method"):
        resolve_method(mesh, "exact")
    ray_sol = solve_method(scene, F_HZ, th, ph, rays_per_wavelength=2)
    assert ray_sol.attrs["method"] == "rays" and "method_description" in ray_sol.attrs

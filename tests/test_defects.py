"""Plate defects (issue 13): geometry, inspection round trip, the laws, bad input, the commands.

Expected values are closed forms of the definitions (sagitta 27 b₀b₁b₂ = 1 at the centroid, a
zone filled to T, Rq of a Gaussian surface and Ra = Rq √(2/π), a gap G from each fold line) or
independent algorithms (the GO aperture by polygon clipping); tolerances from the mesh grid or
the statistics of a finite surface, stated where used.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from geometry.defects import (
    Defects,
    bow_w,
    check_defects,
    defect_arrays,
    defect_mesh,
    defect_plates,
    ra_from_rq,
)
from geometry.errors import InputError
from geometry.inspect import inspect_mesh, to_report_units
from geometry.targets import Trihedral
from tests.conftest import isolated_cli

LAM = 299792458.0 / 77e9


def _inspect(mesh, kind="trihedral"):
    return to_report_units(inspect_mesh(mesh, kind))


def test_bow_is_the_sagitta_at_the_centroid_and_zero_on_the_edges():
    uv = np.array([[1 / 3, 1 / 3], [0.5, 0.0], [0.0, 0.3], [0.4, 0.6]])
    w = bow_w(uv, 1e-3, square=False)
    assert w[0] == pytest.approx(1e-3, rel=1e-12)
    assert np.allclose(w[1:], 0.0, atol=1e-18)
    ws = bow_w(np.array([[0.5, 0.5], [0.0, 0.7], [1.0, 0.2]]), 1e-3, square=True)
    assert ws[0] == pytest.approx(1e-3) and np.allclose(ws[1:], 0.0, atol=1e-18)
    # H > 0 moves the plate towards the inside (its lit normal): plate xy goes to z > 0
    v, f, owner = defect_arrays(Trihedral(), Defects(bow_m=(1e-3, 0.0, 0.0)))
    xy = np.unique(f[owner == 0])
    # grid of 32: the vertex nearest the centroid has b = (10, 11, 11)/32
    assert v[xy, 2].max() == pytest.approx(1e-3 * 27 * 10 * 11 * 11 / 32 ** 3, rel=1e-12)
    assert v[xy, 2].min() >= -1e-15


def test_bowed_plates_stay_joined_along_the_fold_lines():
    v, f, owner = defect_arrays(Trihedral(), Defects(bow_m=(1e-3, -5e-4, 2e-3)))
    # the vertices of plate xy on the x axis and of plate zx on the x axis are the same points
    xy = v[np.unique(f[owner == 0])]
    zx = v[np.unique(f[owner == 2])]
    on_x_xy = np.sort(xy[(np.abs(xy[:, 1]) < 1e-12) & (np.abs(xy[:, 2]) < 1e-12), 0])
    on_x_zx = np.sort(zx[(np.abs(zx[:, 1]) < 1e-12) & (np.abs(zx[:, 2]) < 1e-12), 0])
    assert len(on_x_xy) == 33 and np.allclose(on_x_xy, on_x_zx, atol=1e-15)


@pytest.mark.parametrize("square", [False, True])
def test_inspection_round_trip_of_every_defect(square, tmp_path):
    """Build, write as STL (float32), read back, measure: what was asked comes back."""
    from geometry.io import read_model, write_mesh

    kind = "square-trihedral" if square else "trihedral"
    t = Trihedral(square=square)
    cases = [
        (Defects(flatness_m=3e-4, seed=5), "flatness_mm", 0.3, 0.02),  # grid of the zone: 2 %
        (Defects(seam_gap_m=1.5e-3), "seam_gap_mm", 1.5, 0.01),
        (Defects(roughness_rq_m=20e-6, corr_m=4e-3, seed=2), "roughness_rq_um", 20.0, 0.12),
    ]
    for d, key, expected, rel in cases:
        path = tmp_path / f"part_{key}.stl"
        write_mesh(defect_mesh(t, d), path)
        r = _inspect(read_model(path, "m"), kind)
        # roughness: a plate holds ~(l/LC)² correlation cells, the rms of one surface scatters
        # by ~1/√(2·cells) ≈ 3 %, the degree-4 form fit removes a few % more: 12 %
        assert np.allclose(r[key], expected, rtol=rel), (key, r[key])
        assert np.allclose(r["legs_m"], 0.1, atol=2e-3 if key == "seam_gap_mm" else 2e-4)
    # a perfect reflector measures zero defects
    from geometry.fast_mesh import trihedral_mesh

    r = _inspect(trihedral_mesh(square=square), kind)
    assert max(r["flatness_mm"]) < 1e-9 and max(r["seam_gap_mm"]) < 1e-9
    assert max(r["roughness_rq_um"]) < 1e-6


def test_ra_rq_relation_of_a_gaussian_surface():
    assert ra_from_rq(1.0) == pytest.approx(math.sqrt(2 / math.pi))
    rng = np.random.default_rng(0)
    h = rng.standard_normal(200_000)
    assert np.mean(np.abs(h)) == pytest.approx(ra_from_rq(1.0), rel=0.01)  # 1/√n ≈ 0.2 %


def test_seam_cut_plates_and_their_go_aperture():
    from geometry.frame import BORESIGHT_PHI_RAD, BORESIGHT_THETA_RAD
    from validation.laws import aperture

    t = Trihedral()
    cut = defect_plates(t, Defects(seam_gap_m=2e-3))
    for p in cut:  # right isosceles plates of legs l cut to legs l − 2G (offset 2 mm each side)
        v = p.vertices_m
        area = 0.5 * np.linalg.norm(np.cross(v[1] - v[0], v[2] - v[0]))
        assert area == pytest.approx(0.5 * (0.1 - 2 * 2e-3) ** 2, rel=1e-12)
    a0 = aperture.go_aperture_area_m2(t, BORESIGHT_THETA_RAD, BORESIGHT_PHI_RAD)
    assert a0 == pytest.approx(0.1 ** 2 / math.sqrt(3), rel=1e-12)  # eq. 2.2's l²/√3
    a = aperture.go_aperture_area_m2(aperture.PlateSet(cut), BORESIGHT_THETA_RAD,
                                     BORESIGHT_PHI_RAD)
    assert 0 < a < a0


def test_aperture_phase_model_is_a_phase_screen():
    """Zero defects: no loss; the model is even in w; small H: 1 − k² Var(Δ) over the aperture."""
    from geometry.frame import BORESIGHT_PHI_RAD as PH
    from geometry.frame import BORESIGHT_THETA_RAD as TH
    from validation.laws import aperture

    t = Trihedral()
    assert aperture.defect_loss(t, Defects(), 77e9, TH, PH) == pytest.approx(1.0, abs=1e-12)
    lp = aperture.defect_loss(t, Defects(bow_m=(LAM / 20,) * 3), 77e9, TH, PH)
    lm = aperture.defect_loss(t, Defects(bow_m=(-LAM / 20,) * 3), 77e9, TH, PH)
    assert lp == pytest.approx(lm, rel=1e-10) and lp[0] < 1.0


def test_ruze_law():
    from validation.laws import ruze

    rq = LAM / (4 * math.pi)
    assert float(ruze.ruze_loss(rq, 77e9)) == pytest.approx(math.exp(-1.0), rel=1e-12)
    assert ruze.ruze_rq_for_loss(math.exp(-1.0), 77e9) == pytest.approx(rq, rel=1e-12)


@pytest.mark.parametrize("defects, option", [
    (Defects(seam_gap_m=0.06), "--seam-gap-mm"),
    (Defects(bow_m=(0.02, 0, 0)), "--bow-mm"),
    (Defects(flatness_m=0.03, seed=1), "--flatness-mm"),
    (Defects(roughness_rq_m=2e-3, corr_m=50e-3), "--roughness-um"),
    (Defects(roughness_rq_m=2e-4, corr_m=2e-3), "--roughness-um"),  # rms slope 0.14
    (Defects(roughness_rq_m=1e-7, corr_m=0.2e-3), "--corr-mm"),
])
def test_defects_that_break_the_reflector_are_bad_input(defects, option):
    with pytest.raises(InputError) as err:
        check_defects(Trihedral(), defects)
    assert err.value.parameter == option


@pytest.mark.parametrize("kw, option", [
    ({"seam_gap_m": -1e-3}, "--seam-gap-mm"), ({"flatness_m": math.nan}, "--flatness-mm"),
    ({"bow_m": (math.inf, 0, 0)}, "--bow-mm"), ({"roughness_rq_m": 1e-6}, "--corr-mm"),
    ({"seed": -1}, "--seed"),
])
def test_defect_values_are_checked(kw, option):
    with pytest.raises(InputError) as err:
        Defects(**kw)
    assert err.value.parameter == option


@pytest.fixture
def geometry_run(monkeypatch, capsys):
    from reports.commands import geometry_cmd

    return isolated_cli(monkeypatch, capsys, geometry_cmd, "geometry")


def test_geometry_cli_defects_inspect_json_and_bad_input(geometry_run, tmp_path):
    code, out, err = geometry_run("--bow-mm", "0.3", "--seam-gap-mm", "1", "--inspect",
                                  "--json")
    assert code == 0, err
    r = json.loads(out)
    for key in ("legs_m", "dihedral_errors_deg", "flatness_mm", "roughness_rq_um",
                "seam_gap_mm", "defects"):
        assert key in r
    assert np.allclose(r["seam_gap_mm"], 1.0, rtol=1e-3)
    out_file = tmp_path / "m.stl"
    for args, option in ((["--seam-gap-mm", "70"], "--seam-gap-mm"),
                         (["--roughness-um", "5"], "--corr-mm"),
                         (["--corr-mm", "5"], "--corr-mm"),
                         (["--roughness-um", "1", "--corr-mm", "0.05"], "--corr-mm"),
                         (["--bow-mm", "1,2"], "--bow-mm"),
                         (["--flatness-mm", "-1"], "--flatness-mm"),
                         (["--target", "plate", "--bow-mm", "1"], "--bow-mm"),
                         (["--thickness", "0.002", "--bow-mm", "0.1"], "--thickness")):
        code, out, err = geometry_run(*args, "--out", out_file)
        assert code == 2, (args, err)
        assert option in err and len(err.strip().splitlines()) == 1, err
        assert not out_file.exists()


@pytest.fixture
def tol_run(monkeypatch, capsys):
    from reports.commands import tolerance_cmd

    return isolated_cli(monkeypatch, capsys, tolerance_cmd, "tolerance")


CHEAP = ("--leg", "0.05", "--band", "77-77", "--band-points", "1", "--confidence", "0.8",
         "--rays-per-wavelength", "4", "--no-progress", "--seed", "3")


def test_tolerance_seam_row_json_and_file_marks(tol_run, tmp_path):
    """The deterministic seam row (fast): --json keys, a .json table and its mark."""
    path = tmp_path / "table.json"
    code, out, err = tol_run(*CHEAP, "--defects", "seam", "--no-combined", "--json", "--out",
                             path)
    assert code == 0, err
    t = json.loads(out)
    assert set(t) >= {"rows", "combined", "classes"}
    (r,) = t["rows"]
    assert {"leg_m", "defect", "limit", "unit", "worst_loss_db", "confidence"} <= set(r)
    assert r["defect"] == "seam" and r["unit"] == "mm"
    assert -1.0 - 1e-9 <= r["worst_loss_db"] <= -0.9  # at the limit: the budget, to rtol 2 %
    from reports.atomic import written_by_cornercal

    assert written_by_cornercal(path) and json.loads(path.read_text())["rows"][0] == r
    foreign = tmp_path / "mine.json"
    foreign.write_text('{"a": 1}')
    code, _, err = tol_run(*CHEAP, "--defects", "seam", "--out", foreign)
    assert code == 2 and foreign.read_text() == '{"a": 1}'
    for args, option in ((["--defects", "dihedral,bogus"], "--defects"),
                         (["--corr-mm", "0"], "--corr-mm"),
                         (["--defects", "seam", "--out", tmp_path / "t.txt"], "--out")):
        code, _, err = tol_run(*CHEAP, *args)
        assert code == 2 and option in err, err


@pytest.mark.slow
def test_tolerance_defects_table_combined_and_formats(tol_run, tmp_path):
    """Seam and orientation rows, the combined row on an independent sample, md and csv."""
    code, out, err = tol_run(*CHEAP, "--defects", "seam,orientation", "--json")
    assert code == 0, err
    t = json.loads(out)
    rows = {r["defect"]: r for r in t["rows"]}
    assert rows["orientation"]["unit"] == "deg"
    # the confidence is a guarantee: the Clopper-Pearson bound reaches the target
    assert rows["orientation"]["confidence"] >= 0.8
    assert rows["orientation"]["realizations"] >= 14  # ln 0.05 / ln 0.8 = 13.4
    c = t["combined"][0]
    assert c["scale"] <= 1.0 and c["scaled_confidence"] >= 0.8
    from reports.atomic import written_by_cornercal

    for suffix in ("md", "csv"):
        path = tmp_path / f"table.{suffix}"
        for _ in range(2):  # the second run replaces its own file
            code, _, err = tol_run(*CHEAP, "--defects", "seam,orientation", "--out", path)
            assert code == 0, err
        assert written_by_cornercal(path)


def test_iso_2768_tables():
    from validation.montecarlo.defect_tolerance import (
        iso_angle_deviation_deg,
        iso_flatness_mm,
        min_realizations,
    )

    assert iso_angle_deviation_deg(100.0) == {"f": 1 / 3, "m": 1 / 3, "c": 0.5, "v": 1.0}
    assert iso_flatness_mm(141.4) == {"H": 0.2, "K": 0.4, "L": 0.8}
    assert min_realizations(0.99) == 299  # 0.99²⁹⁹ < 0.05 ≤ 0.99²⁹⁸


@pytest.fixture
def verify_run(monkeypatch, capsys):
    from reports.commands import verify_cmd

    return isolated_cli(monkeypatch, capsys, verify_cmd, "verify")


# Closed-law advice: this test is about the sign-off folder and bad input, not the limits (the
# verdicts on parts made apart from the reference mesh, and the table's advice limits, are in
# tests/test_verify.py); the table's advice would add minutes of searches.
FAST = ("--leg", "0.1", "--window-deg", "0", "--band-points", "1", "--band", "77-77",
        "--rays-per-wavelength", "4", "--advice-limits", "laws")


def test_verify_passes_a_perfect_part_and_fails_a_cut_one(verify_run, tmp_path):
    from geometry.fast_mesh import trihedral_mesh
    from geometry.io import write_mesh

    good = tmp_path / "good.stl"
    write_mesh(trihedral_mesh(), good)
    code, out, err = verify_run("--mesh", good, "--unit", "m", *FAST, "--json",
                                "--report", tmp_path / "signoff")
    assert code == 0, err
    r = json.loads(out)
    assert r["passed"] and set(r) >= {"passed", "worst_loss_db", "criteria"}
    for c in r["criteria"]:
        assert set(c) >= {"name", "value", "limit", "unit", "passed"}
    assert (tmp_path / "signoff" / "index.html").is_file()
    bad = tmp_path / "bad.stl"
    write_mesh(defect_mesh(Trihedral(), Defects(seam_gap_m=5e-3)), bad)
    code, out, err = verify_run("--mesh", bad, "--unit", "m", *FAST, "--report",
                                tmp_path / "signoff")
    assert code == 1 and "FAIL" in out
    (tmp_path / "signoff" / "notes.txt").write_text("mine")
    code, out, err = verify_run("--mesh", good, "--unit", "m", *FAST, "--report",
                                tmp_path / "signoff")
    assert code == 2 and "--report" in err
    assert (tmp_path / "signoff" / "notes.txt").read_text() == "mine"
    for args, option in ((["--mesh", good, "--unit", "m", "--leg", "-1"], "--leg"),
                         (["--mesh", good, "--unit", "m", "--leg", "0.1", "--window-deg",
                           "90"], "--window-deg"),
                         (["--mesh", tmp_path / "none.stl", "--unit", "m", "--leg", "0.1"],
                          "--mesh")):
        code, out, err = verify_run(*args)
        assert code == 2 and option in err


def test_campaign_with_plate_defects_and_unchanged_fingerprints():
    from validation.montecarlo.campaign import CampaignConfig, CampaignSolver, sample

    plain = CampaignConfig(realizations=4, seed=1, sigma_dihedral_rad=1e-3)
    assert "flatness_m" not in plain.as_dict()  # campaigns without defects keep fingerprints
    # 40 rays/λ: a seam-cut aperture has six more edges for the tubes to straddle
    cfg = CampaignConfig(realizations=4, seed=1, seam_gap_m=2e-3, orders="3",
                         rays_per_wavelength=40).validate()
    assert "L_plates" in cfg.factors()
    losses = CampaignSolver(cfg).solve_chunk(sample(cfg, 0, 4))
    # a deterministic defect: every realization the loss of the cut GO aperture, (A/A₀)², to
    # the ray-grid noise of a loss (±0.6 %: two σ of ±0.3 % each at 10 rays/λ; 40 here)
    from geometry.frame import BORESIGHT_PHI_RAD as PH
    from geometry.frame import BORESIGHT_THETA_RAD as TH
    from validation.laws import aperture

    t = Trihedral()
    go = (aperture.go_aperture_area_m2(aperture.PlateSet(defect_plates(
        t, Defects(seam_gap_m=2e-3))), TH, PH) / aperture.go_aperture_area_m2(t, TH, PH)) ** 2
    assert np.allclose(losses["L_plates"], go, atol=6e-3)
    with pytest.raises(InputError):
        CampaignConfig(realizations=4, seed=1, seam_gap_m=0.2).validate()


# --- STEP of defect plates (geometry.cad.defect_shape) ---------------------------------------

#: The B-spline surfaces' fit tolerance and the free-form tessellation's chordal deflection
#: (geometry.cad: 1 µm each), restated here as the numbers the tests hold them to.
FIT_TOL_M = 1e-6
TESS_TOL_M = 1e-6
#: A zone (peak to valley) measured on a tessellation of the STEP surface: its vertices lie on
#: the surface, which is within FIT_TOL_M of the shape; the surface peaks at most TESS_TOL_M
#: above its nearest triangle, so each extreme is missed by ≤ TESS_TOL_M + FIT_TOL_M.
ZONE_TOL_M = 2 * (TESS_TOL_M + FIT_TOL_M)


def _triangle_zone_pv(apex, a, b, normal, w_of_bary, n=300) -> float:
    """Peak to valley (m) of the deformed triangle apex + u a + v b + w n about its
    area-weighted least-squares (orthogonal) plane: equal-area sub-triangles of an n-grid, plane
    by the midpoint rule, extremes over the grid's vertices and centroids (numpy only)."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    corners = np.stack([i[keep], j[keep]], axis=1) / n
    up = i + j <= n - 1
    down = i + j <= n - 2
    cen = np.concatenate([np.stack([i[up] + 1 / 3, j[up] + 1 / 3], axis=1),
                          np.stack([i[down] + 2 / 3, j[down] + 2 / 3], axis=1)]) / n

    def surface(uv):
        b1, b2 = uv[:, 0], uv[:, 1]
        w = w_of_bary(1 - b1 - b2, b1, b2)
        return apex + b1[:, None] * a + b2[:, None] * b + w[:, None] * normal

    pc = surface(cen)
    c = pc.mean(axis=0)
    nrm = np.linalg.eigh((pc - c).T @ (pc - c))[1][:, 0]
    h = np.concatenate([surface(corners), pc]) @ nrm
    return float(h.max() - h.min())


def _bow_formula(sagitta_m):
    return lambda b0, b1, b2: 27.0 * sagitta_m * b0 * b1 * b2  # the bow's definition


def test_step_of_bowed_plates_is_one_smooth_face_per_plate(tmp_path):
    """Bow: three valid B-spline faces (not 3072 facets), edges straight lines shared by the
    plates, the surface through the bow's formula to the fit tolerance."""
    from OCP.BRepCheck import BRepCheck_Analyzer

    from geometry.cad import defect_shape, distance_to_shape_m
    from geometry.io import write_step

    h, l_m = 3e-4, 0.1
    shape = defect_shape(Trihedral(), Defects(bow_m=(h,) * 3))
    assert BRepCheck_Analyzer(shape.wrapped).IsValid()
    assert [f.geomType() for f in shape.Faces()] == ["BSPLINE"] * 3
    # sewn: 3 fold lines shared by two plates each + 3 outer edges, all straight (w = 0 there)
    assert [e.geomType() for e in shape.Edges()] == ["LINE"] * 6
    # points of the bow's definition on plate xy (apex 0, legs l along x and y, normal +z)
    rng = np.random.default_rng(1)
    b1, b2 = rng.uniform(size=(2, 400))
    inside = b1 + b2 < 1
    b1, b2 = b1[inside], b2[inside]
    w = 27 * h * (1 - b1 - b2) * b1 * b2
    pts = np.stack([l_m * b1, l_m * b2, w], axis=1)
    assert distance_to_shape_m(shape, pts).max() <= FIT_TOL_M
    path = tmp_path / "bow.step"
    write_step(shape, path)
    # the faceted export of issue 13 took 7.5 MB; three faces take kilobytes
    assert path.stat().st_size < 100_000


def test_step_of_a_square_bow_and_a_flatness_zone_follow_the_deformation():
    """Square plates (w = H sin πu sin πv, not a polynomial: the fit has knots) and a flatness
    zone (w ≠ 0 on the outer edges, which follow the plate) lie within the fit tolerance of
    the defect mesh's vertices (the deformation's exact values), and every edge lies on its
    face (edge tolerances ≤ the fit tolerance)."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepCheck import BRepCheck_Analyzer

    from geometry.cad import defect_shape, distance_to_shape_m

    for target, d in ((Trihedral(square=True), Defects(bow_m=(3e-4,) * 3)),
                      (Trihedral(), Defects(flatness_m=3e-4, seed=3)),
                      (Trihedral(square=True), Defects(flatness_m=3e-4, seed=3,
                                                       seam_gap_m=1e-3))):
        shape = defect_shape(target, d)
        assert BRepCheck_Analyzer(shape.wrapped).IsValid()
        assert [f.geomType() for f in shape.Faces()] == ["BSPLINE"] * 3
        assert max(BRep_Tool.Tolerance_s(e.wrapped) for e in shape.Edges()) <= FIT_TOL_M * 1e3
        v, _, _ = defect_arrays(target, d)
        sample = np.random.default_rng(2).choice(len(v), 300, replace=False)
        assert distance_to_shape_m(shape, v[sample]).max() <= FIT_TOL_M, target


def test_rough_plates_stay_faceted_in_step():
    from geometry.cad import defect_shape

    d = Defects(roughness_rq_m=5e-6, corr_m=20e-3, seed=1)
    shape = defect_shape(Trihedral(), d, subdivisions=4)
    # one planar face per facet: 3 plates × 4² triangles
    assert [f.geomType() for f in shape.Faces()] == ["PLANE"] * 48


def test_step_round_trip_of_a_bowed_seam_cut_reflector(geometry_run, tmp_path):
    """`geometry --out part.step` then `--mesh part.step --inspect`: the zone of the STEP's
    bowed plates is the bow's peak to valley about its best-fit plane (computed here from the
    definition on the seam-cut plate) to ZONE_TOL_M, and the seam gaps come back; rough plates
    are refused as STEP."""
    h, g, l_m = 3e-4, 1e-3, 0.1
    path = tmp_path / "part.step"
    code, _, err = geometry_run("--bow-mm", "0.3", "--seam-gap-mm", "1", "--out", path)
    assert code == 0, err
    code, out, err = geometry_run("--mesh", path, "--inspect", "--json")
    assert code == 0, err
    r = json.loads(out)
    # plate xy cut G short of the x and y axes: apex (G, G), legs l − 2G along x and y
    side = l_m - 2 * g
    pv = _triangle_zone_pv(np.array([g, g, 0.0]), np.array([side, 0, 0]),
                           np.array([0, side, 0]), np.array([0, 0, 1.0]), _bow_formula(h))
    assert pv == pytest.approx(h, rel=1e-3)  # symmetric bow: the plane stays parallel
    assert np.allclose(r["flatness_mm"], pv * 1e3, rtol=0, atol=ZONE_TOL_M * 1e3)
    # the seam: edges straight, exact in the STEP: the mesh path's 1e-3
    assert np.allclose(r["seam_gap_mm"], 1.0, rtol=1e-3)
    code, _, err = geometry_run("--roughness-um", "5", "--corr-mm", "2", "--out",
                                tmp_path / "rough.step")
    assert code == 2 and "--out" in err and not (tmp_path / "rough.step").exists()


def test_step_round_trip_of_a_flatness_zone(tmp_path):
    """A flatness-zone STEP measures back the zone of its deformation about the area-weighted
    best-fit plane (from the plates' deformation fields on a fine grid) to ZONE_TOL_M."""
    from geometry.cad import defect_shape
    from geometry.defects import deformations
    from geometry.io import read_model, write_step

    t, d = Trihedral(), Defects(flatness_m=3e-4, seed=3)
    path = tmp_path / "flat.step"
    write_step(defect_shape(t, d), path)
    r = _inspect(read_model(path, "mm"))
    for k, dfm in enumerate(deformations(t, d)):
        v = dfm.plate.vertices_m
        expected = _triangle_zone_pv(
            v[0], v[1] - v[0], v[2] - v[0], dfm.plate.normal,
            lambda b0, b1, b2, dfm=dfm: dfm.smooth_w(np.stack([b1, b2], axis=1)))
        assert r["flatness_mm"][k] == pytest.approx(expected * 1e3, abs=ZONE_TOL_M * 1e3)

"""Inspection measures back what the generator was asked for, from the mesh alone.

The issue's property: over legs in [0.02, 1] m and dihedral errors in [-3°, 3°], inspected angles
equal the requested within 1e-6 rad and legs within 1e-9 m, and neighbouring plates share edges.
Inspection uses plane normals and vertex positions only, not the generator's spherical
trigonometry, so agreement is a real check of the construction.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from geometry import Trihedral
from geometry.cad import cad_mesh
from geometry.errors import InputError
from geometry.fast_mesh import dihedral_mesh, plate_mesh, trihedral_mesh
from geometry.inspect import inspect_mesh

legs = st.tuples(*[st.floats(0.02, 1.0)] * 3)
errs = st.tuples(*[st.floats(-math.radians(3), math.radians(3))] * 3)
ANGLE_TOL_RAD = 1e-6
LEG_TOL_M = 1e-9


def check_against_request(result: dict, legs_m, errs_rad) -> None:
    assert np.allclose(result["dihedral_errors_rad"], errs_rad, rtol=0, atol=ANGLE_TOL_RAD)
    assert np.allclose(result["legs_m"], legs_m, rtol=0, atol=LEG_TOL_M)


def shared_inner_edges(mesh) -> int:
    """Number of mesh edges used by two faces that lie in different planes (plate joints)."""
    edges = mesh.edges_sorted
    _, inverse, counts = np.unique(edges, axis=0, return_inverse=True, return_counts=True)
    face_of_edge = np.repeat(np.arange(len(mesh.faces)), 3)
    joints = 0
    for k in np.flatnonzero(counts == 2):
        f1, f2 = face_of_edge[inverse.ravel() == k]
        if abs(mesh.face_normals[f1] @ mesh.face_normals[f2]) < 0.9:
            joints += 1
    return joints


@given(legs, errs, st.booleans())
def test_fast_mesh_inspects_back_to_the_request(legs_m, errs_rad, square):
    mesh = trihedral_mesh(legs_m, errs_rad, square=square)
    check_against_request(inspect_mesh(mesh), legs_m, errs_rad)
    # Three plate joints, each an edge shared by two triangles of different plates: no gaps.
    assert shared_inner_edges(mesh) == 3


@settings(max_examples=12)
@given(legs, errs, st.booleans())
def test_thick_cad_solid_inspects_back_to_the_request(legs_m, errs_rad, square):
    thickness_m = 0.2 * min(legs_m) / 4
    mesh = cad_mesh(Trihedral(legs_m, errs_rad, thickness_m, square=square))
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    check_against_request(inspect_mesh(mesh), legs_m, errs_rad)


@given(st.floats(0.02, 1.0))
def test_plate_areas_and_boresight_of_the_perfect_trihedral(leg_m):
    # Closed forms: each triangular plate has area l²/2 (square: l²); the boresight is the
    # symmetry axis θ₀ = arccos(1/√3), φ₀ = 45° (CONVENTIONS.md).
    for square, area in ((False, leg_m**2 / 2), (True, leg_m**2)):
        res = inspect_mesh(trihedral_mesh((leg_m,) * 3, square=square))
        assert np.allclose(res["plate_areas_m2"], area, rtol=1e-12)
        assert res["boresight_rad"][0] == pytest.approx(math.acos(1 / math.sqrt(3)), abs=1e-12)
        assert res["boresight_rad"][1] == pytest.approx(math.pi / 4, abs=1e-12)


@given(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-1.0, 1.0))
def test_installation_pose_shows_in_the_inspected_boresight(d_theta, d_phi, roll):
    res = inspect_mesh(trihedral_mesh((0.1,) * 3, pose_rad=(d_theta, d_phi, roll)))
    assert res["boresight_rad"][0] == pytest.approx(math.acos(1 / math.sqrt(3)) + d_theta,
                                                    abs=1e-9)
    assert res["boresight_rad"][1] == pytest.approx(math.pi / 4 + d_phi, abs=1e-9)
    assert np.allclose(res["dihedral_errors_rad"], 0, atol=1e-9)


@given(st.floats(math.radians(20), math.radians(160)))
def test_dihedral_fold_angle_and_boresight(fold_rad):
    res = inspect_mesh(dihedral_mesh((0.1, 0.2), fold_rad), "dihedral")
    assert res["fold_angle_rad"] == pytest.approx(fold_rad, abs=1e-12)
    assert res["fold_length_m"] == pytest.approx(0.2, abs=1e-12)
    assert res["boresight_rad"] == pytest.approx([math.pi / 2, fold_rad / 2], abs=1e-12)
    assert res["plate_areas_m2"] == pytest.approx([0.02, 0.02], rel=1e-12)


def test_plate_area_and_normal():
    res = inspect_mesh(plate_mesh((0.1, 0.3)), "plate")
    assert res["plate_areas_m2"] == pytest.approx([0.03], rel=1e-12)
    assert res["boresight_rad"][0] == pytest.approx(0.0, abs=1e-12)


def test_a_flat_mesh_is_not_a_trihedral():
    with pytest.raises(InputError, match="mesh"):
        inspect_mesh(plate_mesh((0.1, 0.1)), "trihedral")


# -- thick plates from mesh files (issue 19): the inner faces, measured as from the STEP --------

#: From a mesh file the numbers are float32 (STL) or printed decimals: 0.1 mm and 0.01° are the
#: issue's tolerances, far above that rounding and far below a plate thickness (0.5–5 mm).
FILE_LEG_TOL_M = 1e-4
FILE_ANGLE_TOL_DEG = 0.01


def _inspect_file(path, unit):
    from geometry.io import read_model

    return inspect_mesh(read_model(path, unit), "trihedral")


def _same_as(result: dict, ref: dict) -> None:
    assert np.allclose(result["legs_m"], ref["legs_m"], rtol=0, atol=FILE_LEG_TOL_M)
    assert np.allclose(np.degrees(result["dihedral_errors_rad"]),
                       np.degrees(ref["dihedral_errors_rad"]), rtol=0, atol=FILE_ANGLE_TOL_DEG)
    assert np.allclose(result["seam_gap_m"], ref["seam_gap_m"], rtol=0, atol=FILE_LEG_TOL_M)
    assert np.allclose(result["boresight_rad"], ref["boresight_rad"], rtol=0,
                       atol=math.radians(FILE_ANGLE_TOL_DEG))


@pytest.mark.parametrize("thickness_m", [5e-4, 2e-3, 5e-3])
def test_cornercal_thick_plates_from_stl_ply_obj_measure_like_the_step(tmp_path, thickness_m):
    """``geometry --thickness T --out part.{stl,ply,obj,step}``: every format measures the
    requested legs and dihedral errors (independent of the file: the request), seams 0."""
    from geometry.cad import target_shape
    from geometry.io import write_mesh, write_step

    errs = tuple(math.radians(v) for v in (0.6, -0.4, 0.25))
    t = Trihedral((0.1, 0.09, 0.11), errs, thickness_m)
    write_step(target_shape(t), tmp_path / "p.step")
    ref = _inspect_file(tmp_path / "p.step", None)
    assert np.allclose(ref["legs_m"], t.legs_m, rtol=0, atol=FILE_LEG_TOL_M)
    assert np.allclose(ref["dihedral_errors_rad"], errs, rtol=0,
                       atol=math.radians(FILE_ANGLE_TOL_DEG))
    mesh = cad_mesh(t)
    for ext in ("stl", "ply", "obj"):
        write_mesh(mesh, tmp_path / f"p.{ext}")
        got = _inspect_file(tmp_path / f"p.{ext}", "m")
        _same_as(got, ref)
        assert max(got["seam_gap_m"]) < FILE_LEG_TOL_M, ext
        assert got["plate_shape"]["kind"] == "trihedral"


def _box(cq, x0, x1, y0, y1, z0, z1):
    return cq.Workplane().box(x1 - x0, y1 - y0, z1 - z0, centered=False) \
        .translate((x0, y0, z0)).val()


@pytest.mark.parametrize("joint", ["butt", "overlap", "cyclic"])
@pytest.mark.parametrize("t_mm", [0.5, 2.0, 5.0])
def test_three_cadquery_boxes_from_stl_measure_like_the_step(tmp_path, joint, t_mm):
    """A square trihedral built directly with CadQuery (not cornercal's geometry): three boxes
    of thickness t behind the planes z = 0, x = 0, y = 0, legs 100 mm. Joints: butt (boxes
    touch along the inner edges), overlap (every box runs t past the corner), cyclic (each box
    runs t past one neighbour). From STL (millimetres) and from STEP: legs 100 mm, right
    angles, seams 0, square plates (the construction, not a run, gives these numbers). Dihedral
    errors of thick plates are covered by cornercal's parts above: a turned box cannot stay
    flush with both neighbours."""
    import cadquery as cq

    L, t = 100.0, t_mm
    a0 = {"butt": 0.0, "overlap": -t, "cyclic": -t}[joint]
    boxes = {"butt": [(0, L, 0, L, -t, 0), (-t, 0, 0, L, 0, L), (0, L, -t, 0, 0, L)],
             "overlap": [(a0, L, a0, L, -t, 0), (-t, 0, a0, L, a0, L), (a0, L, -t, 0, a0, L)],
             "cyclic": [(0, L, -t, L, -t, 0), (-t, 0, 0, L, -t, L), (-t, L, -t, 0, 0, L)]}
    solids = [_box(cq, *b) for b in boxes[joint]]
    part = cq.Workplane().add(cq.Compound.makeCompound(solids))
    cq.exporters.export(part, str(tmp_path / "boxes.stl"))
    cq.exporters.export(part, str(tmp_path / "boxes.step"))
    ref = _inspect_file(tmp_path / "boxes.step", None)
    got = _inspect_file(tmp_path / "boxes.stl", "mm")
    _same_as(got, ref)
    for r in (ref, got):
        assert np.allclose(r["legs_m"], 0.1, rtol=0, atol=FILE_LEG_TOL_M)
        assert np.allclose(np.degrees(r["dihedral_errors_rad"]), 0.0, rtol=0,
                           atol=FILE_ANGLE_TOL_DEG)
        assert max(r["seam_gap_m"]) < FILE_LEG_TOL_M
        assert r["plate_shape"]["kind"] == "square-trihedral"

"""The beam engine over many realizations at once (rcs_solver.beams_batch) and the campaigns on it.

Expected values: the exit-aperture PO of :mod:`validation.laws.aperture` (polygon clipping and
Gauss quadrature, no solver code) for the triple bounce, and the one-target engine
(:func:`rcs_solver.beams.solve_beams`, itself checked against the closed forms in
tests/test_beams.py) for the whole S: stacking realizations only reorders float64 sums, so the
two agree to ~1e-13 relative (tolerance 1e-11: 100× that rounding, far below any physics).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from geometry.errors import InputError
from geometry.fast_mesh import trihedral_mesh
from geometry.frame import BORESIGHT_PHI_RAD, BORESIGHT_THETA_RAD
from geometry.targets import Trihedral
from rcs_solver.beams import solve_beams
from rcs_solver.beams_batch import solve_beams_pairs, stacked_parts
from rcs_solver.campaign import realization_method
from validation.laws import aperture

F_HZ = 77e9
REL = 1e-11


def _draws(n: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    legs = 0.1 + 0.002 * rng.standard_normal((n, 3))
    dih = np.radians(0.5) * rng.standard_normal((n, 3))
    th = BORESIGHT_THETA_RAD + np.radians(3.0) * rng.standard_normal(n)
    ph = BORESIGHT_PHI_RAD + np.radians(8.0) * rng.standard_normal(n)
    return legs, dih, th, ph


def test_pairs_match_one_target_solves():
    """Each (realization, direction) pair equals solve_beams of that realization alone, all
    bounce buckets and all four channels, at two frequencies."""
    legs, dih, th, ph = _draws(60)
    meshes = [trihedral_mesh(tuple(l), tuple(d)) for l, d in zip(legs, dih, strict=True)]
    verts = np.stack([m.vertices for m in meshes])
    s_order, s_sel, stats = solve_beams_pairs(verts, meshes[0].faces, [76e9, 77e9], th, ph)
    assert stats["groups"] == 1 and s_order.shape == (60, 2, 4, 2, 2)
    for i in range(0, 60, 7):
        one = solve_beams(meshes[i], [76e9, 77e9], [th[i]], [ph[i]], threads=1).s_order
        ref = one[:, :, 0, 0].transpose(1, 0, 2, 3)                     # (F, bucket, 2, 2)
        assert np.abs(s_order[i] - ref).max() <= REL * np.abs(ref).max(), i
    np.testing.assert_allclose(s_sel, s_order.sum(axis=2), rtol=1e-14, atol=0)


def test_triple_bounce_matches_exact_aperture_po():
    """Order-3 bucket of stacked realizations (legs, dihedral errors) against the exit-aperture
    PO (S_beams = j · S_aperture, tests/test_beams.py), within 10° of boresight, to 1e-9."""
    legs, dih, th, ph = _draws(8, seed=11)
    th = BORESIGHT_THETA_RAD + np.clip(th - BORESIGHT_THETA_RAD, -0.15, 0.15)
    ph = BORESIGHT_PHI_RAD + np.clip(ph - BORESIGHT_PHI_RAD, -0.15, 0.15)
    verts = np.stack([trihedral_mesh(tuple(l), tuple(d)).vertices
                      for l, d in zip(legs, dih, strict=True)])
    s_order, _, _ = solve_beams_pairs(verts, trihedral_mesh().faces, F_HZ, th, ph)
    for i in range(8):
        target = Trihedral(legs_m=tuple(legs[i]), dihedral_errors_rad=tuple(dih[i]))
        ref = 1j * aperture.triple_bounce_s(target, F_HZ, th[i], ph[i])
        assert np.abs(s_order[i, 0, 2] - ref).max() <= 1e-9 * np.abs(ref).max(), i


def test_one_target_many_directions_and_targets_index():
    """One realization seen from many directions (targets all 0), and explicit ``targets``
    that address realizations out of order, give the same S per pair."""
    legs, dih, th, ph = _draws(5, seed=5)
    verts = np.stack([trihedral_mesh(tuple(l), tuple(d)).vertices
                      for l, d in zip(legs, dih, strict=True)])
    faces = trihedral_mesh().faces
    single, _, _ = solve_beams_pairs(verts[2], faces, F_HZ, th, ph)
    picked, _, _ = solve_beams_pairs(verts, faces, F_HZ, th, ph, targets=[2, 2, 2, 2, 2])
    np.testing.assert_allclose(picked, single, rtol=0, atol=1e-14 * np.abs(single).max())
    order = np.array([4, 0, 3, 1, 2])
    shuffled, _, _ = solve_beams_pairs(verts, faces, F_HZ, th[order], ph[order],
                                       targets=order)
    direct, _, _ = solve_beams_pairs(verts, faces, F_HZ, th, ph)
    np.testing.assert_allclose(shuffled, direct[order], rtol=0,
                               atol=1e-12 * np.abs(direct).max())


def test_a_row_that_changes_topology_is_grouped_apart():
    """A realization whose plates no longer group like the first row's (here all four vertices
    in one plane: coplanar neighbours merge into one face) is traced in a group of its own;
    the first row's S is still its own solve's."""
    faces = trihedral_mesh().faces
    good = np.asarray(trihedral_mesh((0.1,) * 3, (0.01, -0.02, 0.005)).vertices)
    apex = good[faces[0][0]]
    a, b = good[faces[0][1]], good[faces[0][2]]
    flat = good.copy()
    flat[[v for v in range(4) if v not in faces[0]][0]] = a + b - apex  # a parallelogram
    groups = stacked_parts(np.stack([good, flat]), faces)
    assert sorted(len(idx) for idx, _ in groups) == [1, 1]
    th, ph = [BORESIGHT_THETA_RAD] * 2, [BORESIGHT_PHI_RAD] * 2
    both, _, stats = solve_beams_pairs(np.stack([good, flat]), faces, F_HZ, th, ph)
    assert stats["groups"] == 2
    alone = solve_beams(trihedral_mesh((0.1,) * 3, (0.01, -0.02, 0.005)), F_HZ, [th[0]],
                        [ph[0]]).s_order[:, 0, 0, 0]
    assert np.abs(both[0] - alone).max() <= REL * np.abs(alone).max()


def test_bad_inputs_are_named():
    faces = trihedral_mesh().faces
    v = trihedral_mesh().vertices
    with pytest.raises(InputError, match="phi_rad"):
        solve_beams_pairs(v, faces, F_HZ, [0.9, 0.9], [0.7])
    with pytest.raises(InputError, match="targets"):
        solve_beams_pairs(np.stack([v, v]), faces, F_HZ, [0.9], [0.7], targets=[2])
    with pytest.raises(InputError, match="finite"):
        solve_beams_pairs(v, faces, F_HZ, [math.nan], [0.7])


def test_auto_picks_beams_for_flat_realizations_and_rays_for_curved():
    assert realization_method(len(trihedral_mesh().faces), "auto") == "beams"
    assert realization_method(len(trihedral_mesh().faces), "auto", free_form=True) == "rays"
    assert realization_method(500, "auto") == "rays"
    assert realization_method(len(trihedral_mesh().faces), "rays") == "rays"
    with pytest.raises(InputError, match="--method"):
        realization_method(len(trihedral_mesh().faces), "beams", free_form=True)
    with pytest.raises(InputError, match="--method"):
        realization_method(len(trihedral_mesh().faces), "exact")


def test_campaign_beams_agree_with_rays_to_the_ray_grid_noise():
    """The same 24 realizations (orientation, legs, dihedral errors) by the campaign on beams
    and on rays: the loss ratios agree within the ray engine's grid noise at 10 rays/λ (±0.3 %
    per σ at l = 0.1 m, docs/montecarlo.md; 1 % on a ratio of two σ allows 3× that), and the
    store says which engine ran."""
    from validation.montecarlo.campaign import CampaignConfig, CampaignSolver, sample

    base = dict(realizations=24, seed=8, sigma_leg_m=1e-3, sigma_dihedral_rad=math.radians(0.3),
                sigma_theta_rad=math.radians(1.0), sigma_phi_rad=math.radians(3.0))
    beams_cfg = CampaignConfig(**base).validate()
    rays_cfg = CampaignConfig(**base, method="rays").validate()
    assert beams_cfg.engine() == "beams" and rays_cfg.engine() == "rays"
    assert beams_cfg.fingerprint() != rays_cfg.fingerprint()
    assert "method" not in rays_cfg.as_dict()  # rays campaigns keep their old fingerprint
    b = CampaignSolver(beams_cfg).solve_chunk(sample(beams_cfg, 0, 24))
    r = CampaignSolver(rays_cfg).solve_chunk(sample(rays_cfg, 0, 24))
    assert set(b) == set(r)
    for name in b:
        np.testing.assert_allclose(b[name], r[name], rtol=1e-2, err_msg=name)


def _box_trihedral(tmp_path, joint: str, t_mm: float = 2.0, leg_mm: float = 100.0):
    """A square trihedral of three CadQuery boxes (plates ``t_mm`` thick, inner faces
    ``leg_mm`` squares), read back from STL in metres. ``butt``: the boxes touch along edges,
    so a box's inner face merges with a neighbour's coplanar end cap into one part that runs
    through the other walls' planes; ``overlap``: the boxes interpenetrate at the corner and
    their outer faces coincide there."""
    import cadquery as cq
    import trimesh

    t, big = t_mm, leg_mm
    boxes = {"butt": [(0, big, 0, big, -t, 0), (-t, 0, 0, big, 0, big), (0, big, -t, 0, 0, big)],
             "overlap": [(-t, big, -t, big, -t, 0), (-t, 0, -t, big, -t, big),
                         (-t, big, -t, 0, -t, big)]}[joint]
    solids = [cq.Workplane().box(x1 - x0, y1 - y0, z1 - z0, centered=False)
              .translate((x0, y0, z0)).val() for x0, x1, y0, y1, z0, z1 in boxes]
    path = tmp_path / f"boxes_{joint}.stl"
    cq.exporters.export(cq.Workplane().add(cq.Compound.makeCompound(solids)), str(path))
    mesh = trimesh.load(path)
    mesh.vertices *= 1e-3
    return mesh


def test_a_thick_box_trihedral_has_the_square_corners_triple_bounce(tmp_path):
    """Plates that run through another plate's plane (butt-jointed CadQuery boxes): the beams
    take them (``auto``), and the triple bounce at boresight is the square trihedral's
    12π l⁴/λ² (the inner faces are the zero-thickness corner's plates; the rims do not enter a
    triple bounce there). Until 2026-12-21 it came out 14.4 dBsm, not 23.96: a box's inner face
    merged with a neighbour's end cap and kept the cap's normal, and the PO current took the
    sign of the stored normal instead of the lit side's. Tolerance 0.01 dB: the footprints are
    exact polygons; 1e-3 dB would do, the margin is for the STL's float32 vertices."""
    from rcs_solver.api import resolve_method
    from rcs_solver.beams_faces import crossing_pairs, planar_parts

    mesh = _box_trihedral(tmp_path, "butt")
    assert crossing_pairs(planar_parts(mesh.vertices, mesh.faces))  # the geometry in question
    assert resolve_method(mesh, "auto")[0] == "beams"
    sol = solve_beams(mesh, F_HZ, [BORESIGHT_THETA_RAD], [BORESIGHT_PHI_RAD], orders=[3])
    lam = 299_792_458.0 / F_HZ
    want_db = 10 * math.log10(12 * math.pi * 0.1 ** 4 / lam ** 2)
    got_db = 10 * math.log10(abs(sol.s_order[2, 0, 0, 0, 0, 0]) ** 2)
    assert got_db == pytest.approx(want_db, abs=0.01)


@pytest.mark.parametrize("square", [False, True])
def test_a_plate_wound_backwards_scatters_the_same(square):
    """The scattered field does not depend on which way a plate's triangles are wound (the
    stored normal): one plate of a zero-thickness trihedral reversed gives the same S, every
    order, over directions that light the plates from the front and from behind (θ to 170°).
    Round-off tolerance (1e-9 of the peak): the same polygons are traced either way."""
    import trimesh

    mesh = trihedral_mesh(square=square)
    faces = np.array(mesh.faces).copy()
    plate = np.abs(mesh.face_normals[:, 1]) > 0.9                # the zx plate (n̂ = ±ŷ)
    assert plate.any() and not plate.all()
    faces[plate] = faces[plate][:, ::-1]
    flipped = trimesh.Trimesh(mesh.vertices, faces, process=False)
    th = np.radians([10.0, 54.7356, 80.0, 120.0, 170.0])
    ph = np.radians([20.0, 45.0, 100.0, 250.0])
    a = solve_beams(mesh, F_HZ, th, ph).s_order
    b = solve_beams(flipped, F_HZ, th, ph).s_order
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * np.abs(a).max())


def test_coincident_faces_of_interpenetrating_boxes_go_to_the_rays(tmp_path):
    """Boxes that interpenetrate at the corner have outer faces that coincide there (the
    floor's bottom and the walls' bottom strips, one plane): the beams would radiate that area
    twice, so ``auto`` takes the rays and ``beams`` is refused by name; the zero-thickness
    trihedrals stay on the beams."""
    from rcs_solver.api import resolve_method
    from rcs_solver.beams_faces import coplanar_overlaps, planar_parts

    mesh = _box_trihedral(tmp_path, "overlap")
    assert coplanar_overlaps(planar_parts(mesh.vertices, mesh.faces))
    assert not coplanar_overlaps(planar_parts(*(lambda m: (m.vertices, m.faces))(
        _box_trihedral(tmp_path, "butt"))))
    assert resolve_method(mesh, "auto")[0] == "rays"
    with pytest.raises(InputError, match="--method"):
        resolve_method(mesh, "beams")
    for ok in (trihedral_mesh(), trihedral_mesh(square=True)):
        assert resolve_method(ok, "auto")[0] == "beams"

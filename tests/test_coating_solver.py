"""Layered plates in the solvers (issue 24): Γ routes, the ray engine's table, both engines on
coated targets, the campaigns' paths, the cover and the command line.

The closed forms the solver is held to live in validation/laws (characteristic matrices, Airy
sums, GO of the coated corner) and in the materials suite; these tests hold the pieces."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from geometry.coating import coat_all, coat_plates
from geometry.fast_mesh import plate_arrays, trihedral_mesh
from geometry.materials import Layer, parse_coating, resolve_layers
from geometry.targets import FlatPlate, Trihedral
from rcs_solver.api import solve_method
from rcs_solver.layers import ETA0_OHM, gamma_table, interpolate_table, stack_gamma
from rcs_solver.scene import MeshArrays
from validation.laws.coating_optics import stack_reflection_resolved

F = 77e9


def _random_stack(rng):
    """Two or three lossy layers (ε′ 1–12, ε″ 0–15, 5 µm – 3 mm), sometimes with a sheet."""
    layers = []
    for _ in range(rng.integers(2, 4)):
        eps = complex(rng.uniform(1, 12), -rng.uniform(0, 15))
        layers.append((np.array([eps]), np.array([1.0 + 0j]), float(rng.uniform(5e-6, 3e-3)),
                       None))
    if rng.random() < 0.5:
        layers.insert(int(rng.integers(0, len(layers))),
                      (np.array([1.0 + 0j]), np.array([1.0 + 0j]), 0.0,
                       float(rng.uniform(50, 1000))))
    return layers


@pytest.mark.parametrize("halfspace", [False, True])
def test_transmission_line_equals_characteristic_matrices(halfspace):
    # two derivations of one physics (impedance recursion vs Born & Wolf's matrices): equal to
    # float64 round-off over random lossy stacks, sheets and angles 0-89°
    rng = np.random.default_rng(24)
    theta = np.radians(np.linspace(0.0, 89.0, 37))
    for _ in range(20):
        layers = _random_stack(rng)
        if halfspace and layers[-1][3] is not None:
            layers = layers[:-1]
        te, tm = stack_gamma(layers, [F], np.cos(theta), halfspace)
        te_cm, tm_cm = stack_reflection_resolved(layers, F, theta,
                                                 "halfspace" if halfspace else "pec")
        np.testing.assert_allclose(te[0], np.squeeze(te_cm), atol=1e-10)
        np.testing.assert_allclose(tm[0], np.squeeze(tm_cm), atol=1e-10)


def test_lossless_stack_on_metal_reflects_everything():
    # energy: no loss and nothing transmitted into the metal, so |Γ| = 1 at every angle
    layers = resolve_layers(parse_coating("custom(3.1,0),custom(7,0):1mm".replace(
        "custom(3.1,0)", "custom(3.1,0):300um")), [F], 20.0)
    te, tm = stack_gamma(layers, [F], np.linspace(0.01, 1.0, 50))
    np.testing.assert_allclose(np.abs(te), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(tm), 1.0, atol=1e-12)


@pytest.mark.parametrize("spec", ["water:200um", "ice:5mm", "powder:80um,water:100um"])
def test_ray_engine_table_matches_direct_evaluation(spec):
    # the rays interpolate Γ linearly in cos θ between 4097 nodes: |error| < 1e-5 (the
    # module's bound h²/8·|Γ''| for films up to 10 mm), at random angles
    temperature = -5.0 if spec.startswith("ice") else 20.0
    layers = resolve_layers(parse_coating(spec), [F], temperature)
    table = gamma_table(layers, F)
    cos = np.random.default_rng(7).uniform(0.0, 1.0, 2000)
    te, tm = interpolate_table(table, cos)
    te0, tm0 = stack_gamma(layers, [F], cos)
    assert np.abs(te - te0[0]).max() < 1e-5
    assert np.abs(tm - tm0[0]).max() < 1e-5


def _mesh(target):
    return MeshArrays(*plate_arrays(target.plates()))


def test_rays_agree_with_beams_on_a_coated_skewed_trihedral():
    # both engines apply the same per-hit physics; the rays differ from the exact beams by
    # their grid's staircase error, which the coating (|Γ| <= 1 per bounce) cannot enlarge:
    # the coated difference stays within 3 x the bare one (plus float32 rounding)
    tri = Trihedral(legs_m=(0.1, 0.1, 0.1), dihedral_errors_rad=tuple(np.radians([0.6, -0.4,
                                                                                  0.3])))
    mesh = _mesh(tri)
    coat = coat_all(mesh.faces, parse_coating("powder:80um,water:150um"), 20.0, "x")
    th, ph = np.radians([40.0]), np.radians([30.0])
    out = {}
    for name, c in (("bare", None), ("coated", coat)):
        s_b = solve_method(mesh, [F], th, ph, method="beams", coating=c).s_order.sum(0)
        s_r = solve_method(mesh, [F], th, ph, method="rays", coating=c,
                           rays_per_wavelength=20).s_order.sum(0)
        out[name] = (s_b, s_r)
    bare_err = np.abs(out["bare"][1] - out["bare"][0]).max()
    coated_err = np.abs(out["coated"][1] - out["coated"][0]).max()
    scale = np.abs(out["bare"][0]).max()
    assert coated_err <= 3.0 * bare_err + 1e-5 * scale
    assert np.abs(out["coated"][0]).max() < np.abs(out["bare"][0]).max()  # the film loses


def test_coating_some_plates_only():
    # water on xy alone: the triple bounce crosses xy once, so it loses less than water on all
    tri = Trihedral(legs_m=(0.1, 0.1, 0.1))
    mesh = _mesh(tri)
    layers = parse_coating("water:200um")
    th, ph = tri.boresight_rad
    one = coat_plates(mesh.vertices, mesh.faces, layers, tri.plates(), ["xy"])
    assert one.face_stack.tolist() == [1, 0, 0]
    every = coat_all(mesh.faces, layers)
    s = {k: abs(solve_method(mesh, [F], [th], [ph], coating=c).s_order.sum(0)[0, 0, 0, 0, 0])
         for k, c in (("bare", None), ("one", one), ("all", every))}
    assert s["all"] < s["one"] < s["bare"]
    for engine in ("beams", "rays"):
        s_one = solve_method(mesh, [F], [th], [ph], coating=one, method=engine,
                             rays_per_wavelength=20).s_order.sum(0)[0, 0, 0, 0, 0]
        assert abs(abs(s_one) - s["one"]) <= 0.01 * s["one"]


def test_campaign_paths_equal_standalone_coated_solves():
    # slot scenes (rays) and stacked beams reproduce the standalone coated solve of each
    # realization: beams to float64 round-off, rays to their float32 slot placement (1e-3)
    from rcs_solver.campaign import SlotScene, solve_realizations

    rng = np.random.default_rng(5)
    meshes = [trihedral_mesh((0.1 + 0.002 * rng.standard_normal(),) * 3,
                             tuple(np.radians(0.5 * rng.standard_normal(3)))) for _ in range(3)]
    faces = np.asarray(meshes[0].faces)
    verts = np.stack([m.vertices for m in meshes])
    coat = coat_all(faces, parse_coating("water:100um"))
    th, ph = np.radians([54.7, 50.0, 60.0]), np.radians([45.0, 40.0, 50.0])
    for method, slots, tol in (("beams", 1, 1e-12), ("rays", 3, 1e-3)):
        sol = solve_realizations(SlotScene(faces, 4, slots, 0.12), verts, [F, 79e9], th, ph,
                                 method=method, coating=coat)
        for i in range(3):
            ref = solve_method(MeshArrays(verts[i], faces), [F, 79e9], [th[i]], [ph[i]],
                               method=method, coating=coat).s_order.sum(0)[:, 0, 0]
            assert np.abs(sol.S[i] - ref).max() <= tol * np.abs(ref).max()


def test_salisbury_screen_on_both_engines():
    # Γ = 0 at the design frequency (η₀ sheet a quarter wave above the metal): the plate
    # vanishes at normal incidence on both engines, to round-off
    plate = _mesh(FlatPlate(size_m=(0.1, 0.1)))
    lam = 299_792_458.0 / F
    coat = coat_all(plate.faces, (Layer("sheet", 0.0, ETA0_OHM), Layer("air", lam / 4)))
    for engine in ("beams", "rays"):
        s = solve_method(plate, [F], [0.0], [0.0], method=engine, coating=coat).s_order.sum(0)
        bare = solve_method(plate, [F], [0.0], [0.0], method=engine).s_order.sum(0)
        assert np.abs(s).max() <= 1e-6 * np.abs(bare).max()


def test_cover_own_return_at_normal_incidence():
    # the cover's front face alone, head-on: the plate's PO σ = 4πA²|r|²/λ² (Knott et al.
    # ch. 5, with the slab's reflection r from the independent Airy sum)
    from rcs_solver.cover import Cover, cover_return
    from validation.laws.coating_optics import slab_reflection_transmission

    (eps, mu, t, _), = resolve_layers(parse_coating("pc:3mm"), [F], 20.0)
    side = 0.2
    cover = Cover(eps, mu, t, np.array([0.0, 0.0, 0.15]), np.array([0.0, 0.0, 1.0]), side)
    z, x, y = np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0,
                                                                                  0.0]])
    s = cover_return(cover, [F], z, x, y)[0, 0]
    r = slab_reflection_transmission(eps[0], 1.0, t, F, 0.0)[0]
    lam = 299_792_458.0 / F
    expected = math.sqrt(4 * math.pi) * side ** 2 * abs(r) / lam
    assert abs(abs(s[0, 0]) - expected) <= 1e-9 * expected
    assert abs(s[0, 1]) <= 1e-12 * expected


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "reports.cli", *args], capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("args, name", [
    (["--coating", "mud:1mm"], "--coating"),
    (["--coating", "water:-5um"], "--coating"),
    (["--coating", "water:11mm"], "--coating"),
    (["--coating", "water:200um", "--temperature-c", "-11"], "--temperature-c"),
    (["--coating", "water:200um", "--temperature-c", "61"], "--temperature-c"),
    (["--coating-plates", "xy"], "--coating-plates"),
    (["--coating", "water:200um", "--coating-plates", "ab"], "--coating-plates"),
    (["--cover", "pc:3mm", "--cover-tilt-deg", "75"], "--cover-tilt-deg"),
])
def test_bad_coating_input_is_one_line_and_exit_2(args, name):
    res = _cli("rcs", "--leg", "0.1", "--json", *args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0]
    assert res.stdout == ""


def test_dihedral_water_film_from_the_command_line():
    # the done-when: rcs --coating water:200um on a dihedral gives the transmission-line
    # losses: VV |Γ_TE(45°)|⁴, HH |Γ_TM(45°)|⁴ (Γ from the characteristic matrices)
    base = ["rcs", "--target", "dihedral", "--leg", "0.1", "--theta-deg", "90", "--phi-deg",
            "45", "--json", "--orders", "2"]
    bare = json.loads(_cli(*base).stdout)[0]
    wet = json.loads(_cli(*base, "--coating", "water:200um", "--temperature-c", "20").stdout)[0]
    layers = resolve_layers(parse_coating("water:200um"), [F], 20.0)
    te, tm = stack_reflection_resolved(layers, F, math.pi / 4)
    assert abs((wet["VV_dbsm"] - bare["VV_dbsm"]) - 40 * math.log10(abs(complex(
        np.squeeze(te))))) < 1e-6
    assert abs((wet["HH_dbsm"] - bare["HH_dbsm"]) - 40 * math.log10(abs(complex(
        np.squeeze(tm))))) < 1e-6


def test_coated_part_round_trips_through_its_sidecar(tmp_path):
    out = tmp_path / "part.stl"
    res = _cli("geometry", "--leg", "0.1", "--coating", "water:200um", "--coating-plates",
               "xy,yz", "--out", str(out))
    assert res.returncode == 0, res.stderr
    sidecar = tmp_path / "part.stl.coating.json"
    assert json.loads(sidecar.read_text())["written_by"].startswith("cornercal")
    from_mesh = json.loads(_cli("rcs", "--mesh", str(out), "--unit", "m", "--json").stdout)[0]
    direct = json.loads(_cli("rcs", "--leg", "0.1", "--coating", "water:200um",
                             "--coating-plates", "xy,yz", "--json").stdout)[0]
    assert abs(from_mesh["VV_dbsm"] - direct["VV_dbsm"]) < 1e-6
    # an uncoated export to the same path removes our stale sidecar
    assert _cli("geometry", "--leg", "0.1", "--out", str(out)).returncode == 0
    assert not sidecar.exists()


def test_pool_in_the_corner():
    # a level water surface in a cup-shaped corner: its triangle's corners lie on the edges at
    # H / (e·ẑ) from the apex, the surface is level, and both engines see the same target
    from geometry.pool import pool_triangle

    tri = Trihedral(legs_m=(0.1, 0.1, 0.1), pose_rad=(-math.acos(1 / math.sqrt(3)), 0.0, 0.0))
    surface = pool_triangle(tri, 0.004)
    np.testing.assert_allclose(surface[:, 2], 0.004, atol=1e-15)
    for corner in surface:  # on an edge: parallel to one of them
        cos = np.abs(tri.edges() @ corner / np.linalg.norm(corner))
        assert cos.max() > 1 - 1e-12
    with pytest.raises(Exception, match="cup"):
        pool_triangle(Trihedral(legs_m=(0.1, 0.1, 0.1)), 0.004)
    res = _cli("rcs", "--leg", "0.1", "--pose-deg=-54.7356,0,0", "--theta-deg", "0",
               "--phi-deg", "45", "--pool-mm", "5", "--json")
    beams = json.loads(res.stdout)[0]
    rays = json.loads(_cli("rcs", "--leg", "0.1", "--pose-deg=-54.7356,0,0", "--theta-deg", "0",
                           "--phi-deg", "45", "--pool-mm", "5", "--method", "rays",
                           "--json").stdout)[0]
    assert abs(beams["VV_dbsm"] - rays["VV_dbsm"]) < 0.05

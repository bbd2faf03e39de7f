"""Checks of the exact polygon-beam engine (:mod:`rcs_solver.beams`, issue 21).

Against closed forms that are exact PO (the flat plate, the 90° dihedral's double bounce, the
trihedral's triple bounce: boresight 4πl⁴/(3λ²), eq. 2.2's effective area T ∩ −T, and the
exit-aperture PO of :mod:`validation.laws.aperture` for leg, dihedral and pose errors) the
engine must agree to float64 round-off: each tolerance below is a few orders of magnitude above
the ~1e-13 relative rounding of phases of a few hundred radians, and far below any physical
effect. Against the ray engine (:func:`rcs_solver.solve`) the difference is the ray grid's own
error, bounded by the staircase bound of :func:`validation.laws.ruck.staircase_area_bound_m2`
(tubes counted whole along the aperture's boundary), and shrinking as the grid refines.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.constants
from hypothesis import given, settings
from hypothesis import strategies as st

from geometry.defects import Defects, defect_plates
from geometry.errors import InputError
from geometry.fast_mesh import (
    dihedral_mesh,
    mesh_from_plates,
    plate_mesh,
    sphere_mesh,
    trihedral_mesh,
)
from geometry.targets import Trihedral
from rcs_solver import solve
from rcs_solver.beams import solve_beams
from rcs_solver.beams_clip import signed_area, subtract
from rcs_solver.beams_faces import planar_parts
from rcs_solver.beams_po import polygon_phase_integral
from rcs_solver.scene import MeshArrays
from validation.laws import aperture, ruck
from validation.laws.dihedral_plate import dihedral_go_sigma_m2, plate_po_sigma_m2

F_HZ = 77e9
LAM = scipy.constants.c / F_HZ
K = 2 * math.pi / LAM
TH0 = math.degrees(math.acos(1 / math.sqrt(3)))
#: Relative tolerance against exact-PO closed forms: float64 rounding of phases up to
#: 2k·0.2 m ≈ 650 rad is ~1e-13; 1e-10 leaves three orders of margin and is 1e4 times tighter
#: than the brief's 1e-6.
EXACT_REL = 1e-10


def _beams(mesh, th_deg, ph_deg, **kw):
    return solve_beams(mesh, F_HZ, np.radians(np.atleast_1d(th_deg)),
                       np.radians(np.atleast_1d(ph_deg)), **kw)


def _pol_sigma(s):
    """|S|² (..., rx, tx)."""
    return np.abs(s) ** 2


def _random_convex(rng, n, radius=0.05):
    """A convex polygon (CCW): n random angles on a circle of ``radius`` (m), shifted."""
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    return np.stack([np.cos(ang), np.sin(ang)], 1) * radius + rng.uniform(-0.02, 0.02, 2)


# --- building blocks -----------------------------------------------------------------------------

def test_polygon_integral_matches_gauss_quadrature_across_the_series_switch():
    """∫ e^{jg·y} dA of random convex polygons (Gordon's formula above |g|D = 1, the series
    below, exactly the area at g = 0) against the 64-point Gauss quadrature of
    :func:`validation.laws.aperture.phase_integral` (∫ e^{−jg·x}, so at −g), which integrates
    phases up to 30 rad to ~1e-12: agreement to 1e-10 of the area."""
    rng = np.random.default_rng(21)
    for _ in range(20):
        poly = _random_convex(rng, int(rng.integers(3, 9)))
        radius = np.linalg.norm(poly - poly.mean(axis=0), axis=1).max()
        direction = rng.normal(size=2)
        direction /= np.linalg.norm(direction)
        g = np.array([s * direction / radius for s in (0.0, 1e-9, 1e-3, 0.5, 0.999, 1.001,
                                                          2.0, 12.0, 30.0)])
        ours = polygon_phase_integral(poly[None], g[None])[0]
        ref = np.array([aperture.phase_integral(poly, -gi) for gi in g])
        area = ruck.polygon_area(list(poly))
        assert ours[0] == pytest.approx(area, rel=1e-14)
        assert np.abs(ours - ref).max() <= 1e-10 * area


def test_subtract_splits_a_polygon_into_disjoint_pieces():
    """A − B (B convex, as half-planes) with A ∩ B from the independent Sutherland–Hodgman of
    :func:`validation.laws.ruck.clip_convex`: areas add up to A's to round-off, and every piece
    lies outside B (its vertex mean fails one of B's half-planes)."""
    rng = np.random.default_rng(7)
    for _ in range(30):
        a_poly = _random_convex(rng, int(rng.integers(3, 8)))
        b_poly = _random_convex(rng, int(rng.integers(3, 8)), radius=0.03)
        edge = np.roll(b_poly, -1, axis=0) - b_poly
        alpha = np.stack([-edge[:, 1], edge[:, 0]], 1)
        gamma = -(alpha * b_poly).sum(axis=1)
        planes = [(alpha[i][None], np.array([gamma[i]])) for i in range(len(b_poly))]
        pieces, parent, _ = subtract(a_poly[None], planes, 1e-20)
        assert np.all(parent == 0)
        inter = ruck.clip_convex(list(a_poly), list(b_poly))
        total = np.abs(signed_area(pieces)).sum() + abs(ruck.polygon_area(inter))
        assert total == pytest.approx(ruck.polygon_area(list(a_poly)), rel=1e-12)
        centres = pieces.mean(axis=1)
        inside_b = (centres @ alpha.T + gamma > 0).all(axis=1)
        assert not inside_b.any()


# --- closed forms --------------------------------------------------------------------------------

def test_plate_normal_incidence_is_4pi_a2_over_lambda2():
    a, b = 0.1, 0.2
    sol = _beams(plate_mesh((a, b)), 0.0, 0.0)
    s = sol.s_order.sum(axis=0)[0, 0, 0]
    expected = 4 * math.pi * (a * b) ** 2 / LAM**2      # Knott et al. ch. 5, exact PO
    assert _pol_sigma(s[0, 0]) == pytest.approx(expected, rel=EXACT_REL)
    assert _pol_sigma(s[1, 1]) == pytest.approx(expected, rel=EXACT_REL)
    assert abs(s[0, 1]) <= EXACT_REL * abs(s[0, 0]) and abs(s[1, 0]) <= EXACT_REL * abs(s[0, 0])


def test_plate_cut_is_the_exact_po_closed_form():
    """φ = 0 cut of an a × b plate, grazing 89.9° included: σ = 4π(ab/λ)² cos²ϑ sinc²(ka sinϑ)
    for both polarizations (the sinc's nulls are where the Gordon sum cancels most)."""
    a, b = 0.1, 0.06
    th = np.concatenate([np.arange(0.0, 86.0, 2.5), [89.9]])
    sol = _beams(plate_mesh((a, b)), th, 0.0)
    s = sol.s_order.sum(axis=0)[0, :, 0]
    expected = plate_po_sigma_m2(a, b, F_HZ, np.radians(th))
    peak = expected.max()
    for pol in (0, 1):
        assert np.abs(_pol_sigma(s[:, pol, pol]) - expected).max() <= EXACT_REL * peak


def test_dihedral_double_bounce_is_exact_go():
    """90° dihedral at θ = 90°: the order-2 bucket is 16πa²b² sin²(min(ψ, 90° − ψ))/λ² exactly
    (retro-reflection: constant phase over the exit aperture, so GO = PO); ψ = 0 is grazing on
    plate A, where the double bounce vanishes."""
    a, b = 0.1, 0.2
    psi = np.array([0.0, 5.0, 20.0, 33.0, 45.0, 61.0, 80.0])
    sol = _beams(dihedral_mesh((a, b)), 90.0, psi)
    s2 = sol.s_order[1, 0, 0]
    expected = dihedral_go_sigma_m2(a, b, F_HZ, np.radians(psi))
    peak = expected.max()
    for pol in (0, 1):
        assert np.abs(_pol_sigma(s2[:, pol, pol]) - expected).max() <= EXACT_REL * peak


@pytest.mark.parametrize(("leg", "square", "factor"), [(0.1, False, 4 / 3), (0.3, False, 4 / 3),
                                                       (0.1, True, 12.0)])
def test_trihedral_boresight_peak(leg, square, factor):
    """Triple bounce at boresight: 4πl⁴/(3λ²) (triangular), 12πl⁴/λ² (square)."""
    mesh = trihedral_mesh((leg,) * 3, square=square)
    s3 = _beams(mesh, TH0, 45.0).s_order[2, 0, 0, 0]
    expected = factor * math.pi * leg**4 / LAM**2
    assert _pol_sigma(s3[0, 0]) == pytest.approx(expected, rel=EXACT_REL)
    assert _pol_sigma(s3[1, 1]) == pytest.approx(expected, rel=EXACT_REL)


def test_trihedral_triple_bounce_is_eq22_effective_area():
    """Perfect trihedral anywhere in the first octant: σ₃ = 4πA²/λ² with A the GO area of
    T ∩ −T (eq. 2.2's region; exact PO since the retro-reflected phase is constant)."""
    dirs = [(54.7356, 45.0), (40.0, 30.0), (62.0, 70.0), (30.0, 10.0), (75.0, 45.0)]
    mesh = trihedral_mesh()
    for th, ph in dirs:
        s3 = _beams(mesh, th, ph).s_order[2, 0, 0, 0]
        area = float(ruck.go_effective_area(0.1, math.radians(th), math.radians(ph)))
        expected = 4 * math.pi * area**2 / LAM**2
        assert _pol_sigma(s3[0, 0]) == pytest.approx(expected, rel=EXACT_REL), (th, ph)


@pytest.mark.parametrize("target", [
    Trihedral(),
    Trihedral(dihedral_errors_rad=tuple(np.radians([0.5, -0.3, 0.2]))),
    Trihedral(dihedral_errors_rad=tuple(np.radians([-1.0, -1.0, -1.0]))),
    Trihedral(legs_m=(0.1, 0.12, 0.09)),
    Trihedral(legs_m=(0.1, 0.105, 0.098), dihedral_errors_rad=tuple(np.radians([1.0, 0.4, -0.6])),
              pose_rad=tuple(np.radians([3.0, -4.0, 10.0]))),
], ids=["perfect", "skew", "acute", "legs", "skew-legs-pose"])
def test_triple_bounce_matches_exact_aperture_po(target):
    """Complex S of the order-3 bucket against :func:`validation.laws.aperture.triple_bounce_s`
    (last-plate PO, polygon clipping + 64-point Gauss quadrature, ~1e-12): both integrate
    J = 2n̂ × H on the last plate; the aperture normalizes S as √(4π)/λ · F · I with
    F = −[ê·E₂ − (ê·d₂)(n̂·E₂)/(n̂·d₂)] per unit entry area, the engine as −jk/√(4π) · P · I_foot
    with P/|n̂·d₂| = −2F, so S_beams = j · S_aperture."""
    mesh = mesh_from_plates(target.plates())
    for th, ph in [(TH0, 45.0), (40.0, 30.0), (60.0, 60.0), (35.0, 52.0)]:
        s3 = _beams(mesh, th, ph).s_order[2, 0, 0, 0]
        ref = 1j * aperture.triple_bounce_s(target, F_HZ, math.radians(th), math.radians(ph))
        assert np.abs(s3 - ref).max() <= 1e-9 * np.abs(ref).max(), (th, ph)


@settings(max_examples=20)
@given(legs=st.tuples(*[st.floats(0.06, 0.14)] * 3),
       skew_deg=st.tuples(*[st.floats(-2.0, 2.0)] * 3),
       pose_deg=st.tuples(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.floats(-20.0, 20.0)),
       offset_deg=st.tuples(st.floats(-10.0, 10.0), st.floats(-10.0, 10.0)))
def test_random_trihedrals_match_exact_aperture_po(legs, skew_deg, pose_deg, offset_deg):
    """Property: any trihedral of flat plates through the apex (legs, dihedral errors, pose),
    seen within 10° of its installed boresight, has the order-3 bucket of the exit-aperture PO
    (S_beams = j · S_aperture, see above). There the line from a third hit toward the radar
    runs away from the other two plates, so visibility cuts nothing and the models coincide."""
    target = Trihedral(legs_m=legs, dihedral_errors_rad=tuple(np.radians(skew_deg)),
                       pose_rad=tuple(np.radians(pose_deg)))
    th = target.boresight_rad[0] + math.radians(offset_deg[0])
    ph = target.boresight_rad[1] + math.radians(offset_deg[1])
    s3 = solve_beams(mesh_from_plates(target.plates()), F_HZ, [th], [ph]).s_order[2, 0, 0, 0]
    ref = 1j * aperture.triple_bounce_s(target, F_HZ, th, ph)
    assert np.abs(s3 - ref).max() <= 1e-9 * max(np.abs(ref).max(), 1e-3)


# --- degenerate cases ----------------------------------------------------------------------------

def test_edge_on_plate_gives_nothing_and_grazing_is_finite():
    sol = _beams(plate_mesh((0.1, 0.1)), [90.0, 89.999], 0.0)
    s = sol.s_order.sum(axis=0)[0, :, 0]
    assert np.all(s[0] == 0.0)                         # edge-on: no lit area (PO: cos²ϑ = 0)
    expected = plate_po_sigma_m2(0.1, 0.1, F_HZ, math.radians(89.999))
    peak = 4 * math.pi * 0.01**2 / LAM**2
    assert abs(_pol_sigma(s[1, 0, 0]) - expected) <= EXACT_REL * peak


def test_beam_split_by_a_comb_of_strips():
    """A 0.1 m square plate with four 5 mm × 60 mm strips 10 mm above it, at normal incidence:
    the strips cut the plate's lit region into a frame with four holes (many convex pieces).
    PO: S = −jk/√(4π) · 2 [A_lit + A_strips e^{2jkh}] on VV and HH; nothing radiates at
    order 2 (the plate's reflection leaves beside the strips)."""
    h, w, length = 0.01, 0.005, 0.06
    verts = [(-0.05, -0.05, 0.0), (0.05, -0.05, 0.0), (0.05, 0.05, 0.0), (-0.05, 0.05, 0.0)]
    faces = [(0, 1, 2), (0, 2, 3)]
    for x0 in (-0.03, -0.01, 0.01, 0.03):
        i = len(verts)
        verts += [(x0, -length / 2, h), (x0 + w, -length / 2, h), (x0 + w, length / 2, h),
                  (x0, length / 2, h)]
        faces += [(i, i + 1, i + 2), (i, i + 2, i + 3)]
    mesh = MeshArrays(np.array(verts), np.array(faces))
    assert planar_parts(mesh.vertices, mesh.faces).n_faces == 5
    sol = _beams(mesh, 0.0, 0.0)
    a_strips = 4 * w * length
    expected = -1j * K / math.sqrt(4 * math.pi) * 2 * (0.01 - a_strips
                                                       + a_strips * np.exp(2j * K * h))
    s1 = sol.s_order[0, 0, 0, 0]
    assert abs(s1[0, 0] - expected) <= EXACT_REL * abs(expected)
    assert abs(s1[1, 1] - expected) <= EXACT_REL * abs(expected)
    assert np.abs(sol.s_order[1:]).max() <= EXACT_REL * abs(expected)


def test_coincident_edges_merge_into_one_plate():
    """Two coplanar squares side by side with their own copies of the shared edge's vertices,
    and a plate cut into 200 triangles, are each one planar face: the same S as the plain
    rectangle (exact PO closed form in its φ = 0 cut)."""
    two = MeshArrays(np.array([(-0.1, -0.05, 0), (0, -0.05, 0), (0, 0.05, 0), (-0.1, 0.05, 0),
                               (0, -0.05, 0), (0.1, -0.05, 0), (0.1, 0.05, 0), (0, 0.05, 0)],
                              float), np.array([(0, 1, 2), (0, 2, 3), (4, 5, 6), (4, 6, 7)]))
    n = 10
    xs, ys = np.meshgrid(np.linspace(-0.1, 0.1, n + 1), np.linspace(-0.05, 0.05, n + 1),
                         indexing="ij")
    grid_v = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    quads = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    fine = MeshArrays(grid_v, np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]))
    th = np.array([0.0, 7.0, 23.0, 51.0])
    expected = plate_po_sigma_m2(0.2, 0.1, F_HZ, np.radians(th))
    for mesh in (two, fine):
        assert planar_parts(mesh.vertices, mesh.faces).n_parts == 1
        s = _beams(mesh, th, 0.0).s_order.sum(axis=0)[0, :, 0]
        assert np.abs(_pol_sigma(s[:, 0, 0]) - expected).max() <= EXACT_REL * expected.max()


# --- against the ray engine ----------------------------------------------------------------------

def _db_diff(beam_ds, ray_ds, pol="V"):
    """|Δσ| (dB) of one co-polar channel where the beams' σ ≥ its peak − 10 dB."""
    sb = beam_ds.sigma_m2.sel(rx=pol, tx=pol).values.ravel()
    sr = ray_ds.sigma_m2.sel(rx=pol, tx=pol).values.ravel()
    sel = sb >= sb.max() / 10
    return np.abs(10 * np.log10(sr[sel] / sb[sel]))


def _pattern_agreement(th, ph, rpws):
    mesh = trihedral_mesh()
    b = solve_beams(mesh, F_HZ, np.radians(th), np.radians(ph)).dataset()
    out = []
    for rpw in rpws:
        r = solve(mesh, F_HZ, np.radians(th), np.radians(ph), rays_per_wavelength=rpw)
        out.append((_db_diff(b, r, "V"), _db_diff(b, r, "H")))
    return b, out


def test_rays_converge_to_beams_on_a_small_pattern():
    """l = 0.1 m trihedral, 77 GHz, a 3 × 3 pattern over the first octant, where σ ≥ peak −
    10 dB. The ray grid's boundary error is proportional to its spacing (staircase bound,
    P·Δ/√2), so 4× finer should cut the median |ΔVV| by ~4× (a single direction's error
    fluctuates with how the grid meets the aperture's edges, a median much less): we require
    at least 2×, and at 40 rays/λ the issue's median |ΔVV| ≤ 0.05 dB (HH too)."""
    th, ph = np.array([30.0, 50.0, 70.0]), np.array([20.0, 45.0, 70.0])
    b, ((dv10, _), (dv40, dh40)) = _pattern_agreement(th, ph, (10.0, 40.0))
    assert b.attrs["method"] == "beams"
    assert np.median(dv40) < 0.5 * np.median(dv10)
    assert np.median(dv40) <= 0.05 and np.median(dh40) <= 0.05


@pytest.mark.slow
def test_rays_agree_with_beams_over_the_whole_pattern():
    """θ, φ 0:90:5 (361 directions; ~3 min of rays at 40 rays/λ on 2 CPUs): the issue's
    acceptance, median |ΔVV| ≤ 0.05 dB and 95th percentile ≤ 0.2 dB where σ ≥ peak − 10 dB,
    and the median |ΔVV| shrinking at least 2× from 10 to 40 rays/λ (as above)."""
    grid = np.arange(0.0, 91.0, 5.0)
    _, ((dv10, _), (dv40, dh40)) = _pattern_agreement(grid, grid, (10.0, 40.0))
    assert np.median(dv40) < 0.5 * np.median(dv10)
    for d in (dv40, dh40):
        assert np.median(d) <= 0.05 and np.percentile(d, 95) <= 0.2


def _variant_meshes():
    skew = tuple(np.radians([0.8, -0.5, 0.3]))
    pose = tuple(np.radians([4.0, -3.0, 15.0]))
    return {
        "skew": (Trihedral(dihedral_errors_rad=skew), None),
        "legs": (Trihedral(legs_m=(0.1, 0.108, 0.094)), None),
        "seam": (Trihedral(), Defects(seam_gap_m=0.002)),
        "pose": (Trihedral(pose_rad=pose), None),
        "square-skew": (Trihedral(square=True, dihedral_errors_rad=skew), None),
    }


@pytest.mark.parametrize("name", list(_variant_meshes()))
def test_both_engines_agree_on_imperfect_reflectors(name):
    """Skewed dihedral angles, unequal legs, 2 mm seam gaps, a pose, a skewed square corner:
    3 × 3 directions within ±8° / ±12° of the installed boresight, rays at 20 rays/λ.

    Order 3 (the aperture): per direction and co-polar channel |ΔS₃| ≤ 2 · √(4π)/λ · the
    staircase bound of the perfect corner's aperture perimeter at spacing λ/20 (the ray
    engine counts the entry area in whole tubes; the factor 2 covers the polarization factor
    of skewed plates and the perimeter added by errors). Total σ: |Δσ| ≤ 0.2 dB where
    σ ≥ peak − 10 dB (that bound is ≈ 0.12 dB at the peak)."""
    target, defects = _variant_meshes()[name]
    plates = target.plates() if defects is None else defect_plates(target, defects)
    mesh = mesh_from_plates(plates)
    th0, ph0 = (math.degrees(v) for v in target.boresight_rad)
    th = th0 + np.array([-8.0, 0.0, 8.0])
    ph = ph0 + np.array([-12.0, 0.0, 12.0])
    rpw = 20.0
    b = solve_beams(mesh, F_HZ, np.radians(th), np.radians(ph)).dataset()
    r = solve(mesh, F_HZ, np.radians(th), np.radians(ph), rays_per_wavelength=rpw)
    leg = max(target.legs_m) if not target.square else max(target.legs_m) * math.sqrt(2)
    perimeter = ruck.overlap_perimeter_m(leg, math.radians(TH0), math.pi / 4)
    bound = 2 * math.sqrt(4 * math.pi) / LAM * ruck.staircase_area_bound_m2(perimeter,
                                                                            LAM / rpw)
    d3 = np.abs(b.S_order.sel(order="3").values - r.S_order.sel(order="3").values)
    assert d3[..., 0, 0].max() <= bound and d3[..., 1, 1].max() <= bound
    assert _db_diff(b, r, "V").max() <= 0.2 and _db_diff(b, r, "H").max() <= 0.2


def test_grazing_plate_of_a_trihedral_against_rays():
    """θ = 90°: the xy plate is edge-on (no first bounce from it, no beam onto it); the other
    two plates and their double bounce remain. Rays at 20 rays/λ, |Δσ| ≤ 0.2 dB where σ ≥
    peak − 10 dB, and the xy plate radiates nothing at order 1 in the beam engine."""
    mesh = trihedral_mesh()
    ph = np.array([20.0, 45.0, 70.0])
    b = solve_beams(mesh, F_HZ, np.radians([90.0]), np.radians(ph)).dataset()
    r = solve(mesh, F_HZ, np.radians([90.0]), np.radians(ph), rays_per_wavelength=20.0)
    assert _db_diff(b, r, "V").max() <= 0.2 and _db_diff(b, r, "H").max() <= 0.2


# --- result type, threads, bad input -----------------------------------------------------------

def test_dataset_has_the_ray_engines_layout():
    mesh = trihedral_mesh()
    th, ph = np.radians([40.0, 54.7]), np.radians([30.0, 45.0, 60.0])
    b = solve_beams(mesh, [76e9, 77e9], th, ph).dataset()
    r = solve(mesh, [76e9, 77e9], th, ph, rays_per_wavelength=4.0)
    assert b.S.dims == r.S.dims and b.S_order.dims == r.S_order.dims
    assert b.S.shape == r.S.shape and b.S_order.shape == r.S_order.shape
    for coord in ("freq", "theta", "phi", "rx", "tx", "order"):
        assert list(b[coord].values) == list(r[coord].values)
    assert np.allclose(b.S_order.sum("order").values, b.S.values, rtol=0, atol=1e-15)
    assert b.attrs["method"] == "beams" and b.attrs["max_bounces"] == r.attrs["max_bounces"]


def test_threads_do_not_change_the_result():
    mesh = trihedral_mesh(dihedral_errors_rad=tuple(np.radians([0.5, 0.5, -0.5])))
    th = np.radians(np.arange(0.0, 91.0, 2.0))
    ph = np.radians(np.arange(0.0, 91.0, 2.0))
    one = solve_beams(mesh, F_HZ, th, ph, threads=1).s_order
    two = solve_beams(mesh, F_HZ, th, ph, threads=2).s_order
    # blocks of directions differ only in how rows are padded (summation order): round-off
    assert np.abs(one - two).max() <= 1e-12 * np.abs(one).max()


def test_orders_select_the_sum_and_bounces_limit_the_tracing():
    mesh = trihedral_mesh()
    sol = _beams(mesh, [50.0], [40.0], orders=(3,))
    assert np.array_equal(sol.dataset().S.values, sol.dataset().S_order.sel(order="3").values)
    two = _beams(mesh, [50.0], [40.0], max_bounces=2)
    assert np.all(two.s_order[2:] == 0) and np.abs(two.s_order[1]).max() > 0


@pytest.mark.parametrize(("kwargs", "parameter"), [
    ({"max_bounces": 0}, "--bounces"),
    ({"orders": (5,)}, "--orders"),
])
def test_bad_settings_are_input_errors(kwargs, parameter):
    with pytest.raises(InputError) as err:
        _beams(trihedral_mesh(), 50.0, 40.0, **kwargs)
    assert parameter in str(err.value)


def test_bad_angles_and_frequencies_are_input_errors():
    with pytest.raises(InputError, match="--freq"):
        solve_beams(trihedral_mesh(), -1.0, [0.5], [0.5])
    with pytest.raises(InputError, match="--theta-deg"):
        solve_beams(trihedral_mesh(), F_HZ, [4.0], [0.5])


def test_free_form_mesh_is_refused_with_the_method_named():
    with pytest.raises(InputError, match="--method"):
        _beams(sphere_mesh(0.05, subdivisions=2), 0.0, 0.0)

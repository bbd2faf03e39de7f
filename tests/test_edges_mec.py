"""Equivalent edge currents on the beam engine (issue 22): edge geometry, the MEC coefficients,
their closed-form segment integration, and the checks of issue 22 item 3 (docs/edges.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geometry.errors import InputError
from geometry.fast_mesh import plate_arrays
from geometry.targets import FlatPlate, Trihedral
from rcs_solver.api import C0_M_PER_S, solve_method
from rcs_solver.beams import solve_beams
from rcs_solver.beams_faces import planar_parts
from rcs_solver.beams_po import polarization_factors, polygon_phase_integral
from rcs_solver.edges import free_edges
from rcs_solver.mec import (
    INV_SQRT_4PI,
    exact_and_po_transforms,
    fringe_vectors,
    gordon_edge_weights,
    segment_phase_integral,
)
from rcs_solver.scene import MeshArrays
from validation.laws.dihedral_plate import plate_po_sigma_m2, ross_perp_sigma_m2

FREQ = 77e9
LAM = C0_M_PER_S / FREQ
K = 2 * math.pi / LAM


def _plate(a, b=None):
    return MeshArrays(*plate_arrays(FlatPlate((a, a if b is None else b)).plates()))


def _grid_plate(a: float, n: int) -> MeshArrays:
    """The a × a plate in the xy plane as 2 n² coplanar triangles (an n × n grid)."""
    xs = np.linspace(-a / 2, a / 2, n + 1)
    verts = np.array([[x, y, 0.0] for y in xs for x in xs])
    faces = []
    for j in range(n):
        for i in range(n):
            v0 = j * (n + 1) + i
            faces += [(v0, v0 + 1, v0 + n + 2), (v0, v0 + n + 2, v0 + n + 1)]
    return MeshArrays(verts, np.array(faces, dtype=np.int64))


def _random_unit(rng, m):
    v = rng.normal(size=(m, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# -- edge geometry ------------------------------------------------------------------------------

def test_trihedral_free_edges_are_the_three_hypotenuses_and_folds_are_left_out():
    parts = planar_parts(*plate_arrays(Trihedral((0.1,) * 3).plates()))
    fe = free_edges(parts)
    assert fe.free_segments == 3
    assert fe.junction_segments == 6          # each fold seen from both of its plates
    assert fe.total_length_m == pytest.approx(3 * 0.1 * math.sqrt(2), rel=1e-12)


def test_coplanar_seams_are_not_edges():
    # an L-shaped plate: not convex, so it is split into convex parts sharing seams
    pts = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0],
                    [1, 0, 0], [0, 1, 0], [1, 1, 0]], float) * 0.01
    faces = np.array([[0, 6, 3], [0, 3, 7], [6, 1, 2], [6, 2, 3], [7, 3, 4], [7, 4, 5]])
    parts = planar_parts(pts, faces)
    assert parts.n_parts >= 2
    fe = free_edges(parts)
    assert fe.seam_segments >= 2 and fe.junction_segments == 0
    assert fe.total_length_m == pytest.approx(0.08, rel=1e-12)   # the L's perimeter


# -- the coefficients ---------------------------------------------------------------------------

def _random_edge_cases(seed=1, m=3000):
    rng = np.random.default_rng(seed)
    t = np.tile([0.0, 0.0, 1.0], (m, 1))
    x = np.tile([1.0, 0.0, 0.0], (m, 1))
    n = np.tile([0.0, 1.0, 0.0], (m, 1))
    d = _random_unit(rng, m)
    d[:, 1] = -np.abs(d[:, 1])                 # lit from +y
    s = _random_unit(rng, m)
    a = np.cross(d, rng.normal(size=(m, 3)))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    fields = np.stack([a, np.cross(d, a)], axis=1)
    return d, t, x, n, fields, s


def _perp(v, s):
    return v - (v * s[:, None, :]).sum(-1)[..., None] * s[:, None, :]


def test_fringe_is_exact_minus_po_without_the_go_poles():
    d, t, x, n, fields, s = _random_edge_cases()
    f = fringe_vectors(d, t, x, n, fields, s)
    exact, po = exact_and_po_transforms(d, t, x, n, fields, s)
    scale = np.abs(_perp(f, s)).max(axis=(1, 2))
    err = np.abs(_perp(f, s) - _perp(exact - po, s)).max(axis=(1, 2)) / scale
    assert np.median(err) < 1e-14 and err.max() < 1e-11


def test_fringe_is_finite_at_the_go_boundaries_and_along_the_grazing_ray():
    rng = np.random.default_rng(3)
    m = 400
    beta = rng.uniform(0.2, math.pi - 0.2, m)
    phi_i = rng.uniform(0.05, math.pi - 0.05, m)
    d = -np.stack([np.sin(beta) * np.cos(phi_i), np.sin(beta) * np.sin(phi_i),
                   -np.cos(beta)], axis=1)     # source direction −d at (β', φ')
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    cos_b = d[:, 2]
    sin_b = np.sqrt(1 - cos_b ** 2)
    # on the Keller cone at the reflection boundary (φ = π − φ') and along ĝ (φ = 0)
    phi_r = math.pi - phi_i
    s_refl = np.stack([sin_b * np.cos(phi_r), sin_b * np.sin(phi_r), cos_b], axis=1)
    s_graze = np.stack([sin_b, np.zeros(m), cos_b], axis=1)
    t = np.tile([0.0, 0.0, 1.0], (m, 1))
    x = np.tile([1.0, 0.0, 0.0], (m, 1))
    n = np.tile([0.0, 1.0, 0.0], (m, 1))
    a = np.cross(d, rng.normal(size=(m, 3)))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    fields = np.stack([a, np.cross(d, a)], axis=1)
    for s_hat in (s_refl, s_graze, s_graze + 1e-9 * rng.normal(size=(m, 3))):
        s_hat = s_hat / np.linalg.norm(s_hat, axis=1, keepdims=True)
        f = fringe_vectors(d, t, x, n, fields, s_hat)
        assert np.isfinite(f).all()
        # |F| ≤ 2(2|h| + 2|e_t|)/(sin²β' (s + c)) with s ≥ 0: bounded by 8/(sin²β' c)
        bound = 8.0 / (sin_b ** 2 * np.cos(phi_i / 2))
        assert (np.abs(_perp(f, s_hat)).max(axis=(1, 2)) <= bound).all()
    # and continuous through the reflection boundary
    near = s_refl + 1e-7 * np.cross(s_refl, t)
    near /= np.linalg.norm(near, axis=1, keepdims=True)
    f0 = _perp(fringe_vectors(d, t, x, n, fields, s_refl), s_refl)
    f1 = _perp(fringe_vectors(d, t, x, n, fields, near), near)
    assert (np.abs(f1 - f0).max(axis=(1, 2)) < 1e-5 * bound).all()   # a 1e-7 rad step


def test_on_the_keller_cone_the_soft_fringe_is_keller_minus_po():
    """Broadside (β' = π/2), bistatic on the cone: the soft (E ∥ edge) fringe per unit length is
    −[D_s − D_s^PO] in Keller's bracket normalisation, D_s = sec((φ−φ')/2) − sec((φ+φ')/2),
    D_s^PO = −2 sin φ'/(cos φ + cos φ') (the textbook half-plane, e.g. Balanis AEE ch. 13)."""
    phi_i, phi_o = np.meshgrid(np.linspace(0.1, 3.0, 23), np.linspace(0.05, 6.2, 31))
    phi_i, phi_o = phi_i.ravel(), phi_o.ravel()
    keep = np.abs(np.cos(phi_o) + np.cos(phi_i)) > 1e-3
    phi_i, phi_o = phi_i[keep], phi_o[keep]
    m = len(phi_i)
    d = -np.stack([np.cos(phi_i), np.sin(phi_i), np.zeros(m)], axis=1)
    s_hat = np.stack([np.cos(phi_o), np.sin(phi_o), np.zeros(m)], axis=1)
    t = np.tile([0.0, 0.0, 1.0], (m, 1))
    x = np.tile([1.0, 0.0, 0.0], (m, 1))
    n = np.tile([0.0, 1.0, 0.0], (m, 1))
    fields = np.tile([[0.0, 0.0, 1.0]], (m, 1, 1))
    f = fringe_vectors(d, t, x, n, fields, s_hat)[:, 0, 2]
    keller = 1 / np.cos((phi_o - phi_i) / 2) - 1 / np.cos((phi_o + phi_i) / 2)
    po = -2 * np.sin(phi_i) / (np.cos(phi_o) + np.cos(phi_i))
    np.testing.assert_allclose(f, -(keller - po), rtol=1e-9, atol=1e-9)


def test_gordon_po_edge_form_reproduces_the_exact_po_of_a_rectangle():
    """PO of an a × b rectangle as a line integral over its four edges (Gordon 1975) through
    :func:`segment_phase_integral`, the MEC's segment integrator: equal to the separable closed
    form ab·sinc·sinc and to beams_po.polygon_phase_integral, to round-off."""
    rng = np.random.default_rng(7)
    a, b = 3 * LAM, 2.2 * LAM
    corners = np.array([[-a / 2, -b / 2], [a / 2, -b / 2], [a / 2, b / 2], [-a / 2, b / 2]])
    m = 500
    r_hat = _random_unit(rng, m)
    r_hat[:, 2] = np.abs(r_hat[:, 2]) + 0.05
    r_hat /= np.linalg.norm(r_hat, axis=1, keepdims=True)
    d = -_random_unit(rng, m)
    w = r_hat - d
    g = K * w[:, :2]                                      # in-plane phase gradient (xy plane)
    keep = np.linalg.norm(g, axis=1) * max(a, b) > 1.0    # Gordon's formula's own range
    w, g = w[keep], g[keep]
    total = np.zeros(len(g), complex)
    for i in range(4):
        p0, p1 = corners[i], corners[(i + 1) % 4]
        e = p1 - p0
        nu = np.array([e[1], -e[0]]) / np.linalg.norm(e)  # outward (CCW polygon)
        x0 = np.tile([p0[0], p0[1], 0.0], (len(g), 1))
        x1 = np.tile([p1[0], p1[1], 0.0], (len(g), 1))
        seg = segment_phase_integral(x0, x1, w, np.array([K]))[:, 0]
        total += gordon_edge_weights(g, np.broadcast_to(nu, g.shape)) * seg
    closed = a * b * np.sinc(g[:, 0] * a / 2 / math.pi) * np.sinc(g[:, 1] * b / 2 / math.pi)
    gordon = polygon_phase_integral(np.broadcast_to(corners, (len(g), 4, 2)), g[:, None, :])[:, 0]
    scale = a * b
    assert np.abs(total - closed).max() / scale < 1e-12
    assert np.abs(total - gordon).max() / scale < 1e-12


def test_gordon_edge_form_times_the_po_factor_is_the_plate_law():
    """σ of the edge form with the PO factor on the φ = 0 cut against the exact plate PO of
    validation.laws.dihedral_plate and the beam engine's PO."""
    a = 3 * LAM
    th = np.radians(np.linspace(3.0, 80.0, 78))
    r_hat = np.stack([np.sin(th), 0 * th, np.cos(th)], axis=1)
    d = -r_hat
    v = np.stack([np.cos(th), 0 * th, -np.sin(th)], axis=1)
    h = np.tile([0.0, 1.0, 0.0], (len(th), 1))
    rec = np.stack([v, h], axis=1)
    pol = polarization_factors(d, np.array([0.0, 0.0, 1.0]), rec, rec)
    corners = np.array([[-a / 2, -a / 2], [a / 2, -a / 2], [a / 2, a / 2], [-a / 2, a / 2]])
    w = r_hat - d
    g = K * w[:, :2]
    integral = np.zeros(len(th), complex)
    for i in range(4):
        p0, p1 = corners[i], corners[(i + 1) % 4]
        e = p1 - p0
        nu = np.array([e[1], -e[0]]) / np.linalg.norm(e)
        seg = segment_phase_integral(np.tile([*p0, 0.0], (len(th), 1)),
                                     np.tile([*p1, 0.0], (len(th), 1)), w, np.array([K]))[:, 0]
        integral += gordon_edge_weights(g, np.broadcast_to(nu, g.shape)) * seg
    s = (-1j * K * INV_SQRT_4PI) * integral[:, None, None] * pol
    law = plate_po_sigma_m2(a, a, FREQ, th)
    beams = solve_beams(_plate(a), FREQ, th, [0.0], edges="none").total()[0, :, 0]
    for ch in ((0, 0), (1, 1)):
        sig = np.abs(s[:, ch[0], ch[1]]) ** 2
        np.testing.assert_allclose(sig, law, rtol=1e-10, atol=1e-12 * law.max())
        np.testing.assert_allclose(sig, np.abs(beams[:, ch[0], ch[1]]) ** 2, rtol=1e-10,
                                   atol=1e-12 * law.max())


# -- the solver --------------------------------------------------------------------------------

def test_edges_off_is_todays_solver_bit_for_bit():
    tri = MeshArrays(*plate_arrays(Trihedral((0.1,) * 3).plates()))
    th = np.radians(np.linspace(0.0, 90.0, 19))
    ph = np.radians([30.0, 45.0])
    base = solve_beams(tri, FREQ, th, ph)
    off = solve_beams(tri, FREQ, th, ph, edges="none")
    on = solve_beams(tri, FREQ, th, ph, edges="mec")
    assert off.s_edge is None and base.s_edge is None
    assert np.array_equal(base.s_order, off.s_order)
    assert np.array_equal(base.s_order, on.s_order)       # the PO buckets are untouched
    assert base.records() == off.records()
    assert set(off.records()[0]) == {"freq_hz", "theta_deg", "phi_deg", "method",
                                     *(f"{c}_{u}" for c in ("VV", "HH", "VH", "HV")
                                       for u in ("dbsm", "m2"))}
    assert "S_edge" not in off.dataset() and "edges" not in off.attrs
    rec = on.records()[10]
    assert rec["edges"] == "mec" and "edge_VV_dbsm" in rec and "po_VV_dbsm" in rec
    assert rec["po_VV_m2"] == pytest.approx(off.records()[10]["VV_m2"], rel=0, abs=0)


def test_coplanar_triangles_add_no_edge_term():
    a = 3 * LAM
    th = np.radians(np.linspace(0.0, 85.0, 18))
    ph = np.radians([0.0, 30.0, 90.0])
    two = solve_beams(_grid_plate(a, 1), FREQ, th, ph, edges="mec")
    eight = solve_beams(_grid_plate(a, 2), FREQ, th, ph, edges="mec")
    scale = np.abs(two.s_edge).max()
    assert scale > 0
    assert np.abs(two.s_edge - eight.s_edge).max() / scale < 1e-12
    assert two.attrs["edge_free_length_m"] == pytest.approx(4 * a, rel=1e-12)
    assert eight.attrs["edge_free_length_m"] == pytest.approx(4 * a, rel=1e-12)


def test_l_plate_edge_term_is_the_sum_over_its_outer_edges():
    """A non-convex plate (convex parts with seams): the solver's edge bucket equals the MEC of
    its six outer edges summed directly (normal-side lighting, no shadows at order 1)."""
    u = 1.5 * LAM
    outline = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float) * u
    pts = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0],
                    [1, 0, 0], [0, 1, 0]], float) * u
    faces = np.array([[0, 6, 3], [0, 3, 7], [6, 1, 2], [6, 2, 3], [7, 3, 4], [7, 4, 5]])
    th = np.radians([10.0, 35.0, 60.0])
    ph = np.radians([20.0])
    sol = solve_beams(MeshArrays(pts, faces), FREQ, th, ph, edges="mec", max_bounces=1)
    from rcs_solver.grid import radar_basis
    r_hat, t_hat, p_hat = radar_basis(th, np.full(3, ph[0]))
    rec = np.stack([t_hat, p_hat], axis=1)
    d = -r_hat
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    ref = np.zeros((3, 2, 2), complex)
    for i in range(6):
        p0, p1 = outline[i], outline[(i + 1) % 6]
        e = (p1 - p0) / np.linalg.norm(p1 - p0)
        x_in = np.tile([-e[1], e[0], 0.0], (3, 1))        # CCW outline: left is inside
        t = np.cross(x_in, n)
        f = fringe_vectors(d, t, x_in, n, rec, r_hat)
        seg = segment_phase_integral(np.tile([*p0, 0.0], (3, 1)), np.tile([*p1, 0.0], (3, 1)),
                                     r_hat - d, np.array([K]))[:, 0]
        ref += INV_SQRT_4PI * seg[:, None, None] * np.einsum("srk,stk->srt", rec, f)
    got = sol.s_edge[0, 0, :, 0]
    assert np.abs(got - ref).max() / np.abs(ref).max() < 1e-12


def test_square_plate_normal_incidence_fringe_vanishes_and_rectangle_is_known():
    a = 3 * LAM
    sq = solve_beams(_plate(a), FREQ, [0.0], [0.0], edges="mec")
    po = np.abs(sq.s_order[0, 0, 0, 0]).max()
    assert np.abs(sq.s_edge).max() < 1e-12 * po
    # a × b: the E-parallel edges give −1, the E-perpendicular +1 per unit length (× 1/√4π)
    b = 2 * LAM
    rect = solve_beams(_plate(a, b), FREQ, [0.0], [0.0], edges="mec")
    s_vv = rect.s_edge[0, 0, 0, 0, 0, 0]   # V = θ̂ at θ = 0, φ = 0: E along x (the a sides)
    assert s_vv == pytest.approx(INV_SQRT_4PI * 2 * (b - a), rel=1e-9)
    s_po = rect.s_order[0, 0, 0, 0, 0, 0]
    assert abs((s_vv / s_po).real) < 1e-9   # in quadrature with PO: σ moves at 2nd order


def test_plate_principal_cut_follows_first_order_gtd():
    """3λ square plate, φ = 0 cut. PO misses the edge diffraction: its nulls and the cos²ϑ
    obliquity. With MEC the two broadside (on-cone) edges carry Keller's GTD, so the result
    must follow the first-order (single-diffraction) GTD of Ross 1966 — the leading term of
    eqs. (2.7)/(2.8), (b²/π)|cos x ∓ j sin x/sin ϑ|², x = k a sin ϑ — to within the off-cone
    edges' endpoint terms, O(1/(k a)) relative; measured ≤ 0.35 dB at 5–85° (PO: up to 16 dB
    off, infinitely at its nulls). Ross's ⊥ case (HH here; its double diffraction is
    O((ka)^-3/2)) within 0.5 dB at 5–80°. The ∥ case's double diffraction, O((ka)^-1/2), is
    not modelled (edge-edge, docs/edges.md): that VV/HH split stays out."""
    a = 3 * LAM
    deg = np.arange(5.0, 86.0, 1.0)
    th = np.radians(deg)
    sol = solve_beams(_plate(a), FREQ, th, [0.0], edges="mec")
    tot = np.abs(sol.total()[0, :, 0]) ** 2
    po = np.abs(total_po := sol.s_order.sum(axis=0)[0, :, 0]) ** 2
    assert total_po.shape == tot.shape
    ka = K * a
    x = ka * np.sin(th)
    lead = a ** 2 / math.pi * (np.cos(x) ** 2 + (np.sin(x) / np.sin(th)) ** 2)
    db = lambda v: 10 * np.log10(v)  # noqa: E731
    for ch in (0, 1):
        err = np.abs(db(tot[:, ch, ch]) - db(lead))
        assert err.max() < 0.35, (ch, err.max(), deg[err.argmax()])
    po_err = np.abs(db(np.maximum(po[:, 0, 0], 1e-30)) - db(lead))
    assert po_err.max() > 10.0
    band = deg <= 80
    perp = ross_perp_sigma_m2(a, a, FREQ, th[band])
    assert np.abs(db(tot[band, 1, 1]) - db(perp)).max() < 0.5


def test_square_plate_cuts_are_symmetric_and_cross_pol_free():
    a = 3 * LAM
    th = np.radians(np.linspace(5.0, 80.0, 16))
    s0 = solve_beams(_plate(a), FREQ, th, [0.0], edges="mec").total()[0, :, 0]
    s90 = solve_beams(_plate(a), FREQ, th, [math.pi / 2], edges="mec").total()[0, :, 0]
    np.testing.assert_allclose(np.abs(s0) ** 2, np.abs(s90) ** 2, rtol=1e-9,
                               atol=1e-15 * np.abs(s0).max() ** 2)
    assert np.abs(s0[:, 0, 1]).max() < 1e-12 * np.abs(s0[:, 0, 0]).max()


def test_trihedral_edge_term_is_small_at_boresight():
    tri = MeshArrays(*plate_arrays(Trihedral((0.1,) * 3).plates()))
    th0 = math.acos(1 / math.sqrt(3))
    sol = solve_beams(tri, FREQ, [th0, 0.8], [math.pi / 4, 0.5], edges="mec")
    po = np.abs(sol.s_order.sum(axis=0)) ** 2
    tot = np.abs(sol.total()) ** 2
    boresight = 10 * np.log10(tot[0, 0, 0, 0, 0] / po[0, 0, 0, 0, 0])
    assert 0.0 < abs(boresight) < 0.3       # l = 25.7 λ: a few hundredths to tenths of a dB
    # (reciprocity is not asserted: Michaeli's fringe currents off the Keller cone are not
    # reciprocal, and edge-then-bounce is left out; the numbers are in docs/edges.md)


def test_single_edge_backscatter_is_reciprocal_on_the_keller_cone_only():
    rng = np.random.default_rng(0)
    m = 50
    t = np.tile([0.0, 0.0, 1.0], (m, 1))
    x = np.tile([1.0, 0.0, 0.0], (m, 1))
    n = np.tile([0.0, 1.0, 0.0], (m, 1))
    out = []
    for cz in (0.0, 0.3):
        phi = rng.uniform(0.1, 3.0, m)
        sb = math.sqrt(1 - cz ** 2)
        src = np.stack([sb * np.cos(phi), sb * np.sin(phi), np.full(m, cz)], axis=1)
        a = np.cross(src, [0.3, 0.5, 0.8])
        a /= np.linalg.norm(a, axis=1, keepdims=True)
        e = np.stack([a, np.cross(src, a)], axis=1)
        s = np.einsum("srk,stk->srt", e, fringe_vectors(-src, t, x, n, e, src))
        out.append(np.abs(s[:, 0, 1] - s[:, 1, 0]).max() / np.abs(s).max())
    assert out[0] < 1e-14 and out[1] > 0.1


def test_refusals():
    tri = MeshArrays(*plate_arrays(Trihedral((0.1,) * 3).plates()))
    with pytest.raises(InputError, match="--edges"):
        solve_beams(tri, FREQ, [0.5], [0.5], edges="utd")
    with pytest.raises(InputError, match="ray engine"):
        solve_method(tri, FREQ, [0.5], [0.5], method="rays", edges="mec")

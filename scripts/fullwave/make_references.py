#!/usr/bin/env python
"""Full-wave (EFIE, RWG, dense LU) references of cornercal's own targets, made with bempp-cl.

Issue 22, item 2.  The targets are zero-thickness PEC screens; the electric-field integral
equation (EFIE) is discretised with lowest-order RWG trial functions and the SNC test functions
(bempp's documented pairing for the Maxwell EFIE), assembled dense, LU-factorised once per mesh
and solved for every incidence direction and both transmit polarisations.  The scattered far
field comes from bempp's Maxwell far-field operator.

    .venv/bin/python scripts/fullwave/make_references.py --target plate3
    .venv/bin/python scripts/fullwave/make_references.py --target tri3 --mesh coarse
    .venv/bin/python scripts/fullwave/make_references.py --target sphere    # Mie check
    .venv/bin/python scripts/fullwave/make_references.py --target platenormal

Each (target, mesh) run caches its result in ``validation/data/fullwave/.cache`` (not needed by
the tests); a target's netCDF is written when both meshes are done.  Needs the optional extra
``fullwave`` (``pip install -e .[fullwave]``, i.e. bempp-cl).

Conventions (CONVENTIONS.md): reflector frame, radar direction r(θ, φ), V = θ̂, H = φ̂ for
transmit and receive, S[rx, tx] in metres with σ = |S|², e^{+jωt}, phase reference the origin.
bempp works in e^{-iωt} (Helmholtz kernel e^{ikR}/4πR, far-field kernel e^{-ik r̂·y}); its
scattering amplitude is conjugated before storage.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np
import scipy.constants
import scipy.linalg
import scipy.special

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
OUT_DIR = ROOT / "validation" / "data" / "fullwave"
CACHE_DIR = OUT_DIR / ".cache"

FREQ_HZ = 77e9
WAVELENGTH_M = scipy.constants.c / FREQ_HZ
K = 2.0 * math.pi / WAVELENGTH_M
BORESIGHT_THETA_DEG = math.degrees(math.acos(1.0 / math.sqrt(3.0)))
BORESIGHT_PHI_DEG = 45.0

# mesh density: segments per wavelength along every leg / side (uniform meshes); the
# trihedrals use coarser meshes than the plate because bempp's dense numba assembly costs
# ~30 µs per element pair on the 2-CPU machine these were made on
MESHES = {"coarse": 10, "fine": 14}
MESH_NAMES = tuple(MESHES)

TARGETS = {
    "plate3": dict(kind="plate", side_lam=3.0, theta=np.arange(0.0, 70.0 + 0.5, 1.0),
                   phi=np.array([0.0, 45.0]),
                   description="square PEC plate, side 3 lambda, in the xy plane centred at "
                               "the origin, lit side +z, zero thickness"),
    "tri3": dict(kind="trihedral", meshes={"coarse": 8, "fine": 11}, leg_lam=3.0,
                 errors_deg=(0.0, 0.0, 0.0),
                 theta=np.arange(20.0, 80.0 + 1.0, 2.0), phi=np.array([30.0, 45.0]),
                 description="triangular PEC trihedral, legs 3 lambda along +x,+y,+z, apex at "
                             "the origin, zero-thickness plates xy, yz, zx"),
    "tri4": dict(kind="trihedral", meshes={"coarse": 8, "fine": 11}, leg_lam=4.0,
                 errors_deg=(0.0, 0.0, 0.0),
                 theta=np.arange(20.0, 80.0 + 1.0, 2.0), phi=np.array([30.0, 45.0]),
                 description="triangular PEC trihedral, legs 4 lambda along +x,+y,+z, apex at "
                             "the origin, zero-thickness plates xy, yz, zx"),
    "tri3_err": dict(kind="trihedral", meshes={"coarse": 8, "fine": 11}, leg_lam=3.0,
                     errors_deg=(2.0, -1.5, 1.0),
                     theta=np.arange(20.0, 80.0 + 1.0, 2.0), phi=np.array([30.0, 45.0]),
                     description="triangular PEC trihedral, legs 3 lambda, dihedral errors "
                                 "(d_xy_yz, d_yz_zx, d_zx_xy) = (2, -1.5, 1) deg, plates from "
                                 "geometry.targets.Trihedral(...).plates(), zero thickness"),
}


# ----------------------------------------------------------------------------------- meshes
def plate_mesh(side_m: float, n: int):
    """n x n squares, each cut along the (1, 1) diagonal; symmetric under x <-> y."""
    s = np.linspace(-side_m / 2, side_m / 2, n + 1)
    X, Y = np.meshgrid(s, s, indexing="ij")
    verts = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    # counter-clockwise seen from +z: (a, b, c) and (a, c, d)
    elems = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return verts, elems


def triangle_plates_mesh(polygons, n: int):
    """Uniform n^2 subdivision of each triangle (apex, p1, p2); shared vertices merged.

    The subdivision points along an edge are i/n of the way, so plates that share an edge share
    its mesh vertices and the junction edges carry RWG functions from plate to plate.  Each
    element keeps the orientation of its polygon (normal toward the lit side).
    """
    pts, tris = [], []
    offset = 0
    for poly in polygons:
        o, p1, p2 = (np.asarray(v, float) for v in poly)
        lut = {}
        local = []
        for i in range(n + 1):
            for j in range(n + 1 - i):
                lut[(i, j)] = len(local)
                local.append(o + (i / n) * (p1 - o) + (j / n) * (p2 - o))
        for i in range(n):
            for j in range(n - i):
                tris.append([lut[(i, j)] + offset, lut[(i + 1, j)] + offset,
                             lut[(i, j + 1)] + offset])
                if i + j + 2 <= n:
                    tris.append([lut[(i + 1, j)] + offset, lut[(i + 1, j + 1)] + offset,
                                 lut[(i, j + 1)] + offset])
        pts.extend(local)
        offset += len(local)
    pts = np.asarray(pts)
    tris = np.asarray(tris)
    scale = np.abs(pts).max()
    key = np.round(pts / (scale * 1e-9)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return pts[first], inverse.ravel()[tris]


def trihedral_polygons(leg_m: float, errors_deg):
    from geometry.targets import Trihedral
    tri = Trihedral(legs_m=(leg_m,) * 3, dihedral_errors_rad=tuple(np.radians(errors_deg)))
    plates = tri.plates()
    return [p.vertices_m for p in plates], [p.name for p in plates]


def sphere_grid(radius_m: float, level: int):
    import bempp_cl.api as bempp
    g = bempp.shapes.regular_sphere(level)
    return g.vertices.T * radius_m, g.elements.T


# ----------------------------------------------------------------------------------- solver
def radar_basis(theta_deg, phi_deg):
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    r = np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])
    th = np.array([np.cos(t) * np.cos(p), np.cos(t) * np.sin(p), -np.sin(t)])
    ph = np.array([-np.sin(p), np.cos(p), 0.0])
    return r, th, ph


def _peak_rss_gb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def solve_monostatic(verts, elems, directions, log=print):
    """EFIE-RWG monostatic scattering matrix for radar directions [(θ°, φ°), ...].

    Returns S (ndir, rx, tx) complex in the project convention (e^{+jωt}, metres, origin phase
    reference) and an info dict (unknowns, timings, peak memory).
    """
    import bempp_cl.api as bempp
    from bempp_cl.api.integration.triangle_gauss import rule as triangle_rule
    from bempp_cl.api.operators.boundary.maxwell import electric_field
    from bempp_cl.api.operators.far_field.maxwell import electric_field as far_electric

    info = {}
    grid = bempp.Grid(np.ascontiguousarray(verts.T), np.ascontiguousarray(elems.T, dtype="uint32"))
    rwg = bempp.function_space(grid, "RWG", 0)
    snc = bempp.function_space(grid, "SNC", 0)
    N = rwg.global_dof_count
    info.update(elements=int(grid.number_of_elements), unknowns=int(N),
                max_edge_m=float(np.max(grid.data().diameters)))
    log(f"  elements {grid.number_of_elements}, RWG unknowns {N}, "
        f"matrix {16 * N * N / 1e9:.2f} GB")

    t0 = time.perf_counter()
    A = electric_field(rwg, rwg, snc, K).weak_form().to_dense()
    info["assembly_s"] = time.perf_counter() - t0
    log(f"  assembly {info['assembly_s']:.1f} s, peak RSS {_peak_rss_gb():.2f} GB")
    asym, blk = 0.0, 1024
    for i in range(0, N, blk):
        asym = max(asym, float(np.max(np.abs(A[i:i + blk] - A[:, i:i + blk].T))))
    info["matrix_asymmetry"] = asym / float(np.max(np.abs(A)))

    t0 = time.perf_counter()
    # factor A^T in place (Fortran view of the C-ordered matrix: no copy); solve with trans=1
    lu, piv = scipy.linalg.lu_factor(A.T, overwrite_a=True, check_finite=False)
    info["lu_s"] = time.perf_counter() - t0
    log(f"  LU {info['lu_s']:.1f} s, peak RSS {_peak_rss_gb():.2f} GB")

    # Right-hand sides b[i, d, t] = <snc_i, E_inc x n> for E_inc = p_t exp(-ik r_d . x) (bempp's
    # tangential trace u x n, e^{-iωt}), for all directions at once with bempp's own SNC basis
    # values and its regular quadrature rule; checked against bempp GridFunction projections.
    t0 = time.perf_counter()
    qorder = bempp.GLOBAL_PARAMETERS.quadrature.regular
    qpts, qw = triangle_rule(qorder)
    gd = grid.data("double")
    E = grid.number_of_elements
    vals = np.empty((E, 3, 3, qpts.shape[1]))  # element, xyz, local fn, quad point
    for e in range(E):
        vals[e] = snc.evaluate(e, qpts)
    v = gd.vertices[:, gd.elements]  # (3, 3 local vertex, E)
    X = (v[:, 0, :, None] + (v[:, 1] - v[:, 0])[:, :, None] * qpts[0]
         + (v[:, 2] - v[:, 0])[:, :, None] * qpts[1])  # (3, E, Q)
    W = gd.integration_elements[:, None] * qw[None, :]  # (E, Q)
    normals = gd.normals * snc.normal_multipliers[:, None]  # (E, 3)
    l2g = snc.local2global
    ndir = len(directions)
    bases = [radar_basis(th, ph) for th, ph in directions]
    R = np.array([b[0] for b in bases])  # (ndir, 3)
    P = np.array([[b[1], b[2]] for b in bases])  # (ndir, pol, 3)

    def projections(d_idx):
        phase = np.exp(-1j * K * np.einsum("dc,ceq->deq", R[d_idx], X)) * W[None]  # (d, E, Q)
        g = np.cross(P[d_idx][:, :, None, :], normals[None, None, :, :])  # (d, pol, E, 3)
        loc = np.einsum("ecfq,dpec,deq->dpef", vals, g, phase, optimize=True)  # (d,pol,E,fn)
        out = np.zeros((N, len(d_idx), 2), dtype=complex)
        for j in range(len(d_idx)):
            for t in range(2):
                out[:, j, t] = (np.bincount(l2g.ravel(), loc[j, t].real.ravel(), minlength=N)
                                + 1j * np.bincount(l2g.ravel(), loc[j, t].imag.ravel(),
                                                   minlength=N))
        return out

    B = np.empty((N, ndir, 2), dtype=complex)
    for start in range(0, ndir, 16):
        idx = np.arange(start, min(ndir, start + 16))
        B[:, idx, :] = projections(idx)
    info["rhs_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    Xs = scipy.linalg.lu_solve((lu, piv), B.reshape(N, -1), trans=1, check_finite=False)
    Xs = Xs.reshape(N, ndir, 2)
    info["solve_s"] = time.perf_counter() - t0
    del lu

    # Far field.  bempp's Maxwell electric far-field operator of the surface current x is
    # F(r) = (1/4π) ∫ e^{-ik r.y} [ik j(y) - r div j(y)] dS (bempp core/numba_kernels.py,
    # maxwell_efield_far_field); its components along θ̂, φ̂ are (ik/4π) ∫ j.q e^{-ik r.y} dS
    # = -(ik/4π) b_q(r)^T x, since snc = n x rwg and (n x f).(q x n) = -f.q.  With the EFIE
    # solved as Z x = <E_inc x n>, the scattered far field is -F (bempp's sign; the Mie check
    # in validation.json confirms it), so S_bempp[q, p] = sqrt(4π) (ik/4π) b_q^T x_p.
    t0 = time.perf_counter()
    S = math.sqrt(4 * math.pi) * (1j * K / (4 * math.pi)) * np.einsum(
        "ndq,ndp->dqp", B, Xs)
    info["farfield_s"] = time.perf_counter() - t0

    # cross-checks against bempp's own GridFunction projection and far-field operator
    t0 = time.perf_counter()
    check = [ndir // 2]

    @bempp.callable(complex=True, parameterized=True)
    def tangential_trace(x, n, domain_index, result, par):
        k = par[0].real
        phase = np.exp(-1j * k * (par[1].real * x[0] + par[2].real * x[1] + par[3].real * x[2]))
        e0 = par[4].real * phase
        e1 = par[5].real * phase
        e2 = par[6].real * phase
        result[0] = e1 * n[2] - e2 * n[1]
        result[1] = e2 * n[0] - e0 * n[2]
        result[2] = e0 * n[1] - e1 * n[0]

    ff = far_electric(rwg, np.ascontiguousarray(R[check].T), K)
    rhs_err, ff_err = 0.0, 0.0
    for j, d in enumerate(check):
        for t in range(2):
            par = np.concatenate([[K], R[d], P[d, t]])
            gf = bempp.GridFunction(rwg, fun=tangential_trace, dual_space=snc,
                                    function_parameters=par)
            ref = gf.projections(snc)
            rhs_err = max(rhs_err, np.max(np.abs(ref - B[:, d, t])) / np.max(np.abs(ref)))
            F = -ff.evaluate(bempp.GridFunction(rwg, coefficients=Xs[:, d, t]))[:, j]
            for q in range(2):
                Sb = math.sqrt(4 * math.pi) * np.dot(P[d, q], F)
                ff_err = max(ff_err, abs(Sb - S[d, q, t]) / np.max(np.abs(S[d, :, t])))
    info["check_rhs_rel_err"] = float(rhs_err)
    info["check_farfield_rel_err"] = float(ff_err)
    info["check_s"] = time.perf_counter() - t0
    info["peak_rss_gb"] = _peak_rss_gb()
    log(f"  rhs {info['rhs_s']:.1f} s, solve {info['solve_s']:.1f} s, far field "
        f"{info['farfield_s']:.1f} s; bempp cross-checks: projections {rhs_err:.1e}, far field "
        f"{ff_err:.1e} ({info['check_s']:.0f} s); peak RSS {info['peak_rss_gb']:.2f} GB")
    return np.conj(S), info  # e^{-iωt} -> e^{+jωt}


# ----------------------------------------------------------------------------------- Mie
def mie_pec_backscatter(ka: float, radius_m: float):
    """Complex monostatic S (project convention, e^{+jωt}) of a PEC sphere, Bohren-Huffman."""
    x = ka
    nmax = int(x + 4 * x ** (1 / 3) + 10)
    n = np.arange(1, nmax + 1)
    jn = scipy.special.spherical_jn(n, x)
    jnp = scipy.special.spherical_jn(n, x, derivative=True)
    yn = scipy.special.spherical_yn(n, x)
    ynp = scipy.special.spherical_yn(n, x, derivative=True)
    hn, hnp = jn + 1j * yn, jnp + 1j * ynp
    psi, dpsi = x * jn, jn + x * jnp
    xi, dxi = x * hn, hn + x * hnp
    a = dpsi / dxi
    b = psi / xi
    S1 = np.sum((2 * n + 1) / 2 * (-1.0) ** (n + 1) * (a - b))
    k = ka / radius_m
    S_bempp = math.sqrt(4 * math.pi) * 1j * S1 / k  # e^{-iωt}: E_s = e^{ikr}/r (i S1/k) E0
    return np.conj(S_bempp)


# ----------------------------------------------------------------------------------- runs
def _log(msg):
    print(msg, flush=True)


def run_mesh(name: str, mesh: str):
    cfg = TARGETS[name]
    npl = cfg.get("meshes", MESHES)[mesh]
    directions = [(float(t), float(p)) for p in cfg["phi"] for t in cfg["theta"]]
    extra = {}
    if cfg["kind"] == "plate":
        side = cfg["side_lam"] * WAVELENGTH_M
        n = int(round(cfg["side_lam"] * npl))
        verts, elems = plate_mesh(side, n)
        geom = {"side_m": side, "side_lambda": cfg["side_lam"], "segments_per_side": n}
    else:
        leg = cfg["leg_lam"] * WAVELENGTH_M
        n = int(round(cfg["leg_lam"] * npl))
        polys, names = trihedral_polygons(leg, cfg["errors_deg"])
        verts, elems = triangle_plates_mesh(polys, n)
        geom = {"leg_m": leg, "leg_lambda": cfg["leg_lam"], "segments_per_leg": n,
                "plate_vertices_m": [np.asarray(p).tolist() for p in polys]}
        directions.append((BORESIGHT_THETA_DEG, BORESIGHT_PHI_DEG))
        extra["boresight"] = True
    _log(f"{name}/{mesh}: {npl} segments per wavelength, {len(directions)} directions")
    t0 = time.perf_counter()
    S, info = solve_monostatic(verts, elems, directions, log=_log)
    info["total_s"] = time.perf_counter() - t0
    info.update(geom)
    info["segments_per_wavelength"] = npl
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    np.savez(CACHE_DIR / f"{name}_{mesh}.npz", S=S, directions=np.array(directions),
             info=json.dumps(info))
    _log(f"{name}/{mesh}: done in {info['total_s']:.1f} s")


def write_dataset(name: str):
    import bempp_cl
    import xarray as xr

    cfg = TARGETS[name]
    theta, phi = cfg["theta"], cfg["phi"]
    S_all, infos, bore = [], [], []
    for mesh in MESH_NAMES:
        z = np.load(CACHE_DIR / f"{name}_{mesh}.npz")
        S = z["S"]
        infos.append(json.loads(str(z["info"])))
        ncut = len(theta) * len(phi)
        S_all.append(S[:ncut].reshape(len(phi), len(theta), 2, 2).transpose(1, 0, 2, 3))
        if S.shape[0] > ncut:
            bore.append(S[ncut])
    S = np.stack(S_all)  # mesh, theta, phi, rx, tx
    coords = {"mesh": list(MESH_NAMES), "theta": theta, "phi": phi, "rx": ["V", "H"],
              "tx": ["V", "H"]}
    dims = ("mesh", "theta", "phi", "rx", "tx")
    ds = xr.Dataset(
        {
            "sigma_m2": (dims, np.abs(S) ** 2, {"units": "m2",
                                                "long_name": "monostatic RCS |S[rx,tx]|^2"}),
            "S_re": (dims, S.real, {"units": "m", "long_name": "Re S[rx,tx], e^{+jwt}"}),
            "S_im": (dims, S.imag, {"units": "m", "long_name": "Im S[rx,tx], e^{+jwt}"}),
        },
        coords=coords,
    )
    ds["theta"].attrs["units"] = "deg"
    ds["phi"].attrs["units"] = "deg"
    if bore:
        B = np.stack(bore)
        d3 = ("mesh", "rx", "tx")
        ds["boresight_sigma_m2"] = (d3, np.abs(B) ** 2, {"units": "m2"})
        ds["boresight_S_re"] = (d3, B.real, {"units": "m"})
        ds["boresight_S_im"] = (d3, B.imag, {"units": "m"})
        ds.attrs["boresight_theta_deg"] = BORESIGHT_THETA_DEG
        ds.attrs["boresight_phi_deg"] = BORESIGHT_PHI_DEG
    for mesh, info in zip(MESH_NAMES, infos, strict=True):
        for key in ("unknowns", "elements", "segments_per_wavelength", "max_edge_m",
                    "assembly_s", "lu_s", "rhs_s", "solve_s", "farfield_s", "total_s",
                    "peak_rss_gb", "matrix_asymmetry", "check_rhs_rel_err",
                    "check_farfield_rel_err"):
            ds.attrs[f"{mesh}_{key}"] = info[key]
    info = infos[0]
    ds.attrs.update({
        "target": name,
        "description": cfg["description"],
        "kind": cfg["kind"],
        "freq_hz": FREQ_HZ,
        "wavelength_m": WAVELENGTH_M,
        "formulation": "EFIE for open PEC screens, RWG (order 0) trial / SNC test functions "
                       "(bempp maxwell electric_field), dense assembly, LU (scipy lu_factor, "
                       "one factorisation per mesh, one back-substitution per direction and "
                       "polarisation), far field from bempp maxwell far_field electric_field; "
                       "bempp default quadrature (regular order 4, singular order 4)",
        "mesh_note": "uniform meshes; segments per wavelength along each leg/side: "
                     + ", ".join(f"{m}={v}" for m, v in cfg.get("meshes", MESHES).items())
                     + ("; square cells cut along the (1,1) diagonal" if cfg["kind"] == "plate"
                        else "; each triangular plate cut into n^2 similar right-isosceles "
                             "triangles (edges h, h, sqrt(2) h with h = leg/n), conforming "
                             "along the shared apex-to-tip edges"),
        "bempp_version": bempp_cl.__version__,
        "date": datetime.date.today().isoformat(),
        "script": "scripts/fullwave/make_references.py",
        "conventions": "CONVENTIONS.md: radar direction r(theta,phi) (theta from +z, phi from "
                       "+x), incident wave along -r, monostatic; V=theta_hat, H=phi_hat for tx "
                       "and rx; S[rx,tx] in m, sigma=|S|^2 m2; time convention e^{+jwt} "
                       "(bempp's e^{-iwt} amplitude conjugated); phase reference the origin of "
                       "the reflector frame (trihedral apex, plate centre)",
        "units": "SI; angles in deg at the edge",
    })
    for key in ("leg_m", "leg_lambda", "side_m", "side_lambda"):
        if key in info:
            ds.attrs[key] = info[key]
    if "plate_vertices_m" in info:
        ds.attrs["dihedral_errors_deg"] = list(cfg["errors_deg"])
        ds.attrs["plate_vertices_m"] = json.dumps(info["plate_vertices_m"])
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    path = OUT_DIR / f"{name}.nc"
    ds.to_netcdf(path, engine="h5netcdf",
                 encoding={v: {"zlib": True, "complevel": 4} for v in ds.data_vars})
    _log(f"wrote {path} ({path.stat().st_size / 1024:.0f} kB)")


def run_sphere():
    """Pipeline check: PEC sphere (closed surface) against the Mie series."""
    results = []
    for ka, level in ((4.0, 4),):
        radius = ka / K
        verts, elems = sphere_grid(radius, level)
        _log(f"sphere ka={ka}, refine level {level}")
        S, info = solve_monostatic(verts, elems, [(0.0, 0.0), (90.0, 30.0)], log=_log)
        S_mie = mie_pec_backscatter(ka, radius)
        rec = {"ka": ka, "radius_m": radius, "refine_level": level,
               "unknowns": info["unknowns"], "max_edge_lambda": info["max_edge_m"] / WAVELENGTH_M,
               "sigma_mie_m2": abs(S_mie) ** 2,
               "sigma_bem_m2": [float(abs(S[d, q, q]) ** 2) for d in range(2) for q in range(2)],
               "S_mie": [S_mie.real, S_mie.imag],
               "S_bem_VV": [S[0, 0, 0].real, S[0, 0, 0].imag],
               "cross_pol_rel": float(np.max(np.abs(S[:, 0, 1])) / abs(S_mie))}
        rec["err_db"] = float(np.max(np.abs(10 * np.log10(np.array(rec["sigma_bem_m2"])
                                                          / rec["sigma_mie_m2"]))))
        rec["phase_err_deg"] = float(np.degrees(np.angle(S[0, 0, 0] / S_mie)))
        _log(json.dumps(rec))
        results.append(rec)
    return results


def run_plate_normal():
    """Normal-incidence plate of growing side against 4 pi A^2 / lambda^2 (PO)."""
    results = []
    for side_lam in (1.0, 2.0):
        side = side_lam * WAVELENGTH_M
        for npl in MESHES.values():
            verts, elems = plate_mesh(side, int(round(side_lam * npl)))
            _log(f"plate {side_lam} lambda, {npl} per lambda")
            S, info = solve_monostatic(verts, elems, [(0.0, 0.0)], log=_log)
            sig_po = 4 * math.pi * side**4 / WAVELENGTH_M**2
            rec = {"side_lambda": side_lam, "segments_per_wavelength": npl,
                   "unknowns": info["unknowns"], "sigma_VV_m2": float(abs(S[0, 0, 0]) ** 2),
                   "sigma_HH_m2": float(abs(S[0, 1, 1]) ** 2), "sigma_po_m2": sig_po,
                   "VV_over_po_db": float(10 * np.log10(abs(S[0, 0, 0]) ** 2 / sig_po)),
                   "S_VV": [S[0, 0, 0].real, S[0, 0, 0].imag],
                   "S_po": [0.0, -2 * math.sqrt(math.pi) * side**2 / WAVELENGTH_M]}
            _log(json.dumps(rec))
            results.append(rec)
    return results


def summary():
    """Markdown tables (docs/fullwave.md) from the checked-in data."""
    from validation import fullwave

    print("| target | mesh | seg/λ | elements | unknowns | assembly s | LU s | RHS+solve s | "
          "peak RSS GB |")
    print("|---|---|---|---|---|---|---|---|---|")
    for t in fullwave.available():
        a = fullwave.load(t).attrs
        for m in MESH_NAMES:
            print(f"| {t} | {m} | {a[m + '_segments_per_wavelength']} | {a[m + '_elements']} | "
                  f"{a[m + '_unknowns']} | {a[m + '_assembly_s']:.0f} | {a[m + '_lu_s']:.1f} | "
                  f"{a[m + '_rhs_s'] + a[m + '_solve_s'] + a[m + '_farfield_s']:.1f} | "
                  f"{a[m + '_peak_rss_gb']:.2f} |")
    print()
    print("| target | φ | channel | max Δ main lobe (≤10 dB below peak) dB | max Δ ≤20 dB dB | "
          "max Δ whole cut dB |")
    print("|---|---|---|---|---|---|")
    for t in fullwave.available():
        ds = fullwave.load(t)
        for phi in ds["phi"].values:
            for ch in ("VV", "HH") if t == "plate3" else ("VV", "HH", "VH"):
                r, x = ch
                vals = [fullwave.mesh_difference_db(ds, r, x, float(phi), w)
                        for w in (10.0, 20.0, None)]
                print(f"| {t} | {phi:g}° | {ch} | {vals[0]:.3f} | {vals[1]:.3f} | "
                      f"{vals[2]:.3f} |")
    print()
    print("| target | mesh | σ_VV boresight dBsm | σ/σ_PO dB | VV/HH dB | VH/VV dB |")
    print("|---|---|---|---|---|---|")
    for t in fullwave.available():
        ds = fullwave.load(t)
        if "boresight_sigma_m2" not in ds:
            continue
        po = fullwave.sigma_po_boresight_m2(ds.attrs["leg_m"], ds.attrs["wavelength_m"])
        for m in MESH_NAMES:
            b = ds["boresight_sigma_m2"].sel(mesh=m)
            vv, hh = float(b.sel(rx="V", tx="V")), float(b.sel(rx="H", tx="H"))
            vh = float(b.sel(rx="V", tx="H"))
            print(f"| {t} | {m} | {10 * np.log10(vv):.3f} | {10 * np.log10(vv / po):.3f} | "
                  f"{10 * np.log10(vv / hh):.1e} | {10 * np.log10(max(vh, 1e-300) / vv):.0f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--target", required=True,
                    choices=[*TARGETS, "sphere", "platenormal", "validation", "summary"])
    ap.add_argument("--mesh", choices=[*MESHES, "both"], default="both")
    ap.add_argument("--write-only", action="store_true", help="write the netCDF from the cache")
    args = ap.parse_args(argv)
    if args.target == "summary":
        summary()
        return
    if args.target in ("sphere", "platenormal", "validation"):
        path = OUT_DIR / "validation.json"
        data = json.loads(path.read_text()) if path.exists() else {}
        if args.target in ("sphere", "validation"):
            data["sphere_mie"] = run_sphere()
        if args.target in ("platenormal", "validation"):
            data["plate_normal_incidence"] = run_plate_normal()
        data.update({"freq_hz": FREQ_HZ, "wavelength_m": WAVELENGTH_M,
                     "script": "scripts/fullwave/make_references.py",
                     "date": datetime.date.today().isoformat()})
        OUT_DIR.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, indent=1) + "\n")
        return
    if not args.write_only:
        for mesh in (MESH_NAMES if args.mesh == "both" else [args.mesh]):
            run_mesh(args.target, mesh)
    if all((CACHE_DIR / f"{args.target}_{m}.npz").exists() for m in MESH_NAMES):
        write_dataset(args.target)


if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "2")
    main()

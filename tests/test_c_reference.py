"""The plain C PO-SBR baseline of issue 12 (benchmarks/c_reference/po_sbr.c) against closed forms.

Compiled with gcc into a temporary folder (skipped when gcc is absent); 77 GHz, 10 rays/λ. Both
radiation methods: ``per-hit`` (cornercal's physics: every visible hit radiates its footprint)
and ``exit-aperture`` (PO-SBR-Python's, the default: every ray radiates once, from its last hit).

per-hit:

* Triangular trihedral l = 0.1 m at boresight: the GO closed form σ = 4π l⁴/(3λ²) is the
  triple-bounce (retro) term, checked alone (``--min-order 3``) within 1 %. The ray grid counts the
  hexagonal aperture in whole tubes: its staircase along the aperture's oblique edges is the
  error (-0.45 % measured; cornercal's own tests bound it by P·Δ/√2 + 6Δ² of the area). The total
  also holds the three plates' single-bounce PO return at 54.7° off normal (|S₁| ≈ 1.4 % of
  |S₃|, in phase with it: exact PO gives σ 2.7 % above the closed form), so the total is checked
  against the closed form within 1 % plus the measured interference bound (1 + |S - S₃|/|S₃|)² - 1,
  as in tests/test_solver_corners.py. HH = VV within 1 %, cross-pol < 1e-3 of co-pol.

exit-aperture, trihedral at boresight (what it should give, reasoned before the number was
looked at): a ray entering the projected triangle hits a plate, say z = 0 at (x, y, 0); its
reflection (-1, -1, 1)/√3 always meets a second plate (at (x - y, 0, y) if y < x, inside that
plate since x ≤ l), and from there the third plate if 2x - y ≤ l, else it leaves. So no ray
leaves after one hit (except on the measure-zero edges): the rays are triple-bounce rays, over
the hexagon (2/3 of the projected triangle), which exit exactly along r̂ with E unchanged
(three mirrors of a corner give -I, and E' = -E + 2(n·E)n three times gives E), all with the
same path, so each radiates B = 2E·p̂ in phase and their sum is the closed form's 4π A²/λ²,
A = l²/√3, up to the grid's staircase of the hexagon (the same tubes as the per-hit grid,
-0.45 % there); and double-bounce rays (the three corner triangles, 1/3) which exit at 70.5°
from r̂ (d·r̂ = 1/3): their aperture phase k(r̂ - d)·ρ turns by ~0.7 rad from tube to tube and
their sum cancels to edge terms (a fine-grid trace of the same algorithm gives 1e-5 of S₃).
Unlike per-hit there is no single-bounce PO term of the plates (no ray radiates from its first
hit), so the total itself must be within 1 % of the closed form, the tolerance of the
staircase; HH the same, cross-pol nil. The ray counts are checked too: no ray radiates with a
single hit, and 2/3 of the radiating rays made three.

Both methods:

* Square plate a = 0.1 m, normal incidence: σ = 4π a⁴/λ² within 1 % where the grid is oblique to
  the plate's edges (φ = 30°, 45°); at φ = 0 the grid rows are parallel to the edges and the
  plate is tiled by whole rows of tubes (256 or 257 of 256.8 per side): there σ must equal
  4π (N_u N_v Δ²)²/λ² for the counted tubes (the footprint integral is exact at normal
  incidence, and an exit aperture of a normal reflection is flat).
* S's phase follows cornercal's conventions (e^{+jωt}, reference at the origin): S_VV = +j√σ
  at the trihedral's boresight (corner at the origin: zero path), -j√σ for the plate in z = 0.
* The 3-triangle trihedral and the same surface as 768 triangles give the same S (BVH check);
  ``--pol both`` equals the two single-polarization traces.
"""

from __future__ import annotations

import importlib.util
import math
import shutil

import numpy as np
import pytest

from tests.conftest import ROOT

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

LAM = 299_792_458.0 / 77e9
METHODS = ("exit-aperture", "per-hit")


def _bench():
    spec = importlib.util.spec_from_file_location(
        "bench_c_reference", ROOT / "benchmarks" / "bench_c_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


bench = _bench()


@pytest.fixture(scope="module")
def exe(tmp_path_factory):
    return bench.compile_reference(tmp_path_factory.mktemp("c_reference") / "po_sbr")


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("meshes")
    return {"trihedral": bench.write_mesh(folder / "tri.txt", *bench.trihedral_arrays(0.1)),
            "plate": bench.write_mesh(folder / "plate.txt", *bench.plate_arrays(0.1)),
            "fine": bench.write_mesh(folder / "fine.txt",
                                     *subdivide(*bench.trihedral_arrays(0.1), levels=4))}


def subdivide(vertices, faces, levels: int):
    """Midpoint subdivision (each triangle into 4, ``levels`` times): the same surface."""
    v = [tuple(p) for p in np.asarray(vertices, float)]
    index = {p: i for i, p in enumerate(v)}

    def mid(a, b):
        p = tuple((np.array(v[a]) + np.array(v[b])) / 2)
        if p not in index:
            index[p] = len(v)
            v.append(p)
        return index[p]

    f = [tuple(t) for t in faces]
    for _ in range(levels):
        f = [t for a, b, c in f for ab, bc, ca in [(mid(a, b), mid(b, c), mid(c, a))]
             for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))]
    return np.array(v), np.array(f)


def boresight():
    return ("--dir", bench.BORESIGHT_THETA_DEG, 45)


def test_trihedral_boresight_closed_form(exe, meshes):
    closed = 4 * math.pi * 0.1**4 / (3 * LAM**2)
    (retro,), _, _ = bench.run_reference(exe, meshes["trihedral"], boresight(),
                                         method="per-hit", min_order=3)
    for ch in ("VV", "HH"):
        assert abs(retro["sigma_m2"][ch] / closed - 1) < 0.01, ch
    (tot,), summary, _ = bench.run_reference(exe, meshes["trihedral"], boresight(),
                                             method="per-hit")
    assert summary["rays"] == 2 * summary["grid_cells"] ** 2 and summary["polarizations"] == 2
    sig = tot["sigma_m2"]
    s3 = bench.s_complex(retro, "VV")
    rest = abs(bench.s_complex(tot, "VV") - s3) / abs(s3)
    assert rest < 0.02  # single- and double-bounce terms: -37 dB of the retro term
    assert abs(sig["VV"] / closed - 1) < 0.01 + (1 + rest) ** 2 - 1
    assert abs(sig["HH"] / sig["VV"] - 1) < 0.01
    assert max(sig["VH"], sig["HV"]) < 1e-3 * sig["VV"]


def test_exit_aperture_trihedral_boresight(exe, meshes):
    closed = 4 * math.pi * 0.1**4 / (3 * LAM**2)
    runs = {n: bench.run_reference(exe, meshes["trihedral"], boresight(), method="exit-aperture",
                                   min_order=n)[:2] for n in (1, 2, 3)}
    ((tot,), summary) = runs[1]
    assert summary["method"] == "exit-aperture" and summary["shadow_tests"] == 0
    assert summary["rays"] == 2 * summary["grid_cells"] ** 2 and summary["polarizations"] == 2
    sig = tot["sigma_m2"]
    for ch in ("VV", "HH"):
        assert abs(sig[ch] / closed - 1) < 0.01, ch
    assert max(sig["VH"], sig["HV"]) < 1e-3 * sig["VV"]
    # The reasoning's ray counts: no ray leaves after one hit; the hexagon's 2/3 make three.
    radiated = {n: s["radiated"] for n, (_, s) in runs.items()}
    assert radiated[2] == radiated[1]
    assert radiated[3] / radiated[1] == pytest.approx(2 / 3, abs=0.01)
    s3 = bench.s_complex(runs[3][0][0], "VV")
    assert abs(bench.s_complex(tot, "VV") - s3) < 1e-3 * abs(s3)  # double-bounce exits cancel


@pytest.mark.parametrize("method", METHODS)
def test_phase_conventions(exe, meshes, method):
    (tri,), _, _ = bench.run_reference(exe, meshes["trihedral"], boresight(), method=method)
    (plate,), _, _ = bench.run_reference(exe, meshes["plate"], ("--dir", 0, 30), method=method,
                                         bounces=1)
    # per-hit's total holds the plates' single-bounce terms, 1.4 % of S₃ and 0.5° off in phase
    assert np.degrees(np.angle(bench.s_complex(tri, "VV"))) == pytest.approx(90, abs=2)
    assert np.degrees(np.angle(bench.s_complex(plate, "VV"))) == pytest.approx(-90, abs=1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_plate_normal_incidence(exe, meshes, method):
    closed = 4 * math.pi * 0.1**4 / LAM**2
    rows, summary, _ = bench.run_reference(
        exe, meshes["plate"], ("--dir", 0, 0, "--dir", 0, 30, "--dir", 0, 45), method=method,
        bounces=1)
    assert summary["method"] == method
    by_phi = {r["phi_deg"]: r["sigma_m2"] for r in rows}
    for phi in (30, 45):
        assert abs(by_phi[phi]["VV"] / closed - 1) < 0.01, phi
        assert abs(by_phi[phi]["HH"] / closed - 1) < 0.01, phi
    # φ = 0: grid axes along the plate's edges (centred frame: the plate spans ±a/2).
    n, delta = summary["grid_cells"], summary["spacing_m"]
    counts = []
    for shift in summary["shift_cells"]:
        u = (np.arange(n) - 0.5 * (n - 1) + shift) * delta
        counts.append(int(np.count_nonzero(np.abs(u) <= 0.05)))
    tiled = 4 * math.pi * (counts[0] * counts[1] * delta**2) ** 2 / LAM**2
    assert by_phi[0]["VV"] == pytest.approx(tiled, rel=1e-9)
    assert abs(by_phi[0]["VV"] / closed - 1) < 4 * delta / 0.1  # whole rows: ≤ Δ/a per side
    for sig in by_phi.values():
        assert max(sig["VH"], sig["HV"]) < 1e-12 * sig["VV"]


@pytest.mark.parametrize("method", METHODS)
def test_fine_mesh_gives_the_same_scattering_matrix(exe, meshes, method):
    dirs = (*boresight(), "--dir", 30, 20)
    coarse, _, _ = bench.run_reference(exe, meshes["trihedral"], dirs, method=method)
    fine, summary, _ = bench.run_reference(exe, meshes["fine"], dirs, method=method)
    assert summary["triangles"] == 3 * 4**4
    for a, b in zip(coarse, fine, strict=True):
        peak = max(abs(bench.s_complex(a, ch)) for ch in ("VV", "HH"))
        for ch in ("VV", "VH", "HV", "HH"):
            assert abs(bench.s_complex(a, ch) - bench.s_complex(b, ch)) < 1e-9 * peak, ch


@pytest.mark.parametrize("method", METHODS)
def test_both_polarizations_are_two_traces(exe, meshes, method):
    dirs = ("--dir", 30, 20)
    run = {pol: bench.run_reference(exe, meshes["trihedral"], dirs, method=method, pol=pol)
           for pol in ("both", "V", "H")}
    (both,), s_both, _ = run["both"]
    (v,), s_v, _ = run["V"]
    (h,), s_h, _ = run["H"]
    assert set(v["S_m"]) == {"VV", "HV"} and set(h["S_m"]) == {"VH", "HH"}
    for single in (v, h):
        for ch in single["S_m"]:
            assert bench.s_complex(single, ch) == pytest.approx(bench.s_complex(both, ch),
                                                                rel=1e-12, abs=1e-15)
    assert s_both["hits"] == s_v["hits"] + s_h["hits"] == 2 * s_v["hits"]

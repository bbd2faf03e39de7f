"""Bad input gets one clear error; the Dataset and the command line keep their contract."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.constants
import trimesh

from geometry.errors import InputError
from geometry.fast_mesh import plate_mesh, trihedral_mesh
from rcs_solver.api import solve_deg
from rcs_solver.dataset import read_netcdf
from reports.cli import main

LAM = scipy.constants.c / 77e9


def run_cli(capsys, *args):
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def cli_ok(capsys, *args):
    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    assert code in (0, None), out.err
    return out.out, out.err


@pytest.mark.parametrize("kwargs, parameter", [
    ({"freq_hz": [-1.0]}, "--freq"),
    ({"freq_hz": [0.0]}, "--freq"),
    ({"freq_hz": []}, "--freq"),
    ({"theta_deg": [181.0]}, "--theta-deg"),
    ({"theta_deg": [-1.0]}, "--theta-deg"),
    ({"phi_deg": [400.0]}, "--phi-deg"),
    ({"rays_per_wavelength": 0.0}, "--rays-per-wavelength"),
    ({"rays_per_wavelength": -3.0}, "--rays-per-wavelength"),
    ({"max_bounces": 0}, "--bounces"),
    ({"orders": [5]}, "--orders"),
])
def test_api_rejects_bad_values(kwargs, parameter):
    args = {"freq_hz": [77e9], "theta_deg": [0.0], "phi_deg": [0.0]}
    args.update({k: v for k, v in kwargs.items() if k in args})
    extra = {k: v for k, v in kwargs.items() if k not in args}
    with pytest.raises(InputError) as exc:
        solve_deg(plate_mesh((0.05, 0.05)), args["freq_hz"], args["theta_deg"], args["phi_deg"],
                  **extra)
    assert exc.value.parameter == parameter


def test_api_rejects_untraceable_meshes_and_accepts_non_manifold():
    with pytest.raises(InputError, match="at least one triangle"):
        solve_deg(trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int), process=False),
                  77e9, [0.0], [0.0])
    v = np.array([[0, 0, 0], [0, 0, 0.05], [0.05, 0, 0], [0, 0.05, 0], [-0.05, 0, 0]], float)
    nan = v.copy()
    nan[1, 2] = np.nan
    with pytest.raises(InputError, match="finite"):
        solve_deg(trimesh.Trimesh(nan, [[0, 1, 2]], process=False), 77e9, [0.0], [0.0])
    # Collinear vertices: every triangle has zero area, nothing to trace.
    line = np.array([[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0]], float)
    with pytest.raises(InputError, match="non-zero area"):
        solve_deg(trimesh.Trimesh(line, [[0, 1, 2]], process=False), 77e9, [0.0], [0.0])
    # Three triangles on one edge (non-manifold) are traced: faces are two-sided PEC sheets.
    # Seen from +x (θ = 90°, φ = 0) the fin (0, 1, 3) in the yz plane faces the radar
    # square-on and the two xz-plane triangles are edge-on (no ray of the grid, shifted off
    # y = 0, touches them): the single bounce is the fin's flat-plate PO, 4π A²/λ² with
    # A = 0.05²/2 (Knott, Shaeffer & Tuley ch. 5), as for the fin alone.
    f = np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]])
    ds = solve_deg(trimesh.Trimesh(v, f, process=False), 77e9, [90.0], [0.0], orders=[1])
    fin = solve_deg(trimesh.Trimesh(v, f[[1]], process=False), 77e9, [90.0], [0.0], orders=[1])
    area = 0.05**2 / 2
    got = float(ds.sigma_m2.sel(rx="V", tx="V").squeeze())
    amplitude = math.sqrt(got / (4 * math.pi * area**2 / LAM**2))
    # Square-on, S ∝ the area of the tubes that hit: the legs lie on the fitted grid's borders
    # (exact), the hypotenuse (length L) cuts about √2·L/Δ cells, each wrong by at most its
    # area Δ²: |ΔA|/A <= √2 L Δ / A (rigorous staircase bound, 3.1 % at 10 rays/λ).
    spacing = ds.attrs["ray_spacing_m"]
    assert abs(amplitude - 1) <= math.sqrt(2) * (0.05 * math.sqrt(2)) * spacing / area
    # Same grid, same rays as the fin alone; only the float32 coordinates differ (the scene is
    # centred elsewhere): phase errors ~2k·4e-9 m ≈ 1e-5 rad per tube.
    assert got == pytest.approx(float(fin.sigma_m2.sel(rx="V", tx="V").squeeze()), rel=1e-4)


def test_dataset_layout_and_order_split():
    ds = solve_deg(trihedral_mesh((0.05,) * 3), [76e9, 77e9], [50.0, 60.0], [40.0])
    assert dict(ds.sizes) == {"freq": 2, "theta": 2, "phi": 1, "rx": 2, "tx": 2, "order": 4}
    assert list(ds.order.values) == ["1", "2", "3", "4+"]
    for name in ("S", "sigma_m2", "sigma_dbsm", "S_order", "sigma_order_m2", "n_rays"):
        assert "units" in ds[name].attrs
    for key in ("mitsuba_variant", "package_version", "git_commit", "rays_per_wavelength",
                "max_bounces"):
        assert key in ds.attrs
    # With all orders selected, S is the sum of the bounce-order split (linearity of the sum).
    assert np.allclose(ds.S.values, ds.S_order.sum("order").values, rtol=0, atol=1e-12)


def test_cli_rcs_json_record(capsys):
    out, _ = cli_ok(capsys, "rcs", "--target", "trihedral", "--leg", "0.1", "--freq", "77e9",
                    "--theta-deg", "54.7356", "--phi-deg", "45", "--json")
    recs = json.loads(out)
    assert len(recs) == 1
    rec = recs[0]
    assert set(rec) == {"freq_hz", "theta_deg", "phi_deg", "VV_dbsm", "HH_dbsm", "VH_dbsm",
                        "HV_dbsm", "VV_m2", "HH_m2", "VH_m2", "HV_m2", "method"}
    assert rec["method"] in ("rays", "beams")  # issue 21: every record says which engine ran
    expected = 4 * math.pi * 0.1**4 / (3 * LAM**2)
    # Boresight peak within the 0.15 dB the plates' single-bounce PO can add (see corners test).
    assert abs(10 * math.log10(rec["VV_m2"] / expected)) < 0.15
    assert abs(rec["VV_dbsm"] - 10 * math.log10(rec["VV_m2"])) < 1e-9


def test_cli_ranges_and_orders(capsys):
    out, _ = cli_ok(capsys, "rcs", "--leg", "0.05", "--freq", "76e9:77e9:0.5e9",
                    "--theta-deg", "50:60:5", "--phi-deg", "45", "--orders", "3", "--json")
    recs = json.loads(out)
    assert len(recs) == 3 * 3  # inclusive ranges: 3 frequencies × 3 θ × 1 φ
    assert sorted({round(r["theta_deg"], 9) for r in recs}) == [50.0, 55.0, 60.0]
    # --orders 3 keeps the triple bounce only; for a perfect trihedral that is S = s·I in GO
    # (reflection matrix -I): VV = HH to float rounding, no cross-pol.
    for r in recs:
        assert abs(r["VV_dbsm"] - r["HH_dbsm"]) < 1e-3
        assert r["VH_m2"] < 1e-6 * r["VV_m2"]
    # Without --orders the single bounce adds in: a different number (same ray grid).
    out_all, _ = cli_ok(capsys, "rcs", "--leg", "0.05", "--freq", "77e9", "--theta-deg", "55",
                        "--phi-deg", "45", "--json")
    triple = [r for r in recs if r["freq_hz"] == 77e9 and abs(r["theta_deg"] - 55) < 1e-9][0]
    assert abs(json.loads(out_all)[0]["VV_m2"] / triple["VV_m2"] - 1) > 1e-4


def test_cli_pattern_writes_dataset(tmp_path, capsys):
    out_file = tmp_path / "pattern.nc"
    cli_ok(capsys, "pattern", "--leg", "0.05", "--theta-deg", "40:60:10", "--phi-deg", "30:60:15",
           "--out", str(out_file))
    ds = read_netcdf(out_file)
    assert dict(ds.sizes)["theta"] == 3 and dict(ds.sizes)["phi"] == 3
    assert np.iscomplexobj(ds.S.values)
    assert np.allclose(np.abs(ds.S.values) ** 2, ds.sigma_m2.values)


@pytest.mark.parametrize("args, fragment", [
    (("--freq", "-1"), "--freq"),
    (("--freq", "abc"), "--freq"),
    (("--theta-deg", "0:90:0"), "--theta-deg"),
    (("--theta-deg", "190"), "--theta-deg"),
    (("--phi-deg", "10:5:1"), "--phi-deg"),
    (("--rays-per-wavelength", "0"), "--rays-per-wavelength"),
    (("--orders", "x"), "--orders"),
])
def test_cli_bad_values_exit_2_with_one_line(capsys, args, fragment):
    code, _, err = run_cli(capsys, "rcs", *args)
    assert code == 2
    assert fragment in err
    assert len(err.strip().splitlines()) == 1


def test_cli_user_mesh_errors(tmp_path, capsys):
    good = trihedral_mesh((0.1,) * 3).copy()
    good.apply_scale(1000.0)  # numbers in mm
    stl = tmp_path / "tri.stl"
    good.export(str(stl))
    out, _ = cli_ok(capsys, "rcs", "--mesh", str(stl), "--unit", "mm", "--json")
    assert json.loads(out)[0]["VV_dbsm"] > 14.0  # a 0.1 m trihedral at boresight
    # A 2 km object (numbers 2000 read as metres): refused, the unit must be wrong.
    huge = good.copy()
    huge.apply_scale(20.0)
    huge_stl = tmp_path / "huge.stl"
    huge.export(str(huge_stl))
    code, _, err = run_cli(capsys, "rcs", "--mesh", str(huge_stl), "--unit", "m")
    assert code == 2 and "--unit" in err
    # The mm numbers read as micrometres: a 0.1 mm object, refused as microscopic.
    code, _, err = run_cli(capsys, "rcs", "--mesh", str(stl), "--unit", "um")
    assert code == 2 and "--unit" in err
    empty = tmp_path / "empty.stl"
    empty.write_text("")
    code, _, err = run_cli(capsys, "rcs", "--mesh", str(empty), "--unit", "mm")
    assert code == 2 and "--mesh" in err
    missing = tmp_path / "nope.stl"
    code, _, err = run_cli(capsys, "rcs", "--mesh", str(missing), "--unit", "mm")
    assert code == 2 and "--mesh" in err
    # A non-manifold mesh (three triangles on one edge) is traced, not refused.
    v = np.array([[0, 0, 0], [0, 0, 50], [50, 0, 0], [0, 50, 0], [-50, 0, 0]], float)
    nm_mesh = trimesh.Trimesh(v, np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]]), process=False)
    nm = tmp_path / "nonmanifold.ply"
    nm_mesh.export(str(nm))
    out, _ = cli_ok(capsys, "rcs", "--mesh", str(nm), "--unit", "mm", "--json")
    assert len(json.loads(out)) == 1
    # Collinear vertices only: nothing can be traced, refused in one line.
    flat = trimesh.Trimesh(np.array([[0, 0, 0], [10, 0, 0], [20, 0, 0], [30, 0, 0]], float),
                           np.array([[0, 1, 2], [1, 2, 3]]), process=False)
    deg = tmp_path / "degenerate.ply"
    flat.export(str(deg))
    code, _, err = run_cli(capsys, "rcs", "--mesh", str(deg), "--unit", "mm")
    assert code == 2 and "--mesh" in err and len(err.strip().splitlines()) == 1


def test_cli_bench_quick_keys(capsys):
    out, _ = cli_ok(capsys, "bench", "--quick", "--json")
    rec = json.loads(out)
    for key in ("solver_hits_per_s", "raw_casts_per_s", "pattern_8281_s", "scaling"):
        assert key in rec
    assert rec["solver_hits_per_s"] > 0 and rec["raw_casts_per_s"] > 0
    assert {row["kind"] for row in rec["scaling"]} == {"leg", "directions"}
    # the reference trihedral (3 triangles) is a small scene: cast by the exhaustive test on
    # the CPU, whose own raw rate is then reported beside Embree's
    assert rec["solver_casts"] in ("exhaustive", "mitsuba")
    if rec["variant"].startswith("llvm"):
        assert rec["solver_casts"] == "exhaustive" and rec["raw_exhaustive_casts_per_s"] > 0


def test_request_too_big_for_memory_is_refused_before_allocating(capsys, monkeypatch):
    """`rcs --theta-deg 0:90:0.001 --phi-deg 0:90:0.001`: 90001² = 8.1e9 directions. The
    result alone (directions × frequencies × 4 orders × 2 × 2 complex128 = 256 B each) is
    1.9 TiB; the request is refused with the estimate before any grid exists.

    Deterministic (issue 19 §6): the available memory is injected (48 GiB, a fixed reading),
    not read twice from a machine whose free memory moves between the readings; "before any
    grid exists" is the traced peak, not wall-clock time: the 90001² float64 grid alone is
    65 GB, the inputs 2 × 0.72 MB, so a 64 MiB bound cannot pass if a grid was allocated.
    """
    import re
    import tracemalloc

    from rcs_solver import api
    from rcs_solver.api import available_memory_bytes, request_memory_bytes

    real = available_memory_bytes()  # the real reading: a positive number or "unknown"
    assert real is None or real > 0
    fixed_gib = 48.0
    monkeypatch.setattr(api, "available_memory_bytes", lambda: fixed_gib * 2**30)
    deg = np.linspace(0.0, 90.0, 90001)
    tracemalloc.start()
    try:
        with pytest.raises(InputError) as exc:
            solve_deg(trihedral_mesh((0.1,) * 3), 77e9, deg, deg)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2**20, f"{peak / 2**20:.1f} MiB traced before the refusal"
    assert exc.value.parameter == "--theta-deg/--phi-deg"
    numbers = [float(x) for x in re.findall(r"([0-9.]+(?:e[+-]?[0-9]+)?) GiB", str(exc.value))]
    assert len(numbers) == 2  # the estimate and the available memory
    bare_result_gib = 90001**2 * 256 / 2**30
    assert numbers[0] >= bare_result_gib * (1 - 1e-3)  # 3 significant digits printed
    assert numbers[1] == fixed_gib  # the injected reading, printed to 3 significant digits
    assert request_memory_bytes(90001**2, 1, 1 << 22) >= 90001**2 * 256
    code, _, err = run_cli(capsys, "rcs", "--theta-deg", "0:90:0.001", "--phi-deg",
                           "0:90:0.001")
    assert code == 2 and "GiB" in err and "48 GiB available" in err
    assert len(err.strip().splitlines()) == 1


def test_memory_check_against_a_given_budget():
    """The limit is MEMORY_FRACTION of what is available: a request just under it passes."""
    from rcs_solver.api import MEMORY_FRACTION, check_request_memory, request_memory_bytes

    need = request_memory_bytes(91 * 91, 3, 1 << 22)
    assert check_request_memory(91, 91, 3, 1 << 22, need / MEMORY_FRACTION * 1.01) == need
    with pytest.raises(InputError, match="GiB"):
        check_request_memory(91, 91, 3, 1 << 22, need / MEMORY_FRACTION * 0.99)

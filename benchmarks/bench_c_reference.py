"""The plain C PO-SBR baseline of issue 12 (benchmarks/c_reference/po_sbr.c): build, check, time.

Compiles ``po_sbr.c`` with ``gcc -std=c99 -O3 -march=native -fopenmp`` (no ``-ffast-math``: the
honest "plain C" baseline) into ``build/c_reference/po_sbr``, writes the meshes there and times
both of its radiation methods (``--method``) on the cases of issue 12: θ = 0..90° in 1° steps at
φ = 45°, 77 GHz, 10 rays/λ, 5 bounces, both transmit polarizations (the full scattering matrix:
two traces, one per transmit polarization), ``OMP_NUM_THREADS`` = the number of CPUs:

* ``exit-aperture`` (the C program's default, issue 12's baseline): PO-SBR-Python's algorithm,
  every ray radiates once from its exit aperture after its last bounce, no shadow tests;
* ``per-hit``: cornercal's physics, every hit that sees the radar radiates its footprint.

Cases: ``leg01`` the triangular trihedral l = 0.1 m (3 triangles); ``mesh5k`` the same surface
as 5,043 triangles (``rcs_solver.bench.subdivided_trihedral``); ``leg03`` l = 0.3 m (3 triangles).
Median of ``--repeats`` runs (``leg03``: ``--repeats-large``), the methods' runs interleaved.

Per case and method: ``seconds`` (the median trace wall the C program reports: rays, bounces,
shadow tests, PO sums; the mesh read and the BVH build excluded), ``process_s`` (median wall of
the whole process), ``build_s`` (BVH build), ``rays``, ``hits``, ``casts``, ``shadow_tests``,
``radiated``, and ``uptime`` / ``load_average`` (1, 5, 15 min) read just before and after.

Accuracy (``accuracy``), per method: at boresight of the l = 0.1 m trihedral, σ_VV against the
GO closed form 4π l⁴/(3λ²) and against "exact PO" (closed form + the three plates'
single-bounce PO integral by quadrature), the retro part alone (``--min-order 3``), and S_VV's
phase against cornercal's total S_VV; the 0.1 m square plate at normal incidence against
4π a⁴/λ²; and the whole cut against cornercal's own solver (max and rms Δσ in dB where
σ_VV > 1e-3 max σ_VV).

    .venv/bin/python benchmarks/bench_c_reference.py [--repeats 3] [--repeats-large 1]
        [--cases leg01,mesh5k,leg03] [--methods exit-aperture,per-hit] [--out FILE]
        [--no-accuracy]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "benchmarks" / "c_reference" / "po_sbr.c"
BUILD = ROOT / "build" / "c_reference"
CFLAGS = ("-std=c99", "-O3", "-march=native", "-fopenmp")
C0_M_PER_S = 299_792_458.0
FREQ_HZ = 77e9
RPW = 10.0
BOUNCES = 5
CUT = ("--cut", "0", "90", "1", "45")
BORESIGHT_THETA_DEG = math.degrees(math.acos(1.0 / math.sqrt(3.0)))
CASES = ("leg01", "mesh5k", "leg03")
LARGE_CASES = ("leg03",)
METHODS = ("exit-aperture", "per-hit")


def compile_reference(out: Path = BUILD / "po_sbr", flags=CFLAGS) -> Path:
    """gcc the C program; returns the executable's path."""
    out.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run(["gcc", *flags, str(SOURCE), "-o", str(out), "-lm"], check=True)
    return out


def trihedral_arrays(leg_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Triangular trihedral: plates in the xy, yz and zx planes, legs l along x, y, z."""
    v = np.array([[0, 0, 0], [leg_m, 0, 0], [0, leg_m, 0], [0, 0, leg_m]], dtype=float)
    return v, np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1]])


def plate_arrays(side_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Square plate side a in the xy plane, corner at the origin (two triangles)."""
    v = np.array([[0, 0, 0], [side_m, 0, 0], [side_m, side_m, 0], [0, side_m, 0]], dtype=float)
    return v, np.array([[0, 1, 2], [0, 2, 3]])


def write_mesh(path: Path, vertices, faces) -> Path:
    """The C program's text mesh: ``n_vertices n_faces``, vertices (m), faces (0-based)."""
    vertices, faces = np.asarray(vertices, float), np.asarray(faces, int)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"{len(vertices)} {len(faces)}"]
    lines += [f"{x:.17g} {y:.17g} {z:.17g}" for x, y, z in vertices]
    lines += [f"{a} {b} {c}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def run_reference(exe: Path, mesh: Path, directions, *, method: str = "exit-aperture",
                  pol: str = "both", min_order: int = 1, freq_hz: float = FREQ_HZ,
                  rpw: float = RPW, bounces: int = BOUNCES, threads: int | None = None):
    """Run the C program; returns (per-direction records, summary, process wall seconds).
    ``directions``: its direction arguments (``("--cut", ...)`` or ``("--dir", θ, φ)``);
    ``method``: ``"exit-aperture"`` (the C program's default) or ``"per-hit"``."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads or os.cpu_count() or 1))
    cmd = [str(exe), str(mesh), repr(freq_hz), repr(rpw), str(bounces), *map(str, directions),
           "--pol", pol, "--min-order", str(min_order), "--method", method]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
    wall = time.perf_counter() - t0
    rows = [json.loads(line) for line in out.splitlines() if line.strip()]
    return rows[:-1], rows[-1], wall


def s_complex(record: dict, channel: str) -> complex:
    re, im = record["S_m"][channel]
    return complex(re, im)


def single_bounce_po(leg_m: float, freq_hz: float, nodes: int = 1500) -> complex:
    """Exact PO S_VV of the three plates' first bounce at boresight (Gauss-Legendre on each
    triangle, Duffy map; phase reference at the origin, as the C program's S)."""
    k = 2 * math.pi * freq_hz / C0_M_PER_S
    r = np.full(3, 1 / math.sqrt(3))
    x, w = np.polynomial.legendre.leggauss(nodes)
    x, w = (x + 1) / 2, w / 2
    u, v = np.meshgrid(x, x, indexing="ij")
    ww = np.outer(w, w) * u
    verts, faces = trihedral_arrays(leg_m)
    total = 0j
    for f in faces:
        a, b, c = (verts[i] for i in f)
        two_area = np.linalg.norm(np.cross(b - a, c - a))
        ra, rb, rc = r @ a, r @ b, r @ c
        phase = ra + u * (1 - v) * (rb - ra) + u * v * (rc - ra)
        total += two_area * np.sum(ww * np.exp(2j * k * phase))
    pol = 2 / math.sqrt(3)  # P_VV = 2 |n·d|, n·d = -1/√3 on every plate
    return -1j * k / math.sqrt(4 * math.pi) * pol * total


def load() -> dict:
    """``uptime``'s line and its load averages (1, 5, 15 min)."""
    try:
        line = subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout
        line = line.strip()
    except (OSError, subprocess.CalledProcessError):
        line = ""
    return {"uptime": line, "load_average": [round(x, 2) for x in os.getloadavg()]}


def cornercal_s(leg_m: float, theta_rad, phi_rad: float) -> np.ndarray:
    """cornercal's total S on (θ, one φ), complex (theta, rx, tx), with the C program's grid
    density and bounces (its defaults too)."""
    from rcs_solver import variant

    variant.select_variant(None)
    from rcs_solver.api import build_scene, solve_arrays
    from rcs_solver.bench import _trihedral

    sol = solve_arrays(build_scene(_trihedral(leg_m)), FREQ_HZ, np.atleast_1d(theta_rad),
                       np.array([phi_rad]), rays_per_wavelength=RPW, max_bounces=BOUNCES)
    return np.asarray(sol.s_order).sum(axis=0)[0, :, 0]  # sum of the order buckets


def accuracy(exe: Path, methods=METHODS, with_cornercal: bool = True) -> dict:
    lam = C0_M_PER_S / FREQ_HZ
    leg, side = 0.1, 0.1
    tri = write_mesh(BUILD / "trihedral_l0.1.txt", *trihedral_arrays(leg))
    plate = write_mesh(BUILD / "plate_a0.1.txt", *plate_arrays(side))
    bore = ("--dir", BORESIGHT_THETA_DEG, 45)
    closed = 4 * math.pi * leg**4 / (3 * lam**2)
    exact = abs(1j * math.sqrt(closed) + single_bounce_po(leg, FREQ_HZ)) ** 2
    plate_closed = 4 * math.pi * side**4 / lam**2
    out = {"closed_form_trihedral_l0.1_m2": closed, "exact_po_trihedral_l0.1_m2": exact,
           "closed_form_plate_a0.1_m2": plate_closed}
    if with_cornercal:
        s_cc_bore = cornercal_s(leg, math.radians(BORESIGHT_THETA_DEG), math.radians(45))[0, 0, 0]
        out["cornercal_boresight_VV"] = {"sigma_m2": abs(s_cc_bore) ** 2,
                                         "rel_err_vs_closed_form": abs(s_cc_bore) ** 2 / closed - 1,
                                         "phase_deg": math.degrees(np.angle(s_cc_bore))}
        cut_rows = {m: run_reference(exe, tri, CUT, method=m)[0] for m in methods}
        theta = np.radians([r["theta_deg"] for r in cut_rows[methods[0]]])
        s_cc_cut = cornercal_s(leg, theta, math.radians(45))
    for m in methods:
        (tot,), _, _ = run_reference(exe, tri, bore, method=m)
        (retro,), _, _ = run_reference(exe, tri, bore, method=m, min_order=3)
        sig = tot["sigma_m2"]
        res = {"total_VV_m2": sig["VV"], "total_HH_m2": sig["HH"],
               "total_VV_rel_err_vs_closed_form": sig["VV"] / closed - 1,
               "total_VV_rel_err_vs_exact_po": sig["VV"] / exact - 1,
               "min_order3_VV_m2": retro["sigma_m2"]["VV"],
               "min_order3_VV_rel_err_vs_closed_form": retro["sigma_m2"]["VV"] / closed - 1,
               "HH_over_VV_minus_1": sig["HH"] / sig["VV"] - 1,
               "cross_over_co": max(sig["VH"], sig["HV"]) / sig["VV"],
               "S_VV_phase_deg": math.degrees(np.angle(s_complex(tot, "VV")))}
        if with_cornercal:
            res["S_VV_phase_minus_cornercal_deg"] = math.degrees(
                np.angle(s_complex(tot, "VV") / s_cc_bore))
        plate_rows, _, _ = run_reference(
            exe, plate, ("--dir", 0, 0, "--dir", 0, 30, "--dir", 0, 45), method=m, bounces=1)
        res["plate_a0.1_normal"] = {f"phi{r['phi_deg']:g}_VV_rel_err":
                                    r["sigma_m2"]["VV"] / plate_closed - 1 for r in plate_rows}
        if with_cornercal:
            res["cut_vs_cornercal"] = compare_cut(cut_rows[m], s_cc_cut)
        out[m] = res
    return out


def compare_cut(rows, s_cc: np.ndarray) -> dict:
    """A C run's θ 0..90° cut at φ = 45° against cornercal's total S on it (theta, rx, tx)."""
    theta = np.radians([r["theta_deg"] for r in rows])
    sig_cc = np.abs(s_cc) ** 2
    index = {"VV": (0, 0), "VH": (0, 1), "HV": (1, 0), "HH": (1, 1)}
    sig_c = {ch: np.array([r["sigma_m2"][ch] for r in rows]) for ch in index}
    mask = sig_c["VV"] > 1e-3 * sig_c["VV"].max()
    out = {"directions_compared": int(mask.sum())}
    for ch in ("VV", "HH"):
        ddb = 10 * np.log10(sig_c[ch][mask] / sig_cc[(slice(None), *index[ch])][mask])
        worst = int(np.argmax(np.abs(ddb)))
        out[ch] = {"max_abs_db": float(np.abs(ddb[worst])),
                   "theta_of_max_deg": float(np.degrees(theta[mask][worst])),
                   "rms_db": float(np.sqrt(np.mean(ddb**2))), "mean_db": float(ddb.mean())}
    peak = np.abs(s_cc).max()
    out["max_abs_S_diff_over_peak"] = float(max(
        np.abs(np.array([s_complex(r, ch) for r in rows]) - s_cc[:, i, j]).max() / peak
        for ch, (i, j) in index.items()))
    return out


def case_meshes(names) -> dict[str, Path]:
    paths = {}
    for name in names:
        if name == "leg01":
            paths[name] = write_mesh(BUILD / "trihedral_l0.1.txt", *trihedral_arrays(0.1))
        elif name == "leg03":
            paths[name] = write_mesh(BUILD / "trihedral_l0.3.txt", *trihedral_arrays(0.3))
        elif name == "mesh5k":
            from rcs_solver.bench import MESH5K_DIVISIONS, subdivided_trihedral

            m = subdivided_trihedral(0.1, MESH5K_DIVISIONS)
            paths[name] = write_mesh(BUILD / "trihedral_l0.1_5043.txt", m.vertices, m.faces)
        else:
            raise SystemExit(f"unknown case {name!r}: choose among {', '.join(CASES)}")
    return paths


def time_case(exe: Path, mesh: Path, repeats: int, methods=METHODS) -> dict:
    """Both methods on the cut, ``repeats`` runs each, interleaved (exit, per-hit, exit, ...);
    the load average read before and after each method's runs as a whole."""
    runs = {m: [] for m in methods}
    loads = {m: {"before": [], "after": []} for m in methods}
    for _ in range(repeats):
        for m in methods:
            loads[m]["before"].append(load())
            runs[m].append(run_reference(exe, mesh, CUT, method=m)[1:])
            loads[m]["after"].append(load())
    out = {}
    for m in methods:
        summary = runs[m][-1][0]
        out[m] = {"seconds": statistics.median(s["trace_s"] for s, _ in runs[m]),
                  "process_s": statistics.median(w for _, w in runs[m]),
                  "build_s": statistics.median(s["build_s"] for s, _ in runs[m]),
                  "trace_runs_s": [s["trace_s"] for s, _ in runs[m]],
                  "load_before_runs": loads[m]["before"], "load_after_runs": loads[m]["after"],
                  **{key: summary[key] for key in (
                      "method", "rays", "hits", "casts", "shadow_tests", "radiated",
                      "grid_cells", "triangles", "bvh_nodes", "threads")}}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs per case and method (median)")
    parser.add_argument("--repeats-large", type=int, default=1,
                        help=f"runs per method of the large case(s) {', '.join(LARGE_CASES)}")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated cases")
    parser.add_argument("--methods", default=",".join(METHODS), help="comma-separated methods")
    parser.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    parser.add_argument("--no-accuracy", action="store_true", help="timings only")
    args = parser.parse_args()
    methods = tuple(m for m in args.methods.split(",") if m)
    if not methods or set(methods) - set(METHODS):
        raise SystemExit(f"--methods: choose among {', '.join(METHODS)}")
    exe = compile_reference()
    gcc = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout.split("\n")[0]
    result = {"compiler": gcc, "cflags": " ".join(CFLAGS), "cpus": os.cpu_count(),
              "load_at_start": load()}
    names = [c for c in args.cases.split(",") if c]
    result["cases"] = {}  # timed first: no Dr.Jit (cornercal's solve) warm in this process yet
    for name, mesh in case_meshes(names).items():
        repeats = args.repeats_large if name in LARGE_CASES else args.repeats
        result["cases"][name] = {"repeats": repeats, **time_case(exe, mesh, repeats, methods)}
    result["load_after_timings"] = load()
    if not args.no_accuracy:
        result["accuracy"] = accuracy(exe, methods)
    text = json.dumps(result, indent=2, ensure_ascii=False)
    print(text)
    if args.out:
        args.out.write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())

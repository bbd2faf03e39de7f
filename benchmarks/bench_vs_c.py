"""cornercal against the plain C baseline, side by side in the same minutes (issue 12).

Usage:
    .venv/bin/python benchmarks/bench_vs_c.py [--rounds 5] [--cases leg01,mesh5k,leg03]
                                              [--out FILE]

The issue's three cases (VV, VH, HV, HH: the full scattering matrix; 10 rays/λ, 77 GHz,
θ = 0..90° step 1°, φ = 45°, 5 bounces, all orders): a triangular trihedral l = 0.1 m, the
same surface as a 5,043-triangle mesh, and l = 0.3 m. Per round and case, in this order: the C
program (`benchmarks/c_reference/po_sbr.c`, both transmit polarizations, exit-aperture PO =
the issue's baseline, then per-hit PO = cornercal's physics) as a subprocess, then one warm
in-process cornercal solve (`rcs_solver.api.solve_arrays` on a scene built once; compiled
kernels reused). Interleaving puts every implementation under the same load; the medians
and minima over the rounds and their ratios are reported with the machine's load average.
(On a shared VM whose core runs at two speeds, by phases of about a second that follow
neighbours' load, the minimum is the better estimate of each implementation's own cost.) The C times
are its trace time as it reports it (mesh read and BVH build excluded, as cornercal's scene
build is excluded).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_c_reference import CUT, case_meshes, compile_reference, load, run_reference  # noqa: E402

CASES = ("leg01", "mesh5k", "leg03")
#: The issue's plain-C figures (another, faster machine; one transmit polarization, then both).
ISSUE_C_S = {"leg01": (0.36, 0.49), "mesh5k": (1.58, 1.9), "leg03": (3.6, 4.3)}


def cornercal_case(name: str):
    """(scene, solve) for a case: the scene is built and the kernels compiled here."""
    from rcs_solver import variant

    variant.select_variant(None)
    from rcs_solver.api import build_scene, solve_arrays
    from rcs_solver.bench import MESH5K_DIVISIONS, REF_FREQ_HZ, _trihedral, subdivided_trihedral

    mesh = {"leg01": lambda: _trihedral(0.1), "leg03": lambda: _trihedral(0.3),
            "mesh5k": lambda: subdivided_trihedral(0.1, MESH5K_DIVISIONS)}[name]()
    scene = build_scene(mesh)
    theta = np.radians(np.arange(0.0, 90.5, 1.0))
    phi = np.radians([45.0])

    def solve() -> dict:
        stats: dict = {}
        t0 = time.perf_counter()
        solve_arrays(scene, REF_FREQ_HZ, theta, phi, stats=stats)
        return {"seconds": time.perf_counter() - t0, "rays": stats["rays"],
                "hits": stats["hits"]}

    solve()  # warm-up: compiles (or loads) the kernels
    return solve


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (median)")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated cases")
    parser.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    args = parser.parse_args()
    names = [c for c in args.cases.split(",") if c]
    for name in names:
        if name not in CASES:
            parser.error(f"--cases: unknown case {name!r} (allowed: {', '.join(CASES)})")
    if args.rounds < 1:
        parser.error(f"--rounds: must be >= 1, got {args.rounds}")
    exe = compile_reference()
    meshes = case_meshes(names)
    solvers = {name: cornercal_case(name) for name in names}
    runs = {name: {"c_exit_aperture": [], "c_per_hit": [], "cornercal": []} for name in names}
    counts = {name: {} for name in names}
    loads = [load()]
    for _ in range(args.rounds):
        for name in names:
            for key, method in (("c_exit_aperture", "exit-aperture"), ("c_per_hit", "per-hit")):
                _, summary, _ = run_reference(exe, meshes[name], CUT, method=method)
                runs[name][key].append(summary["trace_s"])
                counts[name][key] = {"rays": summary["rays"], "hits": summary["hits"]}
            result = solvers[name]()
            runs[name]["cornercal"].append(result["seconds"])
            counts[name]["cornercal"] = {"rays": result["rays"], "hits": result["hits"]}
        loads.append(load())
    record = {"rounds": args.rounds, "load": loads, "cases": {}}
    for name in names:
        med = {key: statistics.median(v) for key, v in runs[name].items()}
        low = {key: min(v) for key, v in runs[name].items()}
        record["cases"][name] = {
            "median_s": med, "min_s": low, "runs_s": runs[name], "counts": counts[name],
            "speedup_vs_c_exit_aperture": med["c_exit_aperture"] / med["cornercal"],
            "speedup_vs_c_per_hit": med["c_per_hit"] / med["cornercal"],
            "speedup_of_minima_vs_c_exit_aperture": low["c_exit_aperture"] / low["cornercal"],
            "speedup_of_minima_vs_c_per_hit": low["c_per_hit"] / low["cornercal"],
            "issue_c_s_one_pol_both_pol_other_machine": ISSUE_C_S[name]}
    text = json.dumps(record, indent=2)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()

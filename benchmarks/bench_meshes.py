"""Solver hits/s against the raw Embree cast rate on the same mesh, for meshes of 3 to 10⁵
triangles (issue 13: "the solver must stay fast on rough meshes").

For each mesh, in one process and one run: the solver's hit throughput (all orders, 10 rays/λ,
77 GHz, 5 bounces) on a 15 × 15 grid of directions near boresight (θ 44..65°, φ 35..55°), and
Mitsuba's raw `ray_intersect_preliminary` (coherent) and `ray_intersect` rates on the solver's
own primary rays. The ratio says how much of the slow-down on big meshes is the ray engine's.

    .venv/bin/python benchmarks/bench_meshes.py [--out meshes.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def meshes(leg_m: float = 0.1):
    from geometry.defects import Defects, defect_arrays
    from geometry.fast_mesh import plate_arrays
    from geometry.targets import Trihedral
    from rcs_solver.scene import MeshArrays

    tri = Trihedral((leg_m,) * 3)
    out = {"perfect trihedral (3 triangles)": MeshArrays(*plate_arrays(tri.plates()))}
    for n in (32, 100, 200):
        v, f, _ = defect_arrays(tri, Defects(), subdivisions=n)
        out[f"flat plates, defect grid {n}/leg ({len(f)} triangles)"] = MeshArrays(v, f)
    rough = Defects(roughness_rq_m=20e-6, corr_m=2e-3, seed=1)
    v, f, _ = defect_arrays(tri, rough)
    out[f"rough Rq 20 um, LC 2 mm ({len(f)} triangles)"] = MeshArrays(v, f)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    from rcs_solver import variant
    from rcs_solver.api import solve_arrays
    from rcs_solver.bench import raw_cast_rates
    from rcs_solver.scene import build_scene

    chosen = variant.select_variant(None)
    theta = np.radians(np.linspace(44.0, 65.0, 15))
    phi = np.radians(np.linspace(35.0, 55.0, 15))
    rows = []
    load0 = os.getloadavg()[0]
    for name, mesh in meshes().items():
        scene = build_scene(mesh)
        stats: dict = {}
        solve_arrays(scene, 77e9, theta, phi)  # compile / warm
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            solve_arrays(scene, 77e9, theta, phi, stats=stats)
            best = min(best, time.perf_counter() - t0)
        raw = raw_cast_rates(mesh, theta, phi, 77e9, 10.0, 1 << 22)
        row = {"mesh": name, "triangles": int(scene.n_faces), "hits": int(stats["hits"]),
               "solve_s": best, "solver_hits_per_s": stats["hits"] / best, **raw}
        row["hits_to_raw_ratio"] = row["solver_hits_per_s"] / raw["raw_casts_per_s"]
        rows.append(row)
        print(json.dumps(row), flush=True)
    result = {"variant": chosen, "cpus": len(os.sched_getaffinity(0)),
              "load_average": [load0, os.getloadavg()[0]], "rows": rows}
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(result, fh, indent=1)


if __name__ == "__main__":
    main()

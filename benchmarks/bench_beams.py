"""The exact beam engine beside the ray engine, in one run (issue 21).

The 8281-direction pattern (θ, φ 0:90:1) of the l = 0.1 m trihedral at 77 GHz, all orders,
5 bounces: the beam engine (:func:`rcs_solver.beams.solve_beams`, best of ``--rounds`` after a
warm-up) and the ray engine (:func:`rcs_solver.api.solve_arrays` at ``--rays-per-wavelength``,
``--ray-rounds`` timed solves after a small compile solve; at most 2, ~20 s each), wall and
process CPU seconds, the load average around them, and the agreement where σ ≥ peak − 10 dB
(|Δσ| dB: median, 95th percentile, max, VV and HH). Then how the beam engine's cost grows with
the bounce limit (the same pattern) and with the number of plates (a plate under a comb of
strips, 1000 directions).

    .venv/bin/python benchmarks/bench_beams.py [--out beams.json] [--threads N]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def _timed(fn, rounds: int):
    best_wall, best_cpu, result = np.inf, np.inf, None
    for _ in range(rounds):
        w, c = time.perf_counter(), time.process_time()
        result = fn()
        best_wall = min(best_wall, time.perf_counter() - w)
        best_cpu = min(best_cpu, time.process_time() - c)
    return result, best_wall, best_cpu


def _agreement(s_beams: np.ndarray, s_rays: np.ndarray) -> dict:
    """|Δσ| (dB) statistics per co-polar channel where σ_beams ≥ peak − 10 dB; S (..., 2, 2)."""
    out = {}
    for i, name in ((0, "VV"), (1, "HH")):
        sb = np.abs(s_beams[..., i, i].ravel()) ** 2
        sr = np.abs(s_rays[..., i, i].ravel()) ** 2
        sel = sb >= sb.max() / 10
        d = np.abs(10 * np.log10(sr[sel] / sb[sel]))
        out[name] = {"directions": int(sel.sum()), "median_db": float(np.median(d)),
                     "p95_db": float(np.percentile(d, 95)), "max_db": float(d.max())}
    return out


def comb_mesh(n_strips: int):
    """A 0.1 m square plate with ``n_strips`` 60 mm strips 10 mm above it (n + 1 plates)."""
    from rcs_solver.scene import MeshArrays

    verts = [(-0.05, -0.05, 0.0), (0.05, -0.05, 0.0), (0.05, 0.05, 0.0), (-0.05, 0.05, 0.0)]
    faces = [(0, 1, 2), (0, 2, 3)]
    width = 0.08 / max(1, 2 * n_strips)
    for x0 in np.linspace(-0.04, 0.04 - width, n_strips):
        i = len(verts)
        verts += [(x0, -0.03, 0.01), (x0 + width, -0.03, 0.01), (x0 + width, 0.03, 0.01),
                  (x0, 0.03, 0.01)]
        faces += [(i, i + 1, i + 2), (i, i + 2, i + 3)]
    return MeshArrays(np.array(verts), np.array(faces))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--leg", type=float, default=0.1)
    parser.add_argument("--freq", type=float, default=77e9)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--ray-rounds", type=int, default=1, choices=(0, 1, 2))
    parser.add_argument("--rays-per-wavelength", type=float, default=10.0)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()

    from geometry.fast_mesh import plate_arrays
    from geometry.targets import Trihedral
    from rcs_solver.beams import solve_beams
    from rcs_solver.scene import MeshArrays

    mesh = MeshArrays(*plate_arrays(Trihedral((args.leg,) * 3).plates()))
    grid = np.radians(np.arange(0.0, 91.0, 1.0))
    load0 = os.getloadavg()[0]
    solve_beams(mesh, args.freq, grid[:3], grid[:3], threads=args.threads)  # imports, warm
    beams, b_wall, b_cpu = _timed(
        lambda: solve_beams(mesh, args.freq, grid, grid, threads=args.threads), args.rounds)
    record = {
        "pattern": f"theta, phi 0:90:1 (8281 directions), trihedral l = {args.leg:g} m, "
                   f"{args.freq / 1e9:g} GHz",
        "cpus": os.cpu_count(), "threads": beams.attrs.get("threads", args.threads),
        "beams": {"wall_s": b_wall, "cpu_s": b_cpu, "rounds": args.rounds,
                  "pieces": beams.attrs["beam_pieces_total"]},
    }
    if args.ray_rounds:
        from rcs_solver.api import solve_arrays

        solve_arrays(mesh, args.freq, grid[:2], grid[:2],
                     rays_per_wavelength=args.rays_per_wavelength)  # compile
        rays, r_wall, r_cpu = _timed(
            lambda: solve_arrays(mesh, args.freq, grid, grid,
                                 rays_per_wavelength=args.rays_per_wavelength), args.ray_rounds)
        record["rays"] = {"wall_s": r_wall, "cpu_s": r_cpu, "rounds": args.ray_rounds,
                          "rays_per_wavelength": args.rays_per_wavelength}
        record["speedup_wall"] = r_wall / b_wall
        s_b = beams.s_order.sum(axis=0)[0]
        s_r = rays.s_order.sum(axis=0)[0]
        record["agreement_sigma_ge_peak_minus_10db"] = _agreement(s_b, s_r)
    record["by_max_bounces"] = {}
    for mb in (1, 2, 3, 5):
        _, wall, cpu = _timed(lambda mb=mb: solve_beams(mesh, args.freq, grid, grid,
                                                        max_bounces=mb, threads=args.threads), 1)
        record["by_max_bounces"][mb] = {"wall_s": wall, "cpu_s": cpu}
    record["by_plates"] = {}
    th = np.radians(np.linspace(0.0, 60.0, 25))
    ph = np.radians(np.linspace(0.0, 90.0, 40))
    for n in (1, 3, 7, 15):
        comb = comb_mesh(n)
        sol, wall, cpu = _timed(lambda c=comb: solve_beams(c, args.freq, th, ph,
                                                           threads=args.threads), 1)
        record["by_plates"][n + 1] = {"directions": len(th) * len(ph), "wall_s": wall,
                                      "cpu_s": cpu, "pieces": sol.attrs["beam_pieces_total"]}
    record["load_average_before_after"] = [load0, os.getloadavg()[0]]
    text = json.dumps(record, indent=2)
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()

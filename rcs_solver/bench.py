"""Solver benchmark: hit throughput beside the raw Mitsuba ray-cast rate, a full 2-D pattern, and
how the time grows with target size and with the number of directions.

Definitions (all wall-clock, after a warm-up call so that kernel compilation is excluded):

* ``solver_hits_per_s``: hit points processed per second by :func:`rcs_solver.api.solve`
  (each hit: the cast that found it, the shadow test, the PO footprint integral for every
  frequency, the accumulation), on the reference case: perfect triangular trihedral
  l = 0.1 m, 77 GHz, 10 rays/λ, θ, φ on a 10 × 10 grid over 5..85°.
* ``raw_casts_per_s``: ``scene.ray_intersect`` (full surface interaction) rays per second on
  the same primary rays (same grids, same scene, same process); ``raw_preliminary_casts_per_s``
  the same with ``ray_intersect_preliminary`` (what the solver calls on large scenes);
  ``raw_exhaustive_casts_per_s`` the same with the exhaustive test of a small scene on the CPU
  (:mod:`rcs_solver.casts`; None where the scene is not small), and ``solver_casts`` which of
  the two the solver used (``"exhaustive"`` or ``"mitsuba"``). ``hits_to_raw_ratio`` keeps
  its definition: solver hits/s over ``raw_casts_per_s``.
* ``pattern_8281_s``: θ and φ each 0..90° in 1° steps (8281 directions), l = 0.1 m, 77 GHz,
  10 rays/λ.
* ``pattern_8281_beams_s``: the same pattern by the exact beam engine
  (:func:`rcs_solver.beams.solve_beams`, the default ``--method auto`` of a flat-plate target),
  in the same run, after one small warm-up solve; ``pattern_beams``: its beam pieces, threads
  and the speed-up over the rays (``pattern_8281_s`` / ``pattern_8281_beams_s``).
* ``scaling``: one record per run, ``{"kind": "leg" | "directions", "leg_m", "n_directions",
  "rays", "hits", "seconds"}``: l from 0.05 to 0.4 m on a fixed 5 × 5 direction grid, and
  1 to 1024 directions at l = 0.1 m.

The cases of issue 12 (VV+HH and the cross-polar channels: the full scattering matrix; 10 rays/λ,
77 GHz, θ = 0..90° in 1° steps at φ = 45°, 5 bounces, all orders), median of
:data:`REPEATS` runs:

* ``cli_help_s``, ``cli_single_s``, ``cli_cut91_s``: whole commands in fresh subprocesses
  (``cornercal --help``; ``cornercal rcs --json --method rays`` at boresight, l = 0.1 m; the
  same with ``--theta-deg 0:90:1``): start-up, imports, the first solve of a process, the JSON
  (pinned to the rays, the engine these figures have always timed; ``auto`` now picks the
  beams for this target);
* ``inprocess_cut91_s``: the 91-direction cut of the l = 0.1 m trihedral (3 triangles) by
  :func:`rcs_solver.api.solve_arrays` in this process, warm; ``mesh5k_cut91_s``: the same
  trihedral as a 5,043-triangle binary STL (each plate cut into 41² triangles) read with
  :func:`geometry.io.read_model`; ``leg03_cut91_s``: l = 0.3 m; ``cut91_beams_s``: the
  l = 0.1 m cut by :func:`rcs_solver.beams.solve_beams`, warm, median of the same repeats;
* ``profile_split``: where the l = 0.1 m cut spends its time. ``stages_s``: seconds per stage
  (:data:`rcs_solver.tracer.PROFILE_STAGES` plus the host's planning and finishing), each stage
  evaluated on its own, so the parts add up to more than a normal (fused) solve; and the
  fused solve whole (``fused_s``), without the PO radiation and accumulation, without the
  shadow tests, and with the primary casts and the first bounce only (no radiation) — the
  differences are what each part costs inside the fused kernels; ``fused_kernels``: the
  seconds of a normal solve's compiled kernels, compactions and prefix sums from Dr.Jit's
  kernel history (:func:`fused_kernel_split`), the split that matches a normal solve;
* ``load_average``: the machine's 1-minute load average before and after (other processes
  share the CPUs: compare figures only within one run).
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rcs_solver import variant as variant_mod
from rcs_solver.api import C0_M_PER_S, solve, solve_arrays
from rcs_solver.grid import batch_directions, batches, plan_directions
from rcs_solver.scene import MeshArrays, build_scene

REF_LEG_M = 0.1
REF_FREQ_HZ = 77e9
#: Runs per timed case of issue 12 (the median is reported).
REPEATS = 3
#: Triangles per plate edge of the 5,043-triangle trihedral (3 plates × 41² triangles).
MESH5K_DIVISIONS = 41


def _trihedral(leg_m: float):
    from geometry.fast_mesh import plate_arrays
    from geometry.targets import Trihedral

    return MeshArrays(*plate_arrays(Trihedral((leg_m,) * 3).plates()))


def subdivided_trihedral(leg_m: float, divisions: int):
    """The triangular trihedral with each plate cut into ``divisions²`` congruent triangles
    (vertices on the barycentric grid of the plate): the same surface as a fine mesh."""
    from geometry.targets import Trihedral

    vertices, faces = [], []
    for plate in Trihedral((leg_m,) * 3).plates():
        a, b, c = (np.asarray(p, float) for p in plate.vertices_m)
        base = len(vertices)
        index = {}
        for i in range(divisions + 1):
            for j in range(divisions + 1 - i):
                index[i, j] = len(vertices) - base
                vertices.append(a + (b - a) * i / divisions + (c - a) * j / divisions)
        for i in range(divisions):
            for j in range(divisions - i):
                faces.append((index[i, j], index[i + 1, j], index[i, j + 1]))
                if i + j + 1 < divisions:
                    faces.append((index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]))
        faces[-(divisions * divisions):] = [tuple(base + v for v in f)
                                            for f in faces[-(divisions * divisions):]]
    return MeshArrays(np.array(vertices), np.array(faces, dtype=np.int64))


def _median_seconds(run, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def cli_command() -> list[str]:
    """The ``cornercal`` console script beside this Python, else ``python -m reports.cli``."""
    script = Path(sys.executable).with_name("cornercal")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "reports.cli"]


def cli_seconds(args: list[str], repeats: int = REPEATS) -> float:
    """Median wall time of a whole ``cornercal`` command in a fresh subprocess."""
    cmd = cli_command() + list(args)

    def run():
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       timeout=600)

    return _median_seconds(run, repeats)


def cut91_seconds(mesh, repeats: int = REPEATS, quick: bool = False) -> dict:
    """Warm in-process time of the issue's 91-direction cut (θ 0..90° step 1°, φ 45°)."""
    theta = np.radians(np.linspace(0.0, 90.0, 7 if quick else 91))
    phi = np.radians([45.0])
    scene = build_scene(mesh)
    stats: dict = {}
    solve_arrays(scene, REF_FREQ_HZ, theta, phi, stats=stats)  # warm-up (compilation)
    seconds = _median_seconds(lambda: solve_arrays(scene, REF_FREQ_HZ, theta, phi), repeats)
    return {"seconds": seconds, "n_faces": scene.n_faces, "rays": stats["rays"],
            "hits": stats["hits"]}


def cut91_beams_seconds(mesh, repeats: int = REPEATS, quick: bool = False) -> dict:
    """Warm in-process time of the 91-direction cut by the beam engine (no compilation: the
    warm-up call only pays for first-use imports and allocations)."""
    from rcs_solver.beams import solve_beams

    theta = np.radians(np.linspace(0.0, 90.0, 7 if quick else 91))
    phi = np.radians([45.0])
    stats: dict = {}
    solve_beams(mesh, REF_FREQ_HZ, theta, phi, stats=stats)  # warm-up
    seconds = _median_seconds(lambda: solve_beams(mesh, REF_FREQ_HZ, theta, phi), repeats)
    return {"seconds": seconds, "pieces": stats["pieces"]}


def timed_beams(mesh, theta_rad, phi_rad, freq_hz=REF_FREQ_HZ) -> dict:
    """One timed :func:`rcs_solver.beams.solve_beams` call; its counters and seconds."""
    from rcs_solver.beams import solve_beams

    stats: dict = {}
    t0 = time.perf_counter()
    solve_beams(mesh, freq_hz, theta_rad, phi_rad, stats=stats)
    stats["seconds"] = time.perf_counter() - t0
    return stats


def profile_split(mesh, quick: bool = False) -> dict:
    """Seconds per stage of the 91-direction cut, each stage evaluated on its own."""
    theta = np.radians(np.linspace(0.0, 90.0, 7 if quick else 91))
    phi = np.radians([45.0])
    scene = build_scene(mesh)
    solve_arrays(scene, REF_FREQ_HZ, theta, phi, timings={})  # warm-up (compilation)
    timings: dict = {}
    solve_arrays(scene, REF_FREQ_HZ, theta, phi, timings=timings)
    total = sum(timings.values())
    variants = {"fused_s": {}, "fused_without_radiation_s": {"skip": ("radiation",)},
                "fused_without_shadow_tests_s": {"skip": ("shadow_tests",)},
                "fused_first_bounce_only_s": {"max_bounces": 1, "skip": ("radiation",)}}
    for kwargs in variants.values():
        solve_arrays(scene, REF_FREQ_HZ, theta, phi, **kwargs)  # compile
    times: dict = {name: [] for name in variants}
    for _ in range(REPEATS):  # interleaved, so that a change of load hits every variant
        for name, kwargs in variants.items():
            t0 = time.perf_counter()
            solve_arrays(scene, REF_FREQ_HZ, theta, phi, **kwargs)
            times[name].append(time.perf_counter() - t0)
    ablation = {name: statistics.median(v) for name, v in times.items()}
    return {"stages_s": timings, "shares": {k: v / total for k, v in timings.items()},
            "sum_of_stages_s": total, **ablation,
            "fused_kernels": fused_kernel_split(scene, theta, phi)}


def fused_kernel_split(scene, theta, phi) -> dict:
    """Where a normal (fused) solve spends its time, from Dr.Jit's kernel history.

    Seconds of the compiled kernels (``jit_s``: primary casts, then one kernel per bounce with
    its hit geometry, next cast, shadow test and PO radiation; ``jit_kernels``: size and
    seconds of each), of the stream compactions (``compress_s``), prefix sums
    (``prefix_sum_s``) and buffer clears (``memset_s``), beside the solve's wall time.
    """
    import drjit as dr

    dr.kernel_history()  # drop earlier entries
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        t0 = time.perf_counter()
        solve_arrays(scene, REF_FREQ_HZ, theta, phi)
        wall = time.perf_counter() - t0
        history = dr.kernel_history()
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    groups = {"JIT": "jit_s", "Compress": "compress_s", "BlockPrefixReduce": "prefix_sum_s",
              "Memset": "memset_s"}
    out = {name: 0.0 for name in groups.values()} | {"other_s": 0.0}
    kernels = []
    for entry in history:
        kind = str(entry.get("type", "")).rsplit(".", 1)[-1]
        seconds = float(entry.get("execution_time", 0.0)) * 1e-3  # Dr.Jit reports ms
        out[groups.get(kind, "other_s")] += seconds
        if kind == "JIT":
            kernels.append({"size": int(entry.get("size", 0)), "seconds": seconds})
    return out | {"jit_kernels": kernels, "wall_s": wall}


def _grid(n: int, lo_deg: float = 5.0, hi_deg: float = 85.0) -> np.ndarray:
    return np.radians(np.linspace(lo_deg, hi_deg, n))


def raw_cast_rates(mesh, theta_rad, phi_rad, freq_hz: float, rays_per_wavelength: float,
                   max_rays_per_batch: int, repeats: int = 3) -> dict:
    """Rays/s of ``ray_intersect`` and ``ray_intersect_preliminary`` on the solver's primary
    rays (the same grids the solver launches), best of ``repeats``."""
    import drjit as dr
    import mitsuba as mi

    from rcs_solver.grid import column_direction, column_index, launch_rays

    target = build_scene(mesh)
    th, ph = np.meshgrid(theta_rad, phi_rad, indexing="ij")
    spacing = C0_M_PER_S / freq_hz / rays_per_wavelength
    plan = plan_directions(th.ravel(), ph.ravel(), target.projection_points_m, spacing)
    launch = dr.opaque(mi.Float, 1.05 * target.radius_m + 10 * target.offset_m)
    rays = []
    for batch in batches(plan, max_rays_per_batch):
        dirs = batch_directions(plan, batch)
        col = column_index(batch, dirs)
        origin = launch_rays(dr.arange(mi.UInt32, batch.n_rays), col, dirs, launch)
        d = -dr.gather(mi.Vector3f, dirs.r_hat, column_direction(col, dirs))
        dr.eval(origin, d)
        rays.append(mi.Ray3f(origin, d))
    total = plan.total_rays
    out = {}
    names = ("full", "preliminary") + (("exhaustive",) if target.triangles is not None else ())
    for name in names:
        best = math.inf
        for _ in range(repeats + 1):  # the first pass compiles
            t0 = time.perf_counter()
            for ray in rays:
                if name == "full":
                    si = target.scene.ray_intersect(ray)
                    dr.eval(si.t, si.p, si.n)
                elif name == "exhaustive":
                    dr.eval(*target.triangles.closest(ray.o, ray.d))
                else:
                    pi = target.scene.ray_intersect_preliminary(ray, coherent=True)
                    dr.eval(pi.t, pi.prim_index)
            dr.sync_thread()
            best = min(best, time.perf_counter() - t0)
        out[name] = total / best
    return {"rays": total, "raw_casts_per_s": out["full"],
            "raw_preliminary_casts_per_s": out["preliminary"],
            "raw_exhaustive_casts_per_s": out.get("exhaustive")}


def timed_solve(mesh, theta_rad, phi_rad, freq_hz=REF_FREQ_HZ, rays_per_wavelength=10.0,
                **kwargs) -> dict:
    """One timed :func:`solve` call; returns its counters (rays, casts, hits, seconds)."""
    stats: dict = {}
    t0 = time.perf_counter()
    solve(mesh, freq_hz, theta_rad, phi_rad, rays_per_wavelength=rays_per_wavelength,
          stats=stats, **kwargs)
    stats["seconds"] = time.perf_counter() - t0
    return stats


def run_benchmark(quick: bool = False, variant: str | None = None,
                  with_pattern: bool = True) -> dict:
    """The benchmark record. ``quick`` shrinks every case (for smoke tests, not for figures)."""
    # Whole commands first, before this process has solved anything: a parent that holds a
    # warm Dr.Jit (its allocation cache, its worker threads) made the child's 91-direction cut
    # 0.15 s slower (0.82 s against 0.67 s, idle), which is not what a user's shell sees.
    cli = cli_figures(quick)
    chosen = variant_mod.select_variant(variant)
    from rcs_solver.api import DEFAULT_MAX_RAYS_CUDA, DEFAULT_MAX_RAYS_LLVM

    max_rays = DEFAULT_MAX_RAYS_CUDA if variant_mod.is_cuda(chosen) else DEFAULT_MAX_RAYS_LLVM
    leg = 0.03 if quick else REF_LEG_M
    n_ref = 3 if quick else 10
    mesh = _trihedral(leg)
    theta, phi = _grid(n_ref), _grid(n_ref)

    timed_solve(mesh, theta[:2], phi[:2])  # warm-up: compile every kernel once
    ref = min((timed_solve(mesh, theta, phi) for _ in range(2)), key=lambda s: s["seconds"])
    raw = raw_cast_rates(mesh, theta, phi, REF_FREQ_HZ, 10.0, max_rays)

    record = {
        "variant": chosen,
        "threads": variant_mod.usable_cpu_count(),
        "solver_hits_per_s": ref["hits"] / ref["seconds"],
        "raw_casts_per_s": raw["raw_casts_per_s"],
        "raw_preliminary_casts_per_s": raw["raw_preliminary_casts_per_s"],
        "hits_to_raw_ratio": ref["hits"] / ref["seconds"] / raw["raw_casts_per_s"],
        "raw_exhaustive_casts_per_s": raw["raw_exhaustive_casts_per_s"],
        "solver_casts": "exhaustive" if ref["exhaustive_casts"] else "mitsuba",
        "reference_case": {"leg_m": leg, "freq_hz": REF_FREQ_HZ, "rays_per_wavelength": 10.0,
                           "n_directions": n_ref * n_ref, "rays": ref["rays"],
                           "casts": ref["casts"], "shadow_tests": ref["shadow_tests"],
                           "hits": ref["hits"], "seconds": ref["seconds"]},
    }
    if with_pattern:
        n_pat = 7 if quick else 91
        deg = np.radians(np.linspace(0.0, 90.0, n_pat))
        pat = timed_solve(_trihedral(leg), deg, deg)
        record["pattern_8281_s"] = None if quick else pat["seconds"]
        if quick:
            record["pattern_quick_s"] = pat["seconds"]
        record["pattern"] = {"n_directions": n_pat * n_pat, "rays": pat["rays"],
                             "hits": pat["hits"], "seconds": pat["seconds"],
                             "hits_per_s": pat["hits"] / pat["seconds"]}
        timed_beams(_trihedral(leg), deg[:2], deg[:2])  # warm-up (first-use imports)
        beams = timed_beams(_trihedral(leg), deg, deg)
        record["pattern_8281_beams_s"] = None if quick else beams["seconds"]
        if quick:
            record["pattern_quick_beams_s"] = beams["seconds"]
        record["pattern_beams"] = {"n_directions": n_pat * n_pat, "pieces": beams["pieces"],
                                   "threads": beams["threads"], "seconds": beams["seconds"],
                                   "speedup_vs_rays": pat["seconds"] / beams["seconds"]}
    scaling = []
    legs = (0.02, 0.04) if quick else (0.05, 0.1, 0.2, 0.4)
    grid5 = _grid(5)
    for leg_m in legs:
        s = timed_solve(_trihedral(leg_m), grid5, grid5)
        scaling.append({"kind": "leg", "leg_m": leg_m, "n_directions": 25, "rays": s["rays"],
                        "hits": s["hits"], "seconds": s["seconds"]})
    counts = (1, 4) if quick else (1, 16, 64, 256, 1024)
    for n in counts:
        side = int(round(math.sqrt(n)))
        g = _grid(side)
        s = timed_solve(mesh, g, g)
        scaling.append({"kind": "directions", "leg_m": leg, "n_directions": side * side,
                        "rays": s["rays"], "hits": s["hits"], "seconds": s["seconds"]})
    record["scaling"] = scaling
    record.update(issue12_figures(cli, quick=quick))
    return record


def cli_figures(quick: bool = False) -> dict:
    """``cli_help_s``, ``cli_single_s``, ``cli_cut91_s``: whole commands in fresh subprocesses
    (median of :data:`REPEATS`), and the load average before them."""
    repeats = 1 if quick else REPEATS
    leg = 0.03 if quick else REF_LEG_M
    load_before = os.getloadavg()[0]
    return {
        "load_before": load_before,
        "cli_help_s": cli_seconds(["--help"], repeats),
        "cli_single_s": cli_seconds(["rcs", "--json", "--method", "rays", "--leg", str(leg)],
                                    repeats),
        "cli_cut91_s": cli_seconds(["rcs", "--json", "--method", "rays", "--leg", str(leg),
                                    "--theta-deg", "0:90:15" if quick else "0:90:1",
                                    "--phi-deg", "45"], repeats),
    }


def issue12_figures(cli: dict, quick: bool = False) -> dict:
    """The whole-command and in-process figures of issue 12 (see the module docstring);
    ``cli``: :func:`cli_figures`, measured before the process solved anything."""
    from geometry.io import read_model, write_mesh

    cli = dict(cli)
    load_before = cli.pop("load_before")
    repeats = 1 if quick else REPEATS
    leg = 0.03 if quick else REF_LEG_M
    out = dict(cli)
    ref = cut91_seconds(_trihedral(leg), repeats, quick)
    out["inprocess_cut91_s"] = ref["seconds"]
    out["cut91_beams_s"] = cut91_beams_seconds(_trihedral(leg), repeats, quick)["seconds"]
    with tempfile.TemporaryDirectory(prefix="cornercal-bench-") as tmp:
        import trimesh

        fine = subdivided_trihedral(leg, 5 if quick else MESH5K_DIVISIONS)
        stl = Path(tmp) / "trihedral_5k.stl"
        write_mesh(trimesh.Trimesh(fine.vertices, fine.faces, process=False), stl)
        mesh5k = cut91_seconds(read_model(stl, "m"), repeats, quick)
    out["mesh5k_cut91_s"] = mesh5k["seconds"]
    out["mesh5k_n_faces"] = mesh5k["n_faces"]
    out["leg03_cut91_s"] = cut91_seconds(_trihedral(0.05 if quick else 0.3), repeats,
                                         quick)["seconds"]
    out["cut91_rays"] = ref["rays"]
    out["cut91_hits"] = ref["hits"]
    out["profile_split"] = profile_split(_trihedral(leg), quick)
    out["load_average"] = {"before": load_before, "after": os.getloadavg()[0],
                           "cpus": variant_mod.usable_cpu_count()}
    return out

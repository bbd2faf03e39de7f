"""Campaign engines benchmark (issue 10): one campaign in-process, --workers N, and a scheduler.

    .venv/bin/python benchmarks/bench_campaigns.py --realizations 10000 --out bench.json

Runs ``cornercal montecarlo`` (the issue-4 reference case: l = 0.1 m, independent dihedral
errors σ_δ = 0.2°, 77 GHz, 10 rays/λ, all orders, seed 1, chunks of 512) three times in a row
on this machine, each into its own Zarr store, and times each whole command (start-up and
cluster start included): in this process; with ``--workers N``; and through a ``dask
scheduler`` with N ``dask worker`` processes (one thread each, ``CORNERCAL_DRJIT_THREADS`` =
CPUs // N) started here on 127.0.0.1 beforehand (their start is not timed). Then it compares
the three stores (largest relative difference of every loss factor) and records the load
average before and after every run. ``--tolerance`` adds ``cornercal tolerance --leg 0.1
--families dihedral,dihedral_common,leg,orientation`` (the table of spreads)
in-process and with ``--workers N``. ``--method rays|beams|auto`` (default auto: the exact
beam engine for these flat-plate campaigns, issue 21) is passed to both commands; run it once
with ``--method rays`` and once without to compare the engines.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

BIN = Path(sys.executable).parent


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def timed(cmd: list, env=None) -> dict:
    before = load()
    t0 = time.perf_counter()
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"{cmd[:2]} failed: {res.stderr.strip().splitlines()[-1:]}")
    return {"wall_s": round(wall, 2), "load_before": before, "load_after": load(),
            "stdout": res.stdout}


def start_cluster(folder: Path, n: int, threads: int):
    env = {**os.environ, "CORNERCAL_DRJIT_THREADS": str(threads)}
    sched_file = folder / "scheduler.json"
    log = open(folder / "dask.log", "wb")  # noqa: SIM115 - closed by stop()
    procs = [subprocess.Popen([BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", sched_file],
                              stdout=log, stderr=log, env=env)]
    t_end = time.monotonic() + 60
    while not sched_file.exists():
        if time.monotonic() > t_end:
            raise TimeoutError("no scheduler file")
        time.sleep(0.1)
    for _ in range(n):
        procs.append(subprocess.Popen([BIN / "dask", "worker", "--scheduler-file", sched_file,
                                       "--nthreads", "1", "--no-dashboard", "--host",
                                       "127.0.0.1"], stdout=log, stderr=log, env=env))
    from distributed import Client

    with Client(scheduler_file=str(sched_file), timeout="60s") as c:
        c.wait_for_workers(n, timeout=120)

    def stop():
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
        log.close()

    return sched_file, stop


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--realizations", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tolerance", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--method", choices=("rays", "beams", "auto"), default="auto")
    args = ap.parse_args()
    from rcs_solver.variant import usable_cpu_count
    from validation.montecarlo import store

    n = args.workers
    threads = max(1, usable_cpu_count() // n)
    tmp = Path(tempfile.mkdtemp(prefix="bench_campaigns."))
    mc = [BIN / "cornercal", "montecarlo", "--realizations", str(args.realizations), "--leg",
          "0.1", "--sigma-dihedral-deg", "0.2", "--seed", "1", "--json", "--no-progress",
          "--method", args.method]
    record: dict = {"realizations": args.realizations, "workers": n, "method": args.method,
                    "threads_per_worker": threads, "usable_cpus": usable_cpu_count()}
    try:
        runs = {}
        runs["in_process"] = timed([*mc, "--out", tmp / "a.zarr"])
        runs[f"workers_{n}"] = timed([*mc, "--out", tmp / "b.zarr", "--workers", str(n)])
        sched, stop = start_cluster(tmp, n, threads)
        try:
            runs[f"scheduler_{n}_workers"] = timed([*mc, "--out", tmp / "c.zarr",
                                                    "--scheduler", sched])
        finally:
            stop()
        for r in runs.values():
            r.pop("stdout")
        base = runs["in_process"]["wall_s"]
        for r in runs.values():
            r["speedup"] = round(base / r["wall_s"], 3)
        a = store.load(tmp / "a.zarr")
        diffs = {}
        for other in ("b.zarr", "c.zarr"):
            b = store.load(tmp / other)
            diffs[other] = max(float(np.max(np.abs(b[f].values / a[f].values - 1)))
                               for f in a.attrs["loss_factors"].split(","))
        record.update(montecarlo=runs, max_rel_diff_vs_in_process=diffs,
                      elapsed_s_in_stores={k: float(store.load(tmp / k).attrs["elapsed_s"])
                                           for k in ("a.zarr", "b.zarr", "c.zarr")})
        if args.tolerance:
            tol = [BIN / "cornercal", "tolerance", "--leg", "0.1", "--band", "76-77",
                   "--loss-budget-db", "1", "--confidence", "0.99", "--json", "--no-progress",
                   "--families", "dihedral,dihedral_common,leg,orientation",  # spreads
                   "--method", args.method]
            t = {"in_process": timed(tol), f"workers_{n}": timed([*tol, "--workers", str(n)])}
            recs = {k: json.loads(v.pop("stdout"))[0] for k, v in t.items()}
            keys = ("sigma_dihedral_deg", "sigma_dihedral_common_deg", "sigma_leg_mm",
                    "sigma_orientation_deg")
            t["table"] = {k: [recs["in_process"][key], recs[f"workers_{n}"][key]]
                          for k, key in zip(keys, keys, strict=True)}
            t[f"workers_{n}"]["speedup"] = round(t["in_process"]["wall_s"]
                                                 / t[f"workers_{n}"]["wall_s"], 3)
            record["tolerance"] = t
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    text = json.dumps(record, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()

"""The campaign engine's scaling on this machine, measured the honest way (issue 21 item 5).

    .venv/bin/python benchmarks/bench_dask_scaling.py --out scaling.json

One run, on one machine, in this order:

1. **The machine's own two-process figure.** A fixed pure-Python loop (no numpy, no I/O) alone,
   then two copies of it at once in two processes: ``machine = 2 × T_alone / T_both``. On a VM
   whose vCPUs share cores this is well under 2 (about 1.5 on this project's VM).
2. **The engine.** A real ``dask scheduler`` (127.0.0.1) and ``dask worker --nthreads 1``
   processes with ``CORNERCAL_DRJIT_THREADS=1``: the same Monte Carlo campaign (l = 0.1 m,
   independent σ_δ = 0.2°, 77 GHz, seed 1, ``--method`` rays by default, chunks of
   ``--chunk-size``) on one worker, then on two (a second worker joins the same scheduler).
   Each configuration first runs a short warm-up campaign (each worker builds its scene and
   compiles its kernels once), then the timed one, into a fresh Zarr store, through
   :func:`validation.montecarlo.campaign.run_campaign` (the client is connected beforehand: the
   time is the campaign's, not Python's start-up). ``engine = T_1 / T_2``.
3. **The measure:** ``engine / machine`` (goal ≥ 0.90), beside the machine figure measured again
   after the campaigns (its drift is the run's noise).
4. **Overhead per task**, two ways: Dask's task stream (``distributed.get_task_stream``) gives
   every chunk's compute interval on its worker, so ``(W × T − Σ compute) / n_tasks`` is what a
   task costs beyond its computation (scheduling, transfer, the client's store writes, idle
   ends); and 200 no-op tasks give the bare round trip.

The stores of the two runs must hold the same losses (float round-off): checked and recorded.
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
LOOP = "s = 0\nfor i in range({n}):\n    s += i * i % 7\n"


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def machine_figure(n_iter: int) -> dict:
    """``2 × T_alone / T_both`` of a pure-Python loop of ``n_iter`` steps (own processes)."""
    cmd = [sys.executable, "-c", LOOP.format(n=n_iter)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    alone = time.perf_counter() - t0
    t0 = time.perf_counter()
    procs = [subprocess.Popen(cmd) for _ in range(2)]
    for p in procs:
        if p.wait() != 0:
            raise RuntimeError("the loop failed")
    both = time.perf_counter() - t0
    return {"alone_s": round(alone, 3), "both_s": round(both, 3),
            "speedup": round(2 * alone / both, 3)}


class Cluster:
    """A ``dask scheduler`` and single-threaded ``dask worker`` processes on 127.0.0.1."""

    def __init__(self, folder: Path):
        self.env = {**os.environ, "CORNERCAL_DRJIT_THREADS": "1"}
        self.file = folder / "scheduler.json"
        self.log = open(folder / "dask.log", "wb")  # noqa: SIM115 - closed by stop()
        self.procs = [subprocess.Popen(
            [BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", self.file], stdout=self.log, stderr=self.log, env=self.env)]
        t_end = time.monotonic() + 60  # a hang guard: the loop ends when the file appears
        while not self.file.exists():
            if time.monotonic() > t_end:
                raise TimeoutError("no scheduler file within 60 s")
            time.sleep(0.1)
        self.workers = 0

    def add_worker(self, client) -> None:
        self.procs.append(subprocess.Popen(
            [BIN / "dask", "worker", "--scheduler-file", self.file, "--nthreads", "1",
             "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1"],
            stdout=self.log, stderr=self.log, env=self.env))
        self.workers += 1
        client.wait_for_workers(self.workers, timeout=120)

    def stop(self) -> None:
        for p in reversed(self.procs):
            p.terminate()
        for p in self.procs:
            p.wait(timeout=30)
        self.log.close()


def campaign(eng, config, out: Path) -> dict:
    """Run ``config`` into ``out`` on ``eng``; wall seconds and the task stream's compute."""
    from distributed import get_task_stream

    from validation.compute import active
    from validation.montecarlo.campaign import run_campaign

    with active(eng), get_task_stream(client=eng.client) as ts:
        t0 = time.perf_counter()
        run_campaign(config, out, engine=eng)
        wall = time.perf_counter() - t0
    compute = [sum(s["stop"] - s["start"] for s in t["startstops"] if s["action"] == "compute")
               for t in ts.data if str(t["key"]).startswith("cornercal-chunk")]
    return {"wall_s": wall, "tasks": len(compute), "compute_s": float(sum(compute))}


def noop_round_trip(client, n: int = 200) -> float:
    """Seconds per no-op task, submitted at once and gathered (the bare Dask round trip)."""
    t0 = time.perf_counter()
    client.gather(client.map(int, range(n), pure=False))
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--realizations", type=int, default=2048)
    ap.add_argument("--chunk-size", type=int, default=128)
    ap.add_argument("--method", choices=("rays", "beams"), default="rays")
    ap.add_argument("--loop", type=int, default=30_000_000,
                    help="steps of the pure-Python loop (about 2-3 s alone here)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    from validation.compute.engine import remote_engine
    from validation.montecarlo import store
    from validation.montecarlo.campaign import CampaignConfig

    def config(n: int, seed: int = 1) -> CampaignConfig:
        return CampaignConfig(realizations=n, seed=seed, leg_m=0.1, freq_hz=77e9,
                              sigma_dihedral_rad=np.radians(0.2), chunk_size=args.chunk_size,
                              method=args.method).validate()

    record: dict = {"realizations": args.realizations, "chunk_size": args.chunk_size,
                    "method": args.method, "drjit_threads_per_worker": 1,
                    "cpus": os.cpu_count(), "load_before": load()}
    record["machine_before"] = machine_figure(args.loop)
    tmp = Path(tempfile.mkdtemp(prefix="bench_scaling."))
    cluster = Cluster(tmp)
    runs = {}
    try:
        from distributed import Client

        with Client(scheduler_file=str(cluster.file), timeout="60s",
                    set_as_default=False) as boot:
            cluster.add_worker(boot)
            eng = remote_engine(str(cluster.file))
            try:
                for w in (1, 2):
                    if w == 2:
                        cluster.add_worker(eng.client)
                    campaign(eng, config(2 * w * args.chunk_size, seed=99), tmp / f"warm{w}.zarr")
                    r = campaign(eng, config(args.realizations), tmp / f"w{w}.zarr")
                    r["overhead_per_task_s"] = (w * r["wall_s"] - r["compute_s"]) / r["tasks"]
                    r["noop_round_trip_s"] = noop_round_trip(eng.client)
                    r["load_after"] = load()
                    runs[f"workers_{w}"] = {k: (round(v, 4) if isinstance(v, float) else v)
                                            for k, v in r.items()}
            finally:
                eng.close()
        a, b = store.load(tmp / "w1.zarr"), store.load(tmp / "w2.zarr")
        record["max_rel_diff_1_vs_2_workers"] = max(
            float(np.max(np.abs(b[f].values / a[f].values - 1)))
            for f in a.attrs["loss_factors"].split(","))
    finally:
        cluster.stop()
        shutil.rmtree(tmp, ignore_errors=True)
    record["machine_after"] = machine_figure(args.loop)
    engine = runs["workers_1"]["wall_s"] / runs["workers_2"]["wall_s"]
    machine = 0.5 * (record["machine_before"]["speedup"] + record["machine_after"]["speedup"])
    record.update(runs=runs, engine_speedup=round(engine, 3),
                  machine_speedup=round(machine, 3),
                  engine_over_machine=round(engine / machine, 3), load_after=load())
    text = json.dumps(record, indent=2)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()

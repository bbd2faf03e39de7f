"""The campaign engine's scaling on this machine, measured the honest way (issue 21 item 5).

    .venv/bin/python benchmarks/bench_dask_scaling.py --out scaling.json

One run, on one machine, in this order:

1. **The machine's own two-process figure.** A fixed pure-Python loop (no numpy, no I/O) alone,
   then two copies of it at once in two processes: ``machine = 2 × T_alone / T_both``. On a VM
   whose vCPUs share cores this is well under 2 (about 1.5 on this project's VM).
2. **The engine.** A real ``dask scheduler`` (127.0.0.1) and ``dask worker --nthreads 1``
   processes with ``CORNERCAL_DRJIT_THREADS=1``: the same Monte Carlo campaign (l = 0.1 m,
   independent σ_δ = 0.2°, 77 GHz, seed 1, ``--method`` rays by default, chunks of
   ``--chunk-size``) on one worker and on two, each on a fresh scheduler.
   Each configuration first runs a short warm-up campaign (each worker builds its scene and
   compiles its kernels once), then the timed one, into a fresh Zarr store, through
   :func:`validation.montecarlo.campaign.run_campaign` (the client is connected beforehand: the
   time is the campaign's, not Python's start-up). ``engine = T_1 / T_2``.
3. **The measure:** ``engine / machine`` (goal ≥ 0.90). The run is ``--rounds`` rounds of
   1 worker and 2 workers in alternating order (1, 2, then 2, 1, ...), each configuration on
   a fresh scheduler, with a machine figure before every round and after the last (each
   itself alone, both, alone). ``engine = ΣT_1 / ΣT_2`` and the machine figure is the mean, so
   a drift of the host's speed (this VM's vCPUs are shared) that is linear over two rounds
   cancels, and the per-round figures in the record show how large it was.
   ``two_worker_efficiency`` = (Σ compute / 2) / T_2 is what Dask itself keeps of the work.
4. **The workload's own figure** beside it: the same campaign (half the realizations) with no
   Dask, in plain processes pinned to one CPU each, one alone, two at once, one alone
   (``campaign_pair``): what two solver processes cost each other on this machine, which a
   pure-Python loop does not show; ``engine_over_campaign_pair`` is the share of it Dask keeps.
5. **Overhead per task**, two ways: Dask's task stream (``distributed.get_task_stream``) gives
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
    """``2 × T_alone / T_both`` of a pure-Python loop of ``n_iter`` steps (own processes); the
    pair is bracketed by two runs alone (their mean is ``T_alone``), so that a drift of the
    host's speed during the figure shows as the difference of the two."""
    cmd = [sys.executable, "-c", LOOP.format(n=n_iter)]

    def alone() -> float:
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        return time.perf_counter() - t0

    first = alone()
    t0 = time.perf_counter()
    procs = [subprocess.Popen(cmd) for _ in range(2)]
    for p in procs:
        if p.wait() != 0:
            raise RuntimeError("the loop failed")
    both = time.perf_counter() - t0
    last = alone()
    mean = 0.5 * (first + last)
    return {"alone_s": [round(first, 3), round(last, 3)], "both_s": round(both, 3),
            "speedup": round(2 * mean / both, 3)}


def campaign_pair_figure(realizations: int, chunk_size: int, method: str) -> dict:
    """The machine's figure for this workload: the same campaign code with no Dask, in plain
    processes pinned to one CPU each (``taskset``; Dr.Jit then runs one thread): one alone,
    then two at once, then one alone again; ``2 × mean(T_alone) / T_both``. Unlike the
    pure-Python loop it includes what two solver processes cost each other (caches, memory
    bandwidth of shared cores)."""
    if shutil.which("taskset") is None:
        return {"skipped": "no taskset on this machine"}
    code = ("import sys, tempfile, time, pathlib\n"
            "import numpy as np\n"
            "from validation.montecarlo.campaign import CampaignConfig, run_campaign\n"
            f"cfg = CampaignConfig(realizations={realizations}, seed=1, leg_m=0.1, "
            f"freq_hz=77e9, sigma_dihedral_rad=np.radians(0.2), chunk_size={chunk_size}, "
            f"method={method!r}).validate()\n"
            "out = pathlib.Path(tempfile.mkdtemp()) / 'c.nc'\n"
            "run_campaign(cfg, out)\n")
    warm = code.replace(f"realizations={realizations}", f"realizations={chunk_size}")

    def run(cpus: list[int], src: str) -> float:
        t0 = time.perf_counter()
        procs = [subprocess.Popen(["taskset", "-c", str(c), sys.executable, "-c", src])
                 for c in cpus]
        for p in procs:
            if p.wait() != 0:
                raise RuntimeError("the pinned campaign failed")
        return time.perf_counter() - t0

    run([0], warm)  # the first start of a solver process (kernel cache) is not timed
    first, both, last = run([0], code), run([0, 1], code), run([1], code)
    mean = 0.5 * (first + last)
    return {"alone_s": [round(first, 3), round(last, 3)], "both_s": round(both, 3),
            "speedup": round(2 * mean / both, 3)}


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
    ap.add_argument("--realizations", type=int, default=4096)
    ap.add_argument("--chunk-size", type=int, default=128)
    ap.add_argument("--method", choices=("rays", "beams"), default="rays")
    ap.add_argument("--loop", type=int, default=30_000_000,
                    help="steps of the pure-Python loop (about 2-3 s alone here)")
    ap.add_argument("--rounds", type=int, default=2,
                    help="rounds of 1 and 2 workers, in alternating order")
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
    from distributed import Client

    def on_cluster(workers: int, name: str, tmp: Path) -> dict:
        """A fresh scheduler with ``workers`` single-threaded workers: a warm-up campaign
        (scenes built, kernels compiled), then the timed one; the cluster is stopped after."""
        folder = tmp / name
        folder.mkdir()
        cluster = Cluster(folder)
        try:
            with Client(scheduler_file=str(cluster.file), timeout="60s",
                        set_as_default=False) as boot:
                for _ in range(workers):
                    cluster.add_worker(boot)
            eng = remote_engine(str(cluster.file))
            try:
                campaign(eng, config(2 * workers * args.chunk_size, seed=99), folder / "warm.zarr")
                r = campaign(eng, config(args.realizations), folder / "run.zarr")
                r["overhead_per_task_s"] = (workers * r["wall_s"] - r["compute_s"]) / r["tasks"]
                r["noop_round_trip_s"] = noop_round_trip(eng.client)
            finally:
                eng.close()
        finally:
            cluster.stop()
        r["load_after"] = load()
        r["store"] = str(folder / "run.zarr")
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()}

    # rounds of 1 worker / 2 workers in alternating order (1,2 then 2,1 ...), so that a drift
    # of the host's speed that is linear over a pair of rounds cancels; a machine figure before
    # every round and after the last
    tmp = Path(tempfile.mkdtemp(prefix="bench_scaling."))
    rounds: list[dict] = []
    try:
        machines = [machine_figure(args.loop)]
        for k in range(args.rounds):
            order = (1, 2) if k % 2 == 0 else (2, 1)
            rnd = {f"workers_{w}": on_cluster(w, f"r{k}w{w}", tmp) for w in order}
            machines.append(machine_figure(args.loop))
            rnd["machine_speedup"] = round(0.5 * (machines[-2]["speedup"]
                                                  + machines[-1]["speedup"]), 3)
            rnd["engine_speedup"] = round(rnd["workers_1"]["wall_s"]
                                          / rnd["workers_2"]["wall_s"], 3)
            rounds.append(rnd)
        record["machine_figures"] = machines
        record["campaign_pair"] = campaign_pair_figure(args.realizations // 2,
                                                       args.chunk_size, args.method)
        ref = store.load(rounds[0]["workers_1"]["store"])
        record["max_rel_diff_vs_first_run"] = max(
            float(np.max(np.abs(store.load(r[w]["store"])[f].values / ref[f].values - 1)))
            for r in rounds for w in ("workers_1", "workers_2")
            for f in ref.attrs["loss_factors"].split(","))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for r in rounds:
        for w in ("workers_1", "workers_2"):
            r[w].pop("store")
    t1 = sum(r["workers_1"]["wall_s"] for r in rounds)
    t2 = sum(r["workers_2"]["wall_s"] for r in rounds)
    engine = t1 / t2
    machine = float(np.mean([m["speedup"] for m in machines]))
    compute2 = sum(r["workers_2"]["compute_s"] for r in rounds)
    record.update(rounds=rounds, workers_1_total_s=round(t1, 3), workers_2_total_s=round(t2, 3),
                  engine_speedup=round(engine, 3), machine_speedup=round(machine, 3),
                  engine_over_machine=round(engine / machine, 3),
                  # the 2-worker wall against half its chunks' compute: what Dask (scheduler,
                  # client, transfers, idle ends) costs on top of the work itself
                  two_worker_efficiency=round(compute2 / 2 / t2, 3), load_after=load())
    pair = record["campaign_pair"].get("speedup")
    if pair:
        record["engine_over_campaign_pair"] = round(engine / pair, 3)
    text = json.dumps(record, indent=2)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()

"""Campaigns on Dask (issue 10): same numbers on every engine, Zarr stores, faults.

A module fixture starts a real ``dask scheduler`` and two ``dask worker`` processes (no nanny,
one thread each) on 127.0.0.1 and stops them at the end. Every wait is on an event (a file
appears, workers connect), bounded only as a hang guard: no test depends on timing. The campaign:
384 realizations of a 5 cm trihedral (dihedral and elevation spreads), chunks of 64, triple
bounce, 6 rays/λ. Reference: the same campaign in this process.

Tolerance for "the same numbers": every chunk solves the same realizations from the same
streams in the same slot groups, so the engines differ only by the order of the solver's
floating-point sums (Dr.Jit thread count and atomics): measured ≤ 3e-15 relative; the tests
allow 1e-12 relative (a thousand times the float64 round-off of the ~10³-term sums, far below
any physical effect — the ray-grid error is 5e-3).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import isolated_cli
from validation.compute import engine as engines
from validation.montecarlo import store
from validation.montecarlo.campaign import CampaignConfig, run_campaign

DEG = math.pi / 180
RTOL = 1e-12
#: Every wait of these tests is on an event (a file, a worker count); this bound only turns a
#: hang into a failure, far above the slowest normal wait (a worker start under load, ~30 s).
HANG_S = 600
DASK = Path(sys.executable).parent / "dask"
ARGS = ["--realizations", "384", "--leg", "0.05", "--sigma-dihedral-deg", "0.3",
        "--sigma-theta-deg", "0.5", "--seed", "5", "--orders", "3",
        "--rays-per-wavelength", "6", "--chunk-size", "64", "--no-progress"]


def _config() -> CampaignConfig:
    return CampaignConfig(realizations=384, seed=5, leg_m=0.05, sigma_dihedral_rad=0.3 * DEG,
                          sigma_theta_rad=0.5 * DEG, orders="3", rays_per_wavelength=6.0,
                          chunk_size=64).validate()


def _wait(predicate, timeout_s: float, what: str) -> None:
    t_end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > t_end:
            raise TimeoutError(f"{what} within {timeout_s} s")
        time.sleep(0.05)


class Cluster:
    """A scheduler and worker processes on 127.0.0.1, started and stopped by the test."""

    def __init__(self, folder: Path, n_workers: int = 2):
        self.folder = folder
        self.file = folder / "scheduler.json"
        self.env = {**os.environ, engines.THREADS_ENV: "1",
                    "DASK_DISTRIBUTED__SCHEDULER__WORK_STEALING": "False"}
        self.log = open(folder / "dask.log", "wb")  # noqa: SIM115 - closed in stop()
        self.scheduler = subprocess.Popen(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", self.file], stdout=self.log, stderr=self.log, env=self.env)
        self.workers: list[subprocess.Popen] = []
        try:
            _wait(self.file.exists, HANG_S, "the scheduler wrote no scheduler file")
            for _ in range(n_workers):
                self.start_worker()
            self.wait_for(n_workers)
        except BaseException:  # no scheduler or worker outlives a failed start
            self.stop()
            raise

    def start_worker(self) -> None:
        self.workers.append(subprocess.Popen(
            [DASK, "worker", "--scheduler-file", self.file, "--nthreads", "1", "--no-nanny",
             "--no-dashboard", "--host", "127.0.0.1",
             "--local-directory", self.folder / "work"],
            stdout=self.log, stderr=self.log, env=self.env))

    def client(self):
        from distributed import Client

        return Client(scheduler_file=str(self.file), timeout="30s", set_as_default=False)

    def wait_for(self, n: int) -> None:
        with self.client() as c:
            c.wait_for_workers(n, timeout=HANG_S)

    def ensure_workers(self, n: int = 2) -> None:
        """Replace dead workers (a test killed one) and wait until ``n`` are connected."""
        alive = [w for w in self.workers if w.poll() is None]
        for w in self.workers:
            if w.poll() is not None:
                w.wait()
        self.workers = alive
        while len(self.workers) < n:
            self.start_worker()
        self.wait_for(n)

    def stop(self) -> None:
        for p in [*self.workers, self.scheduler]:
            if p.poll() is None:
                p.terminate()
        for p in [*self.workers, self.scheduler]:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=15)
        self.log.close()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("dask"))
    try:
        yield c
    finally:
        c.stop()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The campaign in this process (the default engine)."""
    return run_campaign(_config(), tmp_path_factory.mktemp("ref") / "ref.nc")


def _assert_same(ds, ref) -> None:
    assert int(ds.attrs["complete"]) == 1
    assert np.asarray(ds["done"].values).all()
    for name in ref.attrs["loss_factors"].split(","):
        a, b = np.asarray(ds[name].values), np.asarray(ref[name].values)
        assert np.isfinite(a).all(), name
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=0, err_msg=name)
    for name in ("legs_m", "dihedral_errors_rad", "d_theta_rad"):
        assert np.array_equal(ds[name].values, ref[name].values), name  # bit-identical draws


def _mc_cli(monkeypatch, capsys):
    from reports.commands import montecarlo_cmd

    return isolated_cli(monkeypatch, capsys, montecarlo_cmd, "montecarlo")


# -- the store, in this process ------------------------------------------------------------------

def test_zarr_store_is_chunk_aligned_resumes_and_refuses_other_arguments(tmp_path, reference):
    import zarr

    cfg = _config()
    out = tmp_path / "mc.zarr"
    calls = []

    def stop_after_two_chunks(k):
        calls.append(k)
        if len(calls) == 3:  # the start (0 done), then two chunks
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(cfg, out, progress=stop_after_two_chunks)
    group = zarr.open_group(str(out), mode="r", zarr_format=store.ZARR_FORMAT)
    assert group["L_non_orth"].chunks == (64,) and group["done"].chunks == (64,)
    assert group["done"].shape == (384,)  # the whole axis, preallocated
    assert int(np.asarray(group["done"][:]).sum()) == 128
    assert int(group.attrs["complete"]) == 0
    resumed = run_campaign(cfg, out)  # the remaining four chunks
    _assert_same(resumed, reference)
    assert resumed.attrs["engine"] == "in-process" and int(resumed.attrs["sessions"]) == 2
    with pytest.raises(store.InputError, match="different arguments"):
        run_campaign(CampaignConfig(**{**cfg.__dict__, "seed": 6}).validate(), out)
    foreign = tmp_path / "other.zarr"
    foreign.mkdir()
    (foreign / "data.bin").write_bytes(b"x")
    with pytest.raises(store.InputError, match="not a readable cornercal|not a cornercal"):
        run_campaign(cfg, foreign)
    assert sorted(p.name for p in foreign.iterdir()) == ["data.bin"]  # untouched


def test_export_netcdf_of_a_zarr_campaign(tmp_path, monkeypatch, capsys, reference):
    run = _mc_cli(monkeypatch, capsys)
    code, out, err = run(*ARGS, "--out", tmp_path / "mc.zarr", "--export", tmp_path / "mc.nc",
                         "--json")
    assert code == 0, err
    _assert_same(store.load(tmp_path / "mc.nc"), reference)
    _assert_same(store.load(tmp_path / "mc.zarr"), reference)


def test_bad_engine_options_exit_2_before_any_work(tmp_path, monkeypatch, capsys):
    run = _mc_cli(monkeypatch, capsys)
    for extra, option in ((["--workers", "0"], "--workers"),
                          (["--workers", "1", "--scheduler", "tcp://127.0.0.1:1"], "--workers"),
                          (["--scheduler", "not an address"], "--scheduler"),
                          (["--chunk-size", "3"], "--chunk-size")):
        code, _, err = run(*ARGS, "--out", tmp_path / "mc.zarr", *extra)
        assert code == 2 and option in err and len(err.strip().splitlines()) == 1, err
    assert not list(tmp_path.iterdir())


def test_unreachable_scheduler_is_one_line_exit_2_nothing_written(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(engines, "CONNECT_TIMEOUT_S", 1.0)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    run = _mc_cli(monkeypatch, capsys)
    code, _, err = run(*ARGS, "--out", tmp_path / "mc.zarr", "--scheduler",
                       f"tcp://127.0.0.1:{port}")
    assert code == 2 and "--scheduler" in err and len(err.strip().splitlines()) == 1, err
    assert not list(tmp_path.iterdir())


# -- a real cluster ------------------------------------------------------------------------------

def test_workers_of_another_version_are_refused(cluster, tmp_path, monkeypatch, capsys):
    cluster.ensure_workers()
    monkeypatch.setattr(engines, "cornercal_version", lambda: "cornercal 0.0.0-other")
    run = _mc_cli(monkeypatch, capsys)
    code, _, err = run(*ARGS, "--out", tmp_path / "mc.zarr", "--scheduler", cluster.file)
    assert code == 2 and "workers must run" in err and len(err.strip().splitlines()) == 1, err
    assert not list(tmp_path.iterdir())


def _gated_chunk(gate: str, hang_s: float = HANG_S):
    """``tasks.campaign_chunk`` behind a file gate, for the workers (pickled by value).

    The first chunk to start on any worker claims a pass (an O_EXCL file) and runs at once;
    every other chunk first writes ``started-<start>-<worker pid>`` into ``gate`` and waits for
    the file ``gate/open``. So until the test opens the gate, exactly one chunk can finish and
    every other worker that holds a chunk is inside it: an event, not a timing.
    """

    def chunk(config, start, stop, variant=None, ctx=None):
        import os
        import time
        from pathlib import Path

        from validation.montecarlo import tasks

        folder = Path(gate)
        try:
            os.close(os.open(folder / "first", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            (folder / f"started-{start}-{os.getpid()}").touch()
            t_end = time.monotonic() + hang_s  # a hang guard only: the test opens the gate
            while not (folder / "open").exists():
                if time.monotonic() > t_end:
                    raise TimeoutError("the test never opened the gate") from None
                time.sleep(0.01)
        return tasks.campaign_chunk(config, start, stop, variant, ctx)

    return chunk


def test_worker_killed_mid_chunk_store_equals_in_process(cluster, tmp_path, monkeypatch,
                                                         reference):
    """A worker SIGKILLed inside a chunk, after the first chunk was written: the scheduler
    reruns its chunk elsewhere, each chunk is written once, the store equals the in-process
    campaign. The kill waits on the gate's files (see _gated_chunk), never on timing."""
    from validation.montecarlo import tasks

    cluster.ensure_workers()
    gate = tmp_path / "gate"
    gate.mkdir()
    writes = []
    original = store.ZarrCampaign.write_chunk

    def counted(self, start, stop, losses, seconds):
        writes.append((start, stop))
        return original(self, start, stop, losses, seconds)

    monkeypatch.setattr(store.ZarrCampaign, "write_chunk", counted)
    monkeypatch.setattr(tasks, "campaign_chunk", _gated_chunk(str(gate)))
    eng = engines.remote_engine(str(cluster.file))
    killed = {}

    def kill_a_worker_inside_a_chunk(k):
        if killed or not writes:
            return
        # the first chunk is written; the gate holds every other chunk: wait for a worker to
        # be inside one (the other worker has 5 chunks to pick from)
        _wait(lambda: any(gate.glob("started-*")), HANG_S, "no worker entered a second chunk")
        name = sorted(p.name for p in gate.glob("started-*"))[0]
        pid = int(name.rsplit("-", 1)[1])
        addr = next(a for a, p in eng.client.run(os.getpid).items() if p == pid)
        keys = list(eng.client.processing(workers=[addr])[addr])
        os.kill(pid, signal.SIGKILL)
        killed.update(addr=addr, keys=keys, writes_before=list(writes))
        (gate / "open").touch()

    try:
        with engines.active(eng):
            ds = run_campaign(_config(), tmp_path / "mc.zarr",
                              progress=kill_a_worker_inside_a_chunk)
    finally:
        eng.close()
    assert killed, "run_campaign never reported a written chunk"
    assert len(killed["writes_before"]) == 1  # killed after the first chunk, before the second
    assert any(str(k).startswith("cornercal-chunk-") for k in killed["keys"]), killed
    assert sorted(writes) == [(s, s + 64) for s in range(0, 384, 64)]  # each chunk once
    assert ds.attrs["engine"].startswith("dask scheduler")
    _assert_same(ds, reference)


def test_client_killed_then_rerun_resumes(cluster, tmp_path, monkeypatch, capsys, reference):
    import zarr

    cluster.ensure_workers()
    out = tmp_path / "mc.zarr"
    cli = Path(sys.executable).parent / "cornercal"
    proc = subprocess.Popen([cli, "montecarlo", *ARGS, "--out", out, "--scheduler",
                             cluster.file], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)

    def some_done() -> bool:
        with contextlib.suppress(Exception):
            g = zarr.open_group(str(out), mode="r", zarr_format=store.ZARR_FORMAT)
            return int(np.asarray(g["done"][:]).sum()) > 0
        return False

    try:  # wait for the event "a chunk is in the store" (or the client's early death)
        _wait(lambda: some_done() or proc.poll() is not None, HANG_S,
              "the client finished no chunk")
        assert proc.poll() is None or some_done(), f"the client exited {proc.returncode}"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=15)
    g = zarr.open_group(str(out), mode="r", zarr_format=store.ZARR_FORMAT)
    done_at_kill = int(np.asarray(g["done"][:]).sum())
    assert 0 < done_at_kill and done_at_kill % 64 == 0
    run = _mc_cli(monkeypatch, capsys)
    code, _, err = run(*ARGS, "--out", out, "--scheduler", cluster.file)
    assert code == 0, err
    ds = store.load(out)
    assert int(ds.attrs["sessions"]) == (2 if done_at_kill < 384 else 1)
    _assert_same(ds, reference)


def test_tolerance_and_pattern_on_the_cluster_equal_in_process(cluster, tmp_path, monkeypatch,
                                                               capsys):
    import json

    from rcs_solver.dataset import read_netcdf
    from reports.commands import rcs_cmd, tolerance_cmd

    cluster.ensure_workers()
    tol = isolated_cli(monkeypatch, capsys, tolerance_cmd, "tolerance")
    args = ["--leg", "0.05", "--realizations", "100", "--rays-per-wavelength", "6",
            "--families", "leg", "--confidence", "0.9", "--json", "--no-progress"]
    code, local, err = tol(*args)
    assert code == 0, err
    code, remote, err = tol(*args, "--scheduler", cluster.file)
    assert code == 0, err
    a, b = json.loads(local)[0], json.loads(remote)[0]
    assert b["sigma_leg_mm"] == pytest.approx(a["sigma_leg_mm"], rel=RTOL)
    for key in ("leg_passes", "required_within_budget", "leg_solved"):
        assert b[key] == a[key]

    pat = isolated_cli(monkeypatch, capsys, rcs_cmd, "pattern")
    grid = ["--leg", "0.05", "--theta-deg", "0:90:5", "--phi-deg", "0:90:2",
            "--rays-per-wavelength", "6"]
    assert pat(*grid, "--out", tmp_path / "a.nc")[0] == 0
    code, _, err = pat(*grid, "--out", tmp_path / "b.nc", "--scheduler", cluster.file)
    assert code == 0, err
    assert "874/874" in err  # the bar over the blocks' directions ends at 19 θ × 46 φ (stderr)
    pa, pb = read_netcdf(tmp_path / "a.nc"), read_netcdf(tmp_path / "b.nc")
    assert pb.sizes == pa.sizes
    np.testing.assert_array_equal(pb["theta"].values, pa["theta"].values)
    np.testing.assert_allclose(pb["sigma_m2"].values, pa["sigma_m2"].values, rtol=RTOL,
                               atol=1e-12 * float(pa["sigma_m2"].max()))


def test_local_cluster_of_two_workers_equals_in_process(tmp_path, monkeypatch, capsys,
                                                        reference):
    run = _mc_cli(monkeypatch, capsys)
    code, _, err = run(*ARGS, "--out", tmp_path / "mc.zarr", "--workers", "2")
    assert code == 0, err
    ds = store.load(tmp_path / "mc.zarr")
    assert ds.attrs["engine"] == "dask LocalCluster, 2 workers"
    _assert_same(ds, reference)


@pytest.mark.slow
def test_report_suite_on_two_local_workers(tmp_path, monkeypatch, capsys):
    """``report --workers 2``: the suite's campaigns run on the cluster, its checks still pass."""
    import json

    from reports.commands import report_cmd

    run = isolated_cli(monkeypatch, capsys, report_cmd, "report")
    code, out, err = run("--profile", "quick", "--suite", "montecarlo", "--out",
                         tmp_path / "r", "--workers", "2", "--json")
    assert code == 0, err
    assert json.loads(out)["n_failed"] == 0
    prov = json.loads((tmp_path / "r" / "provenance.json").read_text())
    assert prov["engine"] == {"engine": "dask LocalCluster, 2 workers", "engine_workers": 2,
                              "engine_threads_per_worker": engines.threads_per_worker(2)}

"""Where campaign chunks run: in this process (the default), or on a Dask cluster.

One interface, four executors:

==================== =========================================================================
executor             made by
==================== =========================================================================
in-process           :class:`InProcessEngine` (no option: exactly the serial loop of before)
``--workers N``      :func:`local_engine`: a ``distributed.LocalCluster`` of N worker processes,
                     one Dask thread each, Dr.Jit/LLVM threads = usable CPUs // N (so that
                     N × threads = the CPUs this process may use, :func:`threads_per_worker`)
GPU machine          :func:`local_engine` with a CUDA variant and dask-cuda installed:
                     ``dask_cuda.LocalCUDACluster``, one worker per GPU
``--scheduler ADDR`` :func:`remote_engine`: an existing cluster (``dask scheduler`` +
                     ``dask worker``, or dask-jobqueue), ADDR ``tcp://HOST:PORT`` or a scheduler
                     file (``*.json``); docs/distributed.md
==================== =========================================================================

A unit of work is a chunk of realizations (or directions), 64–512 of them: Dask's overhead per
task (0.2–1 ms) is then noise beside the seconds a chunk takes. Tasks carry parameters (a
frozen config, index ranges), never meshes or Mitsuba objects; every worker builds and caches
its own scenes (:mod:`validation.compute.worker`: :func:`~validation.compute.worker.cached`,
:func:`~validation.compute.worker.prepare_worker`).

Connection faults are bad input (:class:`~geometry.errors.InputError`: one line, exit 2) and
are raised before anything is written: a scheduler that does not answer within
:data:`CONNECT_TIMEOUT_S`, one without workers after :data:`WORKER_WAIT_S`, and workers whose
:func:`cornercal_version` differs from this process's.

The engine of a command is also the *current* engine (:func:`active`) while the command runs,
so that code deep inside (the report's suites calling
:func:`validation.montecarlo.campaign.run_campaign`) picks it up without new arguments.

Nothing here knows what a chunk computes: this module imports no campaign, drive-by or report
code (the campaigns, the tolerance searches, drive-by, deploy and ``pattern`` import it).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import weakref
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from geometry.errors import InputError

__all__ = [
    "CONNECT_TIMEOUT_S", "FORMAT_VERSION", "THREADS_ENV", "WORKER_WAIT_S", "DaskEngine",
    "InProcessEngine", "active", "check_address", "check_workers", "cornercal_version",
    "current", "engine_session", "local_engine", "make_engine", "remote_engine",
    "threads_per_worker",
]

#: Environment variable that fixes the Dr.Jit/LLVM thread count of a worker process.
THREADS_ENV = "CORNERCAL_DRJIT_THREADS"
#: Seconds to reach a scheduler, and to wait for its first worker.
CONNECT_TIMEOUT_S = 10.0
WORKER_WAIT_S = 30.0

#: The campaign format: bump when the meaning of a stored sample (or of what a task returns)
#: changes. Part of every campaign's fingerprint
#: (:data:`validation.montecarlo.campaign.FORMAT_VERSION` is this number) and of
#: :func:`cornercal_version`, which client and workers must share.
FORMAT_VERSION = 1

_current: list = []


def cornercal_version() -> str:
    """What client and workers must share: the package version and the campaign format."""
    from rcs_solver.api import package_version

    return f"cornercal {package_version()}, campaign format {FORMAT_VERSION}"


def threads_per_worker(n_workers: int, cpus: int | None = None) -> int:
    """Dr.Jit threads of each of ``n_workers`` processes sharing ``cpus`` (at least 1)."""
    from rcs_solver.variant import usable_cpu_count

    cpus = usable_cpu_count() if cpus is None else int(cpus)
    return max(1, cpus // max(1, int(n_workers)))


class InProcessEngine:
    """The default: every chunk in this process, in order (no server, no pickling)."""

    name = "in-process"
    distributed = False
    n_workers = 1

    def map_unordered(self, fn: Callable, items: Iterable[tuple],
                      keys: Iterable[str] | None = None) -> Iterator[tuple[int, object]]:
        """Yield ``(index, fn(*items[index]))``; here in order, elsewhere as they finish."""
        for i, args in enumerate(items):
            yield i, fn(*args)

    def map(self, fn: Callable, items: Iterable[tuple]) -> list:
        return [fn(*args) for args in items]

    def describe(self) -> dict:
        return {"engine": self.name, "engine_workers": 1}

    def cancel_all(self) -> None:
        pass

    def close(self) -> None:
        pass


class DaskEngine:
    """Chunks as ``distributed`` futures; results are gathered as they complete.

    A worker that dies during a chunk makes the scheduler run that chunk again on another
    worker (Dask's own recovery, ``distributed.scheduler.allowed-failures`` times); the caller
    sees each chunk's result exactly once.
    """

    distributed = True

    def __init__(self, client, cluster=None, *, name: str, threads: int | None = None):
        self.client = client
        self.cluster = cluster
        self.name = name
        self.threads = threads  # Dr.Jit threads per worker when this engine chose them
        self.threads_by_host: dict[str, int] = {}
        self.version = cornercal_version()
        self._live: weakref.WeakSet = weakref.WeakSet()  # futures submitted, for cancel_all

    @property
    def n_workers(self) -> int:
        return max(1, len(self.client.scheduler_info(n_workers=-1).get("workers", {})))

    def worker_context(self) -> dict:
        """What every task gets: the client's version and the Dr.Jit threads per host."""
        return {"version": self.version, "threads": self.threads,
                "threads_by_host": dict(self.threads_by_host)}

    def map_unordered(self, fn: Callable, items: Iterable[tuple],
                      keys: Iterable[str] | None = None) -> Iterator[tuple[int, object]]:
        from distributed import as_completed

        items = list(items)
        keys = list(keys) if keys is not None else [None] * len(items)
        futures = []
        index = {}
        try:
            for i, (args, key) in enumerate(zip(items, keys, strict=True)):
                kw = {"key": key} if key is not None else {}
                fut = self.client.submit(fn, *args, pure=False, **kw)
                futures.append(fut)
                self._live.add(fut)
                index[fut.key] = i
            for fut, result in as_completed(futures, with_results=True,
                                            loop=self.client.loop):
                yield index[fut.key], result
        finally:  # interrupted or failed: nothing more runs for this call
            pending = [f for f in futures if not f.done()]
            if pending:
                self.client.cancel(pending)

    def map(self, fn: Callable, items: Iterable[tuple]) -> list:
        futures = [self.client.submit(fn, *args, pure=False) for args in items]
        for fut in futures:
            self._live.add(fut)
        try:
            return self.client.gather(futures)
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:
                self.client.cancel(pending)

    def cancel_all(self) -> None:
        """Cancel every future of this client (an interrupted command)."""
        live = [f for f in list(self._live) if not f.done()]
        if live:
            with contextlib.suppress(Exception):
                self.client.cancel(live, force=True)

    def describe(self) -> dict:
        info = {"engine": self.name, "engine_workers": int(self.n_workers)}
        if self.threads:
            info["engine_threads_per_worker"] = int(self.threads)
        return info

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()


# -- the current engine ------------------------------------------------------------------------

def current():
    """The engine of the running command (in-process when none is active)."""
    return _current[-1] if _current else InProcessEngine()


@contextlib.contextmanager
def active(engine):
    """Make ``engine`` the current one inside the block."""
    _current.append(engine)
    try:
        yield engine
    finally:
        _current.pop()


# -- making engines ----------------------------------------------------------------------------

def _quiet_distributed() -> None:
    for name in ("distributed", "distributed.client", "distributed.worker", "distributed.nanny",
                 "distributed.scheduler", "distributed.core", "distributed.comm"):
        logging.getLogger(name).setLevel(logging.ERROR)


def local_engine(n_workers: int, *, variant: str | None = None) -> DaskEngine:
    """N worker processes on this machine (a ``LocalCluster``; ``LocalCUDACluster`` on GPUs)."""
    from rcs_solver.variant import default_variant, usable_cpu_count

    n = int(n_workers)
    cpus = usable_cpu_count()
    wanted = variant or default_variant()
    _quiet_distributed()
    from distributed import Client, LocalCluster

    if wanted.startswith("cuda"):
        try:
            from dask_cuda import LocalCUDACluster
            from dask_cuda.utils import get_n_gpus
        except ImportError:
            LocalCUDACluster = None  # noqa: N806 - the class, when dask-cuda is there
        if LocalCUDACluster is not None:
            gpus = int(get_n_gpus())
            if not 1 <= n <= gpus:
                raise InputError("--workers", f"must be within [1, {gpus}] on this machine "
                                 "(one worker per GPU)", n)
            cluster = LocalCUDACluster(n_workers=n, threads_per_worker=1,
                                       dashboard_address=":0", silence_logs=logging.ERROR)
            client = Client(cluster, set_as_default=False)
            return DaskEngine(client, cluster, name=f"dask-cuda LocalCUDACluster, {n} GPU "
                              "workers")
    threads = threads_per_worker(n, cpus)
    env = {THREADS_ENV: str(threads)}
    if variant:
        env["CORNERCAL_VARIANT"] = variant
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR, env=env)
    client = Client(cluster, set_as_default=False)
    eng = DaskEngine(client, cluster, name=f"dask LocalCluster, {n} workers", threads=threads)
    return eng


_ADDRESS = re.compile(r"^([a-z]+://)?[A-Za-z0-9_.\-\[\]:]+:[0-9]{1,5}$")


def check_address(address: str) -> str:
    """``tcp://HOST:PORT`` (``HOST:PORT``, other Dask protocols) or a scheduler file path."""
    text = str(address).strip()
    if text.endswith(".json"):
        if not Path(text).is_file():
            raise InputError("--scheduler", "a scheduler file (*.json) must exist", text)
        return text
    if not _ADDRESS.match(text):
        raise InputError("--scheduler", "must be a scheduler address tcp://HOST:PORT or a "
                         "scheduler file *.json", text)
    return text


def _probe() -> dict:
    """Run on each worker: its version, usable CPUs and host."""
    import socket

    from rcs_solver.variant import usable_cpu_count

    return {"version": cornercal_version(), "cpus": usable_cpu_count(),
            "host": socket.gethostname(), "threads_env": os.environ.get(THREADS_ENV, "")}


def remote_engine(address: str, *, timeout_s: float | None = None,
                  wait_s: float | None = None) -> DaskEngine:
    """Connect to a running scheduler; check that its workers run this cornercal."""
    address = check_address(address)
    timeout_s = CONNECT_TIMEOUT_S if timeout_s is None else float(timeout_s)
    wait_s = WORKER_WAIT_S if wait_s is None else float(wait_s)
    _quiet_distributed()
    from distributed import Client

    kw = {"scheduler_file": address} if address.endswith(".json") else {"address": address}
    try:
        client = Client(timeout=f"{timeout_s}s", set_as_default=False, **kw)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError("--scheduler", f"must be a running Dask scheduler reachable within "
                         f"{timeout_s:g} s", f"{address} ({type(exc).__name__})") from None
    try:
        try:
            client.wait_for_workers(1, timeout=wait_s)
        except (TimeoutError, OSError):
            raise InputError("--scheduler", f"needs at least one worker connected within "
                             f"{wait_s:g} s", address) from None
        eng = DaskEngine(client, name=f"dask scheduler {address}")
        check_workers(eng)
    except BaseException:
        client.close()
        raise
    return eng


def check_workers(eng: DaskEngine) -> dict:
    """Every worker must run this cornercal; set the Dr.Jit threads per host (CPUs / workers)."""
    probes = eng.client.run(_probe)
    bad = {addr: p["version"] for addr, p in probes.items() if p["version"] != eng.version}
    if bad:
        addr, theirs = next(iter(bad.items()))
        raise InputError("--scheduler", f"workers must run the client's {eng.version}",
                         f"{len(bad)} of {len(probes)} differ, e.g. {addr}: {theirs}")
    per_host: dict[str, list[dict]] = {}
    for p in probes.values():
        per_host.setdefault(p["host"], []).append(p)
    eng.threads_by_host = {host: max(1, min(p["cpus"] for p in ps) // len(ps))
                           for host, ps in per_host.items()}
    return probes


def make_engine(workers: int | None = None, scheduler: str | None = None, *,
                variant: str | None = None):
    """The engine the options ask for: none → in-process; N workers; a scheduler."""
    if workers is not None and scheduler is not None:
        raise InputError("--workers", "cannot be combined with --scheduler (a cluster of "
                         "its own)", workers)
    if scheduler is not None:
        return remote_engine(scheduler)
    if workers is not None:
        return local_engine(workers, variant=variant)
    return InProcessEngine()


@contextlib.contextmanager
def engine_session(workers: int | None = None, scheduler: str | None = None, *,
                   variant: str | None = None):
    """``with engine_session(...) as eng:`` makes, activates and finally closes an engine."""
    eng = make_engine(workers, scheduler, variant=variant)
    try:
        with active(eng):
            yield eng
    finally:
        eng.close()

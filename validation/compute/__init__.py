"""Where chunks of work run, and where their results go: the engine layer below the campaigns.

Nothing here knows what a chunk computes. This package imports only ``geometry``,
``rcs_solver`` (the package version, the CPUs, the Mitsuba variant) and itself: never
``validation.montecarlo``, ``validation.driveby``, ``validation.suites`` or ``reports``. The
Monte Carlo campaigns, the tolerance searches, the chapter 3 suite, drive-by, ``deploy`` and
``pattern`` on Dask all use it through this API:

Engines (:mod:`.engine`)
    ``engine_session(workers=None, scheduler=None, *, variant=None)`` — a context manager that
    makes the engine the options ask for (none: in this process; ``workers=N``: a Dask
    ``LocalCluster``, or ``LocalCUDACluster`` on GPUs; ``scheduler=ADDR``: a running cluster,
    version-checked), makes it current and closes it at the end. ``current()`` — the engine of
    the running command (in-process when none is active); ``active(engine)`` — make one current
    inside a block. An engine has ``map(fn, items)`` (results in order),
    ``map_unordered(fn, items, keys=None)`` (``(index, result)`` as they finish),
    ``worker_context()`` (what every task passes to :func:`prepare_worker`), ``describe()``
    (provenance), ``distributed``, ``name``, ``n_workers``, ``cancel_all()``, ``close()``.
    Also ``check_address``, ``threads_per_worker``, ``cornercal_version``, ``THREADS_ENV``.

Worker side (:mod:`.worker`)
    ``prepare_worker(ctx)`` — first line of every task: the version check
    (:class:`VersionMismatch`) and the Dr.Jit threads per worker; ``cached(key, build)`` — the
    worker's cache of scenes and evaluators between tasks; ``clear_cache()``.

Seeding per chunk (:mod:`.seeds`)
    ``stream(seed, i)`` — item ``i``'s generator, ``default_rng(SeedSequence(seed,
    spawn_key=(i,)))``: a chunk's draws depend neither on the worker nor on the order of chunks.

Chunked stores with resume (:mod:`validation.compute.store`, imported on its own: it needs
xarray)
    ``ZarrStore.open_store(path, new=, check=, chunk_size=, lazy=)`` /
    ``NetcdfStore(path, ds)`` — created atomically (temporary, then rename/replace), reopened
    after the caller's ``check`` of the attributes; ``write_chunk(start, stop, values,
    seconds)`` — a chunk's region, then its ``done``; ``pending_chunks(done, n_chunks,
    chunk_range)`` — what a rerun still has to compute; ``fill(store, engine, task, items,
    keys)`` — run them and write each result as it arrives; ``finalize()``, ``export_netcdf``,
    ``check_out``, ``is_zarr``.
"""

from validation.compute.engine import (
    THREADS_ENV,
    DaskEngine,
    InProcessEngine,
    active,
    check_address,
    cornercal_version,
    current,
    engine_session,
    make_engine,
    threads_per_worker,
)
from validation.compute.seeds import stream
from validation.compute.worker import VersionMismatch, cached, clear_cache, prepare_worker

__all__ = [
    "THREADS_ENV", "DaskEngine", "InProcessEngine", "VersionMismatch", "active", "cached",
    "check_address", "clear_cache", "cornercal_version", "current", "engine_session",
    "make_engine", "prepare_worker", "stream", "threads_per_worker",
]

"""``--workers N`` and ``--scheduler ADDRESS``: the options that put a command on Dask.

Shared by ``montecarlo``, ``tolerance``, ``pattern``, ``report``, ``driveby`` and ``deploy``.
Neither option: the work runs in this process, exactly as before (no server is started).
``--workers N``: a local
cluster of N worker processes (one per GPU with dask-cuda on a CUDA machine); ``--scheduler
ADDRESS``: an existing cluster (``tcp://HOST:PORT`` or a scheduler file ``*.json``; see
docs/distributed.md). :func:`check_engine_options` validates them before any work, and
:func:`engine_for` starts (and finally stops) the engine and makes it the current one
(:func:`validation.compute.active`). Connection faults — an unreachable scheduler, no
workers, workers with another cornercal — are :class:`~geometry.errors.InputError`: one line,
exit 2, raised before anything is written.
"""

from __future__ import annotations

import contextlib
from typing import Annotated

import typer

from geometry.errors import InputError

#: Most local worker processes per usable CPU (more only queue for the same cores).
MAX_WORKERS_PER_CPU = 1

WORKERS_HELP = ("run on a local Dask cluster of N worker processes (threads per worker so "
                "that N x threads = the CPUs this process may use; one worker per GPU with "
                "dask-cuda); default: in this process")
SCHEDULER_HELP = ("run on an existing Dask cluster: scheduler address tcp://HOST:PORT or a "
                  "scheduler file *.json (see docs / distributed.md)")
WorkersOpt = Annotated[int | None, typer.Option("--workers", help=WORKERS_HELP)]
SchedulerOpt = Annotated[str | None, typer.Option("--scheduler", help=SCHEDULER_HELP)]


def check_engine_options(workers: int | None, scheduler: str | None) -> None:
    """Raise :class:`InputError` for a bad ``--workers`` / ``--scheduler`` (no work done)."""
    from rcs_solver.variant import usable_cpu_count
    from validation.compute.engine import check_address

    if workers is not None and scheduler is not None:
        raise InputError("--workers", "cannot be combined with --scheduler (pick one engine)",
                         workers)
    if workers is not None:
        top = MAX_WORKERS_PER_CPU * usable_cpu_count()
        if isinstance(workers, bool) or not 1 <= int(workers) <= top:
            raise InputError("--workers", f"must be a whole number within [1, {top}] (the CPUs "
                             "this process may use)", workers)
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise InputError("--workers", "needs dask.distributed: pip install "
                             "'dask[distributed]'", workers) from None
    if scheduler is not None:
        check_address(scheduler)
        try:
            import distributed  # noqa: F401,F811
        except ImportError:
            raise InputError("--scheduler", "needs dask.distributed: pip install "
                             "'dask[distributed]'", scheduler) from None


@contextlib.contextmanager
def engine_for(workers: int | None, scheduler: str | None, *, variant: str | None = None):
    """Start the engine the options ask for, make it current, stop it at the end."""
    from validation.compute.engine import engine_session

    check_engine_options(workers, scheduler)
    with engine_session(workers, scheduler, variant=variant) as eng:
        yield eng

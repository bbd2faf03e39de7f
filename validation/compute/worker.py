"""What every task does first on a worker, and what a worker keeps between tasks.

- :func:`prepare_worker` checks that the worker runs the client's cornercal (the context's
  ``version``, :func:`validation.compute.engine.cornercal_version`; else :class:`VersionMismatch`)
  and sets the Dr.Jit/LLVM thread count: ``CORNERCAL_DRJIT_THREADS`` when the worker was started
  with it, else the engine's threads per worker, else the client's count for the worker's host
  (:meth:`validation.compute.engine.DaskEngine.worker_context`). An empty context (in-process)
  does nothing.
- :func:`cached` keeps the last :data:`CACHE_SIZE` expensive objects of this process (a
  campaign's scenes, a tolerance leg's evaluator), so that they are built once per worker, not
  once per chunk; :func:`clear_cache` drops them (an in-process campaign does when it ends).
"""

from __future__ import annotations

import os
from collections import OrderedDict

from validation.compute.engine import THREADS_ENV, cornercal_version

_CACHE: OrderedDict = OrderedDict()
CACHE_SIZE = 2


class VersionMismatch(RuntimeError):
    """A worker runs another cornercal than the client."""


def clear_cache() -> None:
    _CACHE.clear()


def cached(key, build):
    """The object cached under ``key``, built by ``build()`` the first time (LRU of
    :data:`CACHE_SIZE`)."""
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    value = build()
    _CACHE[key] = value
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return value


def prepare_worker(ctx: dict | None) -> None:
    """Check the version and set the Dr.Jit thread count (after the variant is chosen)."""
    if not ctx:
        return
    mine = cornercal_version()
    if ctx.get("version") and ctx["version"] != mine:
        raise VersionMismatch(f"worker runs {mine}, the client {ctx['version']}")
    threads = os.environ.get(THREADS_ENV, "").strip()
    if threads:
        n = int(threads)
    elif ctx.get("threads"):
        n = int(ctx["threads"])
    else:
        import socket

        n = int(ctx.get("threads_by_host", {}).get(socket.gethostname(), 0))
    if n > 0:
        import drjit as dr

        if dr.thread_count() != n:
            dr.set_thread_count(n)

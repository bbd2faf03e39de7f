"""Seeding per chunk: every unit of work draws from a stream of its own.

Realization (or item) ``i`` of a run with seed ``seed`` draws from
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))``: the i-th child of
``SeedSequence(seed).spawn``, without spawning the ones before it. A chunk ``[start, stop)``
takes the streams ``start .. stop-1``, so its numbers depend neither on the chunking, nor on the
worker, nor on the order in which chunks finish, nor on where an interrupted run resumed.
Longer keys (``stream(seed, i, j)``) give independent streams below item ``i``.
"""

from __future__ import annotations

import numpy as np


def stream(seed: int, *key: int) -> np.random.Generator:
    """The generator of item ``key`` (``spawn_key=key``) of ``SeedSequence(seed)``."""
    return np.random.default_rng(np.random.SeedSequence(int(seed),
                                                        spawn_key=tuple(int(k) for k in key)))

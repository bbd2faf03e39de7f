"""The function a worker runs for a campaign: one chunk of realizations.

The task gets parameters only (a frozen config, an index range) and the engine's context
(:meth:`validation.compute.engine.DaskEngine.worker_context`); the worker builds its scenes
itself and keeps them (:func:`validation.compute.worker.cached`), so a campaign's scenes are
built once per worker, not once per chunk. In-process, :func:`campaign_chunk` is called directly
(empty context) and :func:`validation.compute.worker.clear_cache` drops the scenes when the
campaign ends. The tolerance searches' tasks are in :mod:`validation.montecarlo.tolerance`
(``band_setup``, ``band_losses``) and :mod:`validation.montecarlo.defect_tolerance`.

Random draws: chunk ``[start, stop)`` samples realizations ``start .. stop-1`` from their own
streams (``SeedSequence(seed, spawn_key=(i,))``, :func:`validation.compute.seeds.stream`), so a
chunk's numbers depend neither on the worker nor on the order in which chunks complete.
"""

from __future__ import annotations

import time

from validation.compute.worker import cached, prepare_worker
from validation.montecarlo.realizations import CampaignSolver, sample, solver_info


def campaign_chunk(config, start: int, stop: int, variant: str | None = None,
                   ctx: dict | None = None) -> dict:
    """Loss factors of realizations ``start .. stop-1`` of ``config``.

    Returns ``{"start", "stop", "losses": {name: (stop-start,) array}, "info", "seconds"}``.
    """
    t0 = time.perf_counter()
    solver = cached(("campaign", config.fingerprint(), variant),
                    lambda: CampaignSolver(config, variant))
    prepare_worker(ctx)
    losses = solver.solve_chunk(sample(config, start, stop))
    return {"start": int(start), "stop": int(stop), "losses": losses,
            "info": solver_info(solver), "seconds": time.perf_counter() - t0}

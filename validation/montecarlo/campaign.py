"""A Monte Carlo campaign: sample reflectors and their installation, solve every loss factor.

This module is the campaign's entry point: :func:`run_campaign` (the chunks on the current
engine, into a resumable store), and every name of :mod:`validation.montecarlo.realizations`
(the parameters :class:`CampaignConfig`, the draws :func:`sample` / :func:`standard_draws` /
:func:`realization_stream`, the solver :class:`CampaignSolver` of one chunk), re-exported so
that ``from validation.montecarlo.campaign import CampaignConfig, run_campaign`` stays the one
import of a campaign's user. Layers (each imports only those before it, no circles):

- :mod:`validation.montecarlo.realizations` — parameters, draws (one stream per realization,
  :func:`validation.compute.seeds.stream`), the solve of one chunk;
- :mod:`validation.montecarlo.store` — the campaign file or Zarr store (on
  :mod:`validation.compute.store`);
- :mod:`validation.montecarlo.tasks` — the worker task of one chunk;
- this module — the runner, on :mod:`validation.compute` (engine, missing chunks, writes).
"""

from __future__ import annotations

from collections.abc import Callable

from validation import compute
from validation.montecarlo import tasks
from validation.montecarlo.realizations import (
    DRAWS_PER_REALIZATION,
    FORMAT_VERSION,
    MAX_REALIZATIONS,
    MAX_SIGMA_DIHEDRAL_RAD,
    MAX_SIGMA_LEG_FRACTION,
    MAX_SIGMA_PHI_RAD,
    MAX_SIGMA_THETA_RAD,
    CampaignConfig,
    CampaignSolver,
    Draws,
    directions,
    realization_stream,
    sample,
    solver_info,
    standard_draws,
)

__all__ = [
    "DRAWS_PER_REALIZATION", "FORMAT_VERSION", "MAX_REALIZATIONS", "MAX_SIGMA_DIHEDRAL_RAD",
    "MAX_SIGMA_LEG_FRACTION", "MAX_SIGMA_PHI_RAD", "MAX_SIGMA_THETA_RAD", "CampaignConfig",
    "CampaignSolver", "Draws", "directions", "realization_stream", "run_campaign", "sample",
    "solver_info", "standard_draws",
]


def run_campaign(config: CampaignConfig, out_path, *,
                 progress: Callable[[int], None] | None = None,
                 variant: str | None = None, engine=None):
    """Run (or resume) the campaign into ``out_path``; return the finished Dataset.

    ``out_path``: a netCDF file, rewritten atomically after every chunk, or a Zarr store
    (``*.zarr``) whose chunk regions are written as they finish (:mod:`validation.montecarlo.
    store`). A run interrupted at any point (also by Ctrl-C, which propagates as
    ``KeyboardInterrupt`` after the last finished chunk is saved) keeps every finished chunk, and
    the same call again finishes only the missing ones. ``progress(k)`` is called with the
    number of realizations just finished (and once at the start with those already on disk).

    ``engine`` (default: :func:`validation.compute.current`, in-process unless a command
    activated another) runs the chunks: in order here, in any order on a Dask cluster. Each
    chunk draws its own realizations' streams, so the result is the same either way.
    """
    from validation.compute import store as chunked  # xarray: only when a campaign runs
    from validation.montecarlo import store

    config.validate()
    eng = engine if engine is not None else compute.current()
    st = store.open_campaign(out_path, config)
    if progress is not None:
        progress(int(st.done.sum()))
    todo = chunked.pending_chunks(st.done, config.n_chunks, config.chunk_range)
    if not todo:
        return st.finalize()
    ctx = eng.worker_context() if eng.distributed else None
    items = [(config, *config.chunk_range(c), variant, ctx) for c in todo]
    keys = [f"cornercal-chunk-{config.fingerprint()[:12]}-{c}" for c in todo]
    sessions = int(st.attrs.get("sessions", 0))

    def provenance(result: dict) -> None:
        st.update_attrs({**store.solver_attrs(result["info"], sessions), **eng.describe()})

    try:
        chunked.fill(st, eng, tasks.campaign_chunk, items, keys, values="losses",
                     on_first=provenance, progress=progress)
    finally:
        if not eng.distributed:
            compute.clear_cache()
    return st.finalize()

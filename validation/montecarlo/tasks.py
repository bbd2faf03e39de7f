"""The functions a worker runs: one chunk of a campaign, one chunk of a tolerance evaluation.

Each task gets parameters only (a frozen config, index ranges, spreads) and the engine's
context (:meth:`validation.montecarlo.engine.DaskEngine.worker_context`); the worker builds its
scenes itself and keeps the last few in :data:`_CACHE`, so a campaign's scenes are built once
per worker, not once per chunk. In-process, :func:`campaign_chunk` is called directly (empty
context) and :func:`clear_cache` drops the scenes when the campaign ends.

Random draws: chunk ``[start, stop)`` samples realizations ``start .. stop-1`` from their own
streams (``SeedSequence(seed, spawn_key=(i,))``, :func:`validation.montecarlo.campaign.
realization_stream`), so a chunk's numbers depend neither on the worker nor on the order in
which chunks complete.
"""

from __future__ import annotations

import os
from collections import OrderedDict

_CACHE: OrderedDict = OrderedDict()
CACHE_SIZE = 2


class VersionMismatch(RuntimeError):
    """A worker runs another cornercal than the client."""


def clear_cache() -> None:
    _CACHE.clear()


def _cached(key, build):
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    value = build()
    _CACHE[key] = value
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return value


def _prepare_worker(ctx: dict | None) -> None:
    """Check the version and set the Dr.Jit thread count (after the variant is chosen)."""
    if not ctx:
        return
    from validation.montecarlo.engine import THREADS_ENV, cornercal_version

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


def solver_info(solver) -> dict:
    """Provenance of a :class:`~validation.montecarlo.campaign.CampaignSolver` (plain types)."""
    import drjit as dr
    import mitsuba as mi

    from rcs_solver.api import git_commit, package_version

    return {"sigma_ideal_m2": float(solver.sigma_ideal_m2), "package_version": package_version(),
            "git_commit": git_commit(), "mitsuba_variant": str(solver.variant),
            "mitsuba_version": mi.__version__, "drjit_version": dr.__version__,
            "n_slots": int(solver.n_slots), "method": str(solver.method)}


def campaign_chunk(config, start: int, stop: int, variant: str | None = None,
                   ctx: dict | None = None) -> dict:
    """Loss factors of realizations ``start .. stop-1`` of ``config``.

    Returns ``{"start", "stop", "losses": {name: (stop-start,) array}, "info", "seconds"}``.
    """
    import time

    from validation.montecarlo.campaign import CampaignSolver, sample

    t0 = time.perf_counter()
    solver = _cached(("campaign", config.fingerprint(), variant),
                     lambda: CampaignSolver(config, variant))
    _prepare_worker(ctx)
    losses = solver.solve_chunk(sample(config, start, stop))
    return {"start": int(start), "stop": int(stop), "losses": losses,
            "info": solver_info(solver), "seconds": time.perf_counter() - t0}


# -- tolerance --------------------------------------------------------------------------------

def _band_evaluator(params: dict, variant: str | None):
    from validation.montecarlo.tolerance import BandEvaluator

    key = ("band", tuple(sorted((k, repr(v)) for k, v in params.items())), variant)
    return _cached(key, lambda: BandEvaluator(variant=variant, **params))


def band_setup(params: dict, variant: str | None = None, ctx: dict | None = None) -> dict:
    """σ_ideal per frequency and the slot counts of one leg's evaluator (on a worker)."""
    ev = _band_evaluator(params, variant)
    _prepare_worker(ctx)
    return {"sigma_ideal_m2": [float(s) for s in ev.sigma_ideal_m2],
            "n_slots": {fam: int(ev._slot_scene(fam).n_slots) for fam in ("leg", "dihedral")},
            "mitsuba_variant": str(ev.variant), "method": str(ev.method)}


def band_losses(params: dict, family: str, sigma: float, z, variant: str | None = None,
                ctx: dict | None = None):
    """(n, n_freq) loss ratios of rows ``z`` at spread σ (:meth:`BandEvaluator.losses`)."""
    ev = _band_evaluator(params, variant)
    _prepare_worker(ctx)
    return ev.losses(family, sigma, z)


class RemoteBandEvaluator:
    """:class:`~validation.montecarlo.tolerance.BandEvaluator`'s interface on an engine.

    :meth:`losses` splits the rows into chunks (a multiple of the worker's slot count, so that
    the realizations share slot scenes exactly as in one process) and maps them on the engine.
    """

    def __init__(self, engine, leg_m: float, freqs_hz, *, polarization: str = "VV",
                 rays_per_wavelength: float = 10.0, max_bounces: int = 5,
                 orders=(1, 2, 3, 4), leg_mode: str = "common", variant: str | None = None,
                 chunk: int = 256, method: str = "auto"):
        import numpy as np

        self.engine = engine
        self.leg_m = float(leg_m)
        self.freqs_hz = np.atleast_1d(np.asarray(freqs_hz, float))
        self.params = {"leg_m": self.leg_m, "freqs_hz": [float(f) for f in self.freqs_hz],
                       "polarization": polarization,
                       "rays_per_wavelength": float(rays_per_wavelength),
                       "max_bounces": int(max_bounces), "orders": [int(o) for o in orders],
                       "leg_mode": leg_mode, "method": method}
        self.variant = variant
        self.ctx = engine.worker_context()
        setup = engine.map(band_setup, [(self.params, variant, self.ctx)])[0]
        self.sigma_ideal_m2 = np.asarray(setup["sigma_ideal_m2"])
        self.n_slots = setup["n_slots"]
        self.method = setup["method"]
        self.chunk = int(chunk)
        self.solved = 0
        self.solve_seconds = 0.0

    def _rows_per_task(self, family: str) -> int:
        if family == "orientation":
            return self.chunk
        k = self.n_slots["leg" if family == "leg" else "dihedral"]
        return max(k, (self.chunk // k) * k)

    def losses(self, family: str, sigma: float, z):
        import time

        import numpy as np

        t0 = time.perf_counter()
        n = len(z)
        if n == 0:
            return np.empty((0, len(self.freqs_hz)))
        step = self._rows_per_task(family)
        items = [(self.params, family, float(sigma), np.asarray(z[a:a + step]), self.variant,
                  self.ctx) for a in range(0, n, step)]
        out = np.concatenate(self.engine.map(band_losses, items), axis=0)
        self.solved += n
        self.solve_seconds += time.perf_counter() - t0
        return out


def distributed_tolerance_table(engine, config, *, progress=None,
                                variant: str | None = None) -> list[dict]:
    """:func:`~validation.montecarlo.tolerance.tolerance_table` with every search at once.

    One client thread per (leg, family) search, each with its own
    :class:`RemoteBandEvaluator` (its counters are its own); the searches' solves are chunks on
    the engine's workers. The draws are the same ``standard_draws(seed, 0, n)``, and the chunks
    share slot scenes as one process does, so the records equal the in-process ones (to the
    solver's float round-off). ``seconds`` of a leg: the wall time until its last search ended.
    Progress: one line, label ``"tolerance"``.
    """
    import copy
    import time
    from concurrent.futures import ThreadPoolExecutor

    from validation.montecarlo import tolerance as tol
    from validation.montecarlo.campaign import standard_draws

    n = int(config.realizations)
    z = standard_draws(config.seed, 0, n)
    required = tol.required_passes(n, config.confidence, config.conservative, config.cp_level)
    freqs = config.frequencies_hz()
    t0 = time.perf_counter()
    base = {leg: RemoteBandEvaluator(engine, leg, freqs, polarization=config.polarization,
                                     rays_per_wavelength=config.rays_per_wavelength,
                                     max_bounces=config.max_bounces,
                                     orders=config.order_list(), leg_mode=config.leg_mode,
                                     variant=variant, method=config.method)
            for leg in config.legs_m}
    import threading

    lock = threading.Lock()

    def cb(k: int) -> None:
        if progress is not None:
            with lock:
                progress("tolerance", k)

    def one(leg, fam):
        ev = copy.copy(base[leg])
        ev.solved, ev.solve_seconds = 0, 0.0
        r = tol.search_family(ev, fam, z, config.threshold, required,
                              confidence=config.confidence, cp_level=config.cp_level,
                              rtol=config.rtol, verify=config.verify, progress=cb)
        return r, time.perf_counter() - t0

    jobs = [(leg, fam) for leg in config.legs_m for fam in config.families]
    pool = ThreadPoolExecutor(max_workers=len(jobs))
    try:
        done = dict(zip(jobs, pool.map(lambda j: one(*j), jobs), strict=True))
    except BaseException:  # Ctrl-C or a failed search: stop the others' chunks, do not wait
        pool.shutdown(wait=False, cancel_futures=True)
        engine.cancel_all()
        raise
    pool.shutdown()
    records = []
    for leg in config.legs_m:
        results = {fam: done[(leg, fam)][0] for fam in config.families}
        rec = tol._record(config, leg, freqs, results, required, base[leg])
        rec["seconds"] = max(done[(leg, fam)][1] for fam in config.families)
        records.append(rec)
    return records

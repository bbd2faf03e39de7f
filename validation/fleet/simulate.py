"""The fleet simulator: N cars, M reflectors along one road, D days, on the drive-by physics.

**Road and routes** (:func:`routes`, the setup stream ``seeds.stream(seed, 2³¹ − 1, 0)``):
M reflectors at the scenario's spacing (appendix A: 66.243 m). Car i drives its own stretch,
reflectors ``route_start[i] … route_stop[i] − 1``: a contiguous run of about
:data:`ROUTE_FRACTION` of the road (length uniform in 0.5 … 1.5 times that), centred on a
uniformly drawn reflector and clipped to the road. The car–reflector graph must be connected
(the offsets' gauge is then one constant per term): the stretches, sorted by start, must cover
the road and each overlap the union of those before it. A draw that is not is redrawn (up to
:data:`ROUTE_TRIES` times); failing that, the first cars of a seeded permutation are laid end to
end with one shared reflector (every car is given the whole road when there are too few).
Each car has a speed class (:data:`validation.fleet.templates.SPEEDS_KMH`, 25 % trucks at
90 km/h, 75 % cars at 130 km/h).

**Passes per day** are fixed (uniform chunks): ``passes_per_day`` P, by default Σ_i of the
route lengths, i.e. every car drives its stretch once a day (10⁴ cars × 10³ reflectors with a
third of the road each: P ≈ 3.3·10⁶, 10⁸ passes in 30 days; 200 × 50: P ≈ 3.3·10³). A day's
drives: the cars in seeded random order, the order repeated as often as P needs, drives taken
until P passes are reached (the last one cut short: it left the road). With the default P
every car drives exactly once a day; 2 Σ len: twice; fewer: a random subset of the fleet.
Each drive has a lane (uniform over the road's lanes) and a start hour uniform over the day
(the drive ends before midnight); pass k of a drive is at start + (k + ½) spacing / speed.

**A pass** (all of a day's passes at once, vectorised): its template t = (lane, speed) from
:mod:`validation.fleet.templates` (the drive-by physics once per lane and speed), its true
level c = Q_i(d) · L_j,t · 10^((r_fault + w + film)/10) relative to the nominal prediction —
Q_i the car's health (faults), L_j,t the reflector's own loss factor over that pass
(manufacturing and installation, or its misaligned pose), the reflector's dB faults, the
hour's wet radome and the reflector's own water film (:mod:`validation.fleet.weather`). The
pass statistic x̄ = c + √(c var_a + var_b) z (z standard normal: the extended model's
sufficient statistic at the true level), and

    y_db = model_db + 10 log₁₀ max(x̄, 10⁻⁶)   (NaN when c < −headroom_db: not detected)

so y_db = model_db + q + r + w + e with e ≈ N(0, sd_db²) at the nominal level.

**Seeding.** Setup draws (routes, speed classes, rain schedule; the installation poses in the
templates) from streams keyed (2³¹ − 1, k); day d from ``seeds.stream(seed, d)`` alone: a day's
passes depend neither on the engine, nor on the worker, nor on which days ran before (resume).

**Engine.** :func:`run_fleet` runs the missing days (:func:`validation.compute.store.
pending_chunks`) as tasks on the current :mod:`validation.compute` engine (in-process by
default; ``--workers N``, ``--scheduler ADDR``) and writes each into its region of the store
(:mod:`validation.fleet.store`) as it arrives; one day in memory per task (10⁴ × 10³: ~0.4 GB).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from geometry.errors import InputError
from validation.compute import seeds
from validation.fleet import store as fleet_store
from validation.fleet import weather
from validation.fleet.faults import Faults

#: Mean share of the road a car's stretch covers; route redraws before the deterministic tiling.
ROUTE_FRACTION = 1.0 / 3.0
ROUTE_TRIES = 20
#: The setup streams' first key (days use keys 0 … D − 1).
SETUP_KEY = 2**31 - 1
#: Limits of the command line.
MAX_CARS, MAX_REFLECTORS, MAX_DAYS = 10**6, 10**5, 3660
MAX_PASSES_PER_DAY = 2 * 10**7
TINY = 1e-6


def routes(rng: np.random.Generator, n_cars: int, n_reflectors: int,
           fraction: float = ROUTE_FRACTION) -> tuple[np.ndarray, np.ndarray, bool]:
    """(route_start, route_stop, drawn): each car's stretch; ``drawn`` False when the tiling
    fallback was needed (see the module docs)."""
    N, M = int(n_cars), int(n_reflectors)
    for _ in range(ROUTE_TRIES):
        length = np.clip(np.rint(M * fraction * rng.uniform(0.5, 1.5, N)), min(2, M), M)
        centre = rng.integers(0, M, N)
        start = np.clip(centre - length.astype(int) // 2, 0, M)
        stop = np.clip(start + length.astype(int), 0, M)
        start = np.minimum(start, np.maximum(stop - 1, 0))
        start = np.where(stop - start < 1, stop - 1, start)
        if connected(start, stop, M):
            return start.astype(np.int32), stop.astype(np.int32), True
    order = rng.permutation(N)
    lt = max(2, int(round(M * fraction)))
    k = math.ceil(max(M - 1, 1) / (lt - 1))
    start = np.zeros(N, int)
    stop = np.full(N, M)
    if k <= N:
        # the k tiling cars cover the road end to end; the others keep a random stretch
        start = np.clip(rng.integers(0, M, N) - lt // 2, 0, max(M - lt, 0))
        stop = np.minimum(start + lt, M)
        for i, car in enumerate(order[:k]):
            start[car] = min(i * (lt - 1), max(M - lt, 0))
            stop[car] = M if i == k - 1 else min(start[car] + lt, M)
    return start.astype(np.int32), stop.astype(np.int32), False


def connected(start, stop, n_reflectors: int) -> bool:
    """Is the car–reflector graph of these stretches connected (and every reflector seen)?"""
    order = np.argsort(start, kind="stable")
    s, e = np.asarray(start)[order], np.asarray(stop)[order]
    if s.size == 0 or s[0] != 0:
        return False
    reach = np.maximum.accumulate(e)
    return bool(np.all(s[1:] < reach[:-1]) and reach[-1] >= n_reflectors)


@dataclass
class FleetSetup:
    """Everything a day task needs (small, picklable: shipped with every task)."""

    n_cars: int
    n_reflectors: int
    n_days: int
    seed: int
    passes_per_day: int
    route_start: np.ndarray
    route_stop: np.ndarray
    speed_index: np.ndarray
    n_lanes: int
    speeds_kmh: list
    spacing_m: float
    faults: Faults
    rain: dict
    model_db: np.ndarray | None = None
    var_a: np.ndarray | None = None
    var_b: np.ndarray | None = None
    headroom_db: np.ndarray | None = None
    sd_db: np.ndarray | None = None
    loss: np.ndarray | None = None
    tilted: dict = field(default_factory=dict)
    base_db: np.ndarray | None = None
    tilt_db: dict = field(default_factory=dict)
    film: weather.FilmLoss | None = None
    routes_drawn: bool = True
    config: str = "appendix-a"
    fingerprint: str = ""
    templates_info: list = field(default_factory=list)
    physics_info: dict = field(default_factory=dict)


def _check_counts(n_cars, n_reflectors, n_days, seed, rain_days, passes_per_day) -> None:
    for opt, v, top in (("--cars", n_cars, MAX_CARS), ("--reflectors", n_reflectors,
                                                        MAX_REFLECTORS),
                        ("--days", n_days, MAX_DAYS)):
        if isinstance(v, bool) or int(v) != v or not 1 <= int(v) <= top:
            raise InputError(opt, f"must be a whole number within [1, {top}]", v)
    if int(seed) < 0:
        raise InputError("--seed", "must be >= 0", seed)
    if not 0 <= int(rain_days) <= int(n_days):
        raise InputError("--rain-days", f"must be within [0, {n_days}] (--days)", rain_days)
    if passes_per_day is not None and not 1 <= int(passes_per_day) <= MAX_PASSES_PER_DAY:
        raise InputError("--passes-per-day", f"must be a whole number within [1, "
                         f"{MAX_PASSES_PER_DAY}]", passes_per_day)


def plan(n_cars: int, n_reflectors: int, n_days: int, seed: int, faults=(), rain_days: int = 0,
         passes_per_day: int | None = None, config: str = "appendix-a") -> FleetSetup:
    """The cheap part of the setup (no solve): checks, faults, routes, rain, fingerprint."""
    _check_counts(n_cars, n_reflectors, n_days, seed, rain_days, passes_per_day)
    N, M, D = int(n_cars), int(n_reflectors), int(n_days)
    parsed = Faults.parse(list(faults or ()), N, M, D)
    rng = seeds.stream(seed, SETUP_KEY, 0)
    start, stop, drawn = routes(rng, N, M)
    from validation.fleet.templates import SPEED_SHARE, SPEEDS_KMH

    speed_index = rng.choice(len(SPEEDS_KMH), size=N, p=np.asarray(SPEED_SHARE)).astype(np.int8)
    rain = weather.rain_schedule(seeds.stream(seed, SETUP_KEY, 2), D, int(rain_days))
    P = int(passes_per_day) if passes_per_day is not None else int((stop - start).sum())
    setup = FleetSetup(N, M, D, int(seed), P, start, stop, speed_index, 0, list(SPEEDS_KMH),
                       0.0, parsed, rain, routes_drawn=drawn, config=str(config))
    setup.fingerprint = fingerprint(setup)
    return setup


def fingerprint(setup: FleetSetup) -> str:
    """What a resumed store must share with the request (JSON text)."""
    return json.dumps({"format": fleet_store.FORMAT, "n_cars": setup.n_cars,
                       "n_reflectors": setup.n_reflectors, "n_days": setup.n_days,
                       "seed": setup.seed, "passes_per_day": setup.passes_per_day,
                       "faults": [f.text for f in setup.faults.items],
                       "rain_days": sorted(setup.rain), "config": setup.config},
                      sort_keys=True)


def add_physics(setup: FleetSetup, cfg=None, progress=None) -> FleetSetup:
    """The pass templates (the drive-by physics, in this process) and the film-loss table."""
    from validation.driveby import config as dcfg
    from validation.fleet import templates

    cfg = dcfg.load(setup.config) if cfg is None else cfg
    tpl = templates.build(cfg, setup.seed, setup.n_reflectors, setup.faults.tilt_set(),
                          progress=progress)
    setup.n_lanes = len(tpl.lanes)
    setup.speeds_kmh = list(tpl.speeds_kmh)
    setup.spacing_m = tpl.spacing_m
    setup.model_db, setup.var_a, setup.var_b = tpl.model_db, tpl.var_a, tpl.var_b
    setup.headroom_db, setup.sd_db = tpl.headroom_db, tpl.sd_db
    setup.loss, setup.tilted = tpl.loss, tpl.tilted
    setup.base_db = tpl.base_db()
    setup.tilt_db = {k: tpl.tilt_db(*k) for k in tpl.tilted}
    setup.film = weather.FilmLoss(tpl.freq_hz)
    setup.templates_info = tpl.describe()
    setup.physics_info = {**tpl.info, "pool_patterns": templates.N_POOL,
                          "film_loss_source": setup.film.source}
    return setup


def _drives(rng, setup: FleetSetup):
    """(car, offset within its stretch, drive index, number of drives) of the day's P passes."""
    P, N = setup.passes_per_day, setup.n_cars
    lens = (setup.route_stop - setup.route_start).astype(np.int64)
    cycles = int(math.ceil(P / max(int(lens.sum()), 1)))
    order = np.argsort(rng.random((cycles, N)), axis=1).ravel()
    cum = np.cumsum(lens[order])
    k = int(np.searchsorted(cum, P))  # the drive that reaches P
    cars = order[:k + 1]
    dl = lens[cars].copy()
    dl[-1] = P - (cum[k - 1] if k > 0 else 0)
    first = np.concatenate([[0], np.cumsum(dl)[:-1]])
    drive = np.repeat(np.arange(cars.size), dl)
    offset = np.arange(P) - first[drive]
    return cars, dl, drive, offset


def simulate_day(setup: FleetSetup, day: int) -> dict:
    """All passes of ``day``: ``{"start": day, "stop": day + 1, "values": {...}}``."""
    rng = seeds.stream(setup.seed, int(day))
    d, M = int(day), setup.n_reflectors
    cars, dl, drive, offset = _drives(rng, setup)
    n_drv = cars.size
    lane = rng.integers(1, setup.n_lanes + 1, n_drv)
    sidx = setup.speed_index[cars].astype(np.int64)
    v_kmh = np.asarray(setup.speeds_kmh, float)[sidx]
    hours_per_pass = setup.spacing_m / (v_kmh / 3.6) / 3600.0
    duration = dl * hours_per_pass
    start_h = rng.uniform(0.0, 1.0, n_drv) * np.maximum(24.0 - duration, 0.0)
    car = cars[drive]
    refl = setup.route_start[car].astype(np.int64) + offset
    t_h = start_h[drive] + (offset + 0.5) * hours_per_pass[drive]
    time_h = np.minimum(t_h, 24.0 - 1e-3).astype(np.float32)
    hour = np.floor(time_h).astype(np.int64)
    tpl = (lane[drive] - 1) * len(setup.speeds_kmh) + sidx[drive]
    # truth of the day
    q_db = setup.faults.car_db(d)
    r_fault = setup.faults.reflector_db(d)
    loss = setup.loss
    r_true = setup.base_db + r_fault
    tilts = setup.faults.tilts(d)
    if tilts:
        loss = loss.copy()
        for j, deg in tilts.items():
            key = (j, round(deg, 12))
            loss[:, j] = setup.tilted[key]
            r_true[j] += setup.tilt_db[key]
    w_bin = np.zeros(fleet_store.HOURS)
    film_db = np.zeros((fleet_store.HOURS, M))
    rain = setup.rain.get(d)
    if rain:
        hrs = np.asarray(rain["hours"], int)
        thick = weather.draw_films_um(rng, rain["intensity"], M)
        film_db[hrs] = -setup.film(thick)
        w_bin[hrs] = -weather.radome_loss_db(rain["intensity"]) + film_db[hrs].mean(axis=1)
        radome = np.zeros(fleet_store.HOURS)
        radome[hrs] = -weather.radome_loss_db(rain["intensity"])
    else:
        radome = np.zeros(fleet_store.HOURS)
    level_db = q_db[car] + r_fault[refl] + radome[hour] + film_db[hour, refl]
    mu = 10.0 ** (level_db / 10.0) * loss[tpl, refl]
    var = mu * setup.var_a[tpl] + setup.var_b[tpl]
    x = mu + np.sqrt(var) * rng.standard_normal(mu.size)
    detected = 10.0 * np.log10(mu) + setup.headroom_db[tpl] >= 0.0
    y = np.where(detected, setup.model_db[tpl] + 10.0 * np.log10(np.maximum(x, TINY)), np.nan)
    values = {
        "day": np.full(mu.size, d, np.int16), "time_h": time_h,
        "car": car.astype(np.int32), "reflector": refl.astype(np.int32),
        "weather_bin": (d * fleet_store.HOURS + hour).astype(np.int32),
        "lane": lane[drive].astype(np.int8), "y_db": y.astype(np.float32),
        "model_db": setup.model_db[tpl].astype(np.float32),
        "sd_db": setup.sd_db[tpl].astype(np.float32),
        "true_q_db": q_db.astype(np.float32), "true_r_db": r_true.astype(np.float32),
        "true_w_db": w_bin.astype(np.float32), "true_film_db": film_db.astype(np.float32),
    }
    return {"start": d, "stop": d + 1, "values": values}


def day_task(setup: FleetSetup, day: int, ctx: dict | None = None) -> dict:
    """One day on an engine's worker (the version check first)."""
    from validation.compute import prepare_worker

    prepare_worker(ctx)
    return simulate_day(setup, day)


# -- the store ---------------------------------------------------------------------------------

def store_attrs(setup: FleetSetup) -> dict:
    from rcs_solver.api import git_commit, package_version
    from validation.compute import cornercal_version

    return {
        "n_cars": setup.n_cars, "n_reflectors": setup.n_reflectors, "n_days": setup.n_days,
        "seed": setup.seed, "q_nominal": 1.0, "passes_per_day": setup.passes_per_day,
        "faults": setup.faults.to_json(),
        "rain_days": json.dumps(sorted(setup.rain)),
        "rain_hours": json.dumps({str(k): v["hours"] for k, v in sorted(setup.rain.items())}),
        "templates": json.dumps(setup.templates_info),
        "physics": json.dumps(setup.physics_info, default=str),
        "config": setup.config, "spacing_m": setup.spacing_m,
        "freq_hz": float(setup.physics_info.get("freq_hz", 77e9)),
        "lanes": setup.n_lanes, "speeds_kmh": json.dumps(setup.speeds_kmh),
        "routes_drawn": int(setup.routes_drawn),
        "fingerprint": setup.fingerprint,
        "fingerprint_sha256": hashlib.sha256(setup.fingerprint.encode()).hexdigest(),
        "package_version": package_version(), "git_commit": git_commit(),
        "cornercal_version": cornercal_version(), "elapsed_s": 0.0, "complete": 0,
        # the operator's prior of a clean reflector's level (the estimator's r prior): the
        # manufactured population's mean and spread in dB, floored at 0.1 dB
        **({} if setup.base_db is None else {
            "r_prior_mean_db": float(np.mean(setup.base_db)),
            "r_prior_sd_db": float(max(np.std(setup.base_db), 0.1))}),
    }


def _statics(setup: FleetSetup) -> dict:
    S = fleet_store
    return {
        "route_start": ((S.CARS,), setup.route_start.astype(np.int32),
                        {"long_name": "first reflector of the car's stretch"}),
        "route_stop": ((S.CARS,), setup.route_stop.astype(np.int32),
                       {"long_name": "one past the last reflector of the car's stretch"}),
        "speed_kmh": ((S.CARS,), np.asarray(setup.speeds_kmh, np.float32)[setup.speed_index],
                      {"units": "km/h"}),
        "reflector_base_db": ((S.REFLECTORS,), setup.base_db.astype(np.float32),
                              {"units": "dB", "long_name": "own manufacturing/installation "
                               "level, lane mean"}),
    }


def check_existing(setup: FleetSetup, option: str = "--out"):
    """A check for :meth:`FleetStore.open_or_create`: resume only the same simulation."""
    def check(attrs: dict, path: Path) -> None:
        if not fleet_store.is_fleet(attrs):
            raise InputError(option, "exists and is not a cornercal fleet store; refusing to "
                             "overwrite it (choose another --out)", str(path))
        if attrs.get("fingerprint") != setup.fingerprint:
            theirs = json.loads(attrs.get("fingerprint") or "{}")
            mine = json.loads(setup.fingerprint)
            diff = [k for k in mine if theirs.get(k) != mine[k]]
            raise InputError(option, "exists and holds another fleet simulation (it differs in "
                             f"{', '.join(diff) or 'its fingerprint'}); rerun with its options "
                             "to resume it, or choose another --out", str(path))
    return check


def pending_days(out) -> list[int] | None:
    """The days an existing store still lacks (None: no store there)."""
    import zarr

    path = Path(out)
    if not path.exists():
        return None
    group = zarr.open_group(str(path), mode="r", zarr_format=2)
    done = np.asarray(group["done"][:]).astype(bool)
    return [int(d) for d in np.flatnonzero(~done)]


def run_fleet(setup: FleetSetup, out, *, engine=None, cfg=None, progress=None,
              on_day=None) -> dict:
    """Simulate the days ``out`` still lacks on ``engine`` (default: the current one).

    ``progress(message)``: stage lines; ``on_day(n)``: after each day is written (a bar).
    Returns the summary (path, passes, days, days_run, seed, faults, seconds).
    """
    from validation import compute
    from validation.compute import store as chunked

    t0 = time.perf_counter()
    out = chunked.check_out(Path(out), "--out")
    if not chunked.is_zarr(out):
        raise InputError("--out", "a Zarr store name ending in .zarr", str(out))
    check = check_existing(setup, "--out")
    if out.exists():  # refuse a foreign or different store before any physics
        check(chunked.zarr_attrs(out, "cornercal fleet", "--out"), out)
    todo = pending_days(out)
    if todo is None or todo:
        if setup.model_db is None:
            add_physics(setup, cfg, progress)

    def new():
        return fleet_store.new_dataset(store_attrs(setup), _statics(setup),
                                       setup.passes_per_day, setup.n_days, setup.n_cars,
                                       setup.n_reflectors)

    st = fleet_store.FleetStore.open_or_create(out, new=new, check=check)
    todo = chunked.pending_chunks(st.done, setup.n_days, lambda c: (c, c + 1))
    eng = compute.current() if engine is None else engine
    if todo:
        if progress:
            progress(f"{len(todo)} of {setup.n_days} days to simulate on {eng.name}, "
                     f"{setup.passes_per_day} passes a day")
        ctx = eng.worker_context() if getattr(eng, "distributed", False) else {}
        token = uuid.uuid4().hex[:8]
        items = [(setup, d, ctx) for d in todo]
        keys = [f"fleet-day-{d}-{token}" for d in todo]
        st.update_attrs({"engine": json.dumps(eng.describe())})
        try:
            chunked.fill(st, eng, day_task, items, keys, values="values", progress=on_day)
        except BaseException:
            if hasattr(eng, "cancel_all"):
                eng.cancel_all()
            raise
    st.finalize()
    return {"out": str(out), "passes": setup.passes_per_day * setup.n_days,
            "passes_per_day": setup.passes_per_day, "days": setup.n_days,
            "days_run": len(todo), "cars": setup.n_cars, "reflectors": setup.n_reflectors,
            "seed": setup.seed, "faults": [f.text for f in setup.faults.items],
            "rain_days": sorted(setup.rain), "complete": bool(st.done.all()),
            "seconds": time.perf_counter() - t0}


def simulate_fleet(out, n_cars: int, n_reflectors: int, n_days: int, seed: int, faults=(),
                   rain_days: int = 0, passes_per_day: int | None = None,
                   config: str = "appendix-a", progress=None, on_day=None, engine=None
                   ) -> dict:
    """:func:`plan` then :func:`run_fleet` (the library form of ``cornercal fleet simulate``)."""
    setup = plan(n_cars, n_reflectors, n_days, seed, faults, rain_days, passes_per_day, config)
    return run_fleet(setup, out, engine=engine, progress=progress, on_day=on_day)

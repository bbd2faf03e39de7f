"""The fleet store: every pass of every car by every reflector, one Zarr chunk per day.

Written by :func:`validation.fleet.simulate.run_fleet` (``cornercal fleet simulate``), read by
the joint estimator (:func:`open_fleet`, dask-backed: a day at a time). Zarr format 2 through
:mod:`validation.compute.store`: created whole (every variable preallocated, unwritten) in a
temporary folder renamed into place, each day written into its own region (its passes, its
truth rows), then its ``done`` entry; a rerun computes the days not done.

Layout (names are the estimator's contract; ``FORMAT`` = ``cornercal-fleet/1``):

==================  ======================  =======  ==========================================
variable            dimensions              dtype    meaning
==================  ======================  =======  ==========================================
``day``             pass                    int16    day of the pass (0 … n_days − 1)
``time_h``          pass                    float32  hour of day, 0 ≤ t < 24
``car``             pass                    int32    car ID (0 … n_cars − 1)
``reflector``       pass                    int32    reflector ID (0 … n_reflectors − 1)
``weather_bin``     pass                    int32    day × 24 + floor(time_h)
``lane``            pass                    int8     lane of the drive (1 = next to the ESL)
``y_db``            pass                    float32  measured pass level, dB re σ_ideal
                                                     (NaN: not detected)
``model_db``        pass                    float32  predicted level of the pass (nominal
                                                     reflector, range, two-ray F⁴, atmosphere)
``sd_db``           pass                    float32  std of y_db's noise at the nominal level
                                                     (delta method of 1/Σ w)
``true_q_db``       days, cars              float32  truth: the car's radar health, dB
``true_r_db``       days, reflectors        float32  truth: the reflector's condition, dB
                                                     (own manufacturing/installation level +
                                                     faults)
``true_w_db``       weather_bins            float32  truth: common weather term of each hour
                                                     (wet radome + mean film loss)
``true_film_db``    weather_bins,           float32  truth: each reflector's own film loss
                    reflectors
``route_start``,    cars                    int32    the car's stretch of road: reflectors
``route_stop``                                       route_start … route_stop − 1
``speed_kmh``       cars                    float32  the car's speed class
``reflector_base_db`` reflectors            float32  its manufacturing/installation level (dB,
                                                     lane mean)
``done``            days                    int8     1 when the day is written
==================  ======================  =======  ==========================================

so that ``y_db = model_db + true_q_db[day, car] + true_r_db[day, reflector] +
true_w_db[weather_bin] + (film deviation) + e`` with e of std ≈ ``sd_db`` (at a lower level the
noise in dB grows as 1/√level: the simulation draws it at the true level). The truth
dimensions are named ``days``, ``cars``, ``reflectors``, ``weather_bins`` because ``day``,
``car``, ``reflector`` and ``weather_bin`` are the per-pass variables. Each day's passes are
contiguous: pass ``d × passes_per_day … (d + 1) × passes_per_day − 1``, one Zarr chunk.

Attributes: ``format``, ``n_cars``, ``n_reflectors``, ``n_days``, ``seed``, ``q_nominal``
(1.0), ``passes_per_day``, ``faults`` (JSON list), ``rain_days`` (JSON list), ``rain_hours``
(JSON {day: [hours]}), ``templates`` (JSON: lane, speed, model_db, sd_db, headroom per pass
template), ``config``, ``spacing_m``, ``freq_hz``, ``package_version``, ``git_commit``,
``cornercal_version``, ``engine``, ``elapsed_s``, ``complete``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

from geometry.errors import InputError
from validation.compute import store as chunked

FORMAT = "cornercal-fleet/1"
TITLE = "cornercal fleet simulation"
PASS, DAYS, CARS, REFLECTORS, BINS = "pass", "days", "cars", "reflectors", "weather_bins"
HOURS = 24

#: Per-pass variables: dtype, fill value of an unwritten entry, attributes.
PASS_VARS = {
    "day": (np.int16, -1, {"long_name": "day of the pass"}),
    "time_h": (np.float32, np.nan, {"units": "h", "long_name": "hour of day"}),
    "car": (np.int32, -1, {"long_name": "car ID"}),
    "reflector": (np.int32, -1, {"long_name": "reflector ID"}),
    "weather_bin": (np.int32, -1, {"long_name": "day * 24 + floor(time_h)"}),
    "lane": (np.int8, -1, {"long_name": "lane (1 = next to the emergency lane)"}),
    "y_db": (np.float32, np.nan, {"units": "dB", "long_name": "measured pass level re "
                                  "sigma_ideal (NaN: not detected)"}),
    "model_db": (np.float32, np.nan, {"units": "dB", "long_name": "predicted pass level"}),
    "sd_db": (np.float32, np.nan, {"units": "dB", "long_name": "noise std of y_db at the "
                                   "nominal level"}),
}
#: Truth variables written per day: dimensions.
TRUTH_VARS = {
    "true_q_db": (DAYS, CARS),
    "true_r_db": (DAYS, REFLECTORS),
    "true_w_db": (BINS,),
    "true_film_db": (BINS, REFLECTORS),
}
TRUTH_ATTRS = {
    "true_q_db": {"units": "dB", "long_name": "true radar health 10 log10 Q"},
    "true_r_db": {"units": "dB", "long_name": "true reflector condition"},
    "true_w_db": {"units": "dB", "long_name": "true common weather term"},
    "true_film_db": {"units": "dB", "long_name": "true water-film loss of each reflector"},
}


def new_dataset(attrs: dict, statics: dict, passes_per_day: int, n_days: int, n_cars: int,
                n_reflectors: int) -> tuple[xr.Dataset, dict]:
    """The template store (lazy, unwritten variables) and its encoding (one day per chunk)."""
    import dask.array as da

    P, D = int(passes_per_day), int(n_days)
    sizes = {PASS: P * D, DAYS: D, CARS: int(n_cars), REFLECTORS: int(n_reflectors),
             BINS: HOURS * D}
    chunk = {PASS: P, DAYS: 1, CARS: int(n_cars), REFLECTORS: int(n_reflectors), BINS: HOURS}
    data, encoding = {}, {}
    for name, (dtype, fill, a) in PASS_VARS.items():
        data[name] = ((PASS,), da.full(sizes[PASS], fill, dtype=dtype, chunks=P), a)
        encoding[name] = {"chunks": (P,)}  # integers: no fill value (they stay integers)
    for name, dims in TRUTH_VARS.items():
        shape = tuple(sizes[d] for d in dims)
        ch = tuple(chunk[d] for d in dims)
        data[name] = (dims, da.full(shape, np.nan, dtype=np.float32, chunks=ch),
                      TRUTH_ATTRS[name])
        encoding[name] = {"chunks": ch}
    data["done"] = ((DAYS,), da.zeros(D, dtype=np.int8, chunks=1), {})
    encoding["done"] = {"chunks": (1,)}
    for name, (dims, values, a) in statics.items():
        data[name] = (dims, values, a)
    ds = xr.Dataset(data)
    ds.attrs.update({"title": TITLE, "format": FORMAT, **attrs})
    return ds, encoding


def create(path: Path, ds: xr.Dataset, encoding: dict) -> None:
    """Write the template (statics included) in a temporary folder, then rename it into
    place: never overwrites a store that appeared meanwhile (:func:`compute.store.create_zarr`)."""
    chunked.create_zarr(path, ds, encoding)


class FleetStore:
    """An open fleet store: region writes of whole days, ``done`` after the values."""

    def __init__(self, path: Path, attrs: dict, done: np.ndarray):
        self.path = Path(path)
        self.attrs = attrs
        self.done = np.asarray(done).astype(bool)
        self.passes_per_day = int(attrs["passes_per_day"])

    @classmethod
    def open_or_create(cls, path, *, new, check, option: str = "--out") -> FleetStore:
        """Reopen ``path`` after ``check(attrs, path)`` (resume), or create it from ``new()``
        (``(dataset, encoding)``)."""
        import zarr

        path = chunked.check_out(Path(path), option)
        if path.exists():
            attrs = chunked.zarr_attrs(path, "cornercal fleet", option)
            check(attrs, path)
            group = zarr.open_group(str(path), mode="r", zarr_format=chunked.ZARR_FORMAT)
            return cls(path, attrs, np.asarray(group["done"][:]))
        ds, encoding = new()
        create(path, ds, encoding)
        return cls(path, dict(ds.attrs), np.zeros(int(ds.sizes[DAYS]), bool))

    def write_chunk(self, start: int, stop: int, values: dict, seconds: float) -> None:
        """Write days ``start … stop − 1`` (one, from the day task) and then their ``done``."""
        P = self.passes_per_day
        region = {PASS: slice(start * P, stop * P), DAYS: slice(start, stop),
                  BINS: slice(start * HOURS, stop * HOURS)}
        data = {name: ((PASS,), np.asarray(values[name], dtype=PASS_VARS[name][0]))
                for name in PASS_VARS}
        for name, dims in TRUTH_VARS.items():
            arr = np.asarray(values[name], np.float32)
            if dims[0] == DAYS:
                arr = arr.reshape((stop - start,) + arr.shape[-1:])
            data[name] = (dims, arr)
        xr.Dataset(data).to_zarr(self.path, region=region, mode="r+", consolidated=False,
                                 zarr_format=chunked.ZARR_FORMAT)
        xr.Dataset({"done": ((DAYS,), np.ones(stop - start, np.int8))}).to_zarr(
            self.path, region={DAYS: slice(start, stop)}, mode="r+", consolidated=False,
            zarr_format=chunked.ZARR_FORMAT)
        self.done[start:stop] = True
        self.update_attrs({"elapsed_s": float(self.attrs.get("elapsed_s", 0.0)) + seconds})

    def update_attrs(self, attrs: dict) -> None:
        import zarr

        self.attrs.update(attrs)
        zarr.open_group(str(self.path), mode="r+",
                        zarr_format=chunked.ZARR_FORMAT).attrs.update(attrs)

    def finalize(self) -> None:
        if self.done.all() and not int(self.attrs.get("complete", 0)):
            self.update_attrs({"complete": 1})


def is_fleet(attrs: dict) -> bool:
    return attrs.get("format") == FORMAT


def open_fleet(path, option: str = "--input") -> xr.Dataset:
    """The fleet store at ``path`` as a dask-backed Dataset (one chunk per day; nothing is
    loaded). Not a store of ``cornercal fleet simulate``: :class:`InputError` naming
    ``option``."""
    path = Path(path)
    what = ("a fleet store written by cornercal fleet simulate (a .zarr folder of format "
            f"{FORMAT})")
    if not path.is_dir():
        raise InputError(option, f"must be {what}", str(path))
    try:
        attrs = chunked.zarr_attrs(path, "cornercal fleet", option)
    except InputError:
        raise InputError(option, f"must be {what}", str(path)) from None
    if not is_fleet(attrs):
        raise InputError(option, f"must be {what}", f"{path} (format "
                         f"{attrs.get('format', 'none')!r})")
    try:
        return xr.open_zarr(path, consolidated=False, zarr_format=chunked.ZARR_FORMAT)
    except Exception as exc:  # noqa: BLE001 - damaged store
        raise InputError(option, f"must be a readable {what}",
                         f"{path} ({type(exc).__name__})") from None


def json_attr(value) -> str:
    return json.dumps(value, sort_keys=True)

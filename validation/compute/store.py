"""Chunked result stores that many chunks fill in any order, and that a rerun resumes.

A store holds one xarray Dataset along one dimension (``dim``, e.g. ``realization``) whose
length is known up front, cut into chunks of ``chunk_size``, and a ``done`` mask (int8) along
it. What the variables mean is the caller's (:mod:`validation.montecarlo.store` is the campaign
file); this module only knows how they reach the disk:

* **netCDF** (:class:`NetcdfStore`, any path not ending in ``.zarr``): one file, rewritten
  atomically after every chunk (:func:`save_netcdf`: a temporary beside the target, then
  ``os.replace``; never half a file). For small results.
* **Zarr** (:class:`ZarrStore`, ``*.zarr``, a folder; format 2, readable by every Zarr and
  xarray version): created whole with the full axis preallocated (Zarr chunks of
  ``chunk_size`` along ``dim``; the variables named ``lazy`` read as their fill value until
  written) in a temporary folder renamed into place (:func:`create_zarr`: never overwrites a
  store that appeared meanwhile). Each finished chunk is written to its own region
  (``Dataset.to_zarr(region={dim: slice(start, stop)}, mode="r+")``), its values first and
  then its ``done``, so two writers never touch the same Zarr chunk, nothing is appended, and a
  writer killed in between leaves the chunk not done.

Resuming: ``open`` reopens an existing store after the caller's ``check(attrs, path)`` accepted
its attributes (else the caller's :class:`~geometry.errors.InputError`; nothing is changed), and
:func:`pending_chunks` lists the chunks whose ``done`` is not all set: a rerun computes those
only. :func:`fill` runs the missing chunks on an engine (:mod:`validation.compute.engine`) and
writes each result as it arrives. Only the client writes (workers return results; they need no
shared file system).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np
import xarray as xr

from geometry.errors import InputError

NETCDF_ENGINE = "h5netcdf"
ZARR_SUFFIX = ".zarr"
ZARR_FORMAT = 2


def is_zarr(path) -> bool:
    """A path ending in ``.zarr`` is a Zarr store (a folder); anything else netCDF."""
    return Path(path).suffix.lower() == ZARR_SUFFIX


def check_out(path, option: str = "--out") -> Path:
    """The output path must be a file (or ``.zarr`` folder) in an existing, writable folder."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(option, "the output folder must exist", str(parent))
    if not os.access(parent, os.W_OK):
        raise InputError(option, "the output folder must be writable", str(parent))
    if is_zarr(path):
        if path.exists() and not path.is_dir():
            raise InputError(option, "a .zarr store is a folder; this is a file", str(path))
        if path.exists() and not os.access(path, os.W_OK):
            raise InputError(option, "exists and is not writable", str(path))
        return path
    if path.is_dir():
        raise InputError(option, "must be a file path, not a folder", str(path))
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(option, "exists and is not writable", str(path))
    return path


def save_netcdf(ds: xr.Dataset, path) -> None:
    """Write ``ds`` to ``path`` through a temporary in the same folder (atomic replace)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".nc.part", dir=path.parent)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine=NETCDF_ENGINE)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes 0600; give the mode a new file would get
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def read_netcdf(path, what: str, option: str = "--out") -> xr.Dataset:
    """The whole netCDF file, loaded; unreadable: ``InputError`` naming ``what`` it should be."""
    try:
        with xr.open_dataset(path, engine=NETCDF_ENGINE) as ds:
            return ds.load()
    except Exception as exc:  # not netCDF, or damaged
        raise InputError(option, f"exists but is not a readable {what} file; refusing to "
                         "overwrite it", f"{path} ({type(exc).__name__})") from None


def zarr_attrs(path, what: str, option: str = "--out") -> dict:
    """The attributes of the Zarr group at ``path`` (read-only)."""
    import zarr

    try:
        return dict(zarr.open_group(str(path), mode="r", zarr_format=ZARR_FORMAT).attrs)
    except Exception as exc:  # not a Zarr group, or damaged
        raise InputError(option, f"exists but is not a readable {what} store; refusing to "
                         "overwrite it", f"{path} ({type(exc).__name__})") from None


def read_zarr(path, what: str, option: str = "--out") -> xr.Dataset:
    """The whole Zarr store, loaded."""
    zarr_attrs(path, what, option)
    try:
        with xr.open_zarr(path, consolidated=False, zarr_format=ZARR_FORMAT) as ds:
            return ds.load()
    except Exception as exc:  # noqa: BLE001 - damaged store
        raise InputError(option, f"exists but is not a readable {what} store",
                         f"{path} ({type(exc).__name__})") from None


def read(path, what: str, option: str = "--out") -> xr.Dataset:
    """A netCDF file or a Zarr store, loaded."""
    path = Path(path)
    return read_zarr(path, what, option) if is_zarr(path) else read_netcdf(path, what, option)


def zarr_template(ds: xr.Dataset, dim: str, chunk_size: int, lazy: dict
                  ) -> tuple[xr.Dataset, dict]:
    """``ds`` with the variables of ``lazy`` (name → fill value) made lazy, unwritten arrays,
    and the encoding that puts ``chunk_size`` entries of ``dim`` in each Zarr chunk."""
    import dask.array as da

    ds = ds.copy()
    n, c = int(ds.sizes[dim]), int(chunk_size)
    encoding = {}
    for name, var in ds.data_vars.items():
        if name in lazy:
            arr = da.full(n, lazy[name], dtype=var.dtype, chunks=c)
            ds[name] = (var.dims, arr, var.attrs)
        encoding[name] = {"chunks": (c,) + tuple(ds[name].shape[1:])}
    return ds, encoding


def create_zarr(path, ds: xr.Dataset, encoding: dict) -> None:
    """Write the (template) store whole in a temporary folder, then rename it into place."""
    path = Path(path)
    tmp = path.parent / f".{path.name}.part-{uuid.uuid4().hex[:8]}"
    try:
        ds.to_zarr(tmp, mode="w-", compute=False, encoding=encoding, consolidated=False,
                   zarr_format=ZARR_FORMAT)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o777 & ~mask)
        os.rename(tmp, path)  # fails if a store appeared meanwhile: never overwrites
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


class ZarrStore:
    """A Zarr store: chunk-aligned region writes, ``done`` after the values, attributes kept
    current (``elapsed_s`` summed, ``complete`` set when every entry is done)."""

    dim = "realization"
    what = "cornercal"  # the readable-store refusal names it

    def __init__(self, path: Path, attrs: dict, done: np.ndarray):
        self.path = Path(path)
        self.attrs = attrs
        self.done = done.astype(bool)

    @classmethod
    def open_store(cls, path, *, new: Callable[[], xr.Dataset],
                   check: Callable[[dict, Path], None], chunk_size: int, lazy: dict,
                   option: str = "--out"):
        """Reopen ``path`` (after ``check(attrs, path)``), or create it whole from ``new()``
        (the template: variables of ``lazy`` unwritten, ``done`` among them)."""
        import zarr

        path = check_out(Path(path), option)
        if path.exists():
            attrs = zarr_attrs(path, cls.what, option)
            check(attrs, path)
            group = zarr.open_group(str(path), mode="r", zarr_format=ZARR_FORMAT)
            return cls(path, attrs, np.asarray(group["done"][:]))
        ds = new()
        template, encoding = zarr_template(ds, cls.dim, chunk_size, lazy)
        create_zarr(path, template, encoding)
        return cls(path, dict(template.attrs), np.zeros(int(ds.sizes[cls.dim]), bool))

    def write_chunk(self, start: int, stop: int, values: dict, seconds: float) -> None:
        """Write one finished chunk into its own region, then its ``done``, then the times.

        ``done`` is written only after the values are on disk: a writer killed in between
        leaves the chunk not done, and it is computed again on resume.
        """
        n = stop - start
        dim = self.dim
        region = {dim: slice(start, stop)}
        part = {name: ((dim,), np.asarray(v, float)) for name, v in values.items()}
        for data in (part, {"done": ((dim,), np.ones(n, np.int8))}):
            xr.Dataset(data).to_zarr(self.path, region=region, mode="r+", consolidated=False,
                                     zarr_format=ZARR_FORMAT)
        self.done[start:stop] = True
        self.update_attrs({"elapsed_s": float(self.attrs.get("elapsed_s", 0.0)) + seconds})

    def update_attrs(self, attrs: dict) -> None:
        import zarr

        self.attrs.update(attrs)
        zarr.open_group(str(self.path), mode="r+", zarr_format=ZARR_FORMAT).attrs.update(attrs)

    def finalize(self) -> xr.Dataset:
        if self.done.all() and not int(self.attrs.get("complete", 0)):
            self.update_attrs({"complete": 1})
        return read_zarr(self.path, self.what)


def add_time(ds: xr.Dataset, seconds: float) -> None:
    ds.attrs["elapsed_s"] = float(ds.attrs.get("elapsed_s", 0.0)) + float(seconds)


def finalize_netcdf(ds: xr.Dataset, path) -> xr.Dataset:
    """Mark a fully computed Dataset complete (written once more) and return it."""
    if np.asarray(ds["done"].values).all() and not int(ds.attrs.get("complete", 0)):
        ds.attrs["complete"] = 1
        save_netcdf(ds, path)
    return ds


class NetcdfStore:
    """A store in one netCDF file, rewritten atomically after every chunk (small results)."""

    def __init__(self, path: Path, ds: xr.Dataset):
        self.path = Path(path)
        self.ds = ds
        self.attrs = ds.attrs
        self.done = np.asarray(ds["done"].values, dtype=bool).copy()

    def write_chunk(self, start: int, stop: int, values: dict, seconds: float) -> None:
        for name, v in values.items():
            self.ds[name].values[start:stop] = v
        self.ds["done"].values[start:stop] = 1
        self.done[start:stop] = True
        add_time(self.ds, seconds)
        save_netcdf(self.ds, self.path)

    def update_attrs(self, attrs: dict) -> None:
        self.ds.attrs.update(attrs)

    def finalize(self) -> xr.Dataset:
        return finalize_netcdf(self.ds, self.path)


def pending_chunks(done: np.ndarray, n_chunks: int,
                   chunk_range: Callable[[int], tuple[int, int]]) -> list[int]:
    """The chunks (indices) whose ``done`` entries are not all set: what a rerun computes."""
    return [c for c in range(int(n_chunks)) if not done[slice(*chunk_range(c))].all()]


def fill(st, engine, task: Callable, items: list, keys: list | None = None, *,
         values: str = "losses", on_first: Callable[[dict], None] | None = None,
         progress: Callable[[int], None] | None = None) -> None:
    """Run ``task(*item)`` for every item on ``engine`` and write each result as it arrives.

    A result is ``{"start", "stop", values: {name: array}}``; ``on_first(result)`` runs before
    the first write (provenance attributes), ``progress(n)`` after each with the entries just
    written. The seconds stored per chunk are the client's wall time since the previous write,
    so ``elapsed_s`` sums to the session's time. Ctrl-C propagates after the last write.
    """
    t_session = time.perf_counter()
    first = True
    for _, result in engine.map_unordered(task, items, keys):
        if first and on_first is not None:
            on_first(result)
        first = False
        start, stop = result["start"], result["stop"]
        st.write_chunk(start, stop, result[values], time.perf_counter() - t_session)
        t_session = time.perf_counter()
        if progress is not None:
            progress(stop - start)


def export_netcdf(ds: xr.Dataset, path) -> None:
    """Write a (finished) store as one netCDF file, atomically."""
    out = ds.copy()
    out["done"] = out["done"].astype(np.int8)
    for name in out.variables:
        out[name].encoding = {}
    save_netcdf(out, Path(path))

"""The campaign file: one netCDF Dataset, rewritten atomically after every chunk.

Layout (CONVENTIONS.md, "Results on disk"): dimension ``realization``; variables

* ``L_elev`` ... ``L_total`` (realization): the loss factors the campaign solves (units "1"),
  NaN until their chunk is done;
* ``legs_m`` (realization, leg), ``dihedral_errors_rad`` (realization, angle), ``d_theta_rad``,
  ``d_phi_rad``, ``phi_vehicle_rad`` (realization): every sampled parameter, written up front
  (they follow from the seed alone);
* ``done`` (realization, int8): 1 where the loss factors are computed.

Attributes: every :class:`~validation.montecarlo.campaign.CampaignConfig` field (``cfg_*``),
the seed, the argument ``fingerprint``, ``sigma_ideal_m2``, solver provenance, ``complete``,
``elapsed_s`` (summed over sessions) and ``sessions``.

Resuming: :func:`prepare` reopens an existing file only if its fingerprint equals the new
arguments'; otherwise it raises :class:`InputError` and leaves the file untouched. Writes go to
a temporary beside the target and replace it with ``os.replace`` (never half a file), so an
interruption at any moment leaves the last finished chunk on disk.

Zarr (``--out mc.zarr``, a folder; :class:`ZarrCampaign`): the same variables and attributes,
for campaigns that outgrow one machine. The store is created whole, with the full realization
axis preallocated (Zarr chunks of ``chunk_size`` realizations along it: one campaign chunk is
one Zarr chunk; loss factors read NaN and ``done`` 0 until written), in a temporary folder
renamed into place. Each finished chunk is written to its own region
(``Dataset.to_zarr(region={"realization": slice(start, stop)}, mode="r+")``), loss factors and
``done`` together, so two writers never touch the same Zarr chunk and nothing is ever appended
(``append_dim`` races between concurrent writers). Only the client writes (workers return
results, they need no shared file system); the attributes (``elapsed_s``, provenance) are
updated by it after every chunk. Zarr format 2: every Zarr reader understands it, and its
string coordinates (``leg``, ``angle``) have a stable encoding there. Resuming, refusal of a
store made with other arguments and of anything not cornercal's are as for netCDF;
:func:`load` reads both and :func:`export_netcdf` writes a finished campaign as netCDF.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import uuid
from pathlib import Path

import numpy as np
import xarray as xr

from geometry.errors import InputError
from validation.montecarlo.campaign import CampaignConfig, sample
from validation.montecarlo.losses import DESCRIPTIONS, LOSS_FACTORS

KIND = "cornercal Monte Carlo campaign"
ENGINE = "h5netcdf"
ZARR_SUFFIX = ".zarr"
ZARR_FORMAT = 2


def is_zarr(path) -> bool:
    """A campaign path ending in ``.zarr`` is a Zarr store (a folder); anything else netCDF."""
    return Path(path).suffix.lower() == ZARR_SUFFIX


def check_out(path: Path) -> Path:
    """The output path must be a file in an existing, writable folder."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError("--out", "the output folder must exist", str(parent))
    if not os.access(parent, os.W_OK):
        raise InputError("--out", "the output folder must be writable", str(parent))
    if is_zarr(path):
        if path.exists() and not path.is_dir():
            raise InputError("--out", "a .zarr store is a folder; this is a file", str(path))
        if path.exists() and not os.access(path, os.W_OK):
            raise InputError("--out", "exists and is not writable", str(path))
        return path
    if path.is_dir():
        raise InputError("--out", "must be a file path, not a folder", str(path))
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError("--out", "exists and is not writable", str(path))
    return path


def new_dataset(config: CampaignConfig) -> xr.Dataset:
    """The empty campaign: all sampled parameters, NaN loss factors, nothing done."""
    n = int(config.realizations)
    draws = sample(config, 0, n)
    data = {
        "legs_m": (("realization", "leg"), draws.legs_m, {"units": "m",
                   "long_name": "leg lengths (l_x, l_y, l_z)"}),
        "dihedral_errors_rad": (("realization", "angle"), draws.dihedral_errors_rad,
                                {"units": "rad", "long_name": "dihedral errors "
                                 "(δ_xy_yz, δ_yz_zx, δ_zx_xy), positive = obtuse"}),
        "d_theta_rad": (("realization",), draws.d_theta_rad,
                        {"units": "rad", "long_name": "elevation incidence error Δθ"}),
        "d_phi_rad": (("realization",), draws.d_phi_rad,
                      {"units": "rad", "long_name": "azimuth incidence error Δφ"}),
        "phi_vehicle_rad": (("realization",), draws.phi_vehicle_rad,
                            {"units": "rad", "long_name": "azimuth incidence from the vehicle "
                             "position (φ₀ when the vehicle spread is off)"}),
        "done": (("realization",), np.zeros(n, dtype=np.int8),
                 {"units": "1", "long_name": "1 where the loss factors are computed"}),
    }
    for name in LOSS_FACTORS:
        if name in config.factors():
            data[name] = (("realization",), np.full(n, np.nan),
                          {"units": "1", "long_name": DESCRIPTIONS[name],
                           "perturbs": ",".join(sorted(config.factors()[name]))})
    coords = {"realization": np.arange(n), "leg": ["x", "y", "z"],
              "angle": ["xy_yz", "yz_zx", "zx_xy"]}
    attrs = {"title": KIND, "fingerprint": config.fingerprint(), "seed": int(config.seed),
             "loss_factors": ",".join(n for n in LOSS_FACTORS if n in config.factors()),
             "complete": 0, "elapsed_s": 0.0, "sessions": 0,
             "random_streams": "realization i: numpy default_rng(SeedSequence(seed, "
                               "spawn_key=(i,))); draws z_leg(3), z_dihedral(3), z_theta, "
                               "z_phi (standard normal), u_vehicle (uniform)",
             "orientation_model": "incidence (θ₀+Δθ, φ+Δφ) in the reflector frame, φ = φ_vehicle "
                                  "or φ₀"}
    for key, value in config.as_dict().items():
        attrs[f"cfg_{key}"] = value
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _read(path: Path) -> xr.Dataset:
    if is_zarr(path):
        return _read_zarr(path)
    try:
        with xr.open_dataset(path, engine=ENGINE) as ds:
            return ds.load()
    except Exception as exc:  # not netCDF, or damaged
        raise InputError("--out", "exists but is not a readable cornercal Monte Carlo file; "
                         "refusing to overwrite it", f"{path} ({type(exc).__name__})") from None


def prepare(path, config: CampaignConfig) -> xr.Dataset:
    """Open the campaign at ``path`` to resume, or create it (and write it at once)."""
    path = check_out(Path(path))
    if path.exists():
        ds = _read(path)
        _check_same(ds.attrs, config, path)
        ds["done"] = ds["done"].astype(np.int8)
        return ds
    ds = new_dataset(config)
    save(ds, path)
    return ds


def _check_same(attrs, config: CampaignConfig, path: Path) -> None:
    """Refuse a file or store that is not a campaign, or holds one made with other arguments."""
    what = "store" if is_zarr(path) else "file"
    if attrs.get("title") != KIND:
        raise InputError("--out", f"exists and is not a cornercal Monte Carlo {what}; "
                         "refusing to overwrite it", str(path))
    if attrs.get("fingerprint") != config.fingerprint():
        diff = [k for k, v in config.as_dict().items()
                if str(attrs.get(f"cfg_{k}")) != str(v)]
        raise InputError("--out", "already holds a campaign made with different arguments "
                         f"({', '.join(diff) or 'format version'}); use another --out or "
                         f"remove the {what} (nothing was changed)", str(path))


def check(path, config: CampaignConfig) -> Path:
    """Read-only: would :func:`open_campaign` accept ``path`` for ``config``? (else InputError)

    Commands call it before they start a cluster, so that bad arguments cost nothing.
    """
    path = check_out(Path(path))
    if path.exists():
        if is_zarr(path):
            _check_same(_zarr_attrs(path), config, path)
        else:
            _check_same(_read(path).attrs, config, path)
    return path


def save(ds: xr.Dataset, path) -> None:
    """Write ``ds`` to ``path`` through a temporary in the same folder (atomic replace)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".nc.part", dir=path.parent)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine=ENGINE)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes 0600; give the mode a new file would get
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def solver_attrs(info: dict, sessions: int) -> dict:
    """Provenance attributes from a solver's :func:`~validation.montecarlo.tasks.solver_info`."""
    return {
        **info,
        "ideal": "perfect reflector, nominal leg, boresight, same frequency and polarization, "
                 "same solver settings",
        "solver": ("rcs_solver PO with exact polygon beams (rcs_solver.beams_batch)"
                   if info.get("method") == "beams"
                   else "rcs_solver PO-SBR (rcs_solver.campaign slot scenes)"),
        "sessions": int(sessions) + 1,
    }


def set_solver_attrs(ds: xr.Dataset, solver) -> None:
    """Provenance of the solver session (variant, versions, settings, σ_ideal)."""
    from validation.montecarlo.tasks import solver_info

    ds.attrs.update(solver_attrs(solver_info(solver), ds.attrs.get("sessions", 0)))


def add_time(ds: xr.Dataset, seconds: float) -> None:
    ds.attrs["elapsed_s"] = float(ds.attrs.get("elapsed_s", 0.0)) + float(seconds)


def finalize(ds: xr.Dataset, path) -> xr.Dataset:
    """Mark a fully computed campaign complete (written once more) and return it."""
    if np.asarray(ds["done"].values).all() and not int(ds.attrs.get("complete", 0)):
        ds.attrs["complete"] = 1
        save(ds, path)
    return ds


def load(path) -> xr.Dataset:
    """Read a campaign file or Zarr store (for fits and reports)."""
    ds = _read(Path(path))
    if ds.attrs.get("title") != KIND:
        raise InputError("--campaign", "is not a cornercal Monte Carlo file", str(path))
    return ds


# -- Zarr stores -------------------------------------------------------------------------------

def _zarr_attrs(path: Path) -> dict:
    import zarr

    try:
        return dict(zarr.open_group(str(path), mode="r", zarr_format=ZARR_FORMAT).attrs)
    except Exception as exc:  # not a Zarr group, or damaged
        raise InputError("--out", "exists but is not a readable cornercal Monte Carlo store; "
                         "refusing to overwrite it", f"{path} ({type(exc).__name__})") from None


def _read_zarr(path: Path) -> xr.Dataset:
    _zarr_attrs(path)
    try:
        with xr.open_zarr(path, consolidated=False, zarr_format=ZARR_FORMAT) as ds:
            return ds.load()
    except Exception as exc:  # noqa: BLE001 - damaged store
        raise InputError("--out", "exists but is not a readable cornercal Monte Carlo store",
                         f"{path} ({type(exc).__name__})") from None


def _zarr_template(config: CampaignConfig) -> tuple[xr.Dataset, dict]:
    """The new campaign with lazy (unwritten) loss factors and ``done``, and its encoding."""
    import dask.array as da

    ds = new_dataset(config)
    n, c = int(config.realizations), int(config.chunk_size)
    encoding = {}
    for name, var in ds.data_vars.items():
        if name == "done" or name in LOSS_FACTORS:
            fill = 0 if name == "done" else np.nan
            lazy = da.full(n, fill, dtype=var.dtype, chunks=c)
            ds[name] = (var.dims, lazy, var.attrs)
        encoding[name] = {"chunks": (c,) + tuple(ds[name].shape[1:])}
    return ds, encoding


class ZarrCampaign:
    """A campaign in a Zarr store: chunk-aligned region writes, attributes kept current."""

    def __init__(self, path: Path, attrs: dict, done: np.ndarray):
        self.path = Path(path)
        self.attrs = attrs
        self.done = done.astype(bool)

    @classmethod
    def open(cls, path, config: CampaignConfig) -> ZarrCampaign:
        """Reopen ``path`` to resume, or create it whole (temporary folder, then rename)."""
        import zarr

        path = check_out(Path(path))
        if path.exists():
            attrs = _zarr_attrs(path)
            _check_same(attrs, config, path)
            group = zarr.open_group(str(path), mode="r", zarr_format=ZARR_FORMAT)
            return cls(path, attrs, np.asarray(group["done"][:]))
        ds, encoding = _zarr_template(config)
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
        return cls(path, dict(ds.attrs), np.zeros(int(config.realizations), bool))

    def write_chunk(self, start: int, stop: int, losses: dict, seconds: float) -> None:
        """Write one finished chunk into its own region, then its ``done``, then the times.

        ``done`` is written only after the loss factors are on disk: a writer killed in
        between leaves the chunk not done, and it is solved again on resume.
        """
        n = stop - start
        region = {"realization": slice(start, stop)}
        part = {name: (("realization",), np.asarray(values, float))
                for name, values in losses.items()}
        for data in (part, {"done": (("realization",), np.ones(n, np.int8))}):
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
        return _read_zarr(self.path)


class NetcdfCampaign:
    """A campaign in one netCDF file, rewritten atomically after every chunk (small results)."""

    def __init__(self, path: Path, ds: xr.Dataset):
        self.path = Path(path)
        self.ds = ds
        self.attrs = ds.attrs
        self.done = np.asarray(ds["done"].values, dtype=bool).copy()

    @classmethod
    def open(cls, path, config: CampaignConfig) -> NetcdfCampaign:
        return cls(Path(path), prepare(path, config))

    def write_chunk(self, start: int, stop: int, losses: dict, seconds: float) -> None:
        for name, values in losses.items():
            self.ds[name].values[start:stop] = values
        self.ds["done"].values[start:stop] = 1
        self.done[start:stop] = True
        add_time(self.ds, seconds)
        save(self.ds, self.path)

    def update_attrs(self, attrs: dict) -> None:
        self.ds.attrs.update(attrs)

    def finalize(self) -> xr.Dataset:
        return finalize(self.ds, self.path)


def open_campaign(path, config: CampaignConfig):
    """The campaign at ``path`` (Zarr for ``*.zarr``, else netCDF), created or reopened."""
    if is_zarr(path):
        return ZarrCampaign.open(path, config)
    return NetcdfCampaign.open(path, config)


def export_netcdf(ds: xr.Dataset, path) -> None:
    """Write a (finished) campaign as one netCDF file, atomically (``--export mc.nc``)."""
    out = ds.copy()
    out["done"] = out["done"].astype(np.int8)
    for name in out.variables:
        out[name].encoding = {}
    save(out, Path(path))

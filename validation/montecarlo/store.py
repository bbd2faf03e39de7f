"""The campaign file: one netCDF Dataset, rewritten atomically after every chunk.

Layout (CONVENTIONS.md, "Results on disk"): dimension ``realization``; variables

* ``L_elev`` ... ``L_total`` (realization): the loss factors the campaign solves (units "1"),
  NaN until their chunk is done;
* ``legs_m`` (realization, leg), ``dihedral_errors_rad`` (realization, angle), ``d_theta_rad``,
  ``d_phi_rad``, ``phi_vehicle_rad`` (realization): every sampled parameter, written up front
  (they follow from the seed alone);
* ``done`` (realization, int8): 1 where the loss factors are computed.

Attributes: every :class:`~validation.montecarlo.realizations.CampaignConfig` field (``cfg_*``),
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

The mechanics (atomic files, the preallocated store, region writes, ``done``, missing chunks)
are :mod:`validation.compute.store`'s; this module adds what makes them a campaign: the layout,
the fingerprint check and the provenance attributes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from geometry.errors import InputError
from validation.compute import store as chunked
from validation.compute.store import ZARR_FORMAT, ZARR_SUFFIX, check_out, is_zarr
from validation.montecarlo.losses import DESCRIPTIONS, LOSS_FACTORS
from validation.montecarlo.realizations import CampaignConfig, sample, solver_info

KIND = "cornercal Monte Carlo campaign"
ENGINE = chunked.NETCDF_ENGINE
#: How the refusals name what a path should have been ("... a readable cornercal Monte Carlo
#: file / store").
WHAT = "cornercal Monte Carlo"

__all__ = ["ENGINE", "KIND", "ZARR_FORMAT", "ZARR_SUFFIX", "InputError", "NetcdfCampaign",
           "ZarrCampaign", "add_time", "check", "check_out", "export_netcdf", "finalize",
           "is_zarr", "load", "new_dataset", "open_campaign", "prepare", "save", "solver_attrs"]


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
    return chunked.read(path, WHAT)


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
            _check_same(chunked.zarr_attrs(path, WHAT), config, path)
        else:
            _check_same(_read(path).attrs, config, path)
    return path


def save(ds: xr.Dataset, path) -> None:
    """Write ``ds`` to ``path`` through a temporary in the same folder (atomic replace)."""
    chunked.save_netcdf(ds, path)


def solver_attrs(info: dict, sessions: int) -> dict:
    """Provenance attributes from a solver's :func:`~validation.montecarlo.realizations.
    solver_info`."""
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
    ds.attrs.update(solver_attrs(solver_info(solver), ds.attrs.get("sessions", 0)))


add_time = chunked.add_time


def finalize(ds: xr.Dataset, path) -> xr.Dataset:
    """Mark a fully computed campaign complete (written once more) and return it."""
    return chunked.finalize_netcdf(ds, path)


def load(path) -> xr.Dataset:
    """Read a campaign file or Zarr store (for fits and reports)."""
    ds = _read(Path(path))
    if ds.attrs.get("title") != KIND:
        raise InputError("--campaign", "is not a cornercal Monte Carlo file", str(path))
    return ds


# -- Zarr stores -------------------------------------------------------------------------------

def _lazy(config: CampaignConfig) -> dict:
    """The variables a new store leaves unwritten (their fill values): ``done`` and the loss
    factors."""
    return {"done": 0, **{name: np.nan for name in LOSS_FACTORS if name in config.factors()}}


class ZarrCampaign(chunked.ZarrStore):
    """A campaign in a Zarr store: chunk-aligned region writes, attributes kept current."""

    dim = "realization"
    what = WHAT

    @classmethod
    def open(cls, path, config: CampaignConfig) -> ZarrCampaign:
        """Reopen ``path`` to resume, or create it whole (temporary folder, then rename)."""
        return cls.open_store(path, new=lambda: new_dataset(config),
                              check=lambda attrs, p: _check_same(attrs, config, p),
                              chunk_size=int(config.chunk_size), lazy=_lazy(config))


class NetcdfCampaign(chunked.NetcdfStore):
    """A campaign in one netCDF file, rewritten atomically after every chunk (small results)."""

    @classmethod
    def open(cls, path, config: CampaignConfig) -> NetcdfCampaign:
        return cls(Path(path), prepare(path, config))


def open_campaign(path, config: CampaignConfig):
    """The campaign at ``path`` (Zarr for ``*.zarr``, else netCDF), created or reopened."""
    if is_zarr(path):
        return ZarrCampaign.open(path, config)
    return NetcdfCampaign.open(path, config)


def export_netcdf(ds: xr.Dataset, path) -> None:
    """Write a (finished) campaign as one netCDF file, atomically (``--export mc.nc``)."""
    chunked.export_netcdf(ds, path)

"""Reader for the project's own full-wave references (issue 22, item 2).

The data in ``validation/data/fullwave/`` were computed with bempp-cl (EFIE for open PEC screens,
RWG/SNC, dense LU) by ``scripts/fullwave/make_references.py``; docs/fullwave.md says how. This
module only reads them: it never imports bempp.

Each target is a netCDF file ``<target>.nc`` holding an :class:`xarray.Dataset` with dims
``mesh`` (``coarse``, ``fine``), ``theta`` and ``phi`` (deg, the radar direction r(θ, φ) of
CONVENTIONS.md), ``rx`` and ``tx`` (``V`` = θ̂, ``H`` = φ̂), and variables ``sigma_m2``
(= ``S_re``² + ``S_im``²), ``S_re``, ``S_im`` (S[rx, tx] in m, time convention e^{+jωt}, phase
reference the origin of the reflector frame). The trihedrals add ``boresight_sigma_m2``,
``boresight_S_re``, ``boresight_S_im`` (dims ``mesh``, ``rx``, ``tx``) at θ₀ = 54.7356°,
φ₀ = 45°. ``validation.json`` holds the pipeline checks (PEC sphere against Mie, normal-incidence
plates against 4πA²/λ²).

    >>> from validation import fullwave
    >>> ds = fullwave.load("tri3")
    >>> fullwave.sigma_dbsm(ds).sel(mesh="fine", phi=45.0, rx="V", tx="V")
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

DATA_DIR = Path(__file__).resolve().parent / "data" / "fullwave"

#: the targets of issue 22 item 2, by file name
TARGETS = ("plate3", "tri3", "tri4", "tri3_err")


def available() -> list[str]:
    """The targets whose data file is present."""
    return [t for t in TARGETS if (DATA_DIR / f"{t}.nc").exists()]


def path(target: str) -> Path:
    p = DATA_DIR / f"{target}.nc"
    if not p.exists():
        raise FileNotFoundError(f"no full-wave reference {target!r} in {DATA_DIR} "
                                f"(present: {', '.join(available()) or 'none'})")
    return p


def load(target: str) -> xr.Dataset:
    """The reference ``target`` as an in-memory Dataset (the file is closed again)."""
    with xr.open_dataset(path(target), engine="h5netcdf") as ds:
        return ds.load()


def scattering_matrix(ds: xr.Dataset) -> xr.DataArray:
    """Complex S[rx, tx] in m (e^{+jωt}, phase at the origin) over the cut(s)."""
    out = ds["S_re"] + 1j * ds["S_im"]
    out.attrs["units"] = "m"
    return out


def boresight_scattering_matrix(ds: xr.Dataset) -> xr.DataArray:
    """Complex S[rx, tx] at the trihedral boresight (dims mesh, rx, tx)."""
    out = ds["boresight_S_re"] + 1j * ds["boresight_S_im"]
    out.attrs["units"] = "m"
    return out


def sigma_dbsm(ds: xr.Dataset, var: str = "sigma_m2") -> xr.DataArray:
    """σ in dBsm (10·log10 σ/1 m²) of ``var`` (``sigma_m2`` or ``boresight_sigma_m2``)."""
    out = 10.0 * np.log10(ds[var])
    out.attrs["units"] = "dBsm"
    return out


def mesh_difference_db(ds: xr.Dataset, rx: str, tx: str, phi: float,
                       within_db: float | None = None) -> float:
    """Largest |fine − coarse| in dB along the cut at ``phi``, for channel (rx, tx).

    With ``within_db``, only the angles where the fine mesh's σ is within ``within_db`` of the
    cut's peak of that channel count (the main lobe).
    """
    s = sigma_dbsm(ds).sel(phi=phi, rx=rx, tx=tx)
    fine, coarse = s.sel(mesh="fine").values, s.sel(mesh="coarse").values
    mask = np.ones_like(fine, dtype=bool)
    if within_db is not None:
        mask = fine >= np.max(fine) - within_db
    return float(np.max(np.abs(fine - coarse)[mask]))


def sigma_po_boresight_m2(leg_m: float, wavelength_m: float) -> float:
    """PO boresight RCS of the triangular trihedral, 4π l⁴ / (3 λ²)."""
    return 4.0 * np.pi * leg_m**4 / (3.0 * wavelength_m**2)


def sigma_po_plate_normal_m2(side_m: float, wavelength_m: float) -> float:
    """PO normal-incidence RCS of a square plate, 4π A² / λ²."""
    return 4.0 * np.pi * side_m**4 / wavelength_m**2


def load_validation() -> dict:
    """The pipeline checks: ``sphere_mie`` and ``plate_normal_incidence`` records."""
    return json.loads((DATA_DIR / "validation.json").read_text())

"""The solver's result as an ``xarray.Dataset`` (CONVENTIONS.md, "Results on disk").

Dimensions: ``freq`` (Hz), ``theta`` and ``phi`` (rad, CONVENTIONS.md; degree copies as
``theta_deg``, ``phi_deg``, indexed too, so that ``ds.sel(theta_deg=54.7356, method="nearest")``
works beside ``ds.sel(theta=0.9553, method="nearest")``), ``rx`` and ``tx`` (``"V"`` = θ̂,
``"H"`` = φ̂) and ``order`` (bounce order at which the PO current radiated: ``"1"``, ``"2"``,
``"3"``, ``"4+"``).

Variables (each with a ``units`` attribute):

* ``S`` (freq, theta, phi, rx, tx), complex, m: scattering amplitude summed over the bounce
  orders selected by the ``orders`` setting (all by default); σ = |S|².
* ``sigma_m2``, ``sigma_dbsm``: σ per channel (dBsm floored at :data:`DBSM_FLOOR` for σ = 0).
* ``S_order``, ``sigma_order_m2`` (order, freq, theta, phi, rx, tx): the split by bounce order,
  always complete, so a user sees where the RCS comes from (Σ_order S_order = S when all orders
  are selected).
* ``n_rays`` (theta, phi): ray tubes launched per direction.
* With an edge model only (issue 22, ``edges="mec"``; absent otherwise): ``S_edge``
  (order, freq, theta, phi, rx, tx), the fringe field of the free edges by the bounce order of
  the field lighting them, ``S_po`` (freq, theta, phi, rx, tx) the selected orders' PO, and
  ``sigma_edge_m2`` (freq, theta, phi, rx, tx) = |Σ_selected S_edge|²; ``S``, ``sigma_m2`` and
  ``sigma_dbsm`` are then PO + edge.

netCDF has no complex type: :func:`write_netcdf` stores complex variables as ``<name>_real`` and
``<name>_imag``, and :func:`read_netcdf` joins them again. netCDF keeps no index either:
:func:`read_netcdf` indexes ``theta_deg`` and ``phi_deg`` again (:func:`index_degrees`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # imported in the functions that build or read a Dataset (start-up time)
    import xarray as xr

ORDER_LABELS = ("1", "2", "3", "4+")
POL_LABELS = ("V", "H")
#: dBsm reported for σ = 0 (e.g. the cross-polar channels of a perfect target).
DBSM_FLOOR = -300.0


def to_dbsm(sigma_m2):
    """10·log10(σ / 1 m²), floored at :data:`DBSM_FLOOR`."""
    sigma = np.asarray(sigma_m2, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return np.maximum(10.0 * np.log10(sigma), DBSM_FLOOR)


def total_amplitude(s_order: np.ndarray, orders: tuple[int, ...]) -> np.ndarray:
    """S summed over the selected bounce-order buckets (axis 0 of ``s_order``)."""
    keep = np.array([b in orders for b in (1, 2, 3, 4)])
    return s_order[keep].sum(axis=0)


def make_dataset(freq_hz: np.ndarray, theta_rad: np.ndarray, phi_rad: np.ndarray,
                 s_order: np.ndarray, orders: tuple[int, ...], n_rays: np.ndarray,
                 attrs: dict, s_edge: np.ndarray | None = None) -> xr.Dataset:
    """Assemble the Dataset; ``s_order`` is complex (order, freq, theta, phi, rx, tx), and so
    is ``s_edge`` where an edge model ran (None: no edge variables)."""
    import xarray as xr

    s_po = total_amplitude(s_order, orders)
    s_total = s_po if s_edge is None else s_po + total_amplitude(s_edge, orders)
    sigma = np.abs(s_total) ** 2
    dims5 = ("freq", "theta", "phi", "rx", "tx")
    ds = xr.Dataset(
        data_vars={
            "S": (dims5, s_total, {"units": "m", "long_name": "scattering amplitude S[rx, tx]",
                                   "orders": ",".join(ORDER_LABELS[b - 1] for b in orders)}),
            "sigma_m2": (dims5, sigma, {"units": "m2", "long_name": "RCS |S|^2"}),
            "sigma_dbsm": (dims5, to_dbsm(sigma), {"units": "dBsm", "floor": DBSM_FLOOR}),
            "S_order": (("order",) + dims5, s_order,
                        {"units": "m", "long_name": "S radiated at bounce order"}),
            "sigma_order_m2": (("order",) + dims5, np.abs(s_order) ** 2,
                               {"units": "m2", "long_name": "RCS per bounce order"}),
            "n_rays": (("theta", "phi"), n_rays.astype(np.int64),
                       {"units": "1", "long_name": "ray tubes launched"}),
        },
        coords={
            "freq": ("freq", np.asarray(freq_hz, float), {"units": "Hz"}),
            "theta": ("theta", np.asarray(theta_rad, float), {"units": "rad"}),
            "phi": ("phi", np.asarray(phi_rad, float), {"units": "rad"}),
            "theta_deg": ("theta", np.degrees(theta_rad), {"units": "degree"}),
            "phi_deg": ("phi", np.degrees(phi_rad), {"units": "degree"}),
            "rx": ("rx", list(POL_LABELS), {"units": "1", "basis": "V=theta_hat, H=phi_hat"}),
            "tx": ("tx", list(POL_LABELS), {"units": "1", "basis": "V=theta_hat, H=phi_hat"}),
            "order": ("order", list(ORDER_LABELS), {"units": "1"}),
        },
        attrs=attrs,
    )
    if s_edge is not None:
        s_e = total_amplitude(s_edge, orders)
        ds["S_edge"] = (("order",) + dims5, s_edge,
                        {"units": "m", "long_name": "edge (fringe) S by the bounce order of the "
                                                    "field lighting the edge"})
        ds["S_po"] = (dims5, s_po, {"units": "m", "long_name": "PO part of S"})
        ds["sigma_edge_m2"] = (dims5, np.abs(s_e) ** 2,
                               {"units": "m2", "long_name": "RCS of the edge term alone"})
    return index_degrees(ds)


#: Non-dimension coordinates indexed beside their dimension (selection by degrees).
DEGREE_COORDS = ("theta_deg", "phi_deg")


def index_degrees(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` with :data:`DEGREE_COORDS` indexed (``xarray.Dataset.set_xindex``), where present
    and not indexed yet; the dimension coordinates stay in radians."""
    for name in DEGREE_COORDS:
        if name in ds.coords and name not in ds.xindexes and ds[name].ndim == 1:
            ds = ds.set_xindex(name)
    return ds


def records(ds: xr.Dataset) -> list[dict]:
    """One JSON-ready record per (freq, theta, phi) with σ per channel in dBsm and m²."""
    return records_from_arrays(ds["freq"].values, ds["theta"].values, ds["phi"].values,
                               ds["sigma_m2"].values)


def records_from_arrays(freq_hz: np.ndarray, theta_rad: np.ndarray, phi_rad: np.ndarray,
                        sigma_m2: np.ndarray) -> list[dict]:
    """:func:`records` from the arrays: ``sigma_m2`` is (freq, theta, phi, rx, tx) in m²."""
    out = []
    sig = np.asarray(sigma_m2)
    for fi, f in enumerate(np.asarray(freq_hz)):
        for ti, th in enumerate(np.asarray(theta_rad)):
            for pj, ph in enumerate(np.asarray(phi_rad)):
                rec = {"freq_hz": float(f), "theta_deg": math.degrees(float(th)),
                       "phi_deg": math.degrees(float(ph))}
                vals = {}
                for ri, rx in enumerate(POL_LABELS):
                    for xi, tx in enumerate(POL_LABELS):
                        vals[rx + tx] = float(sig[fi, ti, pj, ri, xi])
                for ch in ("VV", "HH", "VH", "HV"):
                    rec[ch + "_dbsm"] = float(to_dbsm(vals[ch]))
                for ch in ("VV", "HH", "VH", "HV"):
                    rec[ch + "_m2"] = vals[ch]
                out.append(rec)
    return out


def netcdf_engine() -> str:
    """'h5netcdf' (netCDF4) when h5py is installed, else 'scipy' (netCDF3, always present)."""
    try:
        import h5py  # noqa: F401

        return "h5netcdf"
    except ImportError:
        return "scipy"


def write_netcdf(ds: xr.Dataset, path: Path) -> None:
    """Write ``ds`` as netCDF (see :func:`netcdf_engine`), complex variables split in two."""
    out = ds.copy()
    for name in list(out.data_vars):
        if np.iscomplexobj(out[name].values):
            var = out[name]
            out[name + "_real"] = var.real.assign_attrs(var.attrs)
            out[name + "_imag"] = var.imag.assign_attrs(var.attrs)
            out = out.drop_vars(name)
    clean = {}
    for key, value in out.attrs.items():
        clean[key] = value if isinstance(value, str | int | float) else str(value)
    out.attrs = clean
    out.to_netcdf(path, engine=netcdf_engine())


def read_netcdf(path: Path) -> xr.Dataset:
    """Read a file written by :func:`write_netcdf`, joining ``*_real``/``*_imag`` again."""
    import xarray as xr

    ds = xr.load_dataset(path, engine=netcdf_engine())
    for name in list(ds.data_vars):
        if name.endswith("_real") and name[:-5] + "_imag" in ds:
            base = name[:-5]
            ds[base] = (ds[name] + 1j * ds[base + "_imag"]).assign_attrs(ds[name].attrs)
            ds = ds.drop_vars([name, base + "_imag"])
    return index_degrees(ds)

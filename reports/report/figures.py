"""One PNG figure per dataset of the report (matplotlib, Agg canvas, no pyplot state).

How a dataset is drawn is chosen by its attributes, so that a suite controls its figure without
importing reports/ (suites must not). Figures speak the report's units: coordinates and
variables in rad are drawn in degrees and those in Hz in GHz (the data stay SI); a loss factor
(unit 1) in a histogram is drawn in dB.

``figure_kind``
    ``"line"`` (variables against one dimension; a second dimension gives one colour per value;
    one panel per unit), ``"bar"`` (categories), ``"image"`` (2-D variables as colour maps),
    ``"octant"`` (θ–φ maps in degrees of dB differences, one panel per frequency, with the
    boundaries of 0/1 masks drawn over them), ``"histogram"`` (densities of the ``realization``
    samples, loss factors in dB, references overlaid), ``"cdf"``, ``"pattern"`` (a solver
    result: σ in dBsm per channel against the swept angle), ``"table"`` (shown as a table, no
    figure) or ``"none"``. Without it the kind follows from the dataset: a solver result
    (``sigma_dbsm`` over ``theta``/``phi``) is a pattern, a ``realization`` dimension a
    histogram, ``theta`` and ``phi`` together an octant map, categories only a table, anything
    else a line plot. A declared kind that fails to draw is an error (no generic fallback):
    the report lists it as a warning and the test run fails on it.
``figure_x``
    the dimension on the horizontal axis (default: the longest numeric dimension).
``figure_series``
    the dimension that gives one colour per value in a line plot (default: a categorical one).
``figure_vars``
    comma-separated data variables to draw (default: every numeric data variable; for an octant
    map the dB variables; for a histogram the loss factors over ``realization`` alone).
``figure_boundary``
    comma-separated 0/1 mask variables over (theta, phi) whose boundaries an octant map draws
    (default: the integer masks over exactly (theta, phi) that have a ``long_name``).
``figure_clim_db``
    the half-range of an octant map's colour scale in dB (default 3).
``figure_ylabel``
    the label of the vertical axis of a line plot (default: from the variables).
``figure_ylim``
    ``"lo,hi"``: the vertical range of a line plot in the drawn unit (e.g. a floor in dB).
``figure_band``
    ``"lo,hi"`` (several pairs separated by ``;``): in a line plot, two variables over the
    horizontal dimension drawn as a shaded band between them (an interval), on the panel of
    their unit and named in the legend by the ``label`` (else ``long_name``) of ``lo``; they
    are not drawn as lines.
``figure_xscale``, ``figure_yscale``
    ``"linear"`` or ``"log"``.
``caption`` (or ``description``, ``title``)
    the caption under the figure.

Per data variable: ``units`` and ``long_name`` label the axes, ``label`` (else ``long_name``)
names it in the legend (a variable with neither is drawn under its raw name and the figure
reports it, see :attr:`FigureResult.warnings`); ``role = "reference"`` draws a dashed line
(closed form, thesis formula) or, in a histogram, an outline of the reference's samples;
``role = "printed"`` open markers (values read off the thesis); ``role = "samples"`` filled
markers (solver samples at a few points). A 1-D variable over another dimension whose coordinate
has ``axis = <figure_x>`` is drawn on the same horizontal axis (e.g. the solver at the lobe
maxima of a closed-form cut). Variables with more dimensions than the kind draws are cut at
index 0 of each extra dimension, and the caption says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

KINDS = ("line", "bar", "image", "octant", "histogram", "cdf", "pattern", "table", "none")
MAX_PANELS = 4
MAX_SERIES = 10
#: Line plots with this many points or fewer also draw a marker at each point.
FEW_POINTS = 5

#: Words for the dimensions of CONVENTIONS.md and of the suites, used when a coordinate has no
#: ``long_name``.
DIM_WORDS = {"theta": "θ", "phi": "φ", "freq": "frequency", "psi": "ψ", "delta": "δ",
             "aspect": "aspect angle ϑ", "radius": "sphere radius a", "pol": "polarization",
             "n_obs": "number of observations", "snr_db": "SNR", "n_targets": "number of targets",
             "estimator": "estimator", "pattern": "error pattern", "realization": "realization",
             "order": "bounce order", "rx": "receive", "tx": "transmit",
             "n_repeats": "repeated measurements N per target", "Q_true": "true Q",
             "Q": "radar health Q", "sigma_phi_rad": "azimuth spread σ_φ",
             "prior_std": "prior standard deviation of Q", "prior_mean": "prior mean of Q",
             "delta_L": "grid step ΔL of the loss", "km": "distance driven",
             "spacing": "reflector spacing", "leg": "leg length l", "gap": "seam gap G",
             "bow": "bow sagitta H", "L": "loss factor L", "range": "slant range",
             "pulse_us": "pulse duration τ"}

RADIANS = ("rad", "radian", "radians")


@dataclass
class FigureResult:
    path: Path | None  # None: no figure for this dataset (kind "table"/"none", or it failed)
    caption: str
    kind: str
    error: str = ""
    warnings: list[str] = field(default_factory=list)  # e.g. a legend that shows a raw name


def caption_of(ds) -> str:
    for key in ("caption", "description", "title", "long_name"):
        if ds.attrs.get(key):
            return str(ds.attrs[key])
    return ""


# -- units and words ---------------------------------------------------------------------------

def display(values, units: str):
    """(values, units) in the report's units: rad -> deg, Hz -> GHz; others unchanged."""
    u = str(units or "")
    arr = np.asarray(values)
    if arr.dtype.kind not in "fiu":
        return arr, u
    if u.lower() in RADIANS:
        return np.degrees(arr.astype(float)), "deg"
    if u == "Hz":
        return arr.astype(float) / 1e9, "GHz"
    return arr, u


def drawing_units(values, units: str):
    """(values, units) of an axis coordinate in a drawing's units: lengths under 5 cm in mm
    (under 50 µm in µm), angles under 1° in arcmin; otherwise :func:`display`."""
    values, units = display(values, units)
    arr = np.asarray(values)
    if arr.dtype.kind not in "fiu" or arr.size == 0 or not np.isfinite(arr).any():
        return values, units
    top = float(np.nanmax(np.abs(arr)))
    if units == "m" and 0 < top < 0.05:
        return (arr * 1e6, "µm") if top < 50e-6 else (arr * 1e3, "mm")
    if units == "deg" and 0 < top < 1.0:
        return arr * 60.0, "arcmin"
    return values, units


def _unit_text(units: str) -> str:
    return "" if units in ("", "1", None) else f" [{units}]"


def _dim_words(ds, dim: str) -> str:
    if dim in ds.coords and ds[dim].attrs.get("long_name"):
        return str(ds[dim].attrs["long_name"])
    return DIM_WORDS.get(dim, dim)


def _coord(ds, dim: str):
    """(values, label) of a dimension for an axis, in the report's units."""
    if dim in ds.coords:
        values, units = drawing_units(ds[dim].values, ds[dim].attrs.get("units", ""))
    else:
        values, units = np.arange(ds.sizes[dim]), ""
    return values, _dim_words(ds, dim) + _unit_text(units)


def _fmt_coord(ds, dim: str, value) -> str:
    """'frequency = 77 GHz': a value of a dimension in words and the report's units."""
    units = ds[dim].attrs.get("units", "") if dim in ds.coords else ""
    if dim in ds.coords and np.asarray(ds[dim].values).dtype.kind in "fiu":
        scale_all, units_all = drawing_units(ds[dim].values, units)  # the axis's own scale
        k = int(np.argmin(np.abs(np.asarray(ds[dim].values, float) - float(value))))
        shown, units = np.asarray([np.asarray(scale_all)[k]]), units_all
    else:
        shown, units = display(np.asarray([value]), units)
    v = shown[0]
    text = f"{float(v):.4g}" if np.asarray(v).dtype.kind in "fiu" else str(v)
    return f"{_dim_words(ds, dim)} = {text}{' ' + units if units not in ('', '1') else ''}"


class Words:
    """Legend names of the variables of one figure; a raw variable name is reported."""

    def __init__(self, warnings: list[str] | None = None):
        self.warnings = warnings if warnings is not None else []

    def __call__(self, da, name: str) -> str:
        text = da.attrs.get("label") or da.attrs.get("long_name")
        if text:
            return str(text)
        msg = f"variable {name!r} has no label or long_name attribute: the legend shows its name"
        if msg not in self.warnings:
            self.warnings.append(msg)
        return name


def _numeric_vars(ds) -> list[str]:
    wanted = ds.attrs.get("figure_vars")
    if wanted:
        names = [v.strip() for v in str(wanted).split(",") if v.strip() in ds.data_vars]
        if names:
            return names
    return [v for v in ds.data_vars
            if ds[v].dtype.kind in "fiucb" and ds[v].size > 0]


def is_solver_result(ds) -> bool:
    return "sigma_dbsm" in ds.data_vars and {"theta", "phi"} <= set(ds["sigma_dbsm"].dims)


def _categorical(ds, dim: str) -> bool:
    return dim in ds.coords and ds[dim].dtype.kind not in "fiucmM"


def kind_of(ds) -> str:
    """The figure kind of ``ds``: its ``figure_kind`` if one of :data:`KINDS`, else inferred.

    An unknown ``figure_kind`` is returned as it is (render reports it as an error).
    """
    kind = str(ds.attrs.get("figure_kind", "")).strip().lower()
    if kind:
        return kind
    if is_solver_result(ds):
        return "pattern"
    names = _numeric_vars(ds)
    if not names:
        return "none"
    dims = {d for v in names for d in ds[v].dims}
    if "realization" in dims and all("realization" in ds[v].dims for v in names):
        return "histogram"
    if {"theta", "phi"} <= dims:
        return "octant"
    if all(_categorical(ds, d) for d in dims):
        return "table"
    return "line"


def _real(da):
    if np.iscomplexobj(da.values):
        return abs(da)
    return da.astype(float) if da.dtype.kind in "biu" else da


def _cut(ds, da, keep: list[str], notes: list[str]):
    """Reduce ``da`` to the dims in ``keep`` by taking index 0 of every other dim (noted)."""
    for dim in [d for d in da.dims if d not in keep]:
        if da.sizes[dim] > 1:
            value = da[dim].values[0] if dim in da.coords else 0
            note = _fmt_coord(ds, dim, value)
            if note not in notes:
                notes.append(note)
        da = da.isel({dim: 0})
    return da


REFERENCE_STYLES = ("--", "-.", ":")
SAMPLE_MARKERS = ("D", "s", "^", "v")


def _style(da, few_points: bool = False, k: int = 0) -> dict:
    """Line style by role: solver solid, reference dashed (k-th: next dash pattern), printed
    values open circles, solver samples filled markers."""
    role = str(da.attrs.get("role", "")).lower()
    if role == "reference":
        style = {"linestyle": REFERENCE_STYLES[k % len(REFERENCE_STYLES)], "linewidth": 1.4}
    elif role == "printed":
        return {"linestyle": "none", "marker": "o", "markersize": 6, "fillstyle": "none"}
    elif role == "samples":
        return {"linestyle": "none", "marker": SAMPLE_MARKERS[k % len(SAMPLE_MARKERS)],
                "markersize": 6}
    else:
        style = {"linestyle": "-", "linewidth": 1.8}
    if few_points:
        style["marker"] = "x" if role == "reference" else "o"
    return style


#: What a vertical axis shows, by unit, when several variables share it.
QUANTITY = {"dBsm": "σ", "m2": "σ", "m^2": "σ", "dB": "level", "m": "length", "deg": "angle",
            "GHz": "frequency"}


def _new_figure(n_panels: int = 1, cols: int | None = None):
    from matplotlib.figure import Figure

    cols = cols or (1 if n_panels == 1 else 2)
    rows = math.ceil(n_panels / cols)
    width = 7.0 if cols == 1 else 5.0 * cols
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = Figure(figsize=(width, 4.2 * rows), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)  # a renderer for the layout and the tick-label boxes
    axes = [fig.add_subplot(rows, cols, k + 1) for k in range(n_panels)]
    return fig, axes


def _scales(ax, ds) -> None:
    for axis, key in (("x", "figure_xscale"), ("y", "figure_yscale")):
        scale = str(ds.attrs.get(key, "")).lower()
        if scale in ("log", "linear", "symlog"):
            getattr(ax, f"set_{axis}scale")(scale)


# -- line --------------------------------------------------------------------------------------

def _pick_x(ds, names: list[str]) -> str | None:
    x = str(ds.attrs.get("figure_x", ""))
    if x in ds.dims:
        return x
    dims = [d for v in names for d in ds[v].dims]
    numeric = [d for d in dict.fromkeys(dims) if not _categorical(ds, d)]
    if numeric:
        return max(numeric, key=lambda d: ds.sizes[d])
    return dims[0] if dims else None


def _series_dim(ds, da, x: str) -> str | None:
    wanted = str(ds.attrs.get("figure_series", ""))
    other = [d for d in da.dims if d != x and da.sizes[d] > 1]
    if wanted in other:
        return wanted
    other.sort(key=lambda d: (not _categorical(ds, d), -da.sizes[d] if _categorical(ds, d)
                              else da.sizes[d]))
    return other[0] if other else None


def _on_axis(ds, x: str) -> list[str]:
    """1-D variables over another dimension whose coordinate is declared to lie on axis x."""
    out = []
    for name in ds.data_vars:
        dims = ds[name].dims
        if len(dims) == 1 and dims[0] != x and dims[0] in ds.coords \
                and ds[dims[0]].attrs.get("axis") == x:
            out.append(name)
    return out


LINESTYLES = ("-", "--", ":", "-.")


def _bands(ds, x: str) -> list[tuple[str, str]]:
    """The (lo, hi) variable pairs of ``figure_band`` that exist and lie over ``x``."""
    out = []
    for pair in str(ds.attrs.get("figure_band", "")).split(";"):
        names = [v.strip() for v in pair.split(",") if v.strip()]
        if len(names) == 2 and all(v in ds.data_vars and x in ds[v].dims for v in names):
            out.append((names[0], names[1]))
    return out


def plot_line(ds, notes: list[str], warnings: list[str] | None = None):
    """Variables against one dimension; one panel per unit, one colour per series value."""
    from matplotlib.lines import Line2D

    words = Words(warnings)
    names = _numeric_vars(ds)
    x = _pick_x(ds, names)
    if x is None:
        raise ValueError("no dimension to plot against")
    extra = [v for v in _on_axis(ds, x) if v in names]
    names = [v for v in names if x in ds[v].dims]
    if not names:
        raise ValueError(f"no variable has the dimension {x!r}")
    names += [v for v in extra if v not in names]
    bands = _bands(ds, x)
    names = [v for v in names if v not in {b for pair in bands for b in pair}]
    if not names:
        raise ValueError("a band needs a variable drawn beside it")
    groups: dict[str, list[str]] = {}
    for name in names:
        _, units = display(np.zeros(1), ds[name].attrs.get("units", ""))
        groups.setdefault(units, []).append(name)
    if len(groups) > MAX_PANELS:
        notes.append(f"variables of the first {MAX_PANELS} units")
        groups = dict(list(groups.items())[:MAX_PANELS])
    if x in ds.coords and ds[x].ndim == 1 and ds[x].dtype.kind in "fiu" \
            and not (np.all(np.diff(ds[x].values) >= 0)):
        ds = ds.sortby(x)  # a line joins the points in the order of its axis
    fig, axes = _new_figure(len(groups), cols=1)
    xs, xlabel = _coord(ds, x)
    raw = np.asarray(ds[x].values, float) if x in ds.coords and \
        ds[x].dtype.kind in "fiu" else None
    nonzero = raw is not None and np.any(raw != 0)
    x_scale = float(np.median(np.asarray(xs, float)[raw != 0] / raw[raw != 0])) \
        if nonzero else 1.0
    few = len(xs) <= FEW_POINTS
    for ax, (units, members) in zip(axes, groups.items(), strict=True):
        series: dict[str, str] = {}
        entries = []  # (label, style) of variables drawn once per series value
        plain = [m for m in members if "role" not in ds[m].attrs]
        same_role: dict[str, int] = {}
        for k, name in enumerate(members):
            role = str(ds[name].attrs.get("role", "samples" if x not in ds[name].dims else ""))
            nth = same_role[role] = same_role.get(role, -1) + 1
            da = _real(ds[name])
            if x not in da.dims:  # a variable declared on this axis (its own coordinate)
                own = da.dims[0]
                px = np.asarray(ds[own].values, float) * x_scale  # the x axis's own unit
                py, _ = display(da.values, da.attrs.get("units", ""))
                style = _style(da.assign_attrs(role=role), k=nth)
                ax.plot(px, py, label=words(da, name), color=f"C{k}", zorder=5, **style)
                continue
            sdim = _series_dim(ds, da, x)
            da = _cut(ds, da, [x] + ([sdim] if sdim else []), notes)
            style = _style(da, few, k=nth)
            if name in plain and len(plain) > 1:
                style["linestyle"] = LINESTYLES[plain.index(name) % len(LINESTYLES)]
            if sdim is None:
                y, _ = display(da.transpose(x).values, da.attrs.get("units", ""))
                ax.plot(xs, y, label=words(da, name), color=f"C{k}", **style)
                continue
            entries.append((words(da, name), style))
            for j, value in enumerate(da[sdim].values[:MAX_SERIES]):
                key = _fmt_coord(ds, sdim, value)
                colour = series.setdefault(key, f"C{len(series) % 10}")
                y, _ = display(da.isel({sdim: j}).transpose(x).values,
                               da.attrs.get("units", ""))
                ax.plot(xs, y, color=colour, **style)
            if da.sizes[sdim] > MAX_SERIES:
                notes.append(f"first {MAX_SERIES} of {da.sizes[sdim]} values of "
                             f"{_dim_words(ds, sdim)}")
        for lo, hi in bands:  # intervals: shaded, under the lines
            if display(np.zeros(1), ds[lo].attrs.get("units", ""))[1] != units:
                continue
            ylo, _ = display(_cut(ds, _real(ds[lo]), [x], notes).transpose(x).values,
                             ds[lo].attrs.get("units", ""))
            yhi, _ = display(_cut(ds, _real(ds[hi]), [x], notes).transpose(x).values,
                             ds[hi].attrs.get("units", ""))
            ax.fill_between(np.asarray(xs, float), np.asarray(ylo, float),
                            np.asarray(yhi, float), color="0.55", alpha=0.3, linewidth=0,
                            zorder=0, label=words(ds[lo], lo))
        ax.set_xlabel(xlabel)
        ylabel = ds.attrs.get("figure_ylabel") if len(groups) == 1 else None
        if not ylabel:
            if len(members) == 1:
                ylabel = words(ds[members[0]], members[0]) + _unit_text(units)
            else:
                ylabel = _shared_words(ds, members, units) + _unit_text(units)
        ax.set_ylabel(ylabel.strip())
        _scales(ax, ds)
        if ds.attrs.get("figure_ylim"):  # "lo,hi" in the drawn unit (e.g. a dB floor)
            lo, hi = (float(v) for v in str(ds.attrs["figure_ylim"]).split(","))
            ax.set_ylim(lo, hi)
        ax.grid(True, which="both", alpha=0.3)
        handles, labels = ax.get_legend_handles_labels()
        if series:
            if len(entries) > 1 or handles:
                handles += [Line2D([], [], color="k", **style) for _, style in entries]
                labels += [label for label, _ in entries]
            elif entries:
                ax.set_title(entries[0][0], fontsize="medium")
            handles += [Line2D([], [], color=c, linewidth=6) for c in series.values()]
            labels += list(series)
        if handles:
            _legend(ax, handles, labels)
    return fig


#: Legend entries longer than this are wrapped onto more lines (a legend wider than the figure
#: leaves constrained layout no room for the axes: "axes sizes collapsed to zero").
LEGEND_WRAP = 34


def _legend(ax, handles, labels) -> None:
    """The legend right of the axes, long entries wrapped; below the axes when it is tall."""
    import textwrap

    labels = [textwrap.fill(str(t), LEGEND_WRAP) for t in labels]
    lines = sum(t.count("\n") + 1 for t in labels)
    if lines > 14:
        ax.legend(handles, labels, fontsize="small", loc="upper center", ncols=2,
                  bbox_to_anchor=(0.5, -0.16), borderaxespad=0.0)
    else:
        ax.legend(handles, labels, fontsize="small", loc="upper left",
                  bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _shared_words(ds, members: list[str], units: str) -> str:
    """The quantity on a vertical axis that several variables share: their common long_name,
    the quantity of their unit, or their labels."""
    names = {str(ds[m].attrs.get("long_name", "")) for m in members}
    if len(names) == 1 and "" not in names:
        return names.pop()
    if units in QUANTITY:
        return QUANTITY[units]
    words = [str(ds[m].attrs.get("label") or ds[m].attrs.get("long_name") or m)
             for m in members]
    text = ", ".join(dict.fromkeys(words))
    return text if len(text) <= 60 else text[:57].rsplit(" ", 1)[0] + " …"


# -- bar and image -----------------------------------------------------------------------------

def plot_bar(ds, notes: list[str], warnings: list[str] | None = None):
    """Categories (non-numeric coordinates) as grouped bars, one panel per variable."""
    words = Words(warnings)
    names = _numeric_vars(ds)[:MAX_PANELS]
    fig, axes = _new_figure(len(names))
    for ax, name in zip(axes, names, strict=True):
        da = _real(ds[name])
        dims = list(da.dims)
        da = _cut(ds, da, dims[:2], notes)
        y_units = display(np.zeros(1), da.attrs.get("units", ""))[1]
        if da.ndim == 0:
            ax.bar([words(da, name)], [display(da.values, da.attrs.get("units", ""))[0]])
        elif da.ndim == 1:
            ax.bar([str(v) for v in da[dims[0]].values],
                   display(da.values, da.attrs.get("units", ""))[0], color="C0")
        else:
            groups, bars = da[dims[0]].values, da[dims[1]].values
            width = 0.8 / len(bars)
            for j, bar in enumerate(bars):
                ax.bar(np.arange(len(groups)) + (j - (len(bars) - 1) / 2) * width,
                       display(da.isel({dims[1]: j}).values, da.attrs.get("units", ""))[0],
                       width, label=str(bar), color=f"C{j}")
            ax.set_xticks(np.arange(len(groups)), [str(g) for g in groups])
            ax.legend(fontsize="small", title=_dim_words(ds, dims[1]))
        ax.set_ylabel(words(ds[name], name) + _unit_text(y_units))
        if dims:
            ax.set_xlabel(_dim_words(ds, dims[0]))
        ax.grid(True, axis="y", alpha=0.3)
    return fig


def plot_image(ds, notes: list[str], warnings: list[str] | None = None):
    """2-D variables as colour maps (axes and colour bar in the report's units)."""
    words = Words(warnings)
    names = [v for v in _numeric_vars(ds) if ds[v].ndim >= 2][:MAX_PANELS]
    if not names:
        raise ValueError("no variable with two dimensions")
    fig, axes = _new_figure(len(names))
    for ax, name in zip(axes, names, strict=True):
        da = _real(ds[name])
        x = str(ds.attrs.get("figure_x", ""))
        dims = [d for d in da.dims if da.sizes[d] > 1] or list(da.dims)
        if x in dims:
            dims.remove(x)
            dims = [dims[0], x]
        y_dim, x_dim = dims[0], dims[1]
        da = _cut(ds, da, [y_dim, x_dim], notes).transpose(y_dim, x_dim)
        xc, xlabel = _coord(ds, x_dim)
        yc, ylabel = _coord(ds, y_dim)
        values, units = display(da.values, da.attrs.get("units", ""))
        if xc.dtype.kind not in "fiu" or yc.dtype.kind not in "fiu":
            mesh = ax.imshow(values, aspect="auto", origin="lower")
            if xc.dtype.kind not in "fiu":
                ax.set_xticks(range(len(xc)), [str(v) for v in xc])
            if yc.dtype.kind not in "fiu":
                ax.set_yticks(range(len(yc)), [str(v) for v in yc])
        else:
            mesh = ax.pcolormesh(xc, yc, values, shading="nearest")
        fig.colorbar(mesh, ax=ax, label=words(da, name) + _unit_text(units))
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
    return fig


# -- octant maps (eq. 2.2 against the solver) --------------------------------------------------

def _octant_vars(ds) -> list[str]:
    if ds.attrs.get("figure_vars"):
        return [v for v in _numeric_vars(ds) if {"theta", "phi"} <= set(ds[v].dims)]
    db = [v for v in ds.data_vars if {"theta", "phi"} <= set(ds[v].dims)
          and ds[v].attrs.get("units") == "dB" and "role" not in ds[v].attrs]
    return db[:1]


def _boundaries(ds) -> list[str]:
    wanted = ds.attrs.get("figure_boundary")
    if wanted:
        return [v.strip() for v in str(wanted).split(",") if v.strip() in ds.data_vars]
    return [v for v in ds.data_vars if set(ds[v].dims) == {"theta", "phi"}
            and ds[v].dtype.kind in "iub" and ds[v].attrs.get("long_name")]


def plot_octant(ds, notes: list[str], warnings: list[str] | None = None):
    """θ–φ maps in degrees of dB differences (e.g. solver − eq. 2.2), one panel per frequency.

    Diverging colours centred on 0 dB, ±``figure_clim_db`` (3 dB unless set); cells where a
    difference is not finite (one side is zero) are grey. The boundaries of the 0/1 masks
    (``figure_boundary``, e.g. the hexagon region where eq. 2.2 is exact GO) are drawn over it.
    """
    import matplotlib as mpl
    from matplotlib.lines import Line2D

    words = Words(warnings)
    names = _octant_vars(ds)
    if not names:
        raise ValueError("no dB variable over (theta, phi) to map")
    panels = []  # (name, {dim: index}) per panel
    for name in names:
        extra = [d for d in ds[name].dims if d not in ("theta", "phi")]
        loop = [d for d in extra if ds.sizes[d] > 1]
        if len(loop) > 1:
            raise ValueError(f"{name}: more than one dimension beside theta, phi: {loop}")
        if loop:
            panels += [(name, {loop[0]: k}) for k in range(ds.sizes[loop[0]])]
        else:
            panels.append((name, {}))
    if len(panels) > 2 * MAX_PANELS:
        notes.append(f"first {2 * MAX_PANELS} panels")
        panels = panels[:2 * MAX_PANELS]
    cols = min(len(panels), 3)
    fig, axes = _new_figure(len(panels), cols=cols)
    clim = float(ds.attrs.get("figure_clim_db", 3.0))
    cmap = mpl.colormaps["RdBu_r"].with_extremes(bad="0.8")
    phi, phi_label = _coord(ds, "phi")
    theta, theta_label = _coord(ds, "theta")
    bounds = _boundaries(ds)
    mesh = None
    for ax, (name, index) in zip(axes, panels, strict=True):
        da = _real(ds[name]).isel(index)
        da = _cut(ds, da, ["theta", "phi"], notes).transpose("theta", "phi")
        values = np.where(np.isfinite(da.values), da.values, np.nan)
        mesh = ax.pcolormesh(phi, theta, np.ma.masked_invalid(values), cmap=cmap,
                             vmin=-clim, vmax=clim, shading="nearest")
        handles = []
        for k, b in enumerate(bounds):
            mask = _cut(ds, _real(ds[b]), ["theta", "phi"], notes).transpose("theta", "phi")
            if 0 < float(mask.values.sum()) < mask.size:
                ax.contour(phi, theta, mask.values, levels=[0.5], colors="k",
                           linestyles=LINESTYLES[k % len(LINESTYLES)], linewidths=1.4)
                handles.append(Line2D([], [], color="k", linestyle=LINESTYLES[k % 4],
                                      label=words(ds[b], b)))
        title = words(da, name)
        if index:
            dim, k = next(iter(index.items()))
            title += "\n" + _fmt_coord(ds, dim, ds[dim].values[k])
        ax.set_title(title, fontsize="medium")
        ax.set_xlabel(phi_label)
        ax.set_ylabel(theta_label)
        ax.set_aspect("equal")
        if handles:
            ax.legend(handles=handles, fontsize="small", loc="lower center",
                      bbox_to_anchor=(0.5, 1.12 if index else 1.08), frameon=False)
    fig.colorbar(mesh, ax=axes, extend="both", shrink=0.9,
                 label="difference [dB] (grey: one side is zero)")
    return fig


# -- distributions -----------------------------------------------------------------------------

def _distribution_vars(ds) -> list[str]:
    if ds.attrs.get("figure_vars"):
        return [v for v in _numeric_vars(ds) if "realization" in ds[v].dims][:MAX_PANELS]
    names = [v for v in ds.data_vars if ds[v].dims == ("realization",)
             and ds[v].attrs.get("units", "1") in ("1", "dB") and "role" not in ds[v].attrs]
    return names[:MAX_PANELS] or [v for v in _numeric_vars(ds)
                                  if "realization" in ds[v].dims][:MAX_PANELS]


def _as_db(ds, values, units: str):
    """A loss factor (unit 1, all > 0) in dB; other samples in the report's units."""
    values = np.asarray(values, float)
    if units in ("", "1") and values.size and np.all(values[np.isfinite(values)] > 0):
        with np.errstate(divide="ignore"):
            return 10.0 * np.log10(values), "dB"
    return display(values, units)


def _samples(ds, name, notes):
    da = _real(ds[name])
    keep = ["realization"] if "realization" in da.dims else list(da.dims)
    values = _cut(ds, da, keep, notes).values.ravel().astype(float)
    values, units = _as_db(ds, values, str(ds[name].attrs.get("units", "")))
    return values[np.isfinite(values)], units


@dataclass
class Reference:
    """What a histogram of solver samples is drawn beside."""

    samples: np.ndarray | None  # the reference law evaluated on the same draws
    label: str
    cdf_db: object = None  # callable: P(loss in dB <= y) of a known law, or None
    cdf_label: str = ""


def _normal_cdf(z):
    from scipy.special import ndtr

    return ndtr(z)


def _cdf_pro_db(leg_m: float, sigma_leg_m: float):
    """P(40 log10(l/l₀) <= y) for l ~ N(l₀, σ_l) (L = (l/l₀)⁴, seed 3.56)."""
    def cdf(y_db):
        leg = leg_m * 10.0 ** (np.asarray(y_db, float) / 40.0)
        return _normal_cdf((leg - leg_m) / sigma_leg_m)
    return cdf


def _cdf_elev_db(sigma_theta_rad: float):
    """P(10 log10 L <= y) of the thesis's quadratic elevation loss L = 1 − N Δθ² (3.18, 3.27),
    Δθ ~ N(0, σ_θ²): L <= x  ⇔  |Δθ| >= √((1 − x)/N)."""
    from validation.montecarlo.analytic import n_factor

    curvature = n_factor()

    def cdf(y_db):
        loss = np.minimum(10.0 ** (np.asarray(y_db, float) / 10.0), 1.0)
        return 2.0 * (1.0 - _normal_cdf(np.sqrt((1.0 - loss) / curvature) / sigma_theta_rad))
    return cdf


def derived_reference(ds, name: str) -> Reference | None:
    """The GO law on the campaign's own draws, and the pdf, for a solver loss factor.

    * ``L_pro`` with the legs ``legs_m`` (realization, leg) all equal per draw (common leg
      error) and the nominal leg ``cfg_leg_m``: the triple-bounce GO aperture scales as l², so
      σ as l⁴ (seed 3.56): L = (l/l₀)⁴; with ``cfg_sigma_leg_m`` also its pdf for
      l ~ N(l₀, σ_l).
    * ``L_elev`` with ``d_theta_rad`` and the other spreads zero: the GO angular factor (3.3)
      at (θ₀ + Δθ, 45°) over its boresight value; with ``cfg_sigma_theta_rad`` also the
      thesis's pdf (3.27).

    Returns None when the dataset holds neither.
    """
    attrs = ds.attrs
    if name == "L_pro" and "legs_m" in ds and "cfg_leg_m" in attrs:
        legs = np.asarray(ds["legs_m"].values, float).reshape(ds.sizes["realization"], -1)
        if np.allclose(legs, legs[:, :1], rtol=0, atol=1e-15):
            leg0, sigma = float(attrs["cfg_leg_m"]), float(attrs.get("cfg_sigma_leg_m", 0.0))
            return Reference((legs[:, 0] / leg0) ** 4, "GO (l/l₀)⁴ (3.56), same draws",
                             _cdf_pro_db(leg0, sigma) if sigma > 0 else None,
                             f"pdf of (l/l₀)⁴, l ~ N(l₀, ({sigma * 1e3:g} mm)²)")
    others = ("cfg_sigma_leg_m", "cfg_sigma_phi_rad", "cfg_sigma_dihedral_rad")
    if name == "L_elev" and "d_theta_rad" in ds and all(
            float(attrs.get(k, 0.0)) == 0.0 for k in others):
        from validation.montecarlo.analytic import go_rcs_shape

        theta0 = math.acos(1 / math.sqrt(3))
        shape = go_rcs_shape(theta0 + np.asarray(ds["d_theta_rad"].values, float), math.pi / 4)
        sigma = float(attrs.get("cfg_sigma_theta_rad", 0.0))
        return Reference(shape / go_rcs_shape(theta0, math.pi / 4),
                         "GO formula (3.3), same draws",
                         _cdf_elev_db(sigma) if sigma > 0 else None,
                         f"thesis pdf (3.27), σ_θ = {math.degrees(sigma):g}°")
    return None


def _references(ds, name: str) -> list[Reference]:
    words = Words()
    refs = [Reference(np.asarray(_real(ds[v]).values, float).ravel(), words(ds[v], v))
            for v in ds.data_vars if v != name and ds[v].attrs.get("role") == "reference"
            and ds[v].dims == ds[name].dims]
    derived = derived_reference(ds, name)
    if derived is not None:
        if refs:  # the suite's own samples replace the derived ones; the pdf is kept
            derived.samples = None
        refs.append(derived)
    return refs


def plot_histogram(ds, notes: list[str], warnings: list[str] | None = None):
    """Densities of the samples over ``realization`` (loss factors in dB), references beside.

    A reference (a ``role = "reference"`` variable over the same draws, or the GO law of
    :func:`derived_reference`) is drawn as a dashed outline on the same bins.
    """
    words = Words(warnings)
    names = _distribution_vars(ds)
    if not names:
        raise ValueError("no samples over 'realization'")
    fig, axes = _new_figure(len(names))
    for ax, name in zip(axes, names, strict=True):
        values, units = _samples(ds, name, notes)
        if values.size == 0:
            raise ValueError(f"{name}: no finite sample")
        refs = _references(ds, name)
        to_db = str(ds[name].attrs.get("units", ""))
        same = [(_as_db(ds, r.samples, to_db)[0], r.label) for r in refs
                if r.samples is not None]
        same = [(r[np.isfinite(r)], label) for r, label in same]
        pooled = np.concatenate([values] + [r for r, _ in same])
        edges = np.histogram_bin_edges(pooled, bins="fd")
        if not 10 <= edges.size - 1 <= 60:
            edges = np.histogram_bin_edges(pooled, bins=int(np.clip(np.sqrt(values.size),
                                                                     10, 60)))
        ax.hist(values, bins=edges, density=True, color="C0", alpha=0.6,
                label=f"{words(ds[name], name)}, n = {values.size}")
        for k, (r, label) in enumerate(same):
            ax.hist(r, bins=edges, density=True, histtype="step", color=f"C{k + 1}",
                    linestyle="--", linewidth=1.6, label=label)
        for r in refs:
            if r.cdf_db is not None and units == "dB":  # the law's density averaged per bin
                density = np.diff(r.cdf_db(edges)) / np.diff(edges)
                ax.stairs(density, edges, color="k", linewidth=1.3,
                          label=r.cdf_label + " (bin average)")
        quantity = "loss factor L" if units == "dB" and str(
            ds[name].attrs.get("units", "1")) in ("", "1") else words(ds[name], name)
        ax.set_xlabel(quantity + _unit_text(units))
        ax.set_ylabel("probability density" + (f" [1/{units}]" if units not in ("", "1")
                                               else ""))
        ax.grid(True, alpha=0.3)
        ax.set_ylim(0.0, 1.35 * ax.get_ylim()[1])  # room for the legend above the bars
        ax.legend(fontsize="small", loc="upper left")
        _scales(ax, ds)
    return fig


def plot_cdf(ds, notes: list[str], warnings: list[str] | None = None):
    words = Words(warnings)
    names = _distribution_vars(ds)
    fig, (ax,) = _new_figure()
    units = ""
    for k, name in enumerate(names):
        values, units = _samples(ds, name, notes)
        values = np.sort(values)
        if values.size:
            ax.step(values, np.arange(1, values.size + 1) / values.size, where="post",
                    color=f"C{k}", label=words(ds[name], name))
    ax.set_ylabel("empirical CDF")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel(("loss factor L" if units == "dB" else
                   _shared_words(ds, names, units)) + _unit_text(units))
    ax.grid(True, alpha=0.3)
    _scales(ax, ds)
    ax.legend(fontsize="small")
    return fig


# -- solver results ----------------------------------------------------------------------------

def plot_pattern(ds, notes: list[str], warnings: list[str] | None = None):
    """A solver result: σ in dBsm of the co- and cross-polar channels against the swept angle."""
    words = Words(warnings)
    sig = ds["sigma_dbsm"]
    swept = [d for d in ("theta", "phi", "freq") if d in sig.dims and sig.sizes[d] > 1]
    x = str(ds.attrs.get("figure_x", "")) or (swept[0] if swept else "theta")
    if x not in sig.dims:
        x = swept[0] if swept else "theta"
    xs, xlabel = _coord(ds, x)
    fig, (ax,) = _new_figure()
    for k, (rx, tx) in enumerate((("V", "V"), ("H", "H"), ("V", "H"), ("H", "V"))):
        if "rx" not in sig.dims or rx not in sig["rx"].values or tx not in sig["tx"].values:
            continue
        da = _cut(ds, sig.sel(rx=rx, tx=tx), [x], notes)
        y = np.atleast_1d(da.values)
        if np.all(y <= -250):  # σ = 0 floors (cross-polar of a perfect target): nothing to draw
            continue
        ax.plot(xs, y, color=f"C{k}", label=f"solver {rx}{tx}",
                linestyle="-" if rx == tx else ":")
    for name in ds.data_vars:  # closed forms stored beside the solver result
        if name != "sigma_dbsm" and ds[name].attrs.get("role") in ("reference", "printed") \
                and x in ds[name].dims:
            da = _cut(ds, _real(ds[name]), [x], notes)
            ax.plot(xs, da.values, label=words(da, name), color="k", **_style(da))
    ax.set_xlabel(xlabel)
    ax.set_ylabel("σ [dBsm]")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")
    return fig


PLOTTERS = {"line": plot_line, "bar": plot_bar, "image": plot_image, "octant": plot_octant,
            "histogram": plot_histogram, "cdf": plot_cdf, "pattern": plot_pattern}


def title_of(ds) -> str:
    """The figure's title: its ``figure_title``, else the caption's head (the case: leg, band,
    the quantity held fixed), cut at the first colon or full stop."""
    title = str(ds.attrs.get("figure_title", "")).strip()
    if title:
        return title
    head = caption_of(ds)
    for stop in (": ", ". ", "; "):
        if stop in head:
            head = head.split(stop, 1)[0]
    head = head.strip().rstrip(".")
    if len(head) > 90:
        head = head[:87].rsplit(" ", 1)[0] + " …"
    return head


def _visible_ticklabels(axis):
    """The tick labels of ``axis`` that a reader sees: text, inside the view interval."""
    lo, hi = sorted(axis.get_view_interval())
    span = hi - lo
    out = []
    for tick in axis.get_major_ticks() + axis.get_minor_ticks():
        label = tick.label1
        if not (label.get_visible() and label.get_text().strip()):
            continue
        loc = tick.get_loc()
        if loc is None or not (lo - 1e-9 * span <= loc <= hi + 1e-9 * span):
            continue
        out.append(label)
    return out


def overlapping_ticks(fig, renderer=None) -> list[str]:
    """'axes k x: "0.0015" overlaps "0.0020"' for each pair of tick labels of one axis of
    ``fig`` whose drawn boxes overlap (from the renderer, after layout)."""
    if renderer is None:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
    out = []
    for k, ax in enumerate(fig.axes):
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            labels = _visible_ticklabels(axis)
            boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in labels]
            for i in range(len(boxes)):
                for j in range(i + 1, len(boxes)):
                    a, b = boxes[i][1], boxes[j][1]
                    if a.x0 < b.x1 - 0.5 and b.x0 < a.x1 - 0.5 and a.y0 < b.y1 - 0.5 \
                            and b.y0 < a.y1 - 0.5:
                        out.append(f"axes {k} {name}: {boxes[i][0]!r} overlaps {boxes[j][0]!r}")
    return out


def _untangle_ticks(fig) -> None:
    """Rotate the x tick labels of an axes whose labels overlap, then thin them out."""
    from matplotlib.ticker import MaxNLocator

    for _ in range(2):
        clashes = overlapping_ticks(fig)
        if not clashes:
            return
        for k in sorted({int(c.split()[1]) for c in clashes}):
            ax = fig.axes[k]
            for t in ax.get_xticklabels():
                t.set_rotation(35)
                t.set_horizontalalignment("right")
            if _ and ax.xaxis.get_scale() == "linear" and ax.xaxis.get_major_locator() \
                    .__class__.__name__ not in ("FixedLocator",):
                ax.xaxis.set_major_locator(MaxNLocator(5))
            if any(f"axes {k} y" in c for c in clashes) and ax.yaxis.get_scale() == "linear":
                ax.yaxis.set_major_locator(MaxNLocator(5))


def draw(ds):
    """``(fig, result)``: the matplotlib Figure of ``ds`` (None for kinds "table"/"none" or on
    an error) and its FigureResult without a path: caption, kind, error and warnings.

    The figure is titled (:func:`title_of`), laid out and drawn once (tick labels that overlap
    are rotated); a caller that treats warnings as errors sees matplotlib's here.
    """
    kind = kind_of(ds)
    caption = caption_of(ds)
    if kind in ("table", "none"):
        return None, FigureResult(None, caption, kind)
    if kind not in PLOTTERS:
        return None, FigureResult(None, caption, kind, f"unknown figure_kind {kind!r} (one of "
                                  f"{', '.join(KINDS)})")
    notes: list[str] = []
    warnings: list[str] = []
    fig = PLOTTERS[kind](ds, notes, warnings)
    title = title_of(ds)
    if title:
        import textwrap

        fig.suptitle(textwrap.fill(title, 90), fontsize="medium")
    _untangle_ticks(fig)
    if notes:
        caption = (caption + " " if caption else "") + "(Shown at " + ", ".join(notes) + ".)"
    return fig, FigureResult(None, caption, kind, warnings=warnings)


def render(ds, path: Path) -> FigureResult:
    """Draw ``ds`` into the PNG ``path`` with the plotter of its kind (no fallback).

    Never raises for a bad dataset: the result then has ``path = None`` and ``error`` set.
    ``warnings`` lists what a reader would find wrong in a drawn figure (raw variable names).
    """
    try:
        fig, result = draw(ds)
        if fig is None:
            return result
        fig.savefig(path, dpi=100)
    except Exception as exc:  # noqa: BLE001 - a figure must not sink the report
        kind = kind_of(ds)
        return FigureResult(None, caption_of(ds), kind, f"{kind}: {type(exc).__name__}: {exc}")
    result.path = path
    return result


def read_dataset(path: Path):
    """A dataset of the report's ``data/*.nc`` as the suite made it (complex variables joined
    from their ``_real``/``_imag`` halves by :func:`rcs_solver.dataset.read_netcdf`, the
    reader of that layout): what :func:`draw` was given."""
    from rcs_solver.dataset import read_netcdf

    return read_netcdf(path)


# -- the report's first screen -----------------------------------------------------------------

def _is_closed_form_check(c) -> bool:
    """A check of the solver against a closed form or an independent computation."""
    j = c.to_json() if hasattr(c, "to_json") else c
    return (j.get("kind") == "check" and "solver" in str(j.get("name", "")).lower()
            and isinstance(j.get("tolerance"), int | float) and j["tolerance"] > 0
            and isinstance(j.get("value"), int | float)
            and isinstance(j.get("expected"), int | float))


def closed_form_checks(checks) -> list:
    return [c for c in checks if _is_closed_form_check(c)]


SUMMARY_CAPTION = ("Every check of the solver against a closed form or an independent "
                   "computation, as the share of its tolerance it uses: |value − expected| / "
                   "tolerance, one bar per check (green: passed, red: failed). Read that every "
                   "bar ends inside the shaded band (≤ 1, the tolerance); the tables of each "
                   "suite below give the values in their units and where each tolerance comes "
                   "from.")


def summary_figure(checks):
    """``(fig, caption)``: the solver against the closed forms in one figure (None without such
    checks): |value − expected| / tolerance per check, with the tolerance band."""
    import textwrap

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = [c.to_json() if hasattr(c, "to_json") else c for c in closed_form_checks(checks)]
    if not rows:
        return None, ""
    used = [abs(r["value"] - r["expected"]) / r["tolerance"] for r in rows]
    labels = []
    for r in rows:
        name = str(r["name"])
        name = name if len(name) <= 70 else name[:67].rsplit(" ", 1)[0] + " …"
        labels.append(f"{r.get('suite', '')}: {name}")
    height = 1.6 + 0.26 * len(rows)
    fig = Figure(figsize=(11.0, height), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    y = np.arange(len(rows))[::-1]
    top = max(1.2, min(max(used) * 1.1, 5.0))
    ax.axvspan(0.0, 1.0, color="#dafbe1", zorder=0, label="within the tolerance")
    ax.axvline(1.0, color="k", linewidth=1.0, linestyle="--", zorder=1)
    colours = ["#1a7f37" if r["passed"] else "#cf222e" for r in rows]
    ax.barh(y, np.minimum(used, top), color=colours, height=0.7, zorder=2)
    ax.set_yticks(y, [textwrap.shorten(t, 90) for t in labels], fontsize="x-small")
    ax.set_xlim(0.0, top)
    ax.set_ylim(-0.6, len(rows) - 0.4)
    ax.set_xlabel("|solver − closed form| / tolerance [1] (1 = the tolerance)")
    ax.set_ylabel("check of the solver")
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(loc="lower right", fontsize="small")
    fig.suptitle(f"Solver against the closed forms: {sum(r['passed'] for r in rows)} of "
                 f"{len(rows)} checks within their tolerance", fontsize="medium")
    return fig, SUMMARY_CAPTION

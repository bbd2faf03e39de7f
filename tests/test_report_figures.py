"""Figures a radar engineer reads at a glance (reports/report/figures.py).

The quick report the gate builds once per session (tests/conftest.py's ``quick_report``): no
warning on its first screen (a figure that
fails to draw, an unknown figure_kind or a legend that shows a raw variable name fails this
test run) and every dataset becomes a figure or a table. The full profile's dataset kinds
(the eq. 2.2 octant maps over several frequencies, the Monte Carlo histograms, the plate cut
with the solver's samples) are drawn from small synthetic datasets with the same dims/attrs.
"""

from __future__ import annotations

import math
import os
import re
import warnings as _warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from scipy.special import ndtr

from reports.report import figures as figs


def _quick(quick_report):
    """The session's quick report (every suite and section, every dataset): its folder and the
    names of the profile's parts."""
    from reports.report.build import select

    assert quick_report.out is not None and (quick_report.out / "index.html").is_file(), \
        quick_report.stderr[-2000:]
    return quick_report.out, [name for name, *_ in select("quick", None)]


def test_quick_report_first_screen_has_no_warning(quick_report):
    out, _ = _quick(quick_report)
    html = (out / "index.html").read_text(encoding="utf-8")
    assert 'id="warnings"' not in html, html.split('id="warnings"')[1].split("</div>")[0]


def test_every_quick_dataset_has_a_figure_or_a_table(quick_report):
    out, parts = _quick(quick_report)
    datasets = sorted(p.stem for p in (out / "data").glob("*.nc"))
    assert datasets, "the quick profile has datasets"
    for stem in datasets:
        figure = out / "figures" / f"{stem}.png"
        table = out / "tables" / f"{stem}.csv"
        assert (figure.is_file() and figure.stat().st_size > 5000) or table.is_file(), stem
    assert {stem.split("_")[0] for stem in datasets} <= {p.split("_")[0] for p in parts}


def _texts(fig) -> str:
    """Every label, title, legend entry and tick label of a figure, joined."""
    out = []
    for ax in fig.axes:
        out += [ax.get_xlabel(), ax.get_ylabel(), ax.get_title()]
        legend = ax.get_legend()
        if legend is not None:
            out += [t.get_text() for t in legend.get_texts()]
    return "\n".join(out)


# -- synthetic datasets of the full profile -----------------------------------------------------

def _octant(freqs_hz=(76e9, 77e9, 81e9), step_deg=5.0):
    grid = np.radians(np.arange(step_deg / 2, 90.0, step_deg))
    tt, pp = np.meshgrid(grid, grid, indexing="ij")
    diff = np.stack([0.05 * np.cos(tt - pp) * k for k in range(1, len(freqs_hz) + 1)])
    ds = xr.Dataset({
        "diff_solver3_eq22_db": (("freq", "theta", "phi"), diff,
                                 {"units": "dB", "long_name": "solver triple bounce − eq. (2.2)"}),
        "sigma_eq22_dbsm": (("freq", "theta", "phi"), diff + 10, {"units": "dBsm",
                                                                  "long_name": "eq. (2.2)"}),
        "in_hexagon": (("theta", "phi"), (np.abs(tt - math.radians(50)) < 0.3).astype(np.int8),
                       {"units": "1", "long_name": "hexagon region"}),
    }, coords={"freq": ("freq", list(freqs_hz), {"units": "Hz"}),
               "theta": ("theta", grid, {"units": "rad"}), "phi": ("phi", grid, {"units": "rad"})})
    return ds


def test_octant_map_one_panel_per_frequency_in_degrees_and_ghz():
    ds = _octant()
    assert figs.kind_of(ds) == "octant"  # theta and phi: a map, not stacked line panels
    warnings = []
    fig = figs.plot_octant(ds, [], warnings)
    maps = [ax for ax in fig.axes if ax.get_xlabel()]
    assert len(maps) == 3 and warnings == []
    text = _texts(fig)
    for f_ghz in (76, 77, 81):
        assert f"frequency = {f_ghz} GHz" in text
    assert "Hz" not in text.replace("GHz", "") and "rad" not in text
    for ax in maps:
        # grid cells centred on 2.5° … 87.5°, 5° wide: the axes span 0° … 90° exactly
        assert ax.get_xlim() == pytest.approx((0.0, 90.0), abs=1e-9)
        assert ax.get_ylim() == pytest.approx((0.0, 90.0), abs=1e-9)
        assert ax.get_xlabel() == "φ [deg]" and ax.get_ylabel() == "θ [deg]"
    # the boundary of the hexagon mask is drawn and named in words
    assert "hexagon region" in text


def _campaign(n=4000, seed=11, sigma_leg_m=2e-3, leg_m=0.1):
    rng = np.random.default_rng(seed)
    leg = leg_m + sigma_leg_m * rng.standard_normal(n)
    loss = (leg / leg_m) ** 4 * (1 + 1e-3 * rng.standard_normal(n))  # a solver's ray noise
    return xr.Dataset({
        "L_pro": ("realization", loss, {"units": "1", "label": "solver, triple bounce"}),
        "legs_m": (("realization", "leg"), np.repeat(leg[:, None], 3, axis=1), {"units": "m"}),
    }, attrs={"cfg_leg_m": leg_m, "cfg_sigma_leg_m": sigma_leg_m, "cfg_sigma_theta_rad": 0.0,
              "cfg_leg_mode": "common"})


def test_monte_carlo_histogram_is_a_density_in_db_beside_the_go_law():
    ds = _campaign()
    assert figs.kind_of(ds) == "histogram"
    fig = figs.plot_histogram(ds, [], [])
    (ax,) = fig.axes  # the loss alone: legs_m (in m) is not a loss factor
    assert ax.get_xlabel() == "loss factor L [dB]"
    assert ax.get_ylabel() == "probability density [1/dB]"
    bars = [p for p in ax.patches if type(p).__name__ == "Rectangle" and p.get_height() > 0]
    area = sum(p.get_width() * p.get_height() for p in bars)
    assert area == pytest.approx(1.0, abs=1e-9)  # density=True: total probability 1
    # the samples in dB: 40 log10(l/l₀) has mean ≈ 0 and sd ≈ 40/ln10 · σ_l/l₀ = 0.347 dB
    centre = sum((p.get_x() + p.get_width() / 2) * p.get_width() * p.get_height() for p in bars)
    assert abs(centre) < 0.05  # 0.35 dB/√4000 = 0.0055 dB standard error, plus binning
    text = _texts(fig)
    assert "GO (l/l₀)⁴ (3.56), same draws" in text and "pdf of (l/l₀)⁴" in text


def test_derived_go_reference_is_the_fourth_power_of_the_drawn_legs():
    ds = _campaign(n=50)
    ref = figs.derived_reference(ds, "L_pro")
    legs = ds.legs_m.values[:, 0]
    assert np.array_equal(ref.samples, (legs / 0.1) ** 4)
    # P(L ≤ 1) = P(l ≤ l₀) = ½ for l ~ N(l₀, σ_l); one σ_l above l₀ is Φ(1)
    assert ref.cdf_db(np.array([0.0]))[0] == pytest.approx(0.5, abs=1e-12)
    y_1sigma = 40 * math.log10(1 + 2e-3 / 0.1)
    assert ref.cdf_db(np.array([y_1sigma]))[0] == pytest.approx(float(ndtr(1.0)), abs=1e-12)


def test_elevation_reference_cdf_is_the_thesis_quadratic_law():
    from validation.montecarlo.analytic import n_factor

    sigma = math.radians(5.0)
    ds = xr.Dataset({"L_elev": ("realization", np.full(10, 0.9), {"units": "1", "label": "x"}),
                     "d_theta_rad": ("realization", np.zeros(10), {"units": "rad"})},
                    attrs={"cfg_sigma_theta_rad": sigma})
    ref = figs.derived_reference(ds, "L_elev")
    # L ≤ 1 − N σ²  ⇔  |Δθ| ≥ σ: probability 2(1 − Φ(1)) = 0.3173 (3.18 with Δθ ~ N(0, σ²))
    y = 10 * math.log10(1 - n_factor() * sigma**2)
    assert ref.cdf_db(np.array([y]))[0] == pytest.approx(2 * (1 - float(ndtr(1.0))), abs=1e-12)
    assert ref.cdf_db(np.array([0.0]))[0] == pytest.approx(1.0, abs=1e-12)
    assert ref.samples == pytest.approx(np.ones(10), abs=1e-12)  # Δθ = 0: no loss


def test_plate_cut_draws_the_solver_at_the_lobe_maxima_as_markers():
    aspect = np.radians(np.linspace(0, 20, 201))
    maxima = np.radians([0.0, 1.7, 2.8])
    ds = xr.Dataset({
        "sigma_po_dbsm": ("aspect", np.cos(aspect), {"units": "dBsm", "label": "PO closed form",
                                                      "role": "reference"}),
        "sigma_solver_hh_dbsm": ("lobe_max", [1.0, 0.5, 0.2],
                                 {"units": "dBsm", "label": "solver HH", "role": "samples"}),
    }, coords={"aspect": ("aspect", aspect, {"units": "rad"}),
               "lobe_max": ("lobe_max", maxima, {"units": "rad", "axis": "aspect"})},
        attrs={"figure_kind": "line", "figure_x": "aspect"})
    warnings = []
    fig = figs.plot_line(ds, [], warnings)
    (ax,) = fig.axes
    solver = [ln for ln in ax.get_lines() if ln.get_label() == "solver HH"]
    assert len(solver) == 1 and solver[0].get_linestyle() == "None"
    assert solver[0].get_xdata() == pytest.approx([0.0, 1.7, 2.8], abs=1e-12)  # degrees
    po = [ln for ln in ax.get_lines() if ln.get_label() == "PO closed form"]
    assert po[0].get_linestyle() == "--" and ax.get_ylabel() == "σ [dBsm]"
    assert warnings == []


def test_a_single_point_is_drawn_as_a_marker_on_its_own_axis():
    """The quick sphere (one radius): a size-1 x dimension is kept, not squeezed away."""
    ds = xr.Dataset({"s": ("radius", [-21.0], {"units": "dBsm", "label": "solver"}),
                     "r": ("radius", [-21.05], {"units": "dBsm", "label": "πa²",
                                                "role": "reference"})},
                    coords={"radius": ("radius", [0.05], {"units": "m"})},
                    attrs={"figure_kind": "line", "figure_x": "radius"})
    (ax,) = figs.plot_line(ds, [], []).axes
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert lines["solver"].get_marker() == "o" and lines["πa²"].get_marker() == "x"
    assert list(lines["solver"].get_xdata()) == [0.05]


def test_frequency_axis_in_ghz_and_series_in_words():
    ds = xr.Dataset({"L_db": (("pattern", "freq"), [[0.0, -1.0, -2.0], [0.0, -2.0, -4.0]],
                              {"units": "dB", "label": "solver"})},
                    coords={"pattern": ["equal_obtuse", "one_obtuse"],
                            "freq": ("freq", [76e9, 77e9, 81e9], {"units": "Hz"})},
                    attrs={"figure_kind": "line", "figure_x": "freq"})
    (ax,) = figs.plot_line(ds, [], []).axes
    assert ax.get_xlabel() == "frequency [GHz]"
    assert max(ln.get_xdata().max() for ln in ax.get_lines()) == pytest.approx(81.0)
    text = _texts(ax.figure)
    assert "error pattern = equal_obtuse" in text and "error pattern = one_obtuse" in text


def test_a_raw_variable_name_in_a_legend_is_reported(tmp_path):
    ds = xr.Dataset({"sigma_go_dbsm": ("x", [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], {"units": "dBsm"}),
                     "b": ("x", np.ones(6), {"units": "dBsm", "label": "b"})},
                    attrs={"figure_kind": "line"})
    result = figs.render(ds, tmp_path / "f.png")
    assert result.path is not None
    assert any("'sigma_go_dbsm' has no label" in w for w in result.warnings)


def test_no_generic_fallback_a_declared_kind_that_fails_is_an_error(tmp_path):
    ds = xr.Dataset({"a": ("x", [1.0, 2.0], {"label": "a"})}, attrs={"figure_kind": "octant"})
    result = figs.render(ds, tmp_path / "f.png")
    assert result.path is None and result.error.startswith("octant: ValueError")
    unknown = figs.render(ds.assign_attrs(figure_kind="nonsense"), tmp_path / "f.png")
    assert unknown.path is None and "unknown figure_kind 'nonsense'" in unknown.error


def test_categories_only_are_a_table():
    ds = xr.Dataset({"value": (("factor", "source"), [[5.0, 5.0], [3.3, 3.3]])},
                    coords={"factor": ["N", "K"], "source": ["closed form", "thesis"]})
    assert figs.kind_of(ds) == "table"



# -- every figure of both profiles, as a person reads it (issue 23 item 9) ----------------------

#: Axis labels that say nothing about the physics: a generic plot of a table.
VAGUE_LABEL = re.compile(r"\b(value|case|index)\b", re.IGNORECASE)


def figure_problems(ds, stem: str) -> list[str]:
    """What a reader would find wrong in the figure of ``ds``, drawn with every warning an
    error: a vague axis label, tick labels whose drawn boxes overlap, no caption, no title, a
    raw variable name in a legend, a figure that fails to draw. [] for a table."""
    with _warnings.catch_warnings():
        _warnings.simplefilter("error")  # a matplotlib (or numpy) warning fails the figure
        try:
            fig, result = figs.draw(ds)
            if fig is None:
                if result.error:
                    return [f"{stem}: {result.error}"]
                return [] if figs.caption_of(ds) else [f"{stem}: a table without a caption"]
            fig.savefig(Path(os.devnull), format="png", dpi=100)
            clashes = figs.overlapping_ticks(fig)
        except Exception as exc:  # noqa: BLE001 - reported as the figure's problem
            return [f"{stem}: {type(exc).__name__}: {exc}"]
    out = [f"{stem}: overlapping tick labels, {c}" for c in clashes]
    if not figs.caption_of(ds):
        out.append(f"{stem}: no caption")
    if not (fig._suptitle and fig._suptitle.get_text().strip()):
        out.append(f"{stem}: no title stating the case")
    out += [f"{stem}: {w}" for w in result.warnings]
    for k, ax in enumerate(fig.axes):
        labels = (("x", ax.get_xlabel()), ("y", ax.get_ylabel()))
        for which, label in labels:
            if VAGUE_LABEL.search(label):
                out.append(f"{stem}: axes {k} {which} label {label!r}")
        if getattr(ax, "_colorbar", None) is not None:  # a colour bar: its one long axis
            if not any(label.strip() for _, label in labels):
                out.append(f"{stem}: colour bar {k} has no label")
            continue
        for which, label in labels:
            if not label.strip() and ax.has_data():
                out.append(f"{stem}: axes {k} has no {which} label")
    return out


def report_datasets(out: Path) -> list[Path]:
    """The netCDF datasets of a report folder, and of the folder the gate's split full profile
    wrote beside it (tests/conftest.py's SplitReport: ``<out>-own``)."""
    folders = [out, out.parent / f"{out.name}-own"]
    return sorted(p for f in folders for p in (f / "data").glob("*.nc"))


def _every_figure(report) -> list[str]:
    assert report.out is not None and (report.out / "index.html").is_file(), \
        report.stderr[-2000:]
    files = report_datasets(report.out)
    assert files, "the report has datasets"
    problems = []
    for path in files:
        problems += figure_problems(figs.read_dataset(path), path.stem)
    html = (report.out / "index.html").read_text(encoding="utf-8")
    for caption in re.findall(r"<figcaption>(.*?)</figcaption>", html, re.S):
        if not re.sub(r"<b>.*?</b>", "", caption).strip():
            problems.append(f"index.html: a figure without a caption: {caption[:80]}")
    return problems


@pytest.mark.slow
def test_every_quick_figure_is_readable(quick_report):
    problems = _every_figure(quick_report)
    assert problems == [], "\n".join(problems)


@pytest.mark.slow
def test_every_full_figure_is_readable(full_report):
    problems = _every_figure(full_report)
    assert problems == [], "\n".join(problems)


def test_figure_rules_catch_a_generic_plot_of_a_table():
    """The named bad example of issue 23: "value" over "case" 0, 1, 2, no caption."""
    ds = xr.Dataset({"a": ("case", [1.0, 0.9, 0.7], {"units": "1", "label": "a"}),
                     "b": ("case", [1.0, 0.8, 0.6], {"units": "1", "label": "b"})},
                    coords={"case": np.arange(3)}, attrs={"figure_kind": "line"})
    problems = figure_problems(ds, "bad")
    assert any("no caption" in p for p in problems)
    assert any("label 'case'" in p for p in problems)


def test_overlapping_tick_labels_are_found_and_untangled():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 2), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_xticks(range(8), [f"a long tick label {k}" for k in range(8)])
    assert figs.overlapping_ticks(fig)
    ds = xr.Dataset({"L_db": ("gap", [-0.1, -0.3, -0.6, -1.0, -1.5, -2.2, -3.0, -4.0],
                              {"units": "dB", "label": "solver"})},
                    coords={"gap": ("gap", np.linspace(0.5e-3, 10e-3, 8),
                                    {"units": "m", "long_name": "seam gap G"})},
                    attrs={"figure_kind": "line", "caption": "Seam gaps, l = 0.1 m, 77 GHz: x"})
    fig, _ = figs.draw(ds)
    assert fig.axes[0].get_xlabel() == "seam gap G [mm]"  # drawing units, not metres
    assert figs.overlapping_ticks(fig) == []
    assert figure_problems(ds, "seam") == []


def test_a_long_legend_leaves_the_axes_their_room():
    """Chapter 3's overlays: legend entries of 150 characters collapsed the constrained layout
    ("axes sizes collapsed to zero"); they are wrapped now."""
    x = np.linspace(0.0, 1.0, 60)
    long = ("seed Beta(3.103, 0.8455): (3.80) of the seed's printed L_ori and Table 3.1 fits "
            "(Fig. 3.31 prints its values only in the figure)")
    ds = xr.Dataset({f"v{k}": ("L", x ** (k + 1), {"units": "1", "label": long + f" {k}",
                                                 "long_name": "probability density"})
                     for k in range(5)},
                    coords={"L": ("L", x, {"units": "1", "long_name": "loss factor L"})},
                    attrs={"figure_kind": "line", "figure_x": "L",
                           "caption": "L_total, σ_δ = 0.5°, l = 0.1 m: a test"})
    assert figure_problems(ds, "overlay") == []


# -- the fleet section (issue 20 item 7): the fleet suite's datasets -----------------------------

def _fleet_datasets():
    """The fleet suite's figures built by its own dataset functions from small inputs: a
    synthetic fleet estimated (the maps and the alarms) and made-up delay rows."""
    from validation.fleet.estimator import estimate_store
    from validation.fleet.synthetic import synthetic_passes
    from validation.suites import fleet_suite as fs

    ds = synthetic_passes(20, 16, 4, seed=2, car_faults={7: (-3.0, 0)},
                          reflector_faults={12: (-4.0, 0)}, rain_days=1)
    ds = ds.assign_attrs(spacing_m=66.243)
    out = estimate_store(ds)
    rows = []
    for unit, sizes in (("car", fs.CAR_SIZES_DB), ("reflector", fs.REFL_SIZES_DB)):
        for k, s in enumerate(sizes):
            for seed in (0, 1):
                drift = 14.0 * (abs(s) - 0.49) / 0.01 if abs(s) > 0.49 else -1.0
                rows.append({"unit": unit, "id": k, "size": s, "seed": seed,
                             "day": fs.DELAY_DAY0 + (k % 2) if k else None,
                             "cause": unit, "drift": drift, "drift_eff": drift, "h": 13.2,
                             "var_d": 1e-3, "n_bin": 4.0, "theory": fs.theory_delay(drift, 13.2),
                             "a": -0.97 if unit == "car" else -3.0, "b": 0.0, "V": 1e-3})
    sets = fs.map_datasets(out, ds)
    sets.update(fs.delay_datasets(rows))
    sets["false_alarms"] = fs.false_alarm_table((40, 0, 14, 0.0, 0.088), [
        {"extra_alarms": False}, {"extra_alarms": True}])
    return sets


def test_fleet_figures_draw_without_warnings():
    sets = _fleet_datasets()
    assert set(sets) == {"reflectors", "cars", "alarms", "delay", "attribution", "false_alarms"}
    for name, ds in sets.items():
        assert figure_problems(ds, name) == [], name
    assert figs.kind_of(sets["false_alarms"]) == "table"
    fig, _ = figs.draw(sets["reflectors"])
    (ax,) = fig.axes
    assert ax.get_xlabel() == "position along the road [km]"
    text = _texts(fig)
    assert "95% interval" in text and "maintenance threshold" in text
    fig, _ = figs.draw(sets["delay"])
    assert "CUSUM theory max(1, h / E λ), cars" in _texts(fig)
    assert fig.axes[0].get_yscale() == "log"


def test_a_band_is_shaded_between_its_two_variables_and_not_drawn_as_lines():
    x = np.linspace(0.0, 1.0, 12)
    ds = xr.Dataset({"est": ("x", x, {"units": "dB", "label": "estimate"}),
                     "lo": ("x", x - 0.1, {"units": "dB", "label": "95 % interval"}),
                     "hi": ("x", x + 0.1, {"units": "dB", "label": "upper"})},
                    coords={"x": ("x", x, {"units": "km", "long_name": "position along the "
                                                                       "road"})},
                    attrs={"figure_kind": "line", "figure_band": "lo,hi",
                           "caption": "A band: a test"})
    fig, _ = figs.draw(ds)
    (ax,) = fig.axes
    assert len(ax.lines) == 1  # the estimate; lo and hi are the band
    (band,) = ax.collections
    verts = band.get_paths()[0].vertices
    assert verts[:, 1].min() == pytest.approx(-0.1) and verts[:, 1].max() == pytest.approx(1.1)
    assert "95 % interval" in _texts(fig) and "upper" not in _texts(fig)
    assert figure_problems(ds, "band") == []

"""Weather, dirt and finishes on the trihedral (issue 24 §6): validation/weather, the weather
suite's quick profile, ``cornercal weather``, ``cornercal tolerance --defects coating`` and the
report's wet-reflector figure.

Expectations come from closed forms that share no code with the solver
(:mod:`validation.weather.go_reference`: the six GO paths of coated_corner with Γ of the
characteristic matrices) or from physics (symmetry, a thickness of zero), with tolerances fixed
here: 1e-4 dB where both sides are exact float64 (beam engine: exact PO of flat plates).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import xarray as xr

from reports.commands import tolerance_cmd, weather_cmd
from tests.conftest import isolated_cli
from validation.weather import film_loss_sample, finish_limit, loss_grid, thickness_step_m
from validation.weather.go_reference import go_first_crossing, go_triple_db

#: Both sides exact in float64 (exact PO beams; GO exact at boresight): round-off only.
ROUNDOFF_DB = 1e-4


def test_water_film_triple_bounce_is_the_go_product():
    films = [50e-6, 100e-6, 200e-6, 300e-6]
    freqs = [76e9, 77e9, 81e9]
    lg = loss_grid("water", films, freqs, temperature_c=20.0)
    go = go_triple_db("water", films, freqs, 20.0)
    assert np.max(np.abs(lg.boresight_db(True) - go)) < ROUNDOFF_DB
    # a lossy film only takes away, and more as it thickens below its first resonance (282 µm
    # at 77 GHz by GO): 50, 100, 200 µm
    tri = lg.boresight_db(True)[:, 1, 0]
    assert np.all(tri < 0) and np.all(np.diff(tri[:3]) < 0)


def test_zero_thickness_is_the_bare_reflector_and_cross_pol_vanishes():
    lg = loss_grid("paint", [0.0, 100e-6], [77e9])
    assert lg.loss_db[0].tolist() == np.zeros_like(lg.loss_db[0]).tolist()  # exact: no solve
    assert lg.solves == 2  # the bare reference and the one coated stack
    # mirror symmetry about φ = 45° at boresight: S_VH = −S_VH = 0 (round-off ~1e-16 of S_VV)
    assert float(lg.cross_pol_db[1].max()) < -200.0


def test_temperature_outside_the_water_model_is_refused():
    from geometry.errors import InputError

    with pytest.raises(InputError, match="temperature"):
        loss_grid("water", [100e-6], [77e9], temperature_c=80.0)


def test_thickness_step_resolves_the_standing_wave():
    """λ₀(81 GHz)/(2 n_max)/64, n_max the band's largest Re√ε (water's is at 76 GHz: it
    disperses): water about 8 µm, powder (√3) about 17 µm."""
    from geometry.materials import get_material

    for material, t_c in (("water", 20.0), ("powder", 20.0)):
        eps, mu = get_material(material).evaluate([76e9, 81e9], t_c)
        n = float(np.sqrt(eps * mu).real.max())
        expected = 299_792_458.0 / 81e9 / n / 128.0
        assert thickness_step_m(material, [76e9, 81e9], t_c) == pytest.approx(expected,
                                                                               rel=1e-12)


def test_film_loss_sample_is_seeded_and_interpolates_the_solver():
    sample = film_loss_sample(100e-6, 0.3, n=200, seed=7)
    again = film_loss_sample(100e-6, 0.3, n=200, seed=7)
    assert np.array_equal(sample.thickness_m, again.thickness_m) and sample.seed == 7
    # the draws are the documented lognormal of a Generator from the seed
    expected = np.exp(math.log(100e-6) + 0.3 * np.random.default_rng(7).standard_normal(200))
    assert np.array_equal(sample.thickness_m, expected)
    # a cubic spline in dB on 64 points per standing-wave period: the documented 1e-3 dB
    pick = np.argsort(sample.thickness_m)[[0, 50, 100, 150, 199]]
    direct = loss_grid("water", sample.thickness_m[pick], [77e9]).boresight_db()[:, 0, 0]
    assert np.max(np.abs(sample.loss_db[pick] - direct)) < 1e-3
    emp = sample.empirical()
    assert type(emp).__name__ == "EmpiricalLoss" and emp.samples.size == 200
    assert 0.0 < emp.mean() < 1.0


def test_finish_limit_is_the_first_crossing_of_the_closed_form():
    rec = finish_limit("powder", 1.0, basis="triple")
    assert rec["defect"] == "coating" and rec["unit"] == "um" and not rec["at_limit"]
    assert rec["confidence_kind"].startswith("deterministic")
    assert rec["worst_loss_db"] == pytest.approx(-1.0, abs=0.01)
    assert rec["grid_smallest_margin_db"] > 0  # every grid point below is within budget
    step = rec["grid_step_um"] * 1e-6
    d_go = go_first_crossing("powder", 1.0, np.asarray(rec["freqs_ghz"]) * 1e9, 20.0, step)
    # the search bisects to 1e-3 of its step; GO to 1e-4 of it: 1.1e-3 step covers both (the
    # round-off of the loss moves the crossing by < 1e-4 dB / slope ≈ 0.01 µm, inside that)
    assert rec["limit"] == pytest.approx(d_go * 1e6, abs=1.1e-3 * rec["grid_step_um"] + 0.02)


# -- command line ------------------------------------------------------------------------------

@pytest.fixture
def weather(monkeypatch, capsys):
    return isolated_cli(monkeypatch, capsys, weather_cmd, "weather")


@pytest.fixture
def tolerance(monkeypatch, capsys):
    return isolated_cli(monkeypatch, capsys, tolerance_cmd, "tolerance")


def test_weather_json_is_the_closed_form_for_the_triple_bounce(weather):
    code, out, err = weather("--what", "water", "--water-um", "100,200", "--temperatures-c",
                             "20", "--freq", "77", "--json", "--quiet")
    assert code == 0 and err == ""
    body = json.loads(out)
    recs = body["records"]
    assert [r["thickness_um"] for r in recs] == [100.0, 200.0]
    go = go_triple_db("water", [100e-6, 200e-6], [77e9], 20.0)[:, 0, 0]
    assert [r["triple_loss_db"][0] for r in recs] == pytest.approx(go.tolist(), abs=ROUNDOFF_DB)
    assert recs[0]["freq_ghz"] == [77.0] and set(recs[0]) >= {"loss_db_vv", "loss_db_hh"}


def test_weather_out_writes_a_netcdf_atomically(weather, tmp_path):
    out = tmp_path / "w.nc"
    code, _, err = weather("--what", "ice,dust", "--ice-mm", "0,1", "--dust-mm", "0.5",
                           "--freq", "76-81", "--freq-points", "3", "--out", out, "--quiet")
    assert code == 0, err
    ds = xr.open_dataset(out)
    assert ds.attrs["title"].startswith("cornercal")
    assert ds["ice_loss_db"].dims == ("ice_thickness", "freq", "theta", "phi", "pol")
    assert ds["ice_loss_db"].attrs["units"] == "dB" and ds.sizes["freq"] == 3
    assert float(ds["ice_loss_db"].isel(ice_thickness=0).max()) == 0.0
    ds.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.nc"]  # no temporary left


@pytest.mark.parametrize("args, needle", [
    (("--what", "rain"), "--what"),
    (("--what", "water", "--water-um", "-5"), "--water-um"),
    (("--what", "water", "--temperatures-c", "80"), "--temperatures-c"),
    (("--freq", "90-80"), "--freq"),
    (("--what", "snow", "--snow-density", "100", "--snow-fraction", "0.2"), "--snow"),
    (("--what", "finish", "--finish", "unobtainium"), "--finish"),
    (("--out", "x.txt"), "--out"),
])
def test_weather_bad_input_is_one_line_and_exit_2(weather, args, needle):
    code, out, err = weather(*args, "--quiet")
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and out == "" and len(lines) == 1 and lines[0].startswith("error:")
    assert needle in lines[0]


def test_tolerance_coating_json_row(tolerance):
    code, out, err = tolerance("--leg", "0.1", "--defects", "coating", "--material", "paint",
                               "--loss-budget-db", "1", "--json", "--quiet")
    assert code == 0, err
    table = json.loads(out)
    (row,) = table["rows"]
    assert {"leg_m", "defect", "limit", "unit", "worst_loss_db", "confidence",
            "confidence_kind", "at_limit", "method", "holds_for"} <= set(row)
    assert row["defect"] == "coating" and row["material"] == "paint"
    assert row["band_ghz"] == [76.0, 81.0]  # coating alone: the whole band by default
    assert 100.0 < row["limit"] < 500.0 and row["worst_loss_db"] == pytest.approx(-1, abs=0.01)


@pytest.mark.parametrize("args, needle", [
    (("--defects", "leg", "--material", "paint"), "--material"),
    (("--defects", "coating", "--material", "unobtainium"), "--material"),
    (("--defects", "coating", "--loss-budget-db", "-1"), "--loss-budget-db"),
    (("--defects", "coating", "--material", "water", "--temperature-c", "90"),
     "--temperature-c"),
])
def test_tolerance_coating_bad_input(tolerance, args, needle):
    code, out, err = tolerance("--leg", "0.1", *args, "--quiet")
    assert code == 2 and out == "" and needle in err and err.count("\n") == 1


# -- the suite and the report ------------------------------------------------------------------

def test_weather_suite_quick_profile_passes():
    from validation.checks import _SUITES, run_one
    from validation.suites import weather_suite  # noqa: F401 - registers the suite

    res = run_one(_SUITES["weather"], "quick")
    assert res.error == "" and res.checks and all(c.passed for c in res.checks)
    assert "weather" not in {s.name for s in _SUITES.values() if "quick" not in s.profiles}


def test_report_wet_reflector_figure_is_readable(tmp_path):
    from reports.report import figures as figs
    from reports.report.sections import weather_finish_rows, weather_water_dataset
    from tests.test_report_figures import figure_problems

    ds, dev = weather_water_dataset(np.linspace(0.0, 500e-6, 11))
    assert dev < ROUNDOFF_DB
    assert figure_problems(ds, "weathering_water_film") == []
    result = figs.render(ds, tmp_path / "weathering_water_film.png")
    assert result.path is not None and result.path.stat().st_size > 5000 and not result.warnings
    # the safe-finish table's row of a finish within budget up to the searched top
    (row,) = weather_finish_rows(("ptfe",), max_thickness_m=0.2e-3)
    assert row[0] == "ptfe" and row[1] == "≥ 200" and row[2] == "≥ 200"

"""Rain on the drive-by (issue 24, item 7; validation/driveby/weather.py): rain periods parsed
and refused, the dry drive unchanged, wet frames lower by the wet pattern's loss, the seed, and
`cornercal driveby --rain` end to end. Each test well under a minute (a 1.5 km road, one
pattern, a 2° grid)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from geometry.errors import InputError
from tests.conftest import isolated_cli
from validation.driveby import config, health, simulate
from validation.driveby import weather as wx

# the fast scenario of the golden dry drive below (recorded before weather existed)
QUICK_TOML = """
[road]
length = "1.5 km"
[reflectors]
n_patterns = 1
pattern_step = "2 deg"
[estimation]
calibration_samples = 300
calibration_patterns = 2
"""
#: The dry drive of QUICK_TOML at seed 5 as the code gave it before weather was added
#: (commit d70be11's validation/driveby): Σ σ_measured (NaN skipped), detections, Σ SNR,
#: Σ σ_true, Σ of the loss draws (extended, thesis).
GOLDEN_DRY = {"sigma_measured": 204037.90889525542, "detections": 990,
              "SNR": 199955.59724654976, "sigma_true": 50316.5315326577,
              "loss_samples_extended": 299.65306504348143,
              "loss_samples_thesis": 289.11384679444564}


@pytest.fixture(scope="module")
def quick_cfg(tmp_path_factory):
    p = tmp_path_factory.mktemp("wx") / "quick.toml"
    p.write_text(QUICK_TOML)
    return config.load(str(p)), p


# --- rain periods: parsed, refused -----------------------------------------------------------


def test_rain_periods_parsed():
    assert wx.parse_periods("none", "k") == ()
    assert wx.parse_periods("all", "k") == ((0.0, math.inf),)
    assert wx.parse_periods("0:60,120:180", "--rain", bare_seconds=True) == ((0, 60), (120, 180))
    assert wx.parse_periods("1min:2min, 150 s:1h", "--rain", bare_seconds=True) == \
        ((60.0, 120.0), (150.0, 3600.0))
    assert wx.parse_periods(["0 s:60 s", "2 min:3 min"], "k") == ((0, 60), (120, 180))
    assert wx.parse_periods([], "k") == ()
    assert wx.format_periods(((0.0, 60.0), (120.0, 180.0))) == "0:60,120:180"
    assert wx.format_periods(((0.0, math.inf),)) == "all"
    # a file needs units on every bound (no silent seconds)
    with pytest.raises(InputError, match="unit"):
        wx.parse_periods("0:60", "[weather].rain")
    fp = wx.frame_periods(np.array([0.0, 59.9, 60.0, 130.0, 200.0]), ((0, 60), (120, 180)))
    assert fp.tolist() == [0, 0, -1, 1, -1]
    assert wx.frame_runs([0, 1, 1, 0, 1]) == [[1, 2], [4, 4]]


def test_config_weather_defaults_and_file(tmp_path):
    cfg = config.load("appendix-a")
    w = cfg["weather"]
    assert w["rain"] == () and w["film_median"] == pytest.approx(60e-6)
    assert w["film_sigma_ln"] == 0.5 and w["radome_loss_db"] == 3.0 and w["temperature_c"] == 20
    p = tmp_path / "r.toml"
    p.write_text('[weather]\nrain = "10 s:20 s"\nfilm_median = "0.1 mm"\nradome_loss_db = 6\n')
    w = config.load(str(p))["weather"]
    assert w["rain"] == ((10.0, 20.0),) and w["film_median"] == pytest.approx(1e-4)
    assert w["radome_loss_db"] == 6 and w["film_sigma_ln"] == 0.5
    rainy = config.load("rainy-day")["weather"]
    assert rainy["rain"] == ((20.0, 45.0), (65.0, 100.0)) and rainy["temperature_c"] == 15.0


@pytest.mark.parametrize("args,key", [
    (["--rain", "60:10"], "--rain"),             # start after end
    (["--rain", "0:60,30:90"], "--rain"),        # overlapping
    (["--rain", "rainy"], "--rain"),
    (["--rain", "0:60:90"], "--rain"),
    (["--rain", "-5:10"], "--rain"),
    (["--rain", "0:5GHz"], "--rain"),
    (["--rain", "5000:6000"], "--rain"),         # after the drive's end (~42 s)
    (["--film-median", "-5"], "--film-median"),
    (["--film-median", "5GHz"], "--film-median"),
    (["--film-median", "2mm"], "--film-median"),
    (["--film-sigma-ln", "3"], "--film-sigma-ln"),
    (["--radome-loss-db", "-1"], "--radome-loss-db"),
    (["--radome-loss-db", "nan"], "--radome-loss-db"),
])
def test_bad_rain_options_one_line_exit_2(monkeypatch, capsys, tmp_path, quick_cfg, args, key):
    from reports.commands import driveby_cmd

    out = tmp_path / "d.nc"
    run = isolated_cli(monkeypatch, capsys, driveby_cmd, "driveby")
    code, _, err = run("--config", quick_cfg[1], "--seed", 1, "--out", out, "--quiet", *args)
    assert code == 2, err
    assert key in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("text,key", [
    ('[weather]\nrain = "0:60"\n', "[weather].rain"),          # bare numbers in a file
    ('[weather]\nrain = 60\n', "[weather].rain"),
    ('[weather]\nrain = "10 s:5 s"\n', "[weather].rain"),
    ('[weather]\nfilm_median = 60\n', "[weather].film_median"),  # no unit
    ('[weather]\nfilm_median = "5 mm"\n', "[weather].film_median"),
    ('[weather]\ntemperature_c = 90\n', "[weather].temperature_c"),
    ('[weather]\nsnow = true\n', "[weather].snow"),
    ('[weather]\nrain = "1 h:2 h"\n', "[weather].rain"),         # after the drive's end
])
def test_bad_weather_file_one_line_exit_2(monkeypatch, capsys, tmp_path, text, key):
    from reports.commands import driveby_cmd

    cfg = tmp_path / "road.toml"
    cfg.write_text('[road]\nlength = "1.5 km"\n' + text)
    out = tmp_path / "drive.nc"
    run = isolated_cli(monkeypatch, capsys, driveby_cmd, "driveby")
    code, _, err = run("--config", cfg, "--seed", 1, "--out", out, "--quiet")
    assert code == 2, err
    assert key in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["road.toml"]


# --- the dry drive is today's, bit for bit ---------------------------------------------------


def test_dry_drive_unchanged(quick_cfg):
    cfg, _ = quick_cfg
    ds = simulate.simulate_drive(cfg, 5, measure_interpolation=False)
    # the numbers of the drive before weather existed (float64 sums: 1e-12 relative)
    assert float(np.nansum(ds["sigma_measured"].values)) == pytest.approx(
        GOLDEN_DRY["sigma_measured"], rel=1e-12)
    assert int(ds["detected"].sum()) == GOLDEN_DRY["detections"]
    for v in ("SNR", "sigma_true", "loss_samples_extended", "loss_samples_thesis"):
        assert float(ds[v].values.sum()) == pytest.approx(GOLDEN_DRY[v], rel=1e-12), v
    # nothing of the weather in a dry drive: no variables, no attributes, no [weather] table
    assert not {"rain", "film_thickness", "wet_loss", "film_draws"} & set(ds.data_vars)
    assert "weather" not in json.loads(ds.attrs["config_values_si"]) and "rain" not in ds.attrs
    # other weather values without rain change nothing, bit for bit
    other = cfg.with_overrides({("weather", "film_median"): 300e-6,
                                ("weather", "radome_loss_db"): 20.0})
    ds2 = simulate.simulate_drive(other, 5, measure_interpolation=False)
    for v in ds.data_vars:
        assert np.array_equal(ds[v].values, ds2[v].values, equal_nan=ds[v].dtype.kind == "f"), v
    assert ds.attrs["config_values_si"] == ds2.attrs["config_values_si"]
    # all weather modes of the estimator are the plain estimator on a dry drive
    e = [health.estimate_drive(ds, "extended", weather=m).Q_hat for m in health.WEATHER_MODES]
    assert e[0] == e[1] == e[2]


# --- wet frames: lower by the wet pattern's loss ---------------------------------------------


def test_wet_frames_lower_by_the_pattern_loss(quick_cfg):
    cfg, _ = quick_cfg
    rain = ((10.0, 25.0),)
    dry = simulate.prepare(cfg, 5, measure_interpolation=False)
    wet = simulate.prepare(cfg.with_overrides({("weather", "rain"): rain}), 5,
                           measure_interpolation=False)
    r = wet.rain
    in_rain = (wet.scene.time_s >= 10.0) & (wet.scene.time_s < 25.0)
    assert np.array_equal(r.frame_period >= 0, in_rain) and r.sample_rain.any()
    assert np.array_equal(r.sample_rain, in_rain[wet.frame])
    # each sighting in rain carries its reflector's film of that period, drawn once
    assert np.array_equal(r.film_m[r.sample_rain], r.films_m[wet.refl[r.sample_rain], 0])
    assert np.all(r.film_m[~r.sample_rain] == 0)
    # the same reflectors, poses and geometry as the dry drive; dry frames bit for bit
    assert np.array_equal(wet.poses, dry.poses) and np.array_equal(wet.sigma_true, dry.sigma_true)
    assert np.array_equal(wet.snr()[~r.sample_rain], dry.snr()[~r.sample_rain])
    # rain frames: lower by W (the wet pattern at this aspect and film) and L_rad = 3 dB
    lrad = 10 ** (-cfg["weather"]["radome_loss_db"] / 10)
    ratio = wet.snr()[r.sample_rain] / dry.snr()[r.sample_rain]
    assert np.allclose(ratio, r.wet[r.sample_rain] * lrad, rtol=1e-12, atol=0)
    # W from the table against W of the pattern evaluated directly at the nodes around the
    # film: the loss depends on the aspect, and lies between the losses of the bracketing films
    w_db = -10 * np.log10(r.wet[r.sample_rain])
    assert np.all(w_db > 0) and np.ptp(w_db) > 0.05
    tab = r.tables[0]
    th, ph = wet.theta[r.sample_rain], wet.phi[r.sample_rain]
    from validation.driveby import road

    los, _, _ = road.line_of_sight(wet.scene, wet.frame[r.sample_rain], wet.refl[r.sample_rain])
    rots = road.installed_rotations(wet.scene, wet.poses)[wet.refl[r.sample_rain]]
    _, _, a, _ = road.own_frame_angles(los, rots)
    node_db = tab.node_loss_db(th, ph, a)
    h = r.film_m[r.sample_rain]
    k = np.searchsorted(tab.thickness_m, h) - 1
    cols = np.arange(h.size)
    lo, hi = node_db[k, cols], node_db[k + 1, cols]
    # (the cubic between nodes is within 0.002 dB of the truth: 0.005 dB of slack)
    assert np.all(w_db >= np.minimum(lo, hi) - 5e-3)
    assert np.all(w_db <= np.maximum(lo, hi) + 5e-3)


def test_wet_table_against_direct_coated_solves():
    """The table's loss (cubic over h between 25 µm nodes) against direct solves off-node."""
    from geometry import build_mesh
    from geometry.coating import coat_all
    from geometry.materials import Layer
    from geometry.targets import Trihedral
    from rcs_solver.api import solve_method
    from rcs_solver.dataset import total_amplitude
    from validation.driveby import reflectors

    f = 76.5e9
    w = {"film_median": 60e-6, "film_sigma_ln": 0.5, "temperature_c": 20.0}
    m = reflectors.Manufactured((0.1, 0.1, 0.1), (0.0, 0.0, 0.0))
    th = np.radians(np.arange(50.0, 60.01, 0.56))  # the λ/4l step of l = 0.1 m
    ph = np.radians(np.arange(40.0, 50.01, 0.56))
    nodes = wx.table_thicknesses(w)
    assert nodes[0] == 0 and np.all(np.diff(nodes) <= wx.FILM_TABLE_STEP_M + 1e-15)
    tab = wx.WetTable(nodes, [reflectors.solve_wet_pattern(m, f, th, ph, h, 20.0, 10.0, "beams")
                              for h in nodes])
    tt, pp = np.radians([54.2, 52.3, 57.7]), np.radians([45.3, 42.2, 47.9])
    hh = np.array([37e-6, 112e-6, 263e-6])
    a = np.array([[1.0, 0.0], [0.0, 1.0], [math.cos(0.3), math.sin(0.3)]])
    got = tab.loss_db(hh, tt, pp, a)
    mesh = build_mesh(Trihedral(legs_m=m.legs_m, dihedral_errors_rad=m.dihedral_errors_rad))

    def co(coating, i):
        sol = solve_method(mesh, f, [tt[i]], [pp[i]], method="beams", coating=coating)
        s = total_amplitude(sol.s_order, sol.orders)[0, 0, 0]
        return abs(a[i] @ s @ a[i]) ** 2

    ref = [10 * np.log10(co(None, i) / co(coat_all(mesh.faces, (Layer("water", hh[i]),)), i))
           for i in range(3)]
    # 2 × 0.02 dB: the difference of two interpolated patterns, each to the drive's 0.02 dB
    assert np.allclose(got, ref, atol=0.04, rtol=0)
    assert ref[0] < ref[1] < ref[2]  # thicker films lose more (below the λ/4 resonance)
    e = tab.expected_factor(tt, pp, a, w)
    assert np.all((e > 0) & (e < 1))


def test_grouped_loss_is_the_sum_of_its_groups():
    from validation.estimators.loss_distributions import EmpiricalLoss
    from validation.estimators.measurement_model import TargetData, log_likelihood

    rng = np.random.default_rng(3)
    a, b = EmpiricalLoss(rng.beta(20, 1, 300)), EmpiricalLoss(0.7 * rng.beta(10, 1, 300))
    yb = rng.uniform(0.5, 1.0, 6)
    n = rng.uniform(50, 100, 6)
    labels = np.array([0, 1, 0, 1, 1, 0])
    q = np.array([0.8, 0.9, 1.0])
    both = log_likelihood(q, TargetData(yb, n, np.zeros(6)), health.GroupedLoss([a, b], labels),
                          1.0)
    sep = sum(log_likelihood(q, TargetData(yb[labels == g], n[labels == g], np.zeros(3)), loss,
                             1.0) for g, loss in enumerate((a, b)))
    assert np.allclose(both, sep, rtol=1e-12, atol=1e-9)


# --- the seed --------------------------------------------------------------------------------


def test_rain_deterministic_with_the_seed(quick_cfg):
    cfg, _ = quick_cfg
    rainy = cfg.with_overrides({("weather", "rain"): ((5.0, 15.0), (30.0, 40.0))})
    d1 = simulate.simulate_drive(rainy, 11, measure_interpolation=False)
    d2 = simulate.simulate_drive(rainy, 11, measure_interpolation=False)
    for v in d1.data_vars:
        assert np.array_equal(d1[v].values, d2[v].values, equal_nan=d1[v].dtype.kind == "f"), v
    assert d1["film_draws"].shape == (d1.sizes["reflector"], 2)
    assert d1.attrs["weather_seed"] == "SeedSequence([11, 2])"
    d3 = simulate.simulate_drive(rainy, 12, measure_interpolation=False)
    assert not np.array_equal(d1["film_draws"].values, d3["film_draws"].values)
    # the film draws are the seeded lognormal of [weather] (own stream), clipped at the table
    z = np.random.default_rng(np.random.SeedSequence([11, 2])).standard_normal(
        d1["film_draws"].shape)
    expect = np.minimum(60e-6 * np.exp(0.5 * z), wx.film_table_top_m(rainy["weather"]))
    assert np.allclose(d1["film_draws"].values, expect, rtol=1e-15, atol=0)


# --- the command: a rainy day ----------------------------------------------------------------


def test_driveby_runs_a_rainy_day(monkeypatch, capsys, tmp_path, quick_cfg):
    from reports.commands import driveby_cmd
    from validation.driveby.store import read_drive

    out = tmp_path / "drive.nc"
    run = isolated_cli(monkeypatch, capsys, driveby_cmd, "driveby")
    code, stdout, err = run("--config", quick_cfg[1], "--seed", 4, "--out", out, "--json",
                            "--quiet", "--rain", "10:25,35:60", "--film-median", "80um",
                            "--radome-loss-db", "4")
    assert code == 0, err
    rec = json.loads(stdout)
    assert rec["rain"] == "10:25,35:60" and rec["radome_loss_db"] == 4.0
    assert rec["film_median_um"] == pytest.approx(80.0)
    ds = read_drive(out)
    t = ds["time"].values
    in_rain = ((t >= 10) & (t < 25)) | ((t >= 35) & (t < 60))
    assert np.array_equal(ds["rain"].values.astype(bool), in_rain)
    assert rec["rain_frames"] == int(in_rain.sum())
    assert rec["rain_frame_ranges"] == wx.frame_runs(in_rain)
    wet = ds["film_thickness"].values > 0
    assert rec["rain_sightings"] == int(wet.sum())
    w_db = -10 * np.log10(ds["wet_loss"].values[wet])
    assert rec["wet_loss_db_true"]["mean"] == pytest.approx(float(w_db.mean()), rel=1e-12)
    assert np.allclose(ds["radome_transmission"].values[wet], 10 ** -0.4, rtol=1e-15)
    # rain read as radar loss: the plain Q̂ falls well below the weather-aware ones
    assert rec["Q_hat"] < 0.85 * rec["Q_hat_rain_dropped"]
    assert rec["Q_hat"] < 0.85 * rec["Q_hat_weather_corrected"]
    lo, hi = rec["Q_interval_weather_corrected"]
    assert lo < rec["Q_hat_weather_corrected"] < hi
    # the file read back gives the same weather-aware estimates
    assert health.estimate_drive(ds, "extended", weather="correct").Q_hat == pytest.approx(
        rec["Q_hat_weather_corrected"], rel=1e-9)
    assert health.estimate_drive(ds, "extended", weather="drop").Q_hat == pytest.approx(
        rec["Q_hat_rain_dropped"], rel=1e-9)
    # the text summary names the rain frames and the true losses
    code, stdout, err = run("--config", quick_cfg[1], "--seed", 4, "--out", tmp_path / "e.nc",
                            "--quiet", "--rain", "all")
    assert code == 0, err
    assert "frames in rain (frames 0-" in stdout and "true wet loss" in stdout

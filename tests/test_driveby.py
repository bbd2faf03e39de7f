"""Drive-by simulator (validation/driveby), `cornercal driveby`, `deploy`, `estimate --input
drive.nc`: closed forms, geometry, bad input, and one small end-to-end drive."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from geometry.errors import InputError
from tests.conftest import isolated_cli
from validation.driveby import config, propagation, reflectors, road

# a fast scenario: 1.5 km, one manufactured pattern on the road and two in the loss model's
# own population, on a 2° grid at 5 rays/λ
QUICK_TOML = """
[road]
length = "1.5 km"
[reflectors]
n_patterns = 1
pattern_step = "2 deg"
rays_per_wavelength = 5
[estimation]
calibration_samples = 300
calibration_patterns = 2
"""


@pytest.fixture(scope="module")
def quick_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("drive") / "quick.toml"
    p.write_text(QUICK_TOML)
    return p


# --- propagation: closed forms ------------------------------------------------------------


def test_fresnel_limits():
    eps = propagation.ASPHALT_PERMITTIVITY
    # grazing: both -> -1; normal incidence: H = (1 - n)/(1 + n), V = -(H) (sign convention)
    for pol in ("V", "H"):
        assert propagation.fresnel(1e-9, eps, pol) == pytest.approx(-1.0, abs=1e-6)
    n = np.sqrt(eps)
    assert propagation.fresnel(math.pi / 2, eps, "H") == pytest.approx((1 - n) / (1 + n))
    assert propagation.fresnel(math.pi / 2, eps, "V") == pytest.approx((n - 1) / (n + 1))
    # Brewster: |Γ_V| minimal near atan(1/sqrt(eps')) from the road
    psi = np.radians(np.linspace(1, 89, 8801))
    psi_b = psi[np.argmin(np.abs(propagation.fresnel(psi, eps, "V")))]
    assert math.degrees(psi_b) == pytest.approx(math.degrees(math.atan(1 / math.sqrt(3.18))),
                                                abs=0.2)


def test_two_ray_equals_one_plus_gamma_squared_and_free_space_limit():
    d = np.linspace(30, 200, 500)
    hr, ht, f = 0.5, 2.2, 77e9
    eps = propagation.ASPHALT_PERMITTIVITY
    k = 2 * np.pi * f / 299_792_458.0
    r_d, r_r, psi = propagation.path_geometry(d, hr, ht)
    g = propagation.fresnel(psi, eps, "H")
    ref = np.abs(1 + g * r_d / r_r * np.exp(-1j * k * (r_r - r_d))) ** 4
    assert np.allclose(propagation.two_ray_f4(d, hr, ht, f, eps, "H"), ref, rtol=1e-12)
    # a very rough road kills the coherent bounce: F⁴ -> 1
    assert np.allclose(propagation.two_ray_f4(d, hr, ht, f, eps, "H", rms_height_m=1.0), 1.0,
                       atol=1e-6)


def test_conductor_nulls_in_closed_form():
    hr, ht, f = 0.5, 2.2, 77e9
    nulls = propagation.null_ground_distances_m(hr, ht, f)
    f4 = propagation.two_ray_f4(nulls, hr, ht, f, complex(1e12, 0), "H")
    assert np.all(f4 < 1e-6)
    # far-field form D_n ~ 2 h_t h_r / (n λ) for the first (farthest) null
    assert nulls[0] == pytest.approx(2 * ht * hr / (299_792_458.0 / f), rel=1e-3)


def test_atmosphere_two_way():
    assert propagation.atmospheric_loss(1000.0, 0.4e-3) == pytest.approx(10 ** -0.08)


# --- geometry ---------------------------------------------------------------------------


def test_nominal_rotation_sends_boresight_to_the_aim_and_theta_down():
    b = np.array([-100.0, 20.0, -1.7])
    R = road.nominal_rotation(b)
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    los = (b / np.linalg.norm(b))[None, :]
    th, ph, a_v, a_h = road.own_frame_angles(los, R[None])
    assert th[0] == pytest.approx(road.BORESIGHT_THETA_RAD, abs=1e-12)
    assert ph[0] == pytest.approx(road.BORESIGHT_PHI_RAD, abs=1e-12)
    # the radar's V lies along ±θ̂ at boresight (θ tracks elevation), H along ±φ̂
    assert abs(a_v[0, 0]) == pytest.approx(1.0, abs=1e-12)
    assert abs(a_h[0, 1]) == pytest.approx(1.0, abs=1e-12)


def test_in_view_matches_a_brute_force_loop():
    cfg = config.load("appendix-a").with_overrides({("road", "length"): 800.0})
    from validation.radar.config import load as load_radar

    sc = road.build_scene(cfg, load_radar(cfg.radar_preset_path))
    frame, refl = road.in_view(sc)
    brute = []
    for i, x in enumerate(sc.car_x_m):
        for j, xr_ in enumerate(sc.reflector_x_m):
            dx, dy, dz = xr_ - x, sc.reflector_y_m - sc.lane_y_m, sc.h_target_m - sc.h_radar_m
            ok = dx > 0 and abs(math.atan2(dy, dx)) <= sc.azimuth_fov_rad \
                and abs(math.atan2(dz, math.hypot(dx, dy))) <= sc.elevation_fov_rad \
                and math.sqrt(dx * dx + dy * dy + dz * dz) <= sc.detection_range_m
            if ok:
                brute.append((i, j))
    assert list(zip(frame.tolist(), refl.tolist(), strict=True)) == brute


def test_iso2768_values():
    ang, lin = reflectors.iso2768_tolerances(0.1, "m")
    assert math.degrees(ang) == pytest.approx(20 / 60) and lin == pytest.approx(0.3e-3)
    ang_f, lin_f = reflectors.iso2768_tolerances(0.1, "f")
    assert ang_f == ang and lin_f == pytest.approx(0.15e-3)  # f and m: same angles
    assert math.degrees(reflectors.iso2768_tolerances(0.3, "m")[0]) == pytest.approx(10 / 60)
    # Table 3 by the shorter leg: ranges are "over ... up to" (upper bound inclusive)
    assert math.degrees(reflectors.iso2768_tolerances(0.12, "c")[0]) == pytest.approx(0.5)
    assert math.degrees(reflectors.iso2768_tolerances(0.121, "c")[0]) == pytest.approx(0.25)
    assert math.degrees(reflectors.iso2768_tolerances(0.5, "v")[0]) == pytest.approx(20 / 60)


def test_shared_angular_tolerance_is_stated():
    from validation.driveby.deploy import shared_angular_notes

    rows = []
    for tc in ("m", "f", "c"):
        a, lin = reflectors.iso2768_tolerances(0.1, tc)
        rows.append({"leg_m": 0.1, "tolerance_class": tc, "angular_tolerance_deg":
                     math.degrees(a), "linear_tolerance_mm": lin * 1e3})
    notes = shared_angular_notes(rows)
    assert len(notes) == 1 and "f and m" in notes[0] and "±20′" in notes[0]


def _stacked(n_frames=1300, n_refl=70, seed=0):
    """A synthetic stacked drive (frame-major runs of 0–4 reflectors in view)."""
    import xarray as xr

    rng = np.random.default_rng(seed)
    fi, ri = [], []
    for f in range(n_frames):
        first = min(n_refl - 4, f * n_refl // n_frames)
        n = int(rng.integers(0, 5))
        fi += [f] * n
        ri += list(range(first, first + n))
    fi, ri = np.array(fi), np.array(ri)
    ds = xr.Dataset({
        "time": ("frame", np.arange(n_frames) * 0.05, {"units": "s"}),
        "reflector_x": ("reflector", np.arange(n_refl) * 66.0, {"units": "m"}),
        "frame_index": ("sample", fi.astype(np.int32)),
        "reflector_index": ("sample", ri.astype(np.int32)),
        "range": ("sample", rng.uniform(10, 200, fi.size), {"units": "m"}),
        "detected": ("sample", rng.random(fi.size) < 0.7),
    }, coords={"frame": np.arange(n_frames), "reflector": np.arange(n_refl)})
    ds["sigma_measured"] = ("sample", np.where(ds["detected"].values, 1.0, np.nan),
                            {"units": "m2"})
    ds.attrs["title"] = "cornercal drive-by simulation"
    return ds


def test_drive_file_layout_round_trip(tmp_path):
    import xarray as xr

    from reports.atomic import written_by_cornercal
    from validation.driveby import store

    ds = _stacked()
    p = tmp_path / "d.nc"
    store.write_drive(ds, p)
    assert written_by_cornercal(p)
    with xr.open_dataset(p, engine="h5netcdf") as lazy:
        for v in ("range", "detected", "sigma_measured"):
            assert lazy[v].dims == ("frame", "reflector")
            assert lazy[v].encoding["zlib"] and lazy[v].encoding["chunksizes"] == (512, 32)
        assert lazy["time"].dims == ("frame",) and lazy["detected"].dtype == bool
        dense = lazy.load()
    f, r = ds["frame_index"].values, ds["reflector_index"].values
    assert np.array_equal(dense["range"].values[f, r], ds["range"].values)
    out = np.ones(dense["range"].shape, bool)
    out[f, r] = False
    assert np.isnan(dense["range"].values[out]).all() and not dense["detected"].values[out].any()
    back = store.read_drive(p)
    for v in ("frame_index", "reflector_index", "range", "detected", "sigma_measured"):
        assert np.array_equal(back[v].values, ds[v].values, equal_nan=True), v


# --- configuration: bad input -------------------------------------------------------------


@pytest.mark.parametrize("text,key", [
    ('[road]\nlenght = "5 km"\n', "[road].lenght"),
    ('[road]\nlength = 5\n', "[road].length"),
    ('[car]\nlane = 4\n', "[car].lane"),
    ('[reflectors]\nspacing = "20 km"\n', "[reflectors].spacing"),
    ('[wheels]\nn = 4\n', "[wheels]"),
    ('[reflectors]\nheight = "30 m"\n', "[reflectors].height"),
])
def test_bad_config_one_line_exit_2_nothing_written(monkeypatch, capsys, tmp_path, text, key):
    from reports.commands import driveby_cmd

    cfg = tmp_path / "road.toml"
    cfg.write_text(text)
    out = tmp_path / "drive.nc"
    run = isolated_cli(monkeypatch, capsys, driveby_cmd, "driveby")
    code, stdout, err = run("--config", cfg, "--seed", 1, "--out", out)
    assert code == 2, err
    assert key in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["road.toml"]


@pytest.mark.parametrize("args,key", [
    (["--lane", "5"], "--lane"),
    (["--spacing-m", "20000"], "--spacing-m"),
    (["--propagation", "three-ray"], "--propagation"),
    (["--km", "-1"], "--km"),
])
def test_bad_options_exit_2(monkeypatch, capsys, tmp_path, args, key):
    from reports.commands import driveby_cmd

    run = isolated_cli(monkeypatch, capsys, driveby_cmd, "driveby")
    code, _, err = run("--config", "appendix-a", "--seed", 1, "--out", tmp_path / "d.nc", *args)
    assert code == 2 and key in err and not list(tmp_path.iterdir())


def test_quantity_parser():
    from validation.driveby.quantities import parse_quantity

    assert parse_quantity("k", "130 km/h", "speed") == pytest.approx(130 / 3.6)
    assert parse_quantity("k", "0.5 deg", "angle") == pytest.approx(math.radians(0.5))
    with pytest.raises(InputError, match="needs a unit"):
        parse_quantity("k", 66.0, "length")
    with pytest.raises(InputError):
        parse_quantity("k", "66 furlong", "length")


# --- end to end -----------------------------------------------------------------------------


def test_driveby_then_estimate_same_record(monkeypatch, capsys, tmp_path, quick_file):
    import xarray as xr

    from reports.commands import driveby_cmd, estimate_cmd

    out = tmp_path / "drive.nc"
    run = isolated_cli(monkeypatch, capsys, driveby_cmd, "driveby")
    code, stdout, err = run("--config", quick_file, "--seed", 3, "--out", out, "--json",
                            "--q", "0.9")
    assert code == 0, err
    rec = json.loads(stdout)
    assert {"out", "frames", "reflectors", "detections", "Q_hat", "Q_interval"} <= set(rec)
    assert rec["reflectors"] == 22 and rec["detections"] > 0
    ds = xr.open_dataset(out, engine="h5netcdf").load()
    # the layout: frame x reflector, per-frame quantities on frame
    for v in ("range", "theta", "phi", "sigma_true", "F4", "SNR", "detected", "sigma_measured"):
        assert ds[v].dims == ("frame", "reflector") and ("units" in ds[v].attrs
                                                          or v == "detected")
    assert ds["time"].dims == ds["car_x"].dims == ("frame",)
    assert ds.attrs["seed"] == "3" and ds.attrs["title"].startswith("cornercal")
    # missed detections are missing samples, not zeros; not in view: NaN / false
    in_view = np.isfinite(ds["range"].values)
    miss = in_view & ~ds["detected"].values
    assert miss.any() and np.isnan(ds["sigma_measured"].values[miss]).all()
    assert not ds["detected"].values[~in_view].any()
    assert in_view.sum() == ds["reflectors_in_view"].sum()
    # the loss model's population is not the road's
    assert not np.allclose(ds["calibration_pattern_dihedral_errors"].values[0],
                           ds["pattern_dihedral_errors"].values[0])
    # the extended estimate is unbiased within its interval here; the thesis model is not
    lo, hi = rec["Q_interval"]
    assert lo < rec["Q_hat"] < hi
    assert abs(rec["Q_hat_thesis_model"] - 0.9) > 0.5
    # Q_interval adds the loss model's uncertainty (2 calibration units) to the noise's
    n_lo, n_hi = rec["Q_interval_noise"]
    assert lo <= n_lo < rec["Q_hat"] < n_hi <= hi and rec["loss_mean_rel_se"] > 0
    # the density the preset's "auto" gave (leg 0.1 m would be 10; the file sets 5) is recorded
    assert rec["rays_per_wavelength"] == 5 and rec["rays_per_wavelength_rule"] == "configured"
    assert ds["loss_samples_extended_member"].dims == ("calibration_extended",)
    assert set(np.unique(ds["loss_samples_extended_member"].values)) <= {0, 1}
    run2 = isolated_cli(monkeypatch, capsys, estimate_cmd, "estimate")
    code, stdout, err = run2("--input", out, "--json")
    assert code == 0, err
    est = json.loads(stdout)
    assert set(est) == {"method", "Q_hat", "interval", "n", "interval_noise", "loss_mean_rel_se"}
    assert est["Q_hat"] == pytest.approx(rec["Q_hat"]) and est["interval"] == rec["Q_interval"]
    assert est["interval_noise"] == rec["Q_interval_noise"]
    code, _, err = run2("--input", out, "--json", "--noise-std", "0.1")
    assert code == 2 and "--noise-std" in err


def test_deploy_table(monkeypatch, capsys, tmp_path, quick_file):
    from reports.atomic import CSV_MARK_COLUMN
    from reports.commands import deploy_cmd

    out = tmp_path / "designs.csv"
    run = isolated_cli(monkeypatch, capsys, deploy_cmd, "deploy")
    code, stdout, err = run("--config", quick_file, "--q-alarm", "0.8",
                            "--false-alarms-per-1e6-km", "1", "--leg", "0.1",
                            "--spacing-m", "100,300", "--tolerance-class", "m", "--cars", "20",
                            "--max-km", "1.5", "--json", "--out", out, "--no-progress")
    assert code == 0, err
    rows = json.loads(stdout)["designs"]
    assert [r["spacing_m"] for r in rows] == [100.0, 300.0]
    for r in rows:
        assert {"leg_m", "spacing_m", "tolerance_class", "reflectors_per_km",
                "detection_km_mean", "detection_km_p95", "false_alarms_per_1e6_km",
                "q_se_after_1km"} <= set(r)
        # Lorden: h = log(1/r) with r the false alarms per target, so the bound is the request
        assert r["false_alarms_per_1e6_km_bound"] == pytest.approx(1.0, rel=1e-12)
        assert r["false_alarm_target_met"] == (r["false_alarms_per_1e6_km"] <= 1.0)
        assert r["calibration_patterns"] == 2 and r["road_patterns"] == 1
        assert r["rays_per_wavelength"] == 5.0  # the file's; the preset's auto gives 10 at 0.1 m
        assert r["q_se_after_1km"] ** 2 == pytest.approx(
            r["q_bias_after_1km"] ** 2 + r["q_sd_over_cars_after_1km"] ** 2 * (1 - 1 / 20),
            rel=1e-9)
    assert json.loads(stdout)["notes"] == []  # one class: nothing shared
    assert out.read_text().splitlines()[0].endswith(CSV_MARK_COLUMN)
    code, _, err = run("--config", quick_file, "--tolerance-class", "x")
    assert code == 2 and "--tolerance-class" in err

"""The fleet simulator and its store (issue 20 items 3 and 5; validation/fleet/).

Small fleets (tens of cars, a dozen reflectors, a week) so that the file runs in well under a
minute on 2 vCPUs; the pass templates (the drive-by physics) are built once per seed.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import xarray as xr

from geometry.errors import InputError
from validation.fleet import faults as fl
from validation.fleet import simulate, weather
from validation.fleet import store as fs

SMALL = dict(n_cars=30, n_reflectors=12, n_days=6)
FAULTS = ["car:3:-3@2", "reflector:5:-4@1", "reflector:8:lost@4", "car:4:-2@1~3"]


def _run(path, seed=3, faults=FAULTS, rain_days=2, **kw):
    args = {**SMALL, **kw}
    return simulate.simulate_fleet(path, args["n_cars"], args["n_reflectors"], args["n_days"],
                                   seed, faults, rain_days)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("fleet") / "f.zarr"
    summary = _run(path)
    return path, summary, fs.open_fleet(path).load()


def _data(ds: xr.Dataset) -> dict:
    return {k: ds[k].values for k in ds.data_vars}


def assert_same_store(a: xr.Dataset, b: xr.Dataset) -> None:
    assert set(a.data_vars) == set(b.data_vars)
    for k in a.data_vars:
        np.testing.assert_array_equal(a[k].values, b[k].values, err_msg=k)
    for k in ("format", "seed", "faults", "rain_days", "rain_hours", "templates",
              "passes_per_day", "fingerprint"):
        assert a.attrs[k] == b.attrs[k], k


# -- the physics pieces ------------------------------------------------------------------------

def test_water_film_reproduces_issue_24_table():
    """Issue 24's transmission-line figures: 100 µm: 0.44 dB at normal incidence, 0.31 / 0.69
    dB TE / TM at 45°; 200 µm: 3.5 dB, 2.4 / 4.6 dB (printed to 2 figures: tolerance 0.01,
    0.05 dB)."""
    n, q = 0.0, math.pi / 4
    assert weather.bounce_loss_db(100e-6, n, pol="TE") == pytest.approx(0.44, abs=0.01)
    assert weather.bounce_loss_db(100e-6, q, pol="TE") == pytest.approx(0.31, abs=0.01)
    assert weather.bounce_loss_db(100e-6, q, pol="TM") == pytest.approx(0.69, abs=0.01)
    assert weather.bounce_loss_db(200e-6, n, pol="TE") == pytest.approx(3.5, abs=0.05)
    assert weather.bounce_loss_db(200e-6, q, pol="TE") == pytest.approx(2.4, abs=0.05)
    assert weather.bounce_loss_db(200e-6, q, pol="TM") == pytest.approx(4.6, abs=0.05)
    film = weather.FilmLoss()
    own = 3 * weather.bounce_loss_db(np.array([50e-6, 100e-6]), weather.TRIHEDRAL_BOUNCE_RAD)
    np.testing.assert_allclose(film([50.0, 100.0]), own, atol=0.01)  # either source agrees
    assert film(0.0) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("text,mode,db,day,ramp", [
    ("car:7:-3", "step", -3.0, 0, 0), ("car:7:-3@4", "step", -3.0, 4, 0),
    ("car:0:-2.5@1~5", "drift", -2.5, 1, 5), ("reflector:12:-4", "step", -4.0, 0, 0),
    ("reflector:2:lost@3", "lost", fl.LOST_DB, 3, 0), ("reflector:2:tilt=5@1", "tilt", 0.0, 1, 0),
])
def test_fault_grammar(text, mode, db, day, ramp):
    f = fl.parse_fault(text, 10, 20, 10)
    assert (f.mode, f.db, f.day, f.ramp_days) == (mode, db, day, ramp)


@pytest.mark.parametrize("text", ["car:10:-3", "reflector:20:-3", "car:1:-3@10", "car:x:-3",
                                  "bus:1:-3", "car:1:lost", "car:1:-3@2~0", "reflector:1:tilt=0",
                                  "car:1:-100", "car:1"])
def test_fault_grammar_refusals(text):
    with pytest.raises(InputError) as exc:
        fl.parse_fault(text, 10, 20, 10)
    assert exc.value.parameter == "--fault"


def test_drift_ramps_linearly_to_its_full_value():
    f = fl.Faults.parse(["car:1:-2@3~4"], 3, 2, 10)
    got = [f.car_db(d)[1] for d in range(9)]
    assert got == pytest.approx([0, 0, 0, -0.5, -1.0, -1.5, -2.0, -2.0, -2.0])


@pytest.mark.parametrize("n_cars,n_refl", [(1, 5), (2, 50), (5, 40), (30, 12), (200, 50),
                                           (400, 1000)])
def test_routes_connect_every_car_and_reflector(n_cars, n_refl):
    from validation.compute import seeds

    start, stop, _ = simulate.routes(seeds.stream(1, 7), n_cars, n_refl)
    assert np.all((0 <= start) & (start < stop) & (stop <= n_refl))
    assert simulate.connected(start, stop, n_refl)


# -- the store ---------------------------------------------------------------------------------

def test_store_layout(small):
    path, summary, ds = small
    P, D = summary["passes_per_day"], SMALL["n_days"]
    dtypes = {"day": np.int16, "time_h": np.float32, "car": np.int32, "reflector": np.int32,
              "weather_bin": np.int32, "y_db": np.float32, "model_db": np.float32,
              "sd_db": np.float32}
    for name, dt in dtypes.items():
        assert ds[name].dims == ("pass",) and ds[name].dtype == dt, name
    assert ds.sizes["pass"] == P * D == summary["passes"]
    assert ds["true_q_db"].dims == ("days", "cars") and ds["true_q_db"].shape == (D, 30)
    assert ds["true_r_db"].dims == ("days", "reflectors") and ds["true_r_db"].shape == (D, 12)
    assert ds["true_w_db"].dims == ("weather_bins",) and ds["true_w_db"].shape == (24 * D,)
    lazy = fs.open_fleet(path)
    assert lazy["y_db"].chunks == ((P,) * D,)  # one chunk per day
    day = ds["day"].values
    assert np.all(np.diff(day) >= 0) and np.all(day.reshape(D, P) == np.arange(D)[:, None])
    t = ds["time_h"].values
    assert np.all((t >= 0) & (t < 24))
    np.testing.assert_array_equal(ds["weather_bin"].values, day * 24 + np.floor(t).astype(int))
    a = ds.attrs
    assert a["format"] == "cornercal-fleet/1" and a["seed"] == 3 and a["q_nominal"] == 1.0
    assert (a["n_cars"], a["n_reflectors"], a["n_days"]) == (30, 12, D)
    assert a["passes_per_day"] == P and a["complete"] == 1
    assert [f["text"] for f in json.loads(a["faults"])] == FAULTS
    assert json.loads(a["rain_days"]) == summary["rain_days"] and len(summary["rain_days"]) == 2
    assert a["package_version"] and a["git_commit"]
    # every car drives its stretch exactly once a day (the default passes per day)
    lens = (ds["route_stop"] - ds["route_start"]).values
    assert P == lens.sum()
    for d in range(D):
        sel = day == d
        np.testing.assert_array_equal(np.bincount(ds["car"].values[sel], minlength=30), lens)
    assert np.all((ds["reflector"].values >= ds["route_start"].values[ds["car"].values])
                  & (ds["reflector"].values < ds["route_stop"].values[ds["car"].values]))


def test_open_fleet_refuses_other_stores(tmp_path, small):
    other = tmp_path / "other.zarr"
    xr.Dataset({"x": ("a", np.zeros(3))}).to_zarr(other, zarr_format=2, consolidated=False)
    for bad in (other, tmp_path / "missing.zarr", tmp_path):
        with pytest.raises(InputError) as exc:
            fs.open_fleet(bad)
        assert exc.value.parameter == "--input"


def test_same_seed_same_store_other_seed_differs(tmp_path, small):
    _, _, ds = small
    _run(tmp_path / "again.zarr")
    assert_same_store(ds, fs.open_fleet(tmp_path / "again.zarr").load())
    _run(tmp_path / "seed4.zarr", seed=4)
    other = fs.open_fleet(tmp_path / "seed4.zarr").load()
    assert not np.array_equal(ds["y_db"].values, other["y_db"].values, equal_nan=True)


def test_faults_are_the_truth_and_show_in_the_passes(small):
    _, _, ds = small
    q, r = ds["true_q_db"].values, ds["true_r_db"].values
    base = ds["reflector_base_db"].values
    np.testing.assert_allclose(q[:2, 3], 0.0)
    np.testing.assert_allclose(q[2:, 3], -3.0)
    np.testing.assert_allclose(q[:, 4], [0, -2 / 3, -4 / 3, -2, -2, -2], atol=1e-6)
    np.testing.assert_allclose(r[0, 5], base[5], atol=1e-6)
    np.testing.assert_allclose(r[1:, 5], base[5] - 4.0, atol=1e-5)
    np.testing.assert_allclose(r[4:, 8], base[8] + fl.LOST_DB, atol=1e-5)
    healthy = [c for c in range(30) if c not in (3, 4)]
    np.testing.assert_allclose(q[:, healthy], 0.0)
    # the car at -3 dB: its passes' mean residual y - model (less the reflectors' and the
    # weather's truth) is -3 dB within the noise standard error (4 SE) plus 0.02 dB, the
    # spread of a reflector's loss between lanes that its lane-mean truth does not carry
    d, c, j, b = (ds[k].values.astype(int) for k in ("day", "car", "reflector", "weather_bin"))
    y, m, sd = ds["y_db"].values, ds["model_db"].values, ds["sd_db"].values
    w = ds["true_w_db"].values
    sel = (c == 3) & (d >= 2) & (w[b] == 0) & np.isfinite(y)
    res = y[sel] - m[sel] - r[d[sel], j[sel]]
    se = np.sqrt(np.mean((sd[sel] * 10 ** (1.5 / 10)) ** 2) / sel.sum())  # noise at Q = 0.5
    assert abs(res.mean() + 3.0) < 4 * se + 0.02, (res.mean(), se)
    # the lost reflector is never detected
    assert np.isnan(y[(j == 8) & (d >= 4)]).all() and np.isfinite(y[(j == 8) & (d < 4)]).all()
    # on dry days every pass's residual matches the truth to its noise
    dry = (w[b] == 0) & np.isfinite(y)
    e = y[dry] - m[dry] - q[d[dry], c[dry]] - r[d[dry], j[dry]]
    assert abs(e.mean()) < 0.01 and e.std() < 1.5 * np.median(sd)


def test_rain_hours_lower_every_reflector(small):
    _, summary, ds = small
    d, c, j, b = (ds[k].values.astype(int) for k in ("day", "car", "reflector", "weather_bin"))
    hours = {int(k): v for k, v in json.loads(ds.attrs["rain_hours"]).items()}
    rain_bins = np.array([24 * day + h for day, hs in hours.items() for h in hs])
    w = ds["true_w_db"].values
    assert np.all(w[rain_bins] < -0.5)
    assert np.all(np.delete(w, rain_bins) == 0.0)
    film = ds["true_film_db"].values
    assert np.all(film[rain_bins] < 0) and np.all(np.delete(film, rain_bins, axis=0) == 0)
    y, m = ds["y_db"].values, ds["model_db"].values
    res = y - m - ds["true_q_db"].values[d, c] - ds["true_r_db"].values[d, j]
    wet = np.isin(b, rain_bins) & np.isfinite(res)
    dry = ~np.isin(b, rain_bins) & np.isfinite(res)
    seen = 0
    for refl in range(12):
        if (wet & (j == refl)).sum() >= 3:
            assert res[wet & (j == refl)].mean() < res[dry & (j == refl)].mean() - 0.3, refl
            seen += 1
    assert seen >= 6


def test_resume_after_interruption_gives_the_identical_store(tmp_path, small):
    _, _, whole = small
    setup = simulate.plan(**SMALL, seed=3, faults=FAULTS, rain_days=2)
    out = tmp_path / "cut.zarr"
    written = []

    def stop_after_two(n):
        written.append(n)
        if len(written) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        simulate.run_fleet(setup, out, on_day=stop_after_two)
    assert simulate.pending_days(out) == [2, 3, 4, 5]
    again = simulate.plan(**SMALL, seed=3, faults=FAULTS, rain_days=2)
    summary = simulate.run_fleet(again, out)
    assert summary["days_run"] == 4 and summary["complete"]
    assert_same_store(whole, fs.open_fleet(out).load())
    assert simulate.run_fleet(again, out)["days_run"] == 0  # complete: nothing to do


def test_another_simulation_is_refused_on_an_existing_store(small):
    path, _, _ = small
    setup = simulate.plan(**SMALL, seed=3, faults=["car:1:-3"], rain_days=2)
    with pytest.raises(InputError) as exc:
        simulate.run_fleet(setup, path)
    assert exc.value.parameter == "--out" and "faults" in str(exc.value)


def test_misalignment_takes_the_pattern_at_the_new_pose(tmp_path):
    """tilt=8: the pass losses come from the solved pattern at the tilted pose (a 0.1 m
    trihedral's broad pattern: a fraction of a dB, different per lane), from its day on."""
    out = tmp_path / "tilt.zarr"
    simulate.simulate_fleet(out, 20, 6, 3, 3, ["reflector:2:tilt=8@1"], 0)
    ds = fs.open_fleet(out).load()
    r = ds["true_r_db"].values
    loss = r[1, 2] - r[0, 2]
    assert -3.0 < loss < -0.05
    assert r[2, 2] == r[1, 2]
    np.testing.assert_allclose(r[:, [0, 1, 3, 4, 5]], r[[0], :][:, [0, 1, 3, 4, 5]].repeat(3, 0))


def test_in_process_and_two_workers_give_identical_stores(tmp_path, small):
    """Light: the small fleet on a LocalCluster of 2 workers, against the in-process store."""
    pytest.importorskip("distributed")
    from validation.compute import engine_session

    _, _, whole = small
    setup = simulate.plan(**SMALL, seed=3, faults=FAULTS, rain_days=2)
    simulate.add_physics(setup)  # in this process, as the command does
    with engine_session(workers=2) as eng:
        simulate.run_fleet(setup, tmp_path / "dask.zarr", engine=eng)
    got = fs.open_fleet(tmp_path / "dask.zarr").load()
    assert_same_store(whole, got)
    assert "LocalCluster" in got.attrs["engine"]

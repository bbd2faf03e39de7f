"""``cornercal fleet simulate`` / ``fleet estimate`` (issue 20 item 4): options, refusals
(exit 2, one line on stderr, nothing written), the summary, and the issue's done-when run."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import xarray as xr

from reports.commands import fleet_cmd
from tests.conftest import isolated_cli

BASE = ["--cars", "20", "--reflectors", "6", "--days", "3", "--seed", "1"]


@pytest.fixture
def fleet(monkeypatch, capsys):
    return isolated_cli(monkeypatch, capsys, fleet_cmd, "fleet")


def _listing(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


@pytest.mark.parametrize("extra,needle", [
    (["--fault", "car:20:-3"], "--fault"),  # car ID out of range
    (["--fault", "reflector:6:-3"], "--fault"),  # reflector ID out of range
    (["--fault", "car:1:-3@3"], "--fault"),  # day out of range
    (["--fault", "car:1:minus3"], "--fault"),  # unparsable
    (["--fault", "reflector:1:tilt=40"], "--fault"),
    (["--rain-days", "4"], "--rain-days"),  # more rain days than days
    (["--rain-days", "-1"], "--rain-days"),
    (["--passes-per-day", "0"], "--passes-per-day"),
    (["--workers", "0"], "--workers"),
])
def test_bad_options_exit_2_one_line_nothing_written(fleet, tmp_path, extra, needle):
    code, out, err = fleet("simulate", *BASE, *extra, "--out", tmp_path / "f.zarr", "--quiet")
    assert code == 2, err
    assert out == "" and err.startswith("error:") and err.strip().count("\n") == 0, err
    assert needle in err
    assert _listing(tmp_path) == []


@pytest.mark.parametrize("option,value", [("--cars", "0"), ("--reflectors", "-2"),
                                          ("--days", "0"), ("--seed", "-1")])
def test_non_positive_counts_are_refused(fleet, tmp_path, option, value):
    args = list(BASE)
    args[args.index(option) + 1] = value
    code, _, err = fleet("simulate", *args, "--out", tmp_path / "f.zarr", "--quiet")
    assert code == 2 and option in err and err.strip().count("\n") == 0, err
    assert _listing(tmp_path) == []


def test_an_out_we_did_not_write_is_refused_and_left_alone(fleet, tmp_path):
    user = tmp_path / "mine.zarr"
    user.mkdir()
    (user / "notes.txt").write_text("keep me")
    other = tmp_path / "other.zarr"
    xr.Dataset({"x": ("a", np.zeros(3))}).to_zarr(other, zarr_format=2, consolidated=False)
    plain = tmp_path / "file.zarr"
    plain.write_text("a file")
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")}
    for out in (user, other, plain, tmp_path / "f.nc", tmp_path / "nofolder" / "f.zarr"):
        code, _, err = fleet("simulate", *BASE, "--out", out, "--quiet")
        assert code == 2 and "--out" in err and err.strip().count("\n") == 0, (out, err)
    assert {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")} == before
    assert (user / "notes.txt").read_text() == "keep me"


def test_json_summary_rerun_and_another_simulation(fleet, tmp_path):
    out = tmp_path / "f.zarr"
    code, text, err = fleet("simulate", *BASE, "--fault", "car:2:-3@1", "--rain-days", "1",
                            "--out", out, "--json", "--quiet")
    assert code == 0, err
    assert err == ""
    s = json.loads(text)
    assert s["out"] == str(out) and s["days"] == 3 and s["seed"] == 1 and s["days_run"] == 3
    assert s["passes"] == 3 * s["passes_per_day"] and s["faults"] == ["car:2:-3@1"]
    assert len(s["rain_days"]) == 1 and s["seconds"] > 0
    # the same simulation again: complete, nothing to do
    code, text, _ = fleet("simulate", *BASE, "--fault", "car:2:-3@1", "--rain-days", "1",
                          "--out", out, "--json", "--quiet")
    assert code == 0 and json.loads(text)["days_run"] == 0
    # another simulation into the same store: refused, the store untouched
    code, _, err = fleet("simulate", *BASE, "--out", out, "--quiet")
    assert code == 2 and "another fleet simulation" in err
    # the progress bar over days and the estimate line, on stderr only
    code, text, err = fleet("simulate", *BASE, "--passes-per-day", "50", "--out",
                            tmp_path / "g.zarr")
    assert code == 0 and "fleet simulate" in err and "3/3" in err
    assert "50 a day" in text


def test_estimate_refuses_what_is_not_a_fleet_store(fleet, tmp_path):
    other = tmp_path / "other.zarr"
    xr.Dataset({"x": ("a", np.zeros(3))}).to_zarr(other, zarr_format=2, consolidated=False)
    for bad in (other, tmp_path / "missing.zarr"):
        code, _, err = fleet("estimate", "--input", bad, "--json", "--quiet")
        assert code == 2 and "--input" in err and err.strip().count("\n") == 0, err
    code, _, err = fleet("estimate", "--input", other, "--q-alarm", "1.5")
    assert code == 2 and "--q-alarm" in err


def test_done_when_200_cars_50_reflectors_30_days(fleet, tmp_path):
    """The issue's done-when command: simulate (timed), then estimate when the estimator is
    there: exactly car 7 and reflector 12 raised, car 7's q̂ within 0.05 of 0.501."""
    out = tmp_path / "f.zarr"
    t0 = time.perf_counter()
    code, text, err = fleet("simulate", "--cars", "200", "--reflectors", "50", "--days", "30",
                            "--seed", "3", "--fault", "car:7:-3", "--fault", "reflector:12:-4",
                            "--rain-days", "5", "--out", out, "--json", "--quiet")
    seconds = time.perf_counter() - t0
    assert code == 0, err
    s = json.loads(text)
    assert s["days"] == 30 and s["cars"] == 200 and s["reflectors"] == 50 and s["complete"]
    assert seconds < 120, seconds  # a hang guard (about 10 s on 2 vCPUs)
    pytest.importorskip("validation.fleet.estimator",
                        reason="the joint estimator (validation/fleet/estimator.py) is not "
                        "there yet")
    code, text, err = fleet("estimate", "--input", out, "--json", "--quiet")
    assert code == 0, err
    r = json.loads(text)
    assert r["car_alarms"] == [7] and r["reflector_alarms"] == [12]
    car7 = next(c for c in r["cars"] if c["id"] == 7)
    assert abs(car7["q_hat"] - 0.501) < 0.05
    assert "car alarms: [7]" in fleet_cmd._table(r, 1.0)  # the human table of the same dict

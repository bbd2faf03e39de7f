"""The fleet suite (validation/suites/fleet_suite.py, issue 20 item 6): its quick profile holds,
its in-memory fleets are the simulator's store, and its statistics are the stated ones.

The quick profile runs once for the module (~20 s: the pass templates, ~5 s, are built once and
shared with the layout test); the full profile is the report's (about 3 minutes).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from validation.suites import fleet_suite as fs


@pytest.fixture(scope="module")
def quick():
    from validation.checks import _SUITES, run_one

    return run_one(_SUITES["fleet"], "quick")


def test_fleet_suite_is_registered_in_both_profiles():
    from validation.suites.registry import suites

    assert "fleet" in [s.name for s in suites("quick")]
    assert "fleet" in [s.name for s in suites("full")]


def test_quick_profile_checks_hold_and_give_the_section_its_datasets(quick):
    assert quick.error == "", quick.error
    failed = [c.name for c in quick.checks if c.passed is False]
    assert failed == []
    assert {c.kind for c in quick.checks} <= {"check", "consistency"}
    assert all(c.source and c.note for c in quick.checks)
    assert set(quick.datasets) == {"reflectors", "cars", "alarms", "delay", "attribution",
                                   "false_alarms"}
    # the seed-3 fleet is the done-when store: car 7's Q̂ is the command's 0.5018
    cars = quick.datasets["cars"]
    assert float(cars["q_hat"].values[7]) == pytest.approx(0.5018, abs=5e-4)
    assert quick.datasets["reflectors"].attrs["alarms"] == "[12]"


def test_fleet_dataset_is_the_simulators_day_by_day():
    """The suite's in-memory fleet holds, day by day, what simulate_day writes to the store
    (same variables and values) when the templates are the same (seed 3, 50 reflectors)."""
    from validation.fleet import simulate
    from validation.fleet import store as store

    ds = fs.fleet_dataset(30, 50, 2, fs.PHYSICS_SEED, ["car:3:-2"], 1)
    assert set(store.PASS_VARS) | set(store.TRUTH_VARS) <= set(ds.data_vars)
    setup = simulate.plan(30, 50, 2, fs.PHYSICS_SEED, ["car:3:-2"], 1)
    for name in fs.PHYSICS_FIELDS:
        setattr(setup, name, getattr(fs.physics(), name))
    setup.loss, setup.base_db = fs.physics().loss, fs.physics().base_db
    day1 = simulate.simulate_day(setup, 1)["values"]
    sel = ds["day"].values == 1
    for name in ("car", "reflector", "weather_bin", "y_db", "model_db", "sd_db"):
        np.testing.assert_array_equal(ds[name].values[sel], day1[name], err_msg=name)
    np.testing.assert_array_equal(ds["true_q_db"].values[1], day1["true_q_db"])


def test_binomial_tolerances_are_the_stated_quantiles():
    assert fs.binom_max(40, 0.2) == 14  # P(K ≤ 14) ≥ 0.99 > P(K ≤ 13) for Binomial(40, 0.2)
    assert stats.binom.cdf(14, 40, 0.2) >= 0.99 > stats.binom.cdf(13, 40, 0.2)
    assert fs.binom_max(25, 0.01) == 2
    lo, hi = fs.clopper_pearson(0, 40)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / 40), rel=1e-9)
    # "no failure in 25 seeds": the one-sided 95 % lower bound of the docs
    assert 0.05 ** (1 / 25) == pytest.approx(0.8871, abs=1e-4)


def test_cusum_theory_delay():
    """Wald/Lorden: h / E λ days, at least one; no detection without a positive drift; the
    drift of a car's step δ at a = q_a, b = 0 is a(2δ − a)/(2V)."""
    assert fs.theory_delay(100.0, 13.0) == 1.0
    assert fs.theory_delay(2.0, 13.0) == pytest.approx(6.5)
    assert math.isinf(fs.theory_delay(-1.0, 13.0))
    a, d, V = -0.97, -0.5, 1e-3
    assert a * (2 * d - a) / (2 * V) == pytest.approx(0.97 * 0.03 / 2e-3)

"""The chapter-3 suite's builders on a tiny campaign (the full suite runs only in the full profile).

64 realizations at l = 0.05 m: the dual-order runner equals ``run_campaign``, the overlay
datasets are normalized line datasets the report can draw, the table has its columns, one
physical fact (the triple-bounce L_pro follows (l/l₀)⁴ of the drawn legs) holds, the (3.80)
product is reported as findings (not as a check of the random draws), and the explanations
carry this run's figures rather than fixed ones.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from validation.suites import chapter3_suite as ch3
from validation.suites.registry import suites

DEG = math.pi / 180


@pytest.fixture(scope="module")
def tiny():
    plan = [
        ch3.Campaign("ori", ch3._cfg(64, 1, 0.05, **ch3._ori(sigma_dihedral_rad=1.0 * DEG,
                                                             dihedral_mode="common")),
                     ("L_elev", "L_azi", "L_veh_pos", "L_ori", "L_non_orth", "L_total")),
        ch3.Campaign("pro", ch3._cfg(64, 2, 0.05, sigma_leg_m=1e-3), ("L_pro",)),
    ]
    return ch3.build(plan, cross_check=False)


def test_registered_for_the_full_profile_only():
    assert "chapter3" in [s.name for s in suites("full")]
    assert "chapter3" not in [s.name for s in suites("quick")]


def test_solve_campaign_equals_run_campaign_for_both_orders():
    (check,) = ch3.runner_check(n=16, leg=0.05)
    assert check.passed, check


def test_table_columns_and_rows(tiny):
    table = tiny.datasets["chapter3_table"]
    assert table.attrs["figure_kind"] == "table"
    assert tuple(table.data_vars) == ch3.TABLE_COLUMNS
    quantities = [str(q) for q in table["quantity"].values]
    # 7 factors, one (3.80) product row
    assert len(quantities) == 8
    assert any(q.startswith("L_total via (3.80)") for q in quantities)
    assert all(str(e) for e in table["explanation"].values)
    assert table.attrs["seeds"] == [1, 2]


def test_overlays_are_normalized_line_datasets(tiny):
    overlays = {k: v for k, v in tiny.datasets.items() if k != "chapter3_table"}
    assert len(overlays) == 7
    for name, ds in overlays.items():
        assert ds.attrs["figure_kind"] == "line" and ds.attrs["figure_x"] == "L", name
        assert ds["thesis"].attrs["role"] == "reference", name
        width = np.diff(ds.attrs["bin_edges"])
        for var in ds.data_vars:
            mass = float((ds[var].values * width).sum())
            assert mass == pytest.approx(1.0, abs=1e-3), (name, var, mass)
        for key in ("seed", "cfg_leg_m", "cfg_rays_per_wavelength", "fingerprint", "fit_all"):
            assert key in ds.attrs, (name, key)


def test_triple_bounce_leg_loss_follows_the_fourth_power(tiny):
    pro = [c for c in tiny.checks if c.name.startswith("L_pro")]
    assert len(pro) == 2 and all(c.passed for c in pro), pro


def test_product_of_factors_is_a_finding_not_a_check(tiny):
    """(3.80) vs the solved L_total has no independent expectation: two findings (α, β)."""
    found = [c for c in tiny.checks if "L_total beta" in c.name]
    assert len(found) == 2
    assert all(c.kind == "finding" and c.passed is None and c.tolerance is None for c in found)
    assert not any("E[L_ori" in c.name for c in tiny.checks)  # the old RNG-independence check
    assert not any(c.failed for c in tiny.checks if c.kind == "finding")


def test_explanations_carry_this_runs_figures(tiny):
    table = tiny.datasets["chapter3_table"]
    text = {str(q).split(",")[0]: str(e) for q, e in zip(table["quantity"].values,
                                                          table["explanation"].values,
                                                          strict=True)}
    assert "−15…−17" not in text["L_non_orth"]
    assert "beyond q = " in text["L_non_orth"]
    cfg = ch3._cfg(1, 1, 0.05, **ch3._ori())
    assert f"{cfg.phi_vehicle_min_rad / DEG:.3f}°" in text["L_veh_pos"]


def test_printed_pro_pdf_integrates_to_two():
    """(3.57) as printed carries twice the prefactor of the pdf of (l/l₀)⁴: mass 2 exactly."""
    attrs = {"cfg_sigma_leg_m": 2e-3, "cfg_leg_m": 0.1}
    assert ch3._pro_thesis_mass(attrs) == pytest.approx(2.0, abs=1e-6)


def test_overlay_figure_draws(tiny, tmp_path):
    from reports.report import figures

    ds = next(v for k, v in tiny.datasets.items() if k.startswith("chapter3_L_non_orth"))
    assert figures.kind_of(ds) == "line"
    fig = figures.plot_line(ds, [])
    fig.savefig(tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 0


@pytest.mark.slow
def test_full_suite_passes(full_report):
    """The chapter-3 suite of the full profile: read from the full gate's report of this session
    (tests/conftest.py), not a second run of the suite."""
    records = [r for r in full_report.records if r.get("suite") == "chapter3"]
    assert records, "the full report holds no chapter3 record"
    failed = [r for r in records if r["kind"] == "check" and r["passed"] is not True]
    assert not failed, failed

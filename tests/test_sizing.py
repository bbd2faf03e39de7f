"""Sizing of the highway calibration trihedral: eqs. 2.10-2.23, appendix A, Table 2.4, CLI.

Every test states the physical fact it checks, its tolerance and why that tolerance.
"""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import typer
from scipy.constants import c, k
from typer.testing import CliRunner

from geometry.errors import InputError
from reports.commands import size_cmd
from reports.sizing import table24
from reports.sizing.highway import configuration
from reports.sizing.size import compute_size
from validation.radar import radar_equation as re
from validation.radar import reflector_size as rs
from validation.radar.config import PRESETS, load

ROOT = Path(__file__).resolve().parents[1]
F77 = 77e9
LRR = dict(
    range_m=200.786, peak_power_w=0.01, gain_tx=1e3, gain_rx=1e3, wavelength_m=c / F77,
    noise_figure=10**1.5, bandwidth_hz=1e9, pulse_s=10e-6, system_loss=100.0,
)


def printed_match(value: float, printed: float, decimals: int) -> bool:
    """True if the printed number is ``value`` rounded *or* truncated to ``decimals``.

    The seed truncates some entries (53.5898 -> 53.589) and rounds others, so both count.
    """
    scale = 10**decimals
    return math.isclose(round(value, decimals), printed) or math.isclose(
        math.floor(value * scale + 1e-9) / scale, printed
    )


# Appendix A road of the seed (Tables A.1-A.3), closed forms from its printed inputs.
NEAR_M = 0.5 * 2.0 + 2.5 + 5.0  # Car 1 / Car 2 lateral distance to T: 8.5 m
FAR_M = 3 * 3.75 + 2.5 + 5.0 - 0.5 * 2.0  # Car 3 / Car 4: 17.75 m
R3_M = math.hypot(200.0, FAR_M)
H_MAX_M = NEAR_M / math.sin(math.radians(15.0)) * math.tan(math.radians(3.0))
R_LOS_M = math.hypot(R3_M, H_MAX_M)


def budget_dbsm(snr_db: float, pulse_s: float, *, p_t_dbw: float = 10.0 - 30.0,
                range_m: float = R_LOS_M) -> float:
    """Eq. 2.13 for the ITU LRR inputs as a dB link budget, written out by hand.

    sigma = SNR + 30 log(4 pi) + 40 log R + 10 log(k T0) + F - P_t - 2 G - 20 log(lambda)
    + L_rad - 10 log(tau), with F 15 dB, G 30 dBi, L_rad 20 dB, T0 290 K, 77 GHz (Table 2.2,
    section 2.6.4); the bandwidth cancels (k T0 F B / (tau B)).
    """
    lg = math.log10
    return (snr_db + 30 * lg(4 * math.pi) + 40 * lg(range_m) + 10 * lg(k * 290.0) + 15.0
            - p_t_dbw - 60.0 - 20 * lg(c / F77) + 20.0 - 10 * lg(pulse_s))


def leg_exact_m(sigma_dbsm: float) -> float:
    """(3 sigma lambda^2 / (4 pi))^(1/4) at 77 GHz."""
    return (3 * 10 ** (sigma_dbsm / 10) * (c / F77) ** 2 / (4 * math.pi)) ** 0.25


def pattern(theta_rad, phi_rad):
    """[u - 2/u]^2 of eq. 2.10, u = cos(theta) + sin(theta)(sin(phi) + cos(phi))."""
    u = np.cos(theta_rad) + np.sin(theta_rad) * (np.sin(phi_rad) + np.cos(phi_rad))
    return (u - 2 / u) ** 2


# --- radar equation ---------------------------------------------------------------------


def test_range_equation_round_trip_gives_back_the_snr():
    # eq. 2.13 written out separately from eq. 2.12: applying 2.12 to its sigma returns the
    # SNR; rel 1e-12 is float rounding of a product of ~15 factors.
    for snr_db in (-3.0, 16.02, 33.11):
        sigma = re.required_rcs_m2(re.db_to_ratio(snr_db), **LRR)
        assert re.snr_from_rcs(sigma, **LRR) == pytest.approx(re.db_to_ratio(snr_db), rel=1e-12)


def test_sigma_req_scales_as_r4_and_inverse_pulse_and_snr():
    # sigma ∝ SNR R^4 / tau (eq. 2.13); exact power laws, so rel 1e-12.
    base = re.required_rcs_m2(1.0, **LRR)
    assert re.required_rcs_m2(1.0, **{**LRR, "range_m": 2 * LRR["range_m"]}) == pytest.approx(
        16 * base, rel=1e-12)
    assert re.required_rcs_m2(1.0, **{**LRR, "pulse_s": 4 * LRR["pulse_s"]}) == pytest.approx(
        base / 4, rel=1e-12)
    assert re.required_rcs_m2(10.0, **LRR) == pytest.approx(10 * base, rel=1e-12)
    # lambda^2 in the denominator: sigma ∝ f^2 at fixed gains
    lam2 = re.required_rcs_m2(1.0, **{**LRR, "wavelength_m": LRR["wavelength_m"] / 2})
    assert lam2 == pytest.approx(4 * base, rel=1e-12)


def test_bandwidth_cancels_but_time_bandwidth_product_counts_at_fixed_noise():
    # The same B is in kT0FB and in tau*B, so sigma does not depend on B (rel 1e-12) ...
    base = re.required_rcs_m2(1.0, **LRR)
    assert re.required_rcs_m2(1.0, **{**LRR, "bandwidth_hz": 75e6}) == pytest.approx(
        base, rel=1e-12)
    # ... while at a fixed noise power (F*B held) sigma ∝ 1/(tau B): halve B, double F.
    fixed_noise = {**LRR, "bandwidth_hz": 0.5e9, "noise_figure": 2 * LRR["noise_figure"]}
    assert re.required_rcs_m2(1.0, **fixed_noise) == pytest.approx(2 * base, rel=1e-12)


def test_unit_helpers():
    # 10 dBm is 10 mW (the unit the seed slipped on); kT0 at 290 K is -173.98 dBm/Hz (textbook
    # value, printed to 0.01 dB).
    assert re.dbm_to_w(10.0) == pytest.approx(0.01, rel=1e-12)
    assert re.w_to_dbm(re.noise_power_w(1.0, 1.0)) == pytest.approx(-173.98, abs=0.005)


# --- datasheet derivations (eqs. 2.14-2.23) ------------------------------------------------


def test_ars_datasheet_derivation_matches_the_seed_where_it_is_right():
    cfg = load("ars30x")
    d = re.derive_from_datasheet(wavelength_m=c / cfg.freq_hz, **cfg.datasheet)
    # eq. 2.14: c/(2*2 m) = 74.95 MHz (rel 1e-12: float); the seed's 75 MHz is 3e8/(2*2).
    assert d.bandwidth_hz == pytest.approx(c / 4.0, rel=1e-12)
    assert round(d.bandwidth_hz / 1e6) == 75
    # eq. 2.15: SNR0 = 0.5 (dR/dR_acc)^2 = 32 exactly (c and B cancel).
    assert d.snr0 == pytest.approx(32.0, rel=1e-12)
    assert printed_match(re.ratio_to_db(d.snr0), 15.05, 2)
    # eq. 2.17: lambda / (2 dv) with dv = 2.76 km/h (rel 1e-12: float). The seed prints 2.55 ms,
    # which is lambda at 76.5 GHz: a finding of the report, not reproduced here.
    cpi_s = (c / F77) / (2 * 2.76 / 3.6)
    assert d.cpi_s == pytest.approx(cpi_s, rel=1e-12)
    assert (c / 76.5e9) / (2 * 2.76 / 3.6) == pytest.approx(2.55e-3, abs=0.01e-3)
    # eq. 2.18: 176.5 km/h = 49.028 m/s; the seed truncates to 49.02.
    assert printed_match(d.v_max_mps, 49.02, 2)
    # eq. 2.21: N = v_max/dv = 176.5/2.76 independent of lambda; 64 after rounding, as printed.
    assert d.n_pulses_exact == pytest.approx(176.5 / 2.76, rel=1e-12)
    assert d.n_pulses == 64
    # eq. 2.22: 10 log10(32*64) = 33.11 dB as printed (rounded).
    assert printed_match(re.ratio_to_db(d.snr_n), 33.11, 2)
    # eq. 2.23: tau = CPI / 64 = 39.67 us (rel 1e-12: float); the seed prints it to the us, 40.
    assert d.pulse_s == pytest.approx(cpi_s / 64, rel=1e-12)
    assert round(d.pulse_s * 1e6) == 40
    # the seed's PRF (eq. 2.19) is half of what makes +-v_max unambiguous
    assert d.prf_nyquist_hz == pytest.approx(2 * d.prf_hz, rel=1e-12)


def test_ars_preset_values_are_the_datasheet_derivation_rounded():
    # The preset carries the seed's inputs; they must agree with eqs. 2.14-2.23 to the seed's
    # rounding: B is 3e8/(2 dR) (the seed's c), SNR printed to 0.01 dB (half a unit: 0.005),
    # tau printed to the us (half a unit: 0.5 us).
    cfg = load("ars30x")
    d = re.derive_from_datasheet(wavelength_m=c / cfg.freq_hz, **cfg.datasheet)
    assert cfg.bandwidth_hz == pytest.approx(d.bandwidth_hz * 3e8 / c, rel=1e-12)
    assert re.ratio_to_db(cfg.snr_req) == pytest.approx(re.ratio_to_db(d.snr_n), abs=0.005)
    assert cfg.pulse_s == pytest.approx(d.pulse_s, abs=0.5e-6)


# --- reflector size ---------------------------------------------------------------------


def test_eq_2_11_at_boresight_equals_the_exact_form():
    # At boresight [u - 2/u]^2 = 1/3 exactly, so eq. 2.11 = (3 sigma lambda^2/(4 pi))^(1/4);
    # rel 1e-12 is float rounding.
    assert rs.pattern_factor(rs.THETA_IDEAL_RAD, rs.PHI_IDEAL_RAD) == pytest.approx(1 / 3,
                                                                                rel=1e-12)
    for sigma in (0.1, 1.0, 1078.0):
        assert rs.leg_from_rcs_m(sigma, F77) == pytest.approx(rs.leg_boresight_exact_m(sigma, F77),
                                                              rel=1e-12)
    # round trip leg -> RCS -> leg
    assert rs.leg_from_rcs_m(rs.rcs_trihedral_m2(0.1, F77), F77) == pytest.approx(0.1, rel=1e-12)
    # a 0.1 m trihedral at 77 GHz: 4 pi l^4/(3 lambda^2) = 4.18879e-4/1.51587e-5 m^2
    # = 27.633 m^2 = 14.414 dBsm (hand value to 0.001 dB)
    assert re.ratio_to_db(rs.rcs_boresight_exact_m2(0.1, F77)) == pytest.approx(14.414, abs=0.001)


def test_ideal_angles_maximise_eq_2_10():
    # Figure 2.15: the maximum of eq. 2.10 is at arccos(1/sqrt 3) = 54.7356 deg and 45 deg;
    # Nelder-Mead to 1e-6 rad, far below the seed's printed 0.1 deg.
    theta, phi = rs.ideal_angles_rad()
    assert theta == pytest.approx(math.acos(1 / math.sqrt(3)), abs=1e-6)
    assert phi == pytest.approx(math.pi / 4, abs=1e-6)
    assert printed_match(math.degrees(theta), 54.7, 1)
    # The seed's rounded 54.7 deg changes l by < 1e-6 relative (flat maximum).
    l_seed = rs.leg_from_rcs_m(1.0, F77, math.radians(54.7))
    assert l_seed == pytest.approx(rs.leg_from_rcs_m(1.0, F77), rel=1e-6)


def test_window_leg_is_set_by_the_weakest_point_of_the_window():
    # Independent: the smallest eq.-2.10 factor on a 401 x 401 grid of the LRR window (edges
    # included), written out here, gives l_w = l_b (1/3 / weakest)^(1/4); rel 1e-12: float.
    # The window from the printed road: delta_phi = 15 deg - beta, delta_theta = eta - Psi.
    g = configuration()
    lw = rs.leg_for_window_m(1.0, F77, g.theta_min_rad, g.theta_max_rad, g.phi_min_rad,
                             g.phi_max_rad)
    lb = float(rs.leg_from_rcs_m(1.0, F77))
    d_phi = math.radians(15.0) - math.atan(NEAR_M / 200.0)
    d_theta = math.atan(R3_M / H_MAX_M) - math.radians(87.0)
    th = math.acos(1 / math.sqrt(3)) + np.linspace(-0.5, 0.5, 401) * d_theta
    ph = math.pi / 4 + np.linspace(-0.5, 0.5, 401) * d_phi
    weakest = float(pattern(*np.meshgrid(th, ph, indexing="ij")).min())
    assert weakest < 1 / 3
    assert lw == pytest.approx(lb * (1 / 3 / weakest) ** 0.25, rel=1e-12)


# --- appendix A -------------------------------------------------------------------------


def test_appendix_a_values_match_the_printed_ones_where_the_seed_is_right():
    g = configuration()
    deg = math.degrees
    printed = [  # (ours, printed, decimals)
        (g.q_y_m, 13.75, 2), (g.p_y_m, 53.589, 3), (g.d_max_m, 66.243, 3),
        (deg(g.alpha_rad), 5.07, 2), (deg(g.beta_rad), 2.43, 2), (g.r1_m, 200.180, 3),
        (g.r3_m, 200.786, 3), (g.r4_m, 68.581, 3), (g.r_min_m, 32.841, 3),
        (deg(g.zeta_rad), 75.0, 2), (deg(g.delta_phi_inc_rad), 12.57, 2), (g.h_max_m, 1.72, 2),
    ]  # omega (printed 88.563 with h_max rounded to 1.72) is in the next test
    for ours, value, dec in printed:
        assert printed_match(ours, value, dec), (ours, value)


def test_appendix_a_where_the_seed_differs():
    g = configuration()
    deg = math.degrees
    # Psi = 90 deg - theta_scan exactly because h_max = R_min tan(theta_scan); the seed's
    # 87.002 is arctan(32.841/1.72) with h_max rounded. abs 1e-9 deg: float rounding.
    assert deg(g.psi_rad) == pytest.approx(87.0, abs=1e-9)
    assert deg(math.atan(32.841 / 1.72)) == pytest.approx(87.002, abs=5e-4)
    assert deg(math.atan(68.581 / 1.72)) == pytest.approx(88.563, abs=5e-4)
    # rho, eta, omega: arctan(distance / h_max) of the closed-form road (rel 1e-12: float).
    # Printed 89.501 for both rho and eta, which R_1 != R_3 rules out; neither formula gives
    # it even with the printed, rounded inputs (findings of the report).
    r1 = math.hypot(200.0, NEAR_M)
    r4 = FAR_M / math.sin(math.radians(15.0))
    assert deg(g.rho_rad) == pytest.approx(deg(math.atan(r1 / H_MAX_M)), rel=1e-12)
    assert deg(g.eta_rad) == pytest.approx(deg(math.atan(R3_M / H_MAX_M)), rel=1e-12)
    assert deg(g.omega_rad) == pytest.approx(deg(math.atan(r4 / H_MAX_M)), rel=1e-12)
    for printed_r in (200.180, 200.786):
        assert abs(deg(math.atan(printed_r / 1.72)) - 89.501) > 5e-4
    # d_min: A.3 prints 5.0 m (= d_1); A.2's formula gives 8.5 m / tan 15 deg = 31.722 m.
    assert g.d_min_m == pytest.approx(8.5 / math.tan(math.radians(15)), rel=1e-12)
    assert printed_match(g.d_min_m, 31.722, 3)
    # delta_theta_inc = max - min of the four angles = eta - Psi (float: abs 1e-12 rad)
    assert g.delta_theta_inc_rad == pytest.approx(
        math.atan(R3_M / H_MAX_M) - math.radians(87.0), abs=1e-12)
    # line of sight includes the climb h_max: sqrt(R_3^2 + h_max^2), 7 mm longer
    assert g.range_los_m == pytest.approx(R_LOS_M, rel=1e-12)


# --- Table 2.4 --------------------------------------------------------------------------


def test_seed_arithmetic_explains_the_table_2_4_findings():
    # The report shows Table 2.4 as findings, explained by the seed's arithmetic (P_t = 10 read
    # as dBW, R = R_3, theta 54.7 deg). That explanation holds if redoing it gives every printed
    # cell to its 4 printed decimals: rounded, except (30 dB, 20 us), 0.083557 printed 0.0835,
    # truncated (within one unit of the last digit, 1e-4 m).
    for (snr, tau), printed in table24.THESIS_TABLE_2_4.items():
        seed = table24.seed_method_leg_m(snr, tau)
        if (snr, tau) == (30.0, 20.0):
            assert round(seed, 4) == 0.0836 and abs(seed - printed) < 1e-4
        else:
            assert round(seed, 4) == printed, (snr, tau, seed)


def test_table_2_4_cornercal_values_against_the_hand_link_budget():
    # cornercal's cells (P_t = 10 dBm, line-of-sight R, exact boresight) against eq. 2.13 as a
    # dB budget written out in this file, then eq. 2.11; rel 1e-12: float64 only.
    for snr, tau in table24.THESIS_TABLE_2_4:
        expected = budget_dbsm(snr, tau * 1e-6)
        assert table24.sigma_req_dbsm(snr, tau) == pytest.approx(expected, abs=1e-10)
        assert table24.leg_m(snr, tau) == pytest.approx(leg_exact_m(expected), rel=1e-12)
        # against the seed's arithmetic the ratio is closed form: 10^(30/40) from the power,
        # (R_los/R_3) from the range, ([u - 2/u]^2 at 54.7 deg / (1/3))^(1/4) from the angle
        ratio = (10 ** 0.75 * (R_LOS_M / R3_M)
                 * (3 * pattern(math.radians(54.7), math.pi / 4)) ** 0.25)
        assert table24.leg_m(snr, tau) / table24.seed_method_leg_m(snr, tau) == pytest.approx(
            ratio, rel=1e-12)


def test_printed_sigma_req_itu_is_a_finding_not_a_pass():
    # The seed's arithmetic (10 W, R_3) is the hand budget with those inputs (abs 1e-10 dB:
    # float) -- and it does NOT give the printed 0.3186 dBsm to its 4 printed decimals: the
    # last 0.005 dB stays unexplained, so the report shows it as a finding.
    seed = table24.sigma_req_dbsm(16.02, 10.0, seed_slip=True)
    assert seed == pytest.approx(budget_dbsm(16.02, 10e-6, p_t_dbw=10.0, range_m=R3_M),
                                 abs=1e-10)
    assert abs(seed - 0.3186) > 0.5e-4
    # sigma_req,CONT = 11.38 dBsm (printed to 0.01 dB: half a unit, 0.005) is the same
    # arithmetic with N = 63.75 unrounded, SNR = 32 * 63.75, and tau = 40 us
    snr_n6375 = re.ratio_to_db(32 * 63.75)
    assert table24.sigma_req_dbsm(snr_n6375, 40.0, seed_slip=True) == pytest.approx(11.38,
                                                                                abs=0.005)


# --- the report's sizing section -------------------------------------------------------


def test_sizing_section_leads_with_passing_checks_then_consistency_then_findings():
    from reports.report.sections import sizing_records
    from validation.checks import tally

    recs = sizing_records()
    kinds = [r.kind for r in recs]
    # every "check" before every "consistency" record before every "finding"
    assert kinds == sorted(kinds) and set(kinds) == {"check", "consistency", "finding"}
    t = tally(recs)
    assert t["n_failed"] == 0, [r.name for r in recs if r.failed]
    # the consistency records gate here although the headline does not count them
    assert t["n_consistency_failed"] == 0, [r.name for r in recs if r.inconsistent]
    # the 13 that recompute the same link budget or round-trip it (issue 19): 3 presets x
    # (sigma_req, l_min, window leg), Table 2.4's grid, ARS SNR0, N and l_min at float64
    same = [r for r in recs if r.kind == "consistency"]
    assert len(same) == 13 and t["n_consistency"] == 13
    assert all(r.tolerance is not None and r.tolerance <= 1e-10 * max(1.0, abs(r.expected))
               for r in same)
    assert [r.name.split(":")[0] for r in same[:9]] == [
        f"sizing {p}" for p in PRESETS for _ in range(3)]
    # no float64-rounding record is left among the checks
    assert not any(r.tolerance < 1e-9 * max(1.0, abs(r.expected)) and r.tolerance > 0
                   for r in recs if r.kind == "check")
    findings = [r for r in recs if r.kind == "finding"]
    # each printed Table 2.4 cell is a finding, none a check
    table = [r for r in findings if r.name.startswith("sizing Table 2.4")]
    assert sorted(r.expected for r in table) == sorted(table24.THESIS_TABLE_2_4.values())
    assert not any("Table 2.4" in r.name and "l_min at" in r.name for r in recs
                   if r.kind == "check")
    for r in findings:
        assert r.passed is None and r.tolerance is None and r.note and r.source


def test_every_preset_has_an_l_min_check_against_the_hand_derivation():
    # issue 19 item 4: cornercal's own l_min is a check per preset, in m, against the literal
    # of docs/sizing.md ("l_min by hand"), with a tolerance from 4-digit rounding (1e-3 rel.)
    from reports.report.sections import LMIN_BY_HAND_M, sizing_records

    docs = (Path(__file__).resolve().parents[1] / "docs" / "sizing.md").read_text("utf-8")
    assert "## l_min by hand" in docs
    recs = {r.name: r for r in sizing_records() if r.kind == "check"}
    assert set(LMIN_BY_HAND_M) == set(PRESETS)
    for p in PRESETS:
        r = recs[f"sizing {p}: l_min (eqs. 2.11-2.13) against the hand derivation"]
        assert r.unit == "m" and r.passed and r.expected == LMIN_BY_HAND_M[p]
        assert r.tolerance == pytest.approx(1e-3 * r.expected)
        assert f"{LMIN_BY_HAND_M[p]:.4f}" in docs  # the literal is the one the docs derive


def test_l_min_check_fails_for_the_seed_s_power_unit(monkeypatch):
    # P_t = 10 dBm read as 10 dBW makes l 10^(30/40) = 5.62x shorter: the check must fail
    from reports.report import sections
    from validation.radar import config

    monkeypatch.setattr(config, "dbm_to_w", lambda p_dbm: 10 ** (p_dbm / 10))
    failed = [r.name for r in sections.sizing_records() if r.failed]
    for p in PRESETS:
        assert f"sizing {p}: l_min (eqs. 2.11-2.13) against the hand derivation" in failed


@pytest.mark.parametrize("slip", ["p_t_as_dbw", "horizontal_range", "theta_54_7"])
def test_sizing_checks_catch_the_seed_s_slips(monkeypatch, slip):
    # The consistency records must fail for each slip the thesis made, even the smallest
    # (R_3 instead of the line of sight: 0.0002 dB; 54.7 deg instead of arccos(1/sqrt 3): 1e-6
    # in l), since their tolerances are float64 rounding.
    from reports.report import sections
    from reports.sizing import highway
    from reports.sizing import size as size_mod
    from validation.radar import config

    if slip == "p_t_as_dbw":
        monkeypatch.setattr(config, "dbm_to_w", lambda p_dbm: 10 ** (p_dbm / 10))
        expect = "sigma_req (eq. 2.13)"
    elif slip == "horizontal_range":
        real = highway.configuration

        def horizontal(*a, **kw):
            g = real(*a, **kw)
            return type(g)(**{**g.__dict__, "range_los_m": g.r3_m})

        monkeypatch.setattr(size_mod, "configuration", horizontal)
        expect = "sigma_req (eq. 2.13)"
    else:
        real_leg, seed_theta = rs.leg_from_rcs_m, math.radians(54.7)
        monkeypatch.setattr(rs, "leg_from_rcs_m", lambda sigma, freq, *_a, **_k: real_leg(
            sigma, freq, seed_theta, rs.PHI_IDEAL_RAD))
        expect = "l_min (eq. 2.11) gives back sigma_req"
    failed = [r.name for r in sections.sizing_records() if r.inconsistent]
    for p in PRESETS:
        assert f"sizing {p}: {expect}" in failed, (slip, failed)


def test_itu_snr_from_sensitivity_is_not_16_02_db():
    # -115 dBm over kT0FB (-68.98 dBm at F 15 dB, B 1 GHz) is -46.02 dB; the seed's 16.02 dB is
    # |-115 dBm - (-98.977 dBW)|, a dBm/dBW mix with the sign dropped. abs 0.005 dB: rounding.
    noise_dbm = re.w_to_dbm(re.noise_power_w(re.db_to_ratio(15), 1e9))
    assert -115 - noise_dbm == pytest.approx(-46.02, abs=0.005)
    assert abs(-115 - (noise_dbm - 30)) == pytest.approx(16.02, abs=0.005)


def test_table_rows_have_every_field():
    rows = table24.table_2_4_rows() + table24.derivation_rows()
    rows += [r for rs_ in table24.appendix_rows().values() for r in rs_]
    assert len(table24.table_2_4_rows()) == 13
    for r in rows:
        assert len(r.cells()) == 6 and r.explanation


# --- config and CLI ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def app():
    a = typer.Typer()
    size_cmd.register(a)

    @a.callback()
    def _root():  # keep `size` a sub-command
        pass

    return a


@pytest.mark.parametrize("preset", PRESETS)
def test_cli_json_contract(app, preset):
    res = CliRunner().invoke(app, ["size", "--radar", preset, "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    for key in ("sigma_req_dbsm", "leg_min_m", "range_m", "inputs"):
        assert key in out
    assert out["inputs"]["radar"] == preset
    assert out["inputs"]["peak_power_dbm"] == 10.0
    # leg from the JSON's own sigma via the exact boresight form (rel 1e-9: JSON float text)
    sigma = 10 ** (out["sigma_req_dbsm"] / 10)
    assert out["leg_min_m"] == pytest.approx(float(rs.leg_boresight_exact_m(sigma, F77)),
                                             rel=1e-9)


def test_cli_overrides_scale_as_the_range_equation(app):
    # +10 dB SNR -> +10 dB sigma; 4x the pulse -> -6.02 dB (abs 1e-9 dB: float rounding)
    run = CliRunner().invoke
    base = json.loads(run(app, ["size", "--radar", "itu-lrr", "--json"]).stdout)
    hi = json.loads(run(app, ["size", "--radar", "itu-lrr", "--json", "--snr-db", "26.02"]).stdout)
    long = json.loads(run(app, ["size", "--radar", "itu-lrr", "--json", "--pulse-us", "40"]).stdout)
    assert hi["sigma_req_dbsm"] - base["sigma_req_dbsm"] == pytest.approx(10.0, abs=1e-9)
    assert long["sigma_req_dbsm"] - base["sigma_req_dbsm"] == pytest.approx(-10 * math.log10(4),
                                                                            abs=1e-9)


def _write(tmp_path, text):
    p = tmp_path / "radar.toml"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize(
    "args_fn, fragment",
    [
        (lambda tmp: ["--radar", "itu-lrr", "--pulse-us", "-1"], "--pulse-us"),
        (lambda tmp: ["--radar", "itu-lrr", "--pulse-us", "abc"], "--pulse-us"),
        (lambda tmp: ["--radar", "itu-lrr", "--snr-db", "500"], "--snr-db"),
        (lambda tmp: ["--radar", "nonesuch"], "--radar"),
        (lambda tmp: ["--radar", _write(tmp, ":: not toml")], "not valid TOML"),
        (lambda tmp: ["--radar", _write(tmp, (ROOT / "validation/radar/presets/itu-lrr.toml")
                                        .read_text().replace("bandwidth_hz = 1e9",
                                                             "bandwidth_hz = 0"))],
         "bandwidth_hz"),
        (lambda tmp: ["--radar", _write(tmp, (ROOT / "validation/radar/presets/itu-lrr.toml")
                                        .read_text().replace("gain_tx_dbi", "gain_dbi"))],
         "gain_dbi"),
        (lambda tmp: ["--radar", _write(tmp, (ROOT / "validation/radar/presets/itu-lrr.toml")
                                        .read_text().replace("pulse_us = 10.0", ""))],
         "pulse_us"),
    ],
)
def test_bad_input_is_one_line_exit_2(app, tmp_path, args_fn, fragment):
    res = CliRunner().invoke(app, ["size", *args_fn(tmp_path)])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and fragment in lines[0]
    assert "Traceback" not in res.output


def test_user_file_with_preset_keys_gives_preset_result(tmp_path):
    # A copy of a preset is a valid user file and gives the same numbers (exact).
    text = (ROOT / "validation/radar/presets/ars30x.toml").read_text()
    a = compute_size(load("ars30x"))
    b = compute_size(load(_write(tmp_path, text)))
    assert a["sigma_req_dbsm"] == b["sigma_req_dbsm"] and a["leg_min_m"] == b["leg_min_m"]
    with pytest.raises(InputError):
        compute_size(load("ars30x"), snr_db=float("nan"))


@pytest.mark.skipif(
    any(importlib.util.find_spec(f"reports.commands.{m}") is None for m in ("geometry_cmd",)),
    reason="the full CLI also needs the other stages' command modules",
)
def test_full_cli_subprocess_bad_input():
    r = subprocess.run([sys.executable, "-m", "reports.cli", "size", "--radar", "itu-lrr",
                        "--pulse-us", "-1"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr

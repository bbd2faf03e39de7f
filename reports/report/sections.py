"""Report-side sections: parts of the report computed in reports/ (not validation suites).

Validation suites live in validation/ and may not import reports/; what the report needs from
reports/ itself (the sizing of chapter 2 first) is a *section* here. A section is run like a
suite, with the profile name, and returns checks and datasets like a suite plus ready-made
tables (:class:`Table`). :data:`SECTIONS` lists them in report order; they come before the
validation suites.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from validation.checks import PROFILES, Check, check_close, consistency, finding


@dataclass
class Table:
    """A table shown in the page and written to DIR/tables/<part>_<name>.csv."""

    name: str
    title: str
    header: list[str]
    rows: list[list[str]]
    note: str = ""


@dataclass
class SectionResult:
    checks: list[Check] = field(default_factory=list)
    datasets: dict = field(default_factory=dict)
    tables: list[Table] = field(default_factory=list)


@dataclass(frozen=True)
class Section:
    name: str
    title: str
    profiles: tuple[str, ...]
    run: Callable[[str], SectionResult]


# -- sizing (seed chapter 2, Table 2.4 and appendix A) ---------------------------------------------
#
# Checks first: cornercal's l_min for every preset against the value worked out by hand in
# docs/sizing.md ("l_min by hand"), from the preset's datasheet inputs by another route (lambda
# cancelled, l = R (3 (4 pi)^2 SNR k T0 F L / (P_t G_t G_r tau))^(1/4)), written here as
# literals; then the numbers the thesis prints that careful physics confirms (tolerance from
# their printed digits). Then *consistency* records (validation.checks.consistency, counted
# apart from the checks): cornercal's sigma_req and l_min against the same eqs. 2.11-2.13
# re-evaluated here -- the preset file read with tomllib, the radar equation summed term by term
# in decibels with scipy.constants (the bandwidth cancelled by hand), the appendix-A distances
# from the road's dimensions -- without calling reports.sizing, at float64 tolerance: they catch
# a slipped unit or exponent, but their expectation is the same model, so they are no check.
# Last, the numbers the thesis prints where careful physics disagrees, as findings (the note says
# why). docs/sizing.md lists them side by side.

#: float64 budget of a dB sum of ~15 terms up to 230 dB each (2.2e-16 relative: < 1e-12 dB);
#: 1e-10 dB leaves 100x headroom and is 10^6 below the smallest physical effect discussed
#: (the 0.0002 dB of the line-of-sight range).
DB_TOL = 1e-10
#: relative float64 budget of a leg (a fourth root of a product of ~15 factors).
REL_TOL = 1e-12
FLOAT_NOTE = ("float64 rounding only: the two evaluations take different routes (dB sum vs "
              "linear product), so any slip of a unit, a constant or an exponent shows")
PRINTED_NOTE = ("one unit of the last printed digit: the thesis rounds some entries and "
                "truncates others")


def _preset_toml(name: str) -> dict:
    """The preset file itself, read with tomllib (not through validation.radar.config)."""
    import tomllib

    from validation.radar.config import PRESET_DIR

    return tomllib.loads((PRESET_DIR / f"{name}.toml").read_text(encoding="utf-8"))


def _road(doc: dict) -> dict:
    """Appendix A from the road's dimensions (Tables A.1-A.3 formulas), SI, written out here."""
    import math

    radar, hw = doc["radar"], doc["highway"]
    r_rad = radar["detection_range_m"]
    phi_scan = math.radians(radar["azimuth_scan_deg"])
    theta_scan = math.radians(radar["elevation_scan_deg"])
    near = 0.5 * hw["car_width_m"] + hw["esl_width_m"] + hw["target_offset_m"]  # Car 1, Car 2
    far = (hw["n_lanes"] * hw["lane_width_m"] + hw["esl_width_m"] + hw["target_offset_m"]
           - 0.5 * hw["car_width_m"])  # Car 3, Car 4
    r_1 = math.sqrt(r_rad**2 + near**2)
    r_3 = math.sqrt(r_rad**2 + far**2)
    r_min = near / math.sin(phi_scan)
    r_4 = far / math.sin(phi_scan)
    h_max = r_min * math.tan(theta_scan)
    angles = [math.atan(d / h_max) for d in (r_1, r_3, r_min, r_4)]  # from the vertical
    return {
        "range_m": math.sqrt(r_3**2 + h_max**2),  # Car 3 to the target, straight line
        "delta_phi_rad": phi_scan - math.atan(near / r_rad),  # 90 deg - zeta - beta
        "delta_theta_rad": max(angles) - min(angles),
        "q_y_m": hw["n_lanes"] * hw["lane_width_m"] + hw["esl_width_m"],
        "p_y_m": r_rad * math.tan(phi_scan), "d_max_m": far / math.tan(phi_scan),
        "alpha_rad": math.atan(far / r_rad), "beta_rad": math.atan(near / r_rad),
        "r_1_m": r_1, "r_3_m": r_3, "r_4_m": r_4, "r_min_m": r_min, "h_max_m": h_max,
        "d_min_m": near / math.tan(phi_scan), "zeta_rad": math.pi / 2 - phi_scan,
        "rho_rad": angles[0], "eta_rad": angles[1], "psi_rad": angles[2], "omega_rad": angles[3],
    }


def _sigma_req_dbsm(doc: dict, *, snr_db: float, pulse_s: float) -> float:
    """Eq. 2.13 as a link budget in dB, B cancelled by hand (k T0 F B / (tau B) = k T0 F / tau).

    sigma = SNR + 30 log(4 pi) + 40 log R + 10 log(k T0) + F + L - P_t[dBW] - G_t - G_r
            - 20 log(lambda) - 10 log(tau), with P_t[dBW] = P_t[dBm] - 30.
    """
    import math

    from scipy.constants import c, k

    r = doc["radar"]
    log = math.log10
    return (snr_db + 30 * log(4 * math.pi) + 40 * log(_road(doc)["range_m"])
            + 10 * log(k * r["noise_temperature_k"]) + r["noise_figure_db"] + r["radome_loss_db"]
            - (r["peak_power_dbm"] - 30.0) - r["gain_tx_dbi"] - r["gain_rx_dbi"]
            - 20 * log(c / r["freq_hz"]) - 10 * log(pulse_s))


def _peak_rcs_dbsm(leg_m: float, freq_hz: float) -> float:
    """The exact boresight peak of a triangular trihedral, 4 pi l^4 / (3 lambda^2), in dBsm."""
    import math

    from scipy.constants import c

    return 10 * math.log10(4 * math.pi * leg_m**4 / (3 * (c / freq_hz) ** 2))


def _leg_from_dbsm(sigma_dbsm: float, freq_hz: float) -> float:
    """Eq. 2.11 at the exact boresight, l = (3 sigma lambda^2 / (4 pi))^(1/4)."""
    import math

    from scipy.constants import c

    return (3 * 10 ** (sigma_dbsm / 10) * (c / freq_hz) ** 2 / (4 * math.pi)) ** 0.25


def _window_min_rcs_dbsm(leg_m: float, freq_hz: float, road: dict, n: int = 201) -> float:
    """Smallest eq.-2.10 RCS over the incidence window theta0 +- dtheta/2, phi0 +- dphi/2."""
    import math

    import numpy as np
    from scipy.constants import c

    th0, ph0 = math.acos(1 / math.sqrt(3)), math.pi / 4
    th = th0 + np.linspace(-0.5, 0.5, n) * road["delta_theta_rad"]
    ph = ph0 + np.linspace(-0.5, 0.5, n) * road["delta_phi_rad"]
    tt, pp = np.meshgrid(th, ph, indexing="ij")
    u = np.cos(tt) + np.sin(tt) * (np.sin(pp) + np.cos(pp))
    sigma = 4 * math.pi * leg_m**4 / (c / freq_hz) ** 2 * (u - 2 / u) ** 2
    return float(10 * np.log10(sigma.min()))


#: l_min (m) of each preset worked by hand in docs/sizing.md, section "l_min by hand", from the
#: preset's inputs (4 significant digits; not computed by any code of cornercal).
LMIN_BY_HAND_M = {"itu-lrr": 0.2499, "ars30x": 0.4726, "itu-srr": 0.8370}
#: relative tolerance of those literals: rounding to 4 significant digits is at most 0.5 unit of
#: the 4th digit, 2.0e-4 relative at 0.2499 m; 1e-3 leaves 5x headroom and still fails any
#: slip of the link budget of 0.02 dB in sigma or more (l goes as sigma^(1/4): 1e-3 in l is
#: 0.017 dB), e.g. the seed's P_t in dBW (x 5.62 in l).
LMIN_REL_TOL = 1e-3


def _lmin_check(name: str) -> Check:
    """cornercal's l_min for preset ``name`` against the hand derivation of docs/sizing.md."""
    from reports.sizing.size import compute_size
    from validation.radar.config import load

    expected = LMIN_BY_HAND_M[name]
    return check_close(
        f"sizing {name}: l_min (eqs. 2.11-2.13) against the hand derivation",
        compute_size(load(name))["leg_min_m"], expected, LMIN_REL_TOL * expected, unit="m",
        source=f"docs/sizing.md, 'l_min by hand', preset {name}: l = R (3 (4 pi)^2 SNR k T0 F L "
        "/ (P_t G_t G_r tau))^(1/4) with every input and intermediate written out, "
        f"{expected:.4f} m",
        note="1e-3 relative: the hand value is rounded to 4 significant digits (<= 2e-4)")


def _preset_checks(name: str) -> list[Check]:
    from reports.sizing.size import compute_size
    from validation.radar.config import load

    doc = _preset_toml(name)
    r = doc["radar"]
    out = compute_size(load(name))
    expected = _sigma_req_dbsm(doc, snr_db=r["snr_req_db"], pulse_s=r["pulse_us"] * 1e-6)
    where = f"preset {name} (SNR {r['snr_req_db']:g} dB, tau {r['pulse_us']:g} us)"
    leg, leg_window = out["leg_min_m"], out["derived"]["leg_min_over_window_m"]
    return [
        consistency(
            f"sizing {name}: sigma_req (eq. 2.13)", out["sigma_req_dbsm"], expected, DB_TOL,
            unit="dBsm", source=f"{where}: eq. 2.13 as a dB link budget from the preset file, "
            "scipy.constants k and c, range from the road's dimensions", note=FLOAT_NOTE),
        consistency(
            f"sizing {name}: l_min (eq. 2.11) gives back sigma_req",
            _peak_rcs_dbsm(leg, r["freq_hz"]), expected, DB_TOL, unit="dBsm",
            source=f"{where}: cornercal's l_min = {leg:.4f} m put into 4 pi l^4 / (3 lambda^2) "
            "against the independent sigma_req", note=FLOAT_NOTE),
        consistency(
            f"sizing {name}: the window leg holds sigma_req over the whole incidence window",
            _window_min_rcs_dbsm(leg_window, r["freq_hz"], _road(doc)), expected, DB_TOL,
            unit="dBsm", source=f"{where}: smallest eq.-2.10 RCS of cornercal's "
            f"l = {leg_window:.4f} m on a 201 x 201 grid of the appendix-A incidence window "
            "(its edges included) against the independent sigma_req",
            note=FLOAT_NOTE + "; the weakest point is a corner of the window"),
    ]


def _grid_check() -> Check:
    """Table 2.4's 13 cells, cornercal against the independent evaluation (one fact, one check)."""
    from reports.sizing import table24 as t

    doc = _preset_toml("itu-lrr")
    worst = max(abs(t.leg_m(snr, tau) / _leg_from_dbsm(
        _sigma_req_dbsm(doc, snr_db=snr, pulse_s=tau * 1e-6), doc["radar"]["freq_hz"]) - 1.0)
        for snr, tau in t.THESIS_TABLE_2_4)
    return consistency(
        "sizing Table 2.4: the 13 cells of cornercal, largest relative deviation", worst, 0.0,
        REL_TOL, source="eq. 2.13 as a dB link budget (itu-lrr inputs, each cell's SNR and tau) "
        "then eq. 2.11 at the exact boresight, written out in the check", note=FLOAT_NOTE)


def _ars_records() -> tuple[list[Check], list[Check], list[Check]]:
    """The ARS 30X derivation (eqs. 2.14-2.23): checks, consistency records and findings."""
    import math

    from scipy.constants import c

    from reports.sizing import table24 as t

    doc = _preset_toml("ars30x")
    ds, freq = doc["datasheet"], doc["radar"]["freq_hz"]
    d = t.ars_derivation()
    src = "seed Table 2.3 datasheet figures (ars30x preset [datasheet])"
    # eq. 2.15 with B of eq. 2.14: c / (2 B dR_acc) = dR / dR_acc, c and B cancel
    snr0 = 0.5 * (ds["range_resolution_m"] / ds["range_accuracy_m"]) ** 2
    # eq. 2.21: CPI PRF = (lambda / 2 dv)(2 v_max / lambda) = v_max / dv, lambda cancels
    n_exact = 0.5 * (abs(ds["speed_min_kmh"]) + ds["speed_max_kmh"]) / ds["speed_resolution_kmh"]
    # one coherent interval CPI = lambda / (2 dv) at SNR0: what SNR0/N per chirp of CPI/N amounts to
    cpi_s = (c / freq) / (2 * ds["speed_resolution_kmh"] / 3.6)
    fp_sigma, fp_leg = t.first_principles_ars_leg_m()
    fp_expected = _leg_from_dbsm(_sigma_req_dbsm(doc, snr_db=10 * math.log10(snr0),
                                                 pulse_s=cpi_s), freq)
    same = [
        consistency("sizing ARS 30X: SNR0 (eq. 2.15)", d.snr0, snr0, REL_TOL * snr0,
                    source=f"{src}: 0.5 (dR / dR_acc)^2 (c and B cancel); the thesis prints 32",
                    note=FLOAT_NOTE),
        consistency("sizing ARS 30X: N_pulses before rounding (eq. 2.21)", d.n_pulses_exact,
                    n_exact, REL_TOL * n_exact,
                    source=f"{src}: CPI PRF = v_max / dv = 176.5 / 2.76 (lambda cancels)",
                    note=FLOAT_NOTE),
        consistency("sizing ARS 30X: l_min with SNR0 required after coherent integration",
                    fp_leg, fp_expected, REL_TOL * fp_expected, unit="m",
                    source=f"{src}: eq. 2.13 as a dB link budget for one coherent interval "
                    "tau = CPI = lambda / (2 dv) at SNR0, then eq. 2.11 (cornercal: SNR0/N per "
                    "chirp of CPI/N, which is the same)", note=FLOAT_NOTE),
    ]
    checks = [
        check_close("sizing ARS 30X: B_CONT (eq. 2.14) against the printed 75 MHz",
                    d.bandwidth_hz / 1e6, 75.0, 1.0, unit="MHz",
                    source="seed eq. 2.14, printed 75 MHz (c = 3e8); cornercal c / (2 dR)",
                    note=PRINTED_NOTE + " (printed to the MHz); B cancels in eq. 2.13"),
        check_close("sizing ARS 30X: v_r,max (eq. 2.18) against the printed 49.02 m/s",
                    d.v_max_mps, 49.02, 0.01, unit="m/s", source="seed eq. 2.18, printed 49.02",
                    note=PRINTED_NOTE + " (176.5 km/h = 49.028 m/s, truncated)"),
        check_close("sizing ARS 30X: N_pulses rounded (eq. 2.21) against the printed 64",
                    d.n_pulses, 64, 0.0, source="seed eq. 2.21, printed 64",
                    note="a whole number: exact"),
        check_close("sizing ARS 30X: tau_CONT (eq. 2.23) against the printed 40 us",
                    d.pulse_s * 1e6, 40.0, 1.0, unit="us", source="seed eq. 2.23, printed 40",
                    note=PRINTED_NOTE + " (printed to the us; 39.67 us)"),
    ]
    findings = [
        finding("sizing ARS 30X: CPI (eq. 2.17)", d.cpi_s * 1e3, 2.55, unit="ms",
                source="seed eq. 2.17, printed 2.55 ms", note=(
                    f"lambda / (2 dv) at 77 GHz is {cpi_s * 1e3:.3f} ms; the printed 2.55 fits "
                    "lambda at 76.5 GHz (2.556 ms), the centre of the band, while the rest of "
                    "the section uses 77 GHz. It moves N and tau, not the consistent l_min")),
        finding("sizing ARS 30X: SNR per chirp in eq. 2.13 (eq. 2.22)",
                10 * math.log10(d.snr_per_chirp), 33.11, unit="dB",
                source="seed eq. 2.22, SNR(N) = N SNR0 = 33.11 dB", note=(
                    "eq. 2.22 multiplies by N where it should divide: SNR0 (eq. 2.15) is what "
                    "the range accuracy needs after coherent integration of N chirps, which "
                    "multiplies the single-chirp SNR of eq. 2.12 by N, so each chirp needs "
                    "SNR0 / N = 32 / 64 = -3.01 dB, not 32 * 64 = 33.11 dB (N^2 = 36.1 dB "
                    "too much)")),
        finding("sizing ARS 30X: the conclusion l_min >= 0.0840 m", fp_leg, 0.0840, unit="m",
                source="seed section 2.6.4 conclusion and Table 2.4 (33.11 dB, 40 us)", note=(
                    f"cornercal (checked above): sigma_req = {fp_sigma:.2f} dBsm and l_min = "
                    f"{fp_leg:.4f} m with P_t = 10 dBm (+30 dB against the thesis's 10 dBW) "
                    "and SNR0 / N per chirp (-36.1 dB against its N SNR0, eq. 2.22); "
                    "net -6.1 dB in sigma, x0.705 in l")),
    ]
    return checks, same, findings


def _appendix_records() -> tuple[list[Check], list[Check]]:
    """Tables A.1-A.3: cornercal's geometry against the printed values."""
    import math

    from reports.sizing.highway import configuration

    g = configuration()
    road = _road(_preset_toml("itu-lrr"))
    deg = math.degrees
    printed = [  # (quantity, cornercal, printed, last printed digit, unit)
        ("Q (y), Table A.1", g.q_y_m, 13.75, 0.01, "m"),
        ("P (y) = R_rad tan(phi_scan), Table A.1", g.p_y_m, 53.589, 0.001, "m"),
        ("d, Table A.1", g.d_max_m, 66.243, 0.001, "m"),
        ("alpha, Table A.1", deg(g.alpha_rad), 5.07, 0.01, "deg"),
        ("beta, Tables A.1/A.2", deg(g.beta_rad), 2.43, 0.01, "deg"),
        ("R_1, Tables A.1/A.3", g.r1_m, 200.180, 0.001, "m"),
        ("R_3, Tables A.1/A.3", g.r3_m, 200.786, 0.001, "m"),
        ("R_4, Tables A.1/A.3", g.r4_m, 68.581, 0.001, "m"),
        ("R_min, Tables A.2/A.3", g.r_min_m, 32.841, 0.001, "m"),
        ("zeta, Table A.2", deg(g.zeta_rad), 75.0, 1.0, "deg"),
        ("delta_phi_inc, Table A.2", deg(g.delta_phi_inc_rad), 12.57, 0.01, "deg"),
        ("h_max, Table A.3", g.h_max_m, 1.72, 0.01, "m"),
    ]
    checks = [check_close(f"sizing appendix A: {q}", ours, value, unit_digit, unit=unit,
                          source=f"seed appendix A, printed {value:g} {unit}",
                          note=PRINTED_NOTE) for q, ours, value, unit_digit, unit in printed]
    h_printed = 1.72
    findings = [
        finding("sizing appendix A: d_min, Table A.3", g.d_min_m, 5.0, unit="m",
                source="seed Table A.3, printed 5.0 m", note=(
                    "the printed 5.0 m is d_1 copied into the row; Table A.2's formula "
                    f"(0.5 w_car + w_esl + d_1) / tan(phi_scan) gives {road['d_min_m']:.3f} m. "
                    "It enters no other value")),
        finding("sizing appendix A: rho = arctan(R_1 / h_max), Table A.3", deg(g.rho_rad),
                89.501, unit="deg", source="seed Table A.3, printed 89.501 deg", note=(
                    f"arctan(R_1 / h_max) = {deg(road['rho_rad']):.3f} deg (with the printed "
                    f"200.180 and 1.72: {deg(math.atan(200.180 / h_printed)):.3f}); rho and eta "
                    "are printed equal although R_1 != R_3, a transcription slip")),
        finding("sizing appendix A: eta = arctan(R_3 / h_max), Table A.3", deg(g.eta_rad),
                89.501, unit="deg", source="seed Table A.3, printed 89.501 deg", note=(
                    f"arctan(R_3 / h_max) = {deg(road['eta_rad']):.3f} deg (with the printed "
                    f"200.786 and 1.72: {deg(math.atan(200.786 / h_printed)):.3f}); see rho")),
        finding("sizing appendix A: Psi = arctan(R_min / h_max), Table A.3", deg(g.psi_rad),
                87.002, unit="deg", source="seed Table A.3, printed 87.002 deg", note=(
                    "exactly 90 deg - theta_scan = 87 deg, since h_max = R_min tan(theta_scan); "
                    f"the printed value is arctan(32.841 / 1.72) = "
                    f"{deg(math.atan(32.841 / h_printed)):.3f} with h_max rounded")),
        finding("sizing appendix A: omega = arctan(R_4 / h_max), Table A.3", deg(g.omega_rad),
                88.563, unit="deg", source="seed Table A.3, printed 88.563 deg", note=(
                    f"{deg(road['omega_rad']):.4f} deg with h_max = {road['h_max_m']:.4f} m; "
                    f"the printed value is arctan(68.581 / 1.72) = "
                    f"{deg(math.atan(68.581 / h_printed)):.4f} with h_max rounded")),
    ]
    return checks, findings


def _table_2_4_findings() -> list[Check]:
    """Section 2.6.4's sigma_req and SNR_req and Table 2.4's 13 cells beside cornercal's values."""
    from reports.sizing import table24 as t
    from reports.sizing.size import compute_size
    from validation.radar import radar_equation as re
    from validation.radar.config import load

    lrr, ars = compute_size(load("itu-lrr")), compute_size(load("ars30x"))
    noise_dbm = lrr["derived"]["noise_power_dbm"]
    slip = ("the thesis read P_t = 10 dBm (10 mW, Tables 2.2 and 2.3) as 10 dBW (10 W): "
            "sigma_req 30 dB too small, so l_min 10^(30/40) = 5.62 times too short")
    out = [
        finding("sizing ITU LRR: SNR_req,ITU from the sensitivity and k T0 F B",
                -115.0 - noise_dbm, 16.02, unit="dB",
                source="seed section 2.6.4: -115 dBm / -98.977 dB = 16.02 dB", note=(
                    f"k T0 F B = {noise_dbm - 30:.3f} dBW = {noise_dbm:.3f} dBm (F 15 dB, "
                    "B 1 GHz; the printed -98.977 is dBW with k = 1.38e-23). The thesis "
                    "subtracts a dBW noise power from a dBm sensitivity and drops the sign. "
                    f"In one unit the ratio is {-115.0 - noise_dbm:.2f} dB: the ITU sensitivity "
                    "is not referred to the 1 GHz noise bandwidth, so no threshold follows. "
                    "cornercal keeps 16.02 dB as an assumed detection threshold")),
        finding("sizing ITU LRR: sigma_req,ITU (eq. 2.13)", lrr["sigma_req_dbsm"], 0.3186,
                unit="dBsm", source="seed section 2.6.4, printed 0.3186 dBsm", note=(
                    f"{slip}. The thesis's arithmetic (10 W, horizontal R_3, k and c of "
                    "scipy) gives "
                    f"{t.sigma_req_dbsm(16.02, 10.0, seed_slip=True):.4f} dBsm; the last "
                    "0.005 dB is not reproduced by k = 1.38e-23, c = 3e8, 76-77 GHz or R_1, and "
                    "changes no printed leg")),
        finding("sizing ARS 30X: sigma_req,CONT (eq. 2.13)", ars["sigma_req_dbsm"], 11.38,
                unit="dBsm", source="seed section 2.6.4, printed 11.38 dBsm", note=(
                    f"{slip}. cornercal's value keeps the thesis's 33.11 dB and 40 us (preset "
                    "ars30x); the printed 11.38 is the 10 W arithmetic with N = 63.75 unrounded "
                    f"({t.sigma_req_dbsm(re.ratio_to_db(32 * 63.75), 40.0, seed_slip=True):.3f})"
                    ". See also the eq. 2.22 finding")),
    ]
    for (snr, tau), printed in t.THESIS_TABLE_2_4.items():
        seed = t.seed_method_leg_m(snr, tau)
        why = f"{slip}; the thesis's arithmetic gives {seed:.6f} m"
        if round(seed, 4) != printed:
            why += f", which rounds to {round(seed, 4)}: the printed {printed} is also truncated"
        if snr == 33.11:
            why += "; SNR 33.11 dB is itself eq. 2.22's N SNR0 (see that finding)"
        out.append(finding(f"sizing Table 2.4: l_min at SNR {snr:g} dB, tau {tau:g} us",
                           t.leg_m(snr, tau), printed, unit="m",
                           source=f"seed Table 2.4, printed {printed:.4f} m", note=why))
    return out


def sizing_records() -> list[Check]:
    """The sizing section's checks (cornercal against independent values), then its
    consistency records (the same model by another route, counted apart), then findings."""
    from validation.radar.config import PRESETS

    checks = [_lmin_check(name) for name in PRESETS]
    same = [c for name in PRESETS for c in _preset_checks(name)]
    same.append(_grid_check())
    ars_checks, ars_same, ars_findings = _ars_records()
    appendix_checks, appendix_findings = _appendix_records()
    return (checks + ars_checks + appendix_checks + same + ars_same
            + _table_2_4_findings() + ars_findings + appendix_findings)


def run_sizing(profile: str) -> SectionResult:
    """Checks of cornercal's sigma_req and l_min, the thesis's numbers beside them as findings,
    and Table 2.4 / appendix A regenerated (see docs/sizing.md)."""
    import numpy as np
    import xarray as xr

    from reports.sizing import table24 as t

    snrs = [*t.SNR_ROWS_DB, 33.11]
    taus = list(t.PULSE_COLS_US)
    ours = np.array([[t.leg_m(s, p) for p in taus] for s in snrs])
    seed = np.array([[t.seed_method_leg_m(s, p) for p in taus] for s in snrs])
    printed = np.array([[t.THESIS_TABLE_2_4.get((s, p), np.nan) for p in taus] for s in snrs])
    ds = xr.Dataset(
        {
            "leg_cornercal_m": (("snr_db", "pulse_us"), ours,
                                {"units": "m", "long_name": "l_min, cornercal (P_t = 10 dBm, "
                                 "line-of-sight R, exact boresight)", "label": "cornercal"}),
            "leg_seed_method_m": (("snr_db", "pulse_us"), seed,
                                  {"units": "m", "long_name": "l_min, the seed's arithmetic",
                                   "role": "reference", "label": "seed's arithmetic"}),
            "leg_thesis_m": (("snr_db", "pulse_us"), printed,
                             {"units": "m", "long_name": "l_min, printed in Table 2.4",
                              "role": "printed", "label": "Table 2.4 (printed)"}),
        },
        coords={"snr_db": ("snr_db", snrs, {"units": "dB", "long_name": "required SNR"}),
                "pulse_us": ("pulse_us", taus, {"units": "us", "long_name": "pulse duration"})},
        attrs={"figure_kind": "line", "figure_x": "pulse_us", "figure_yscale": "log",
               "figure_ylabel": "leg length l_min [m]",
               "caption": "Minimum leg length l_min (eq. 2.11 with 2.13) of a triangular "
                          "trihedral for the ITU LRR case: cornercal (solid) against Table 2.4 "
                          "as printed (markers) and the seed's arithmetic (dashed). cornercal "
                          "is 10^(30/40) = 5.62 times longer because the seed used "
                          "P_t = 10 dBm as 10 dBW (docs/sizing.md).",
               "freq_hz": t.FREQ_HZ, "radar_preset": "itu-lrr"},
    )
    grid_rows = []
    for snr in snrs:
        cells = [f"{snr:g}"]
        for tau in taus:
            p = t.THESIS_TABLE_2_4.get((snr, tau))
            cells.append("-" if p is None else f"{t.leg_m(snr, tau):.4f} / {p:.4f}")
        grid_rows.append(cells)
    tables = [
        Table("table24_grid", "Table 2.4 as laid out in the seed: l_min in m, cornercal / printed",
              ["SNR [dB] \\ tau [us]", *(f"{tau:g}" for tau in taus)], grid_rows),
        Table("table24", "Table 2.4 and section 2.6.4, row by row", list(t.HEADER),
              [r.cells() for r in t.table_2_4_rows() + t.derivation_rows()]),
    ]
    for name, rows in t.appendix_rows().items():
        tables.append(Table(f"table{name.replace('.', '')}", f"Table {name} (highway geometry)",
                            list(t.HEADER), [r.cells() for r in rows]))
    return SectionResult(sizing_records(), {"table24": ds}, tables)


# -- weather and finishes (issue 24 §6): what a road operator looks at ---------------------------
#
# The loss of a wet 0.1 m trihedral against the water-film thickness at the band's frequencies
# (the solver's total σ beside the GO triple bounce of validation.weather.go_reference), and
# which finishes are safe: the largest uniform thickness of each material within 1 dB at
# 76-81 GHz (validation.weather.finish_limit, first crossing). The checks of both against
# closed forms are the weather suite's; this section checks its own figure's triple bounce
# against GO.

#: Finishes of the safe-thickness table, each searched up to 3 mm ("≥ 3 mm": never over budget).
WEATHER_FINISHES = ("paint", "powder", "pc", "abs", "pmma", "ptfe", "dust")
WEATHER_FREQS_HZ = (76e9, 77e9, 79e9, 81e9)
WEATHER_BUDGET_DB = 1.0


def weather_water_dataset(thickness_m=None, freqs_hz=WEATHER_FREQS_HZ, leg_m: float = 0.1,
                          temperature_c: float = 20.0):
    """The figure's dataset: loss (dB) of a water film against its thickness, one line per
    frequency, the solver's total σ (VV) and the GO triple bounce (dashed); and the largest
    |solver triple − GO| (dB), for the section's check."""
    import numpy as np
    import xarray as xr

    from validation.weather import loss_grid
    from validation.weather.go_reference import go_triple_db

    d = np.linspace(0.0, 500e-6, 51) if thickness_m is None else np.asarray(thickness_m)
    lg = loss_grid("water", d, list(freqs_hz), temperature_c=temperature_c, leg_m=leg_m)
    go = go_triple_db("water", d, lg.freq_hz, temperature_c)
    dev = float(np.max(np.abs(lg.boresight_db(True) - go)))
    ds = xr.Dataset(
        {"loss_db": (("freq", "thickness"), lg.boresight_db()[:, :, 0].T,
                     {"units": "dB", "label": "solver, total σ (every bounce order)"}),
         "go_triple_db": (("freq", "thickness"), go[:, :, 0].T,
                          {"units": "dB", "label": "GO triple bounce (six paths)",
                           "role": "reference"})},
        coords={"freq": ("freq", lg.freq_hz, {"units": "Hz"}),
                "thickness": ("thickness", d, {"units": "m",
                                               "long_name": "water-film thickness"})},
        attrs={"figure_kind": "line", "figure_x": "thickness", "figure_series": "freq",
               "figure_ylabel": "loss 10 log10(σ_wet/σ_dry) [dB]",
               "figure_title": f"Wet trihedral, l = {leg_m:g} m, boresight, "
                               f"{temperature_c:g} °C",
               "caption": f"A water film of uniform thickness on all three plates of the "
                          f"{leg_m:g} m trihedral at boresight, {temperature_c:g} °C (Liebe "
                          "1991 water), VV: the loss rises steeply from about 100 µm (each "
                          "ray crosses the film six times on its three bounces) to a peak near "
                          "the first resonance, then settles near the half-space value. Solid: "
                          "the solver's total σ; dashed: geometric optics of the triple bounce "
                          "with the per-bounce Γ of the characteristic matrices.",
               "leg_m": leg_m, "temperature_c": temperature_c})
    return ds, dev


def weather_finish_rows(materials=WEATHER_FINISHES, budget_db: float = WEATHER_BUDGET_DB,
                        max_thickness_m: float = 3e-3, leg_m: float = 0.1) -> list[list[str]]:
    """The safe-finish table: per material the largest thickness within budget (total σ and
    the triple bounce alone), the worst loss there and where, and the grid."""
    from validation.weather import finish_limit

    rows = []
    for m in materials:
        rec = finish_limit(m, budget_db, leg_m=leg_m, max_thickness_m=max_thickness_m)
        tri = finish_limit(m, budget_db, leg_m=leg_m, max_thickness_m=max_thickness_m,
                           basis="triple")
        rows.append([m + (" (rough value)" if rec["rough_value"] else ""),
                     f"{_at_least(rec)}{rec['limit']:.0f}", f"{_at_least(tri)}{tri['limit']:.0f}",
                     f"{rec['worst_loss_db']:.2f} at {rec['worst_freq_ghz']:.2f} GHz",
                     f"{rec['grid_step_um']:.1f} µm × {rec['thickness_points']}, "
                     f"{len(rec['freqs_ghz'])} frequencies"])
    return rows


def _at_least(record: dict) -> str:
    """"≥ " where the finish stayed within budget up to the largest thickness searched."""
    return "≥ " if record["at_limit"] else ""


def run_weather(profile: str) -> SectionResult:
    """The wet-reflector figure and the safe-finish table (see above)."""
    ds, dev = weather_water_dataset()
    checks = [check_close(
        "figure: water film 0-500 µm at 76/77/79/81 GHz, 20 °C: largest |solver triple-bounce "
        "loss − GO| over the drawn curves", dev, 0.0, 1e-4, unit="dB",
        source="validation.weather.go_reference (coated_corner's six GO paths, Γ by "
               "characteristic matrices: no solver code)",
        note="at boresight the six apertures are equal and every path one length: GO is exact; "
             "the beam engine is exact PO in float64 (tolerance round-off)")]
    table = Table(
        "finishes", f"Which finishes are safe: the largest uniform thickness within "
        f"{WEATHER_BUDGET_DB:g} dB at 76-81 GHz (0.1 m trihedral, boresight, VV and HH)",
        ["material", "largest thickness, total σ [µm]", "triple bounce alone [µm]",
         "worst loss at the limit [dB]", "thickness grid"], weather_finish_rows(),
        note="First crossing of the budget: the loss of a layer on metal is not monotonic in "
             "thickness (it resonates every half wavelength in the layer), so thicker coats may "
             "pass again, and are not offered. Every grid thickness below the limit (64 per "
             "standing-wave period in the layer at 81 GHz) is within budget; the crossing is "
             "bisected. \"≥ 3000\": within budget up to 3 mm, the largest thickness searched. "
             "The total σ includes the plates' own single- and double-bounce PO return, which "
             "interferes with the triple bounce (±0.3 dB at 10 dB of loss); the triple-bounce "
             "column is geometric optics' view. Paint, powder and dust are rough values "
             "(geometry/materials.py).")
    return SectionResult(checks, {"water_film": ds}, [table])


SECTIONS: list[Section] = [
    Section("sizing", "Sizing: minimum RCS and leg length (seed chapter 2, Table 2.4, appendix A)",
            PROFILES, run_sizing),
    Section("weathering", "Weather and finishes: the wet reflector and which finishes are safe "
            "(issue 24 §6)", ("full",), run_weather),
]

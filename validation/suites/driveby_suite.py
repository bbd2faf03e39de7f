"""The drive-by simulator and the health estimate from a drive (validation/driveby/).

Quick profile (closed forms and statistical laws, plus one short drive for the figures):

* two-ray F⁴ (:mod:`validation.driveby.propagation`) against the explicit sum of the four
  monostatic paths (out and back, each direct or road-bounced, amplitudes Γ/L, phases kL) with Γ
  from Fresnel evaluated by a different route (complex Snell's law, cos θ_t = √(1 − sin²θ_i/n²)),
  V and H — float64 rounding;
* the null ranges of the two-ray pattern: the minima of the simulated F⁴ on a 1 mm grid of
  ground distances against ΔR(D_n) = nλ (Γ = −1, conductor, closed form) and, for asphalt,
  against the roots (brentq) of the stationarity condition of |1 + A e^{jχ}|², A = |Γ| R_d/R_r,
  χ = arg Γ(ψ(D)) − kΔR(D) (≈ kΔR = arg Γ − π + 2πn, with the slow variation of A kept) — an
  independent closed form with Γ by Snell's law, no fit — two grid steps;
* the radar's measurement: mean and variance of σ_measured against Qσ and (2 SNR + 1)/SNR₁²,
  detection probability against Marcum's Q (scipy's non-central χ²), false-alarm probability
  against e^{−T} — 4 standard errors;
* Brook–Evans ARL of the CUSUM against a direct simulation of Page's recursion — 4 SE;
* the radar equation of the drive against eq. 2.13 (``required_rcs_m2``) — float64 rounding;
* one short drive: the standardized residuals of σ_measured about Q σ_true F⁴ A (high-SNR
  frames) have mean 0 within 4/√n;
* the auto ray density (``rays_per_wavelength = "auto"``, Δ = l/256.8): the solver's triple
  bounce of l = 0.3 m class-m reflectors (3.33 rays/λ) against exact PO
  (:mod:`validation.laws.aperture`) at 9 directions of the drive's window — the non_orth
  suite's tolerance (6e-3 on L), which the same Δ/l carries over; the full profile adds
  l = 0.5 m at the 2.5 rays/λ floor.

Full profile adds Monte Carlo drives with known Q (a fixed calibration population of
manufactured reflectors installed on the road as i.i.d. draws — member and pose — of the p(L)
the estimators use, so the model is correctly specified; new installation errors and noise per
drive): the extended MLE's bias (0 within 4 SE) and its variance against
the Cramér–Rao bound; the thesis model's bias as findings (its model implies none); the CUSUM's
false-alarm probability within a horizon against the value it was calibrated to, and its mean
detection delay against the model's; the pattern interpolation error against direct solves
(≤ 0.02 dB, the solver's own convergence criterion); the detection distance against spacing.

Rain (issue 24, item 7; :mod:`validation.driveby.weather`), both profiles: the wet-pattern
table (films every 25 µm, cubic in dB over h) against direct coated solves (2 × 0.02 dB: the
difference of two interpolated patterns); one half-rainy drive: the standardized residuals of
σ_measured in rain about Q σ_true W F⁴ A 10^(−L_rad/10) (mean 0 within 4/√n), its dry frames
bit for bit the dry drive's. Monte Carlo drives in rain with known Q (correctly specified, as
above; films i.i.d. from the scenario's lognormal): with the weather ignored on a fully rainy
drive with a uniform film, Q̂ against Q 10^(−L_rad/10) c̄ (scale equivariance of eq. 4.29; 4 SE
plus the targets' spread of c) — and, with the film's spread, beside the thesis's Q of eq. 4.6
with L_rad inside A(t) (a finding); with the weather known (rain frames dropped; or divided by
the expected wet loss and L_rad with the film-widened p(L)) the bias of Q̂ (0 within 4 SE) on
fully and half rainy drives, and the coverage of its 95 % interval (4 binomial SE). Full: three
cases × 60 drives; quick: the uniform-film case, 10 drives.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.optimize
import scipy.stats
import xarray as xr
from scipy.constants import c

from validation.checks import SuiteResult, check_close, check_true, finding, suite
from validation.driveby import measurement, propagation

SEED = 20261215
N_SE = 4.0
SRC_FRESNEL = "Fresnel by complex Snell's law (Born & Wolf §1.5), explicit four-path sum"
SRC_APERTURE = ("validation.laws.aperture: exact PO of the triple bounce by polygon clipping and "
                "Gauss quadrature (no solver code)")


def _fresnel_snell(psi, eps, pol):
    n = np.sqrt(eps + 0j)
    cos_i = np.sin(psi)  # incidence from the normal: θ_i = π/2 − ψ
    sin_i = np.cos(psi)
    cos_t = np.sqrt(1 - (sin_i / n) ** 2)
    if pol == "H":
        return (cos_i - n * cos_t) / (cos_i + n * cos_t)
    return (n * cos_i - cos_t) / (n * cos_i + cos_t)


def _four_path_f4(d, hr, ht, f, eps, pol):
    k = 2 * np.pi * f / c
    ld, lr = np.hypot(d, ht - hr), np.hypot(d, ht + hr)
    g = _fresnel_snell(np.arctan2(ht + hr, d), eps, pol)
    paths = {"d": (1.0, ld), "r": (g, lr)}
    total = sum(ga * gb / (la * lb) * np.exp(-1j * k * (la + lb))
                for ga, la in paths.values() for gb, lb in paths.values())
    ref = np.exp(-2j * k * ld) / ld**2
    return np.abs(total / ref) ** 2


def propagation_checks() -> list:
    d = np.linspace(20.0, 250.0, 2001)
    hr, ht, f = 0.5, 2.22, 77e9
    eps = propagation.ASPHALT_PERMITTIVITY
    out = []
    for pol in ("V", "H"):
        mine = propagation.two_ray_f4(d, hr, ht, f, eps, pol)
        ref = _four_path_f4(d, hr, ht, f, eps, pol)
        out.append(check_close(
            f"two-ray F⁴ ({pol}) vs the four-path sum with Fresnel Γ by Snell's law, 20–250 m",
            float(np.max(np.abs(mine - ref))), 0.0, 1e-8, unit="1 (F⁴, absolute)",
            source=SRC_FRESNEL,
            note="the same physics by another algorithm: phases k(L_a + L_b) ~ 6e5 rad carry "
                 "~1e-10 rad of float64 rounding, |dF⁴/dphase| <= 4|F|³|Γ| < 32: 1e-8"))
    gv = propagation.fresnel(np.radians(2.0), eps, "V")
    gh = propagation.fresnel(np.radians(2.0), eps, "H")
    out.append(check_true("|Γ_H| > |Γ_V| at 2° grazing (V and H differ; Brewster far above)",
                          abs(gh) > abs(gv),
                          source="Fresnel: |Γ_V| < |Γ_H| below Brewster's angle",
                          note=f"|Γ_H| = {abs(gh):.4f}, |Γ_V| = {abs(gv):.4f} (ε = {eps})"))
    step = 1e-3
    lo_d, hi_d = 20.0, 200.0
    dd = np.arange(lo_d, hi_d, step)
    k = 2 * np.pi * f / c
    for label, e, pol in (("conductor (Γ = −1)", complex(1e12, 0), "H"),
                          ("asphalt, V", eps, "V"), ("asphalt, H", eps, "H")):
        f4 = propagation.two_ray_f4(dd, hr, ht, f, e, pol)
        i = np.flatnonzero((f4[1:-1] < f4[:-2]) & (f4[1:-1] < f4[2:])) + 1
        found = dd[i]
        if label.startswith("conductor"):
            expected = _conductor_nulls(hr, ht, f)
            src = "ΔR(D_n) = nλ solved in closed form (written out here, not propagation.py's)"
        else:
            expected = _stationary_minima(lo_d, hi_d, hr, ht, k, e, pol)
            src = ("stationarity of |1 + A e^{jχ}|², A = |Γ| R_d/R_r, χ = arg Γ − kΔR, with Γ by "
                   "Snell's law and the path lengths written out here: A χ' sin χ = "
                   "A'(A + cos χ), roots by brentq (a closed-form condition, no fit to the "
                   "simulated F⁴)")
        expected = np.sort(expected[(expected > lo_d + 2 * step) & (expected < hi_d - 2 * step)])
        err = float(np.max(np.abs(np.sort(found) - expected))) \
            if found.size == expected.size and found.size else math.inf
        out.append(check_close(
            f"two-ray null ground distances, {label}: {expected.size} nulls in 20–200 m",
            err, 0.0, 2 * step, unit="m", source=src,
            note="minima of the simulated F⁴ on a 1 mm grid (quantisation ≤ 0.5 mm) against "
                 "the closed form; the asphalt nulls sit where arg Γ(ψ(D)) and the varying "
                 "|Γ| R_d/R_r put them (20–200 m: up to 4.7 mm from ΔR = nλ, and the "
                 "|Γ_V| variation alone up to 2.0 mm from arg-Γ-only nulls); tolerance two grid "
                 "steps, fixed from the grid alone"))
    return out


def _paths(x, hr, ht):
    """Direct and road-bounced path lengths and the grazing angle (image method), m, m, rad."""
    return np.hypot(x, ht - hr), np.hypot(x, ht + hr), np.arctan2(ht + hr, x)


def _conductor_nulls(hr, ht, f):
    """Γ = −1: ΔR = √(D² + a²) − √(D² + b²) = nλ, a = h_t + h_r, b = |h_t − h_r|, gives
    √(D² + b²) = (a² − b² − (nλ)²)/(2nλ), hence D_n (orders with nλ < a − b)."""
    lam = c / f
    a, b = ht + hr, abs(ht - hr)
    n = np.arange(1, int((a - b) / lam) + 1)
    delta = n * lam
    d2 = ((a**2 - b**2 - delta**2) / (2 * delta)) ** 2 - b**2
    return np.sqrt(d2[(delta < a - b) & (d2 > 0)])


def _stationary_minima(lo, hi, hr, ht, k, eps, pol, h=1e-4):
    """Ground distances where |1 + A e^{jχ}|² is stationary with cos χ < 0 (the minima)."""
    def amp_phase(x):
        r_d, r_r, psi = _paths(x, hr, ht)
        g = _fresnel_snell(psi, eps, pol)
        return np.abs(g) * r_d / r_r, np.angle(g) - k * (r_r - r_d)

    def cond(x):
        a, chi = amp_phase(x)
        a1, chi1 = amp_phase(x + h)
        a0, chi0 = amp_phase(x - h)
        da, dchi = (a1 - a0) / (2 * h), (chi1 - chi0) / (2 * h)
        return np.sin(chi) * a * dchi - da * (a + np.cos(chi))

    xs = np.arange(lo, hi, 0.01)
    g = cond(xs)
    _, chi = amp_phase(xs)
    roots = []
    for j in np.flatnonzero(np.sign(g[1:]) != np.sign(g[:-1])):
        if np.cos(chi[j]) < 0:
            roots.append(scipy.optimize.brentq(cond, xs[j], xs[j + 1], xtol=1e-9))
    return np.array(roots)


def measurement_checks(rng) -> list:
    out = []
    n = 200_000
    snr = 10 ** 2.0
    snr1 = 3.0
    T = measurement.detection_threshold(1e-6)
    det, sig, _ = measurement.measure(rng, np.full(n, snr), snr1, 0.0)
    exp_mean, exp_var = snr / snr1, (2 * snr + 1) / snr1**2
    se = math.sqrt(exp_var / n)
    out.append(check_close("σ_measured: mean at SNR 20 dB vs Q σ (unbiased after noise "
                           "subtraction)", float(np.mean(sig)), exp_mean, N_SE * se, unit="m²",
                           source="E|a + n|² = |a|² + 1 for n ~ CN(0, 1)",
                           note=f"4 SE, SE = sqrt(Var/n) = {se:.3g}, n = {n}"))
    v = float(np.var(sig, ddof=1))
    se_v = exp_var * math.sqrt(2.0 / (n - 1)) * 1.2
    out.append(check_close("σ_measured: variance at SNR 20 dB vs (2 SNR + 1)/SNR₁²", v, exp_var,
                           N_SE * se_v, unit="m⁴", source="Var|a + n|² = 2|a|² + 1",
                           note="4 SE of a sample variance (√(2/n), ×1.2 for the excess "
                                "kurtosis of a non-central χ²₂)"))
    for snr_db in (12.0, 14.0):
        s = 10 ** (snr_db / 10)
        det, _, _ = measurement.measure(rng, np.full(n, s), 1.0, T)
        pd = float(scipy.stats.ncx2.sf(2 * T, 2, 2 * s))
        se = math.sqrt(pd * (1 - pd) / n)
        out.append(check_close(f"detection probability at SNR {snr_db:g} dB, P_fa 1e-6 vs "
                               "Marcum Q", float(det.mean()), pd, N_SE * se, unit="1",
                               source="P_d = Q₁(√(2 SNR), √(2T)) (scipy.stats.ncx2)",
                               note=f"4 binomial SE = {N_SE * se:.2g}"))
    T1 = measurement.detection_threshold(1e-2)
    det, _, _ = measurement.measure(rng, np.zeros(n), 1.0, T1)
    se = math.sqrt(1e-2 * (1 - 1e-2) / n)
    out.append(check_close("false-alarm probability (no echo) vs e^{−T}, P_fa 1e-2",
                           float(det.mean()), 1e-2, N_SE * se, unit="1",
                           source="|n|² ~ Exp(1) for n ~ CN(0, 1)", note="4 binomial SE"))
    return out


def cusum_arl_check(rng) -> list:
    from validation.driveby.health import brook_evans_arl

    mu, h, n_runs = -0.5, 3.0, 4000
    lam = rng.normal(mu, 1.0, 400_000)
    arl_be = brook_evans_arl(lam, h)
    runs = np.zeros(n_runs)
    w = np.zeros(n_runs)
    alive = np.ones(n_runs, bool)
    t = 0
    while alive.any() and t < 100_000:
        t += 1
        w[alive] = np.maximum(0.0, w[alive] + rng.normal(mu, 1.0, alive.sum()))
        hit = alive & (w >= h)
        runs[hit] = t
        alive &= ~hit
    se = runs.std(ddof=1) / math.sqrt(n_runs)
    disc = 0.05 * arl_be
    return [check_close("CUSUM ARL₀: Brook–Evans Markov chain vs direct simulation "
                        "(N(−0.5, 1) increments, h = 3)", arl_be, float(runs.mean()),
                        N_SE * se + disc, unit="targets",
                        source="Page's recursion simulated (4000 runs)",
                        note=f"4 SE of the simulated mean ({se:.3g}) plus 5 % for the chain's "
                             "400-cell discretisation (Brook & Evans: O(1/m))")]


def radar_equation_check() -> list:
    from validation.radar import radar_equation as re
    from validation.radar.config import load

    radar = load("itu-lrr")
    r = 120.0
    s_req = re.required_rcs_m2(radar.snr_req, range_m=r, peak_power_w=radar.peak_power_w,
                               gain_tx=radar.gain_tx, gain_rx=radar.gain_rx,
                               wavelength_m=re.wavelength_m(radar.freq_hz),
                               noise_figure=radar.noise_figure, bandwidth_hz=radar.bandwidth_hz,
                               pulse_s=radar.pulse_s, system_loss=radar.system_loss,
                               temperature_k=radar.temperature_k)
    snr = float(measurement.snr_per_m2(radar, r)) * s_req
    return [check_close("drive SNR of σ_req (eq. 2.13) at 120 m vs SNR_req (ITU LRR)",
                        snr / radar.snr_req, 1.0, 1e-12, unit="1",
                        source="eq. 2.13 written out independently (validation/radar)",
                        note="float64 rounding")]


def _small_cfg(km=2.0, quick=False, over=None):
    """appendix-a shortened; ``quick``: a coarse pattern (2° grid, 5 rays/λ) for speed — the
    quick checks compare the measurement with the simulated truth, not with the solver."""
    from validation.driveby.config import load

    base = {("road", "length"): km * 1e3, ("reflectors", "n_patterns"): 1,
            ("reflectors", "pattern_step"): math.radians(2.0 if quick else 1.0),
            ("estimation", "calibration_samples"): 400,
            ("estimation", "calibration_patterns"): 2 if quick else 4}
    if quick:
        base[("reflectors", "rays_per_wavelength")] = 5.0
    base.update(over or {})
    return load("appendix-a").with_overrides(base)


def drive_checks_and_figures(rng) -> tuple[list, dict]:
    from validation.driveby import health, simulate

    cfg = _small_cfg(2.0, quick=True)
    ds = simulate.simulate_drive(cfg, SEED, measure_interpolation=False)
    det = ds["detected"].values
    snr = ds["SNR"].values
    hi = det & (snr > 100.0)
    mean = ds["Q_true"].values[ds["frame_index"].values] * ds["sigma_true"].values \
        * ds["F4"].values * ds["atmosphere"].values
    sd = np.sqrt(2 * snr + 1) / ds["snr_per_m2"].values
    z = (ds["sigma_measured"].values[hi] - mean[hi]) / sd[hi]
    checks = [check_close("drive: standardized σ_measured residuals (SNR > 20 dB) have mean 0",
                          float(z.mean()), 0.0, N_SE / math.sqrt(z.size), unit="1",
                          source="σ_measured = (|z|² − 1)/SNR₁: mean Q σ F⁴ A, "
                                 "sd √(2 SNR + 1)/SNR₁",
                          note=f"4/√n, n = {z.size} frames (detection certain above 20 dB)")]
    # figure: sigma_measured against range for one pass
    mid = int(ds.sizes["reflector"]) // 2
    sel = ds["reflector_index"].values == mid
    order = np.argsort(ds["range"].values[sel])
    rng_m = ds["range"].values[sel][order]
    fig1 = xr.Dataset({
        "sigma_measured": ("range", ds["sigma_measured"].values[sel][order],
                           {"units": "m2", "label": "σ_measured (NaN: missed)",
                            "role": "samples"}),
        "sigma_expected": ("range", mean[sel][order],
                           {"units": "m2", "label": "Q σ_true F⁴ A (expected)",
                            "role": "reference"}),
        "sigma_true": ("range", ds["sigma_true"].values[sel][order],
                       {"units": "m2", "label": "σ_true (free space)"}),
    }, coords={"range": ("range", rng_m, {"units": "m", "long_name": "slant range"})})
    fig1.attrs.update(figure_kind="line", figure_x="range", figure_yscale="log",
                      figure_ylabel="σ [m²]",
                      figure_title=f"σ measured on one pass, leg {cfg['reflectors']['leg']:g} m, "
                                   "ITU LRR 76–77 GHz, two-ray road",
                      caption=f"σ_measured against range for one pass (reflector {mid}, lane "
                              f"{cfg['car']['lane']}, two-ray road, leg "
                              f"{cfg['reflectors']['leg']:g} m): the multipath fades and the "
                              "missed detections (gaps).")
    # figure: Q_hat along the road
    arrays = health.arrays_from_dataset(ds)
    ks, qe, qt = [], [], []
    for model, store in (("extended", qe), ("thesis", qt)):
        loss = health.loss_for(model, ds[f"loss_samples_{model}"].values)
        ids, yb, var = health.target_statistics(arrays, ds["sigma_measured"].values, det, model)
        ok = np.flatnonzero(np.isfinite(yb))
        for j in range(1, ok.size + 1):
            store.append(health.estimate_q(yb[ok[:j]], var[ok[:j]], loss,
                                           with_interval=False).Q_hat)
            if model == "extended":
                ks.append(float(ds["reflector_x"].values[ids[ok[j - 1]]]) / 1e3)
    n = min(len(qe), len(qt))
    fig2 = xr.Dataset({
        "Q_hat_extended": ("km", np.array(qe[:n]), {"units": "1",
                                                    "label": "Q̂, extended likelihood"}),
        "Q_hat_thesis": ("km", np.array(qt[:n]), {"units": "1",
                                                  "label": "Q̂, thesis model (F = 1)"}),
        "Q_true": ("km", np.ones(n) * cfg["radar"]["q"], {"units": "1", "label": "true Q",
                                                          "role": "reference"}),
    }, coords={"km": ("km", np.array(ks[:n]), {"units": "km",
                                               "long_name": "reflectors passed up to"})})
    q_true = float(cfg["radar"]["q"])
    fig2.attrs.update(figure_kind="line", figure_x="km", figure_yscale="linear",
                      figure_ylabel="estimate Q̂ of the radar health Q",
                      figure_title=f"Q̂ along a 2 km two-ray road, leg "
                                   f"{cfg['reflectors']['leg']:g} m, 76–77 GHz, true "
                                   f"Q = {q_true:g}",
                      caption="Q̂ along the road (multi-target MLE of eq. 4.29 over the "
                              "reflectors passed so far), two-ray road: the thesis's model "
                              "(σ' = Q L + n, F = 1) against the extended likelihood. Read "
                              "that the extended likelihood settles on the true "
                              f"Q = {q_true:g} while the thesis's model ends at "
                              f"Q̂ = {qt[n - 1]:.2f}: it has no road bounce (F = 1), so the "
                              "two-ray gain F⁴ of every frame (mean well above 1, the deep "
                              "fades missed) is read as a healthier radar. That bias is a "
                              "finding about the thesis's model, not a cornercal failure (the "
                              "driveby suite's finding records, \"thesis model … bias of "
                              "Q̂\", full profile).")
    return checks, {"driveby_sigma_vs_range": fig1, "driveby_q_along_road": fig2}


def monte_carlo_checks(rng, n_drives=60) -> tuple[list, dict]:
    """Full profile: many drives with known Q; bias/spread vs CRB; thesis-model bias; CUSUM."""
    from validation.driveby import health, simulate
    from validation.estimators.measurement_model import fisher_information
    from validation.estimators.sequential import (
        calibrate_threshold,
        detection_delay,
        per_target_llr,
    )

    q_true = 0.9
    out = []
    for prop in ("two-ray", "free-space"):
        cfg = _small_cfg(2.0, over={("propagation", "model"): prop, ("radar", "q"): q_true})
        ext, the, crbs = [], [], []
        for i in range(n_drives):
            # correctly specified: the road's reflectors are i.i.d. draws (member, pose) of the
            # calibration population the estimators' p(L) comes from
            ech = simulate.prepare(cfg, SEED + 1 + i, measure_interpolation=False,
                                   manufacturing_seed=SEED, calibration_seed=SEED,
                                   road_pool="calibration")
            r_n, r_c = (np.random.default_rng(s)
                        for s in np.random.SeedSequence([SEED, i, 7]).spawn(2))
            det, sig = simulate.observe(ech, r_n)
            if i == 0:
                cal = simulate.calibration_samples(ech, r_c, 2000)
                loss_e = health.loss_for("extended", cal["extended"])
                loss_t = health.loss_for("thesis", cal["thesis"])
            arrays = {"reflector_index": ech.refl, "sigma_nominal": ech.sigma_nominal,
                      "F4_predicted": ech.f4_predicted, "atmosphere": ech.atm,
                      "snr_per_m2": ech.snr1, "sigma_ideal_m2": ech.sigma_ideal_m2,
                      "detection_threshold": ech.threshold, "estimation": cfg["estimation"],
                      "q_variance": q_true}
            _, yb, var = health.target_statistics(arrays, sig, det, "extended")
            ext.append(health.estimate_q(yb, var, loss_e, with_interval=False).Q_hat)
            _, yb_t, var_t = health.target_statistics(arrays, sig, det, "thesis")
            the.append(health.estimate_q(yb_t, var_t, loss_t, with_interval=False).Q_hat)
            if i == 0:
                ok = np.isfinite(var)
                crbs = 1.0 / sum(fisher_information(loss_e, q_true, math.sqrt(v))
                                 for v in var[ok])
        ext, the = np.array(ext), np.array(the)
        se = ext.std(ddof=1) / math.sqrt(ext.size)
        out.append(check_close(f"extended MLE on {ext.size} simulated {prop} drives (2 km, "
                               f"Q = {q_true}): bias", float(ext.mean() - q_true), 0.0,
                               N_SE * se, unit="1", source="known Q of the simulation",
                               note=f"4 SE of the mean over drives, SE = {se:.3g}"))
        ratio = float(ext.var(ddof=1) / crbs)
        out.append(check_close(f"extended MLE on {prop} drives: variance / CRB", ratio, 1.0,
                               N_SE * math.sqrt(2.0 / (ext.size - 1)), unit="1",
                               source="Cramér–Rao bound 1/Σ I_i(Q) of eq. (4.29), per-target "
                                      "variances of the drive",
                               note="4 SE of a sample variance ratio, √(2/(n−1)); the MLE is "
                                    "efficient when the pass-mean model holds"))
        out.append(finding(f"thesis model (σ' = Q L + n, F = 1) on {prop} drives: bias of Q̂",
                           float(the.mean() - q_true), 0.0,
                           source="seed chapter 4: the MLE of Q under its measurement model "
                                  "σ' = Q L + n (eqs. 4.26-4.38), which is unbiased on its own "
                                  "data; here on the simulated drives (known Q)",
                           note="the thesis's model implies an unbiased Q̂; on a road the "
                                "aspect changes within a pass" +
                                (" and the road bounce multiplies every frame by F⁴ (mean "
                                 "≫ 1, deep fades missed)" if prop == "two-ray" else "")
                                + f"; the extended likelihood's bias is "
                                  f"{ext.mean() - q_true:+.4f}"))
    # CUSUM on the extended model: calibrated false-alarm probability and detection delay.
    # Each simulated car passes its own block of reflectors (consecutive blocks of one long
    # road), so the cars are independent: cars sharing the same reflectors would share their
    # loss factors and their false alarms would be correlated. The road is the calibration
    # population itself (road_pool="calibration": each reflector a uniform member with its own
    # pose), so the reflectors' L are i.i.d. draws of the p(L) the threshold was calibrated on.
    from validation.estimators.sequential import cusum_statistic

    n_cars, horizon, alpha, q_alarm = 300, 25, 0.1, 0.98
    spacing = 66.243
    km = n_cars * horizon * spacing / 1e3 + 0.5
    cfg = _small_cfg(km)
    ech = simulate.prepare(cfg, SEED, measure_interpolation=False, manufacturing_seed=SEED,
                           calibration_seed=SEED, road_pool="calibration")
    cal = simulate.calibration_samples(ech, rng, 2000)
    loss = health.loss_for("extended", cal["extended"])
    arrays = {"reflector_index": ech.refl, "sigma_nominal": ech.sigma_nominal,
              "F4_predicted": ech.f4_predicted, "atmosphere": ech.atm, "snr_per_m2": ech.snr1,
              "sigma_ideal_m2": ech.sigma_ideal_m2, "detection_threshold": ech.threshold,
              "estimation": cfg["estimation"]}

    def blocks(q):
        det, sig = simulate.observe(ech, rng, q_frame=np.full(ech.scene.n_frames, q))
        _, yb, var = health.target_statistics(arrays, sig, det, "extended")
        ok = np.isfinite(yb)
        yb, var = yb[ok][: n_cars * horizon], var[ok][: n_cars * horizon]
        return yb.reshape(n_cars, horizon), var.reshape(n_cars, horizon)

    yb, var = blocks(1.0)
    v_med = float(np.median(var))
    h = calibrate_threshold(rng, loss, math.sqrt(v_med), 1.0, q_alarm, alpha, horizon)
    lam = per_target_llr(yb, 1.0 / var, loss, 1.0, 1.0, q_alarm)
    fa = float(np.mean(cusum_statistic(lam).max(axis=1) >= h))
    # Tolerance, fixed a priori from two binomial laws (both known before the run):
    # (1) the count: n_cars independent cars, each alarming within the horizon with probability
    #     p(ĥ) = α if the calibration is right: SE² = α(1 − α)/n_cars;
    # (2) the threshold: ĥ is the empirical (1 − α) quantile of n_sim simulated max-W values, an
    #     order statistic X_(k), k = ⌈n_sim(1 − α)⌉; the exceedance probability it realises,
    #     1 − F(X_(k)), is Beta(n_sim − k + 1, k)-distributed: mean α, variance
    #     ≈ α(1 − α)/n_sim, whatever the law of max W.
    # SE = √(α(1 − α)(1/n_cars + 1/n_sim)) = 0.0186 for α = 0.1, 300 cars, 2000 streams; 4 SE.
    n_sim = 2000  # calibrate_threshold's default
    se = math.sqrt(alpha * (1 - alpha) * (1.0 / n_cars + 1.0 / n_sim))
    out.append(check_close(f"CUSUM on simulated healthy drives: P(false alarm within {horizon} "
                           f"reflectors) vs the calibrated α = {alpha}", fa, alpha, N_SE * se,
                           unit="1", source="calibrate_threshold on the extended model "
                                            "(validation.estimators.sequential)",
                           note=f"4 SE, SE = √(α(1−α)(1/n_cars + 1/n_sim)) = {se:.4f}, fixed "
                                "before the run: binomial SE of the count over "
                                f"{n_cars} independent cars (each passing its own reflectors, "
                                "drawn from the calibrated p(L)) plus the SE of the exceedance "
                                "probability of the threshold, an empirical quantile of "
                                f"{n_sim} simulated streams (order statistic: Beta law)"))
    yb, var = blocks(0.95)
    lam = per_target_llr(yb, 1.0 / var, loss, 1.0, 1.0, q_alarm)
    w = cusum_statistic(lam)
    hit = (w >= h).any(axis=1)
    delay = np.argmax(w >= h, axis=1)[hit] + 1.0
    model = detection_delay(rng, loss, math.sqrt(v_med), 1.0, q_alarm, h, [0.95], n_sim=2000,
                            max_targets=horizon)
    se_d = math.hypot(delay.std(ddof=1) / math.sqrt(delay.size),
                      float(model["mean_delay_se"][0]))
    out.append(check_close("CUSUM on simulated drives at Q = 0.95: mean detection delay vs the "
                           "model's", float(delay.mean()), float(model["mean_delay"][0]),
                           N_SE * se_d, unit="reflectors",
                           source="detection_delay (validation.estimators.sequential)",
                           note="4 combined SE of the two Monte Carlo means (alarms within "
                                f"{horizon} reflectors on both sides)"))
    return out, {}


def interpolation_check() -> list:
    from validation.driveby import simulate

    cfg = _small_cfg(1.0, over={("reflectors", "pattern_step"): None,
                                ("estimation", "calibration_patterns"): 1})
    ech = simulate.prepare(cfg, SEED, measure_interpolation=True)
    e = ech.info["interp_error_db_max"]
    return [check_close("cached pattern (bicubic, step λ/4l) vs direct solves at 8 random "
                        "in-window directions: max |Δσ|", e, 0.0, 0.02, unit="dB",
                        source="rcs_solver.solve at the same directions",
                        note="the interpolation may add at most the solver's own convergence "
                             "criterion (10 → 20 rays/λ: 0.02 dB)")]


#: Legs of the auto-density check: 0.3 m (3.33 rays/λ, Δ/l of the reference) and 0.5 m (the
#: 2.5 rays/λ floor: Δ/l below the reference's).
AUTO_DENSITY_LEGS_M = (0.3, 0.5)


def auto_density_comparison(leg_m: float, n_units: int = 3, tolerance_class: str = "m",
                            seed: int = SEED) -> dict:
    """Solver triple bounce at the auto ray density against exact PO, in the drive's window.

    ``n_units`` reflectors manufactured to ``tolerance_class`` (ISO 2768-1: dihedral errors and
    legs uniform within the limits of this leg) and the perfect one, solved at
    :func:`validation.driveby.reflectors.auto_rays_per_wavelength` on 3 × 3 directions at 10,
    50 and 90 % of the drive's angular window (appendix-a, this leg); the exact PO model
    :mod:`validation.laws.aperture` (polygon clipping and quadrature, no solver code) at the
    same directions. Returns the max |L_solver − L_model| (L = σ₃/σ₃,perfect at the same
    direction, VV and HH), the max relative error of the perfect reflector's σ₃, the density
    and the number of comparisons.
    """
    from geometry import build_mesh
    from geometry.targets import Trihedral
    from rcs_solver import solve
    from validation.driveby import reflectors, road, simulate
    from validation.driveby.config import load
    from validation.laws import aperture
    from validation.radar.config import load as load_radar

    cfg = load("appendix-a").with_overrides({("reflectors", "leg"): leg_m,
                                             ("reflectors", "tolerance_class"): tolerance_class})
    scene = road.build_scene(cfg, load_radar(cfg.radar_preset_path))
    f = scene.freq_hz
    th_w, ph_w = simulate.angular_window(scene, cfg["reflectors"], c / f / (4.0 * leg_m))
    frac = np.array([0.1, 0.5, 0.9])
    th = th_w[0] + frac * (th_w[-1] - th_w[0])
    ph = ph_w[0] + frac * (ph_w[-1] - ph_w[0])
    rpw = reflectors.auto_rays_per_wavelength(leg_m, f)
    units = reflectors.draw_manufactured(np.random.default_rng(seed), n_units,
                                         cfg["reflectors"])

    def solver_o3(legs, errs):
        ds = solve(build_mesh(Trihedral(legs_m=legs, dihedral_errors_rad=errs)), f, th, ph,
                   rays_per_wavelength=rpw)
        s3 = ds.sigma_order_m2.sel(order="3").isel(freq=0).values  # theta, phi, rx, tx
        return np.stack([s3[..., 0, 0], s3[..., 1, 1]], axis=-1)

    def model_o3(legs, errs):
        t = Trihedral(legs_m=legs, dihedral_errors_rad=errs)
        return np.array([[np.diag(aperture.triple_bounce_sigma_m2(t, f, a, b)).real
                          for b in ph] for a in th])

    perfect = ((leg_m,) * 3, (0.0, 0.0, 0.0))
    ref_s, ref_m = solver_o3(*perfect), model_o3(*perfect)
    worst = 0.0
    for u in units:
        ls = solver_o3(u.legs_m, u.dihedral_errors_rad) / ref_s
        lm = model_o3(u.legs_m, u.dihedral_errors_rad) / ref_m
        worst = max(worst, float(np.abs(ls - lm).max()))
    return {"max_abs_dL": worst, "perfect_rel_error": float(np.abs(ref_s / ref_m - 1).max()),
            "rays_per_wavelength": rpw, "comparisons": int(n_units * th.size * ph.size * 2),
            "theta_deg": np.degrees(th), "phi_deg": np.degrees(ph)}


def auto_density_checks(legs_m=AUTO_DENSITY_LEGS_M) -> list:
    """:func:`auto_density_comparison` at each leg of ``legs_m`` as checks (~2 s each)."""
    from validation.suites.non_orth_suite import GRID_NOISE_L

    out = []
    for leg in legs_m:
        r = auto_density_comparison(leg)
        where = (f"θ {r['theta_deg'][0]:.1f}–{r['theta_deg'][-1]:.1f}°, φ "
                 f"{r['phi_deg'][0]:.1f}–{r['phi_deg'][-1]:.1f}°")
        reason = ("the tube integral is exact for the linear phase over a flat footprint, so "
                  "the grid error comes from tubes cut by plate edges, ∝ Δ/l; the auto density "
                  "keeps Δ/l ≤ that of l = 0.1 m at 10 rays/λ, where the solver's ray-grid "
                  "noise is ±0.3 % of σ (±0.6 % on a ratio of two: the non_orth tolerance), "
                  "so the same tolerance holds")
        out.append(check_close(
            f"auto ray density, l = {leg:g} m ({r['rays_per_wavelength']:.2f} rays/λ), 3 "
            f"class-m reflectors × 9 directions of the drive's window ({where}): max |L_solver "
            "− L_exact PO|, triple bounce, VV and HH", r["max_abs_dL"], 0.0, GRID_NOISE_L,
            unit="1 (σ₃/σ₃,perfect)", source=SRC_APERTURE, note=reason))
        out.append(check_close(
            f"auto ray density, l = {leg:g} m: perfect reflector's σ₃ vs exact PO at the same 9 "
            "directions, max relative error", r["perfect_rel_error"], 0.0, 3e-3, unit="1",
            source=SRC_APERTURE, note="±0.3 %: the ray-grid noise of σ at the reference Δ/l "
                                      "(l = 0.1 m, 10 rays/λ; docs/validation.md §1)"))
    return out


def detection_distance_figure() -> dict:
    from validation.driveby import deploy
    from validation.driveby.config import load

    cfg = load("appendix-a")
    rows = deploy.design_table(cfg, [0.1, 0.15], [66.243, 200.0, 500.0], ["m"], q_alarm=0.8,
                               false_alarms_per_1e6_km=1.0, seed=SEED, q_degraded=0.8,
                               n_cars=100, max_km=10.0, n_patterns=2, calibration_patterns=4)
    legs = sorted({r["leg_m"] for r in rows})
    sp = sorted({r["spacing_m"] for r in rows})
    mean = np.full((len(legs), len(sp)), np.nan)
    for r in rows:
        v = r["detection_km_mean_of_alarmed"]
        mean[legs.index(r["leg_m"]), sp.index(r["spacing_m"])] = np.nan if v is None else v
    ds = xr.Dataset({"detection_km_mean": (("leg", "spacing"), mean,
                                           {"units": "km", "label": "mean detection distance"})},
                    coords={"leg": ("leg", legs, {"units": "m", "long_name": "leg l"}),
                            "spacing": ("spacing", sp, {"units": "m",
                                                        "long_name": "reflector spacing"})})
    ds.attrs.update(figure_kind="line", figure_x="spacing", figure_series="leg",
                    figure_ylabel="distance to the CUSUM alarm [km]",
                    figure_title="Detection distance after a drop to Q = 0.8, ITU LRR 76–77 GHz, "
                                 "tolerance class m, 1 false alarm per 10⁶ km",
                    caption="distance driven from the degradation (Q = 0.8) to the CUSUM alarm "
                            "against the reflector spacing, one line per leg (tolerance class m, "
                            "1 false alarm per 10⁶ km). Read how much sooner a denser or larger "
                            f"reflector line raises the alarm ({len(sp)} spacings × {len(legs)} "
                            "legs, drawn as points).")
    return {"driveby_detection_vs_spacing": ds}


@suite("driveby", "Drive-by: the calibration scheme simulated on a road")
def run(profile: str) -> SuiteResult:
    rng = np.random.default_rng(SEED)
    checks = propagation_checks() + measurement_checks(rng) + cusum_arl_check(rng) \
        + radar_equation_check()
    drive_checks, figures = drive_checks_and_figures(rng)
    checks += drive_checks
    # the auto ray density: l = 0.3 m in both profiles (~2 s), the 2.5 rays/λ floor in full
    checks += auto_density_checks(AUTO_DENSITY_LEGS_M[:1] if profile == "quick"
                                  else AUTO_DENSITY_LEGS_M)
    if profile == "full":
        mc, _ = monte_carlo_checks(rng)
        checks += mc + interpolation_check()
        figures.update(detection_distance_figure())
    # rain (issue 24, item 7): the wet table and the wet echo in both profiles (~8 s); the
    # Monte Carlo of Q̂ with the weather ignored / dropped / corrected: 3 cases × 60 drives in
    # full, the uniform-film case with 10 drives in quick
    checks += wet_table_check() + rain_measurement_checks()
    rain_mc, rain_fig = (rain_monte_carlo_checks(60) if profile == "full" else
                         rain_monte_carlo_checks(10, RAIN_CASES[:1], 500))
    checks += rain_mc
    figures.update(rain_fig)
    return SuiteResult(checks, figures)


# --- rain (issue 24, item 7): the wet reflector, the wet radome, Q̂ with and without weather ---

#: True radar health of the rain Monte Carlo drives.
RAIN_Q_TRUE = 0.9


def _rain_cfg(rain, sigma_ln: float, km: float = 2.0):
    """A short quick-grid road (2° patterns: the estimator, not the solver, is under test)
    in the rain ``rain`` with films of spread ``sigma_ln``, Q = :data:`RAIN_Q_TRUE`."""
    return _small_cfg(km, quick=True, over={("weather", "rain"): rain,
                                            ("weather", "film_sigma_ln"): sigma_ln,
                                            ("radar", "q"): RAIN_Q_TRUE})


def _rain_arrays(ech, cfg) -> tuple[dict, dict]:
    """(arrays of health.target_statistics with q_variance = Q_true, what the radar knows of
    the weather per sample)."""
    arrays = {"reflector_index": ech.refl, "sigma_nominal": ech.sigma_nominal,
              "F4_predicted": ech.f4_predicted, "atmosphere": ech.atm,
              "snr_per_m2": ech.snr1, "sigma_ideal_m2": ech.sigma_ideal_m2,
              "detection_threshold": ech.threshold, "estimation": cfg["estimation"],
              "q_variance": RAIN_Q_TRUE}
    r = ech.rain
    return arrays, {"rain": r.sample_rain, "wet_expected": r.wet_expected, "radome": r.radome}


def wet_table_check() -> list:
    """The wet-pattern table (λ/4l grid, 25 µm film steps, cubic in dB over h) against direct
    coated solves at random off-node films, directions and polarizations."""
    from geometry import build_mesh
    from geometry.coating import coat_all
    from geometry.materials import Layer
    from geometry.targets import Trihedral
    from rcs_solver.api import solve_method
    from rcs_solver.dataset import total_amplitude
    from validation.driveby import reflectors
    from validation.driveby import weather as wx

    f = 76.5e9
    w = {"film_median": 60e-6, "film_sigma_ln": 0.5, "temperature_c": 20.0}
    m = reflectors.Manufactured((0.1002, 0.0999, 0.1001), (1e-4, -3e-4, 2e-4))
    step = math.degrees(c / f / (4 * 0.1))
    th = np.radians(np.arange(46.0, 64.0 + 1e-9, step))
    ph = np.radians(np.arange(30.0, 60.0 + 1e-9, step))
    nodes = wx.table_thicknesses(w)
    tab = wx.WetTable(nodes, [reflectors.solve_wet_pattern(m, f, th, ph, h, 20.0, 10.0, "beams")
                              for h in nodes])
    rng = np.random.default_rng(SEED + 24)
    n = 12
    tt, pp = rng.uniform(th[1], th[-2], n), rng.uniform(ph[1], ph[-2], n)
    hh = rng.uniform(5e-6, nodes[-1], n)
    roll = rng.uniform(0.0, 2 * np.pi, n)
    a = np.stack([np.cos(roll), np.sin(roll)], axis=1)
    got = tab.loss_db(hh, tt, pp, a)
    mesh = build_mesh(Trihedral(legs_m=m.legs_m, dihedral_errors_rad=m.dihedral_errors_rad))

    def co(coating, i):
        sol = solve_method(mesh, f, [tt[i]], [pp[i]], method="beams", coating=coating)
        s = total_amplitude(sol.s_order, sol.orders)[0, 0, 0]
        return abs(a[i] @ s @ a[i]) ** 2

    ref = np.array([10 * np.log10(co(None, i) / co(coat_all(mesh.faces, (Layer("water", hh[i]),),
                                                             20.0), i)) for i in range(n)])
    return [check_close(
        f"wet-pattern table (λ/4l grid, {nodes.size} films 0–{nodes[-1] * 1e6:.0f} µm, cubic in "
        f"dB over h) vs direct coated solves at {n} random films, directions and "
        f"polarizations: max |Δ loss| (loss {ref.min():.2f}–{ref.max():.2f} dB)",
        float(np.max(np.abs(got - ref))), 0.0, 2 * 0.02, unit="dB",
        source="rcs_solver.solve_method with geometry.coating.coat_all(water:h) at the same "
               "direction and film (no table)",
        note="the loss is the dB difference of two interpolated patterns (dry and wet), each "
             "held to the dry pattern's interpolation criterion (0.02 dB, the solver's own "
             "10 → 20 rays/λ convergence; the driveby interpolation check): at most 2 × 0.02 "
             "dB; the spline over h alone adds ≤ 0.002 dB at 25 µm steps (measured at three "
             "directions, 0–500 µm)")]


def rain_measurement_checks() -> list:
    """One short half-rainy drive: the echo in rain is the wet pattern's and L_rad's."""
    from validation.driveby import simulate

    half = ((15.0, 35.0),)
    cfg = _rain_cfg(half, 0.5, km=1.5)
    ech = simulate.prepare(cfg, SEED, measure_interpolation=False)
    dry = simulate.prepare(cfg.with_overrides({("weather", "rain"): ()}), SEED,
                           measure_interpolation=False)
    r = ech.rain
    wet = r.sample_rain
    rng = np.random.default_rng(SEED + 7)
    det, sig = simulate.observe(ech, rng)
    snr = ech.snr()
    hi = det & wet & (snr > 100.0)
    mean = ech.q_frame[ech.frame] * ech.sigma_true * r.wet * r.radome * ech.f4 * ech.atm
    sd = np.sqrt(2 * snr + 1) / ech.snr1
    z = (sig[hi] - mean[hi]) / sd[hi]
    same_dry = bool(np.array_equal(snr[~wet], dry.snr()[~wet]))
    ratio = float(np.max(np.abs(snr[wet] / dry.snr()[wet]
                                / (r.wet[wet] * 10 ** (-cfg["weather"]["radome_loss_db"] / 10))
                                - 1.0)))
    return [
        check_close("rain: standardized σ_measured residuals in rain frames (SNR > 20 dB) about "
                    "Q σ_true W F⁴ A 10^(−L_rad/10) have mean 0", float(z.mean()), 0.0,
                    N_SE / math.sqrt(z.size), unit="1",
                    source="σ_measured = (|z|² − 1)/SNR₁ with the wet echo: mean Q σ W F⁴ A/L_rad",
                    note=f"4/√n, n = {z.size} rain frames (detection certain above 20 dB)"),
        check_true("rain: the dry frames of a half-rainy drive have the dry drive's SNR bit for "
                   "bit, the rain frames the dry SNR × W × 10^(−L_rad/10)",
                   same_dry and ratio < 1e-12,
                   source="the weather's draws come from their own stream "
                          "(SeedSequence([seed, 2])); the scenario's L_rad",
                   note=f"max relative deviation of the rain frames {ratio:.2g} (float64 "
                        f"rounding: < 1e-12); {int(wet.sum())} of {wet.size} sightings in rain"),
    ]


#: The rain Monte Carlo's cases: (label, rain periods, film_sigma_ln).
RAIN_CASES = (("uniform film, all rain", ((0.0, math.inf),), 0.0),
              ("film spread 0.5, all rain", ((0.0, math.inf),), 0.5),
              ("film spread 0.5, rain 20–40 s", ((20.0, 40.0),), 0.5))


def rain_monte_carlo_checks(n_drives: int = 60, cases=RAIN_CASES, n_calibration: int = 2000
                            ) -> tuple[list, dict]:
    """Drives with known Q in rain: Q̂ with the weather ignored, dropped and corrected.

    Correctly specified (the road's reflectors are i.i.d. members and poses of the calibration
    population, the films i.i.d. draws of the scenario's lognormal), new installation errors,
    films and noise per drive; the estimators' weights at Q_true (data-independent)."""
    from validation.driveby import health, simulate

    out = []
    lrad_db = float(_rain_cfg((), 0.0)["weather"]["radome_loss_db"])
    lrad = 10 ** (-lrad_db / 10)
    results: dict = {}
    covered = []
    for label, rain, sig_ln in cases:
        cfg = _rain_cfg(rain, sig_ln)
        rec = {"ignore": [], "drop": [], "correct": [], "pred": [], "spread": [], "mean_w": []}
        for i in range(n_drives):
            ech = simulate.prepare(cfg, SEED + 1 + i, measure_interpolation=False,
                                   manufacturing_seed=SEED, calibration_seed=SEED,
                                   road_pool="calibration")
            r_n, r_c, r_w = (np.random.default_rng(s)
                             for s in np.random.SeedSequence([SEED, i, 24]).spawn(3))
            det, sig = simulate.observe(ech, r_n)
            if i == 0:
                loss = health.loss_for("extended", simulate.calibration_samples(
                    ech, r_c, n_calibration)["extended"])
                loss_w = health.loss_for("extended", simulate.wet_calibration_samples(
                    ech, r_w, n_calibration)["extended"])
            arrays, wxd = _rain_arrays(ech, cfg)
            for mode in ("ignore", "drop", "correct"):
                arr, d, wet_t = health.weather_arrays(arrays, det, wxd, mode)
                _, yb, var = health.target_statistics(arr, sig, d, "extended")
                groups = None if wet_t is None else (loss, loss_w, wet_t)
                e = health.estimate_q_weather(yb, var, loss, 0.95, groups,
                                              with_interval=(mode == "correct"))
                rec[mode].append(e.Q_hat)
                if mode == "correct":
                    covered.append(e.interval[0] <= RAIN_Q_TRUE <= e.interval[1])
            # the prediction of the rain-ignored Q̂: each target's noise-free statistic in rain
            # over its dry one, c_t = Σ w r W / Σ w r (used frames, the ignore estimator's w)
            w, used = health.pass_weights(ech.sigma_nominal, ech.f4_predicted, ech.atm,
                                          ech.snr1, ech.sigma_ideal_m2, ech.threshold,
                                          cfg["estimation"], RAIN_Q_TRUE)
            rr = ech.sigma_true / ech.sigma_nominal
            wu = np.where(used, w, 0.0)
            num = np.bincount(ech.refl, wu * rr * ech.rain.wet)
            den = np.bincount(ech.refl, wu * rr)
            ok = den > 0
            ct = num[ok] / den[ok]
            rec["pred"].append(RAIN_Q_TRUE * lrad * float(ct.mean()))
            rec["spread"].append(RAIN_Q_TRUE * lrad * float(ct.max() - ct.min()) / 2)
            rec["mean_w"].append(float(ct.mean()))
        results[label] = {k: np.array(v) for k, v in rec.items()}
    labels = [lab for lab, _, _ in cases]
    # (1) rain ignored, uniform film, every frame in rain: Q̂ = Q 10^(−L_rad/10) c̄
    res = results[RAIN_CASES[0][0]]
    d = res["ignore"] - res["pred"]
    se = d.std(ddof=1) / math.sqrt(d.size)
    slack = float(res["spread"].mean())
    out.append(check_close(
        f"rain ignored (uniform 60 µm film, L_rad {lrad_db:g} dB, all rain, {n_drives} drives, "
        f"Q = {RAIN_Q_TRUE}): Q̂ − Q 10^(−L_rad/10) c̄, c̄ the mean wet factor of the targets' "
        f"passes ({10 * np.log10(res['mean_w'].mean()):+.3f} dB)", float(d.mean()), 0.0,
        N_SE * se + slack, unit="1",
        source="scale equivariance of eq. (4.29) (Q and L enter only as Q L_i): a loss factor c "
               "common to every target moves Q̂ to c Q̂; c from the simulation's true W",
        note=f"4 SE of the mean difference over drives (SE = {se:.3g}) plus half the spread of "
             f"the targets' c_t (mean {slack:.2g}: the factor is common only to that precision); "
             f"mean Q̂ {res['ignore'].mean():.4f}, predicted {res['pred'].mean():.4f}: the "
             "estimator that ignores the weather reads the rain as a radar at "
             f"{res['ignore'].mean() / RAIN_Q_TRUE:.3f} of its health"))
    spread_case = RAIN_CASES[1][0]
    if spread_case in results:
        r1 = results[spread_case]
        out.append(finding(
            "rain ignored, film spread 0.5 (median 60 µm), all rain: Q̂ beside the thesis's "
            "Q of eq. 4.6 with L_sys = L_rad inside A(t) (Q 10^(−L_rad/10))",
            float(r1["ignore"].mean()), RAIN_Q_TRUE * lrad,
            source="seed eqs. 2.12, 4.3, 4.6: the wet radome is part of A(t), hence of Q",
            note="cornercal's Q is the radar's health without the weather; the rain-ignored Q̂ "
                 "also carries the reflectors' wet loss: predicted to first order "
                 f"{r1['pred'].mean():.4f} (Q 10^(−L_rad/10) c̄, c̄ = "
                 f"{10 * np.log10(r1['mean_w'].mean()):+.3f} dB; the films' spread makes the "
                 "targets' c_t differ, so the first order is not exact)"))
    # (2) weather known: unbiased, fully rainy (correct) and half rainy (drop, correct)
    for label, mode in ((labels[i], m) for i, lab in enumerate(labels)
                        for m in (("drop", "correct") if cases[i][1][0][1] < math.inf
                                  else ("correct",))):
        q = results[label][mode]
        se = q.std(ddof=1) / math.sqrt(q.size)
        what = "rain frames dropped" if mode == "drop" else \
            "rain frames divided by E_h[W] and L_rad, film-widened p(L)"
        out.append(check_close(
            f"weather known ({what}), {label}, {n_drives} drives: bias of Q̂",
            float(q.mean() - RAIN_Q_TRUE), 0.0, N_SE * se, unit="1",
            source="known Q of the simulation; road's films from the scenario's lognormal, "
                   "the estimator's p(L) from the same distribution (correctly specified)",
            note=f"4 SE of the mean over drives, SE = {se:.3g}; rain ignored on the same "
                 f"drives: {results[label]['ignore'].mean() - RAIN_Q_TRUE:+.4f}"))
    cov = np.array(covered, float)
    se_c = math.sqrt(0.95 * 0.05 / max(cov.size, 1))
    if cov.size >= 30:  # fewer intervals make a coverage check without power (quick profile)
        out.append(check_close(
            f"weather known (corrected): coverage of Q̂'s 95 % interval over {cov.size} drives "
            f"({len(cases)} rain cases)", float(cov.mean()), 0.95, N_SE * se_c, unit="1",
            source="nominal level of eq. 4.29's likelihood-ratio interval (the loss model is the "
                   "road's: no loss-model term)",
            note=f"4 binomial SE, SE = √(0.95·0.05/n) = {se_c:.3f}, fixed before the run"))
    modes = ("ignore", "drop", "correct")
    fig = xr.Dataset(
        {"Q_hat_mean": (("case", "estimator"),
                        np.array([[results[lab][m].mean() for m in modes] for lab in labels]),
                        {"units": "1", "label": "mean Q̂ over drives"})},
        coords={"case": ("case", labels, {"long_name": "rain scenario (film, periods)"}),
                "estimator": ("estimator", ["rain ignored", "rain frames dropped",
                                            "weather corrected"], {"long_name": "estimator"})})
    fig.attrs.update(figure_kind="bar",
                     figure_title=f"Q̂ in light rain (L_rad {lrad_db:g} dB, films ~60 µm), true "
                                  f"Q = {RAIN_Q_TRUE:g}, {n_drives} drives per case",
                     caption="mean Q̂ of the extended likelihood over simulated drives in rain "
                             f"(true Q = {RAIN_Q_TRUE:g}), three ways: the weather ignored (rain "
                             "read as a failing radar: Q̂ falls by L_rad and the reflectors' "
                             "wet loss), rain frames dropped (no bar when every frame is wet) "
                             "and rain frames corrected by the expected wet loss and L_rad "
                             "with the film-widened p(L). Read that both weather-aware "
                             "estimators sit at the true Q.")
    return out, {"driveby_rain_q_hat": fig}

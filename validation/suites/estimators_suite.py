"""Chapter 4 in the report: estimators of radar health Q, their Monte Carlo behaviour, checks.

The studies are those of :mod:`validation.estimators.evaluation` (the seed's Figures 4.1–4.12
and the multi-target extension); this suite picks their sizes per profile, labels the datasets
for the report's figures and turns statistical facts into checks. Every expected value is a
closed form or a law of statistics (the delta method, the information identity E[S²] = I, the
asymptotic efficiency of the MLE, binomial coverage, the single-target floor); every tolerance is
4 standard errors of the Monte Carlo statistic, the SE computed from the trials themselves
(std of the squared errors / √n) or from a closed form, so a correct estimator fails one such
check in ~16 000. Where the seed states something the statistics contradict (one target's error
has mean ≈ 0 and shrinks with N), the seed's number is a :func:`~validation.checks.finding`
beside the checked value.

Checks (both profiles):

* MoM ȳ/E[L] at N = 250: MSE / exact variance Q² Var(L)/(N E[L]²) (the estimator is linear).
* MoM skewness (4.13) at N = 8000: MSE / delta-method variance (asymptotic in N; at N = 2000
  the O(1/N) term was −8 %, so it is checked where that term is ~4× smaller).
* MLE, one target: 95 % interval coverage at 10, 20, 30 dB (binomial SE).
* MLE, one target, N = 500 repeats: bias against the floor −Q(1 − E[L]) — with the seed's
  E[Q_err] ≈ 0 as a finding.
* Multi-target (eq. 4.29), K = 20 targets × 10 repeats, SNR 30 dB: the information identity
  E[S²] = I(Q) on every target's score (tests the Fisher-information quadrature) and the MLE's
  MSE / CRB with the score as control variate.
* Pooled ȳ/E[L] at K = 10 targets: MSE / exact variance (Q² Var(L) + s²/N)/(K E[L]²).

Quick profile: about 18 s on 2 cores (the figures' multi-target study at 80 trials). Full
profile: every study of ``run_all`` at 500 trials for the figures, the same checks, and the
MAP's floor beside the seed's Fig. 4.9.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.stats

from validation.checks import SuiteResult, check_close, finding, suite

SEED = 20261213
SRC4 = "seed chapter 4"
DEG = math.pi / 180
SIGMA_PHI_RAD = 3.0 * DEG  # the seed's σ_φ of §4.3–4.4
SNR_DB = 30.0              # the seed's SNR of Figs. 4.3, 4.7–4.12
N_REPEATS = 10             # the seed's N of Figs. 4.6–4.11
Q_TRUE = 1.0
N_SE = 4.0                 # every tolerance: 4 standard errors

LEGEND = {
    "mse": ("mean squared error", ""),
    "variance": ("variance", ""),
    "crb": ("Cramér–Rao bound", "reference"),
    "predicted_variance": ("delta-method variance", "reference"),
    "mse_pooled_single": ("mean of single-target MLEs", ""),
    "mse_mom_mean": ("pooled ȳ/E[L]", ""),
}


#: Words and units of the sweeps' coordinates on a figure's axes.
COORDS = {
    "snr_db": {"long_name": "SNR per measurement", "units": "dB"},
    "n_obs": {"long_name": "observations n", "units": "1"},
    "n_repeats": {"long_name": "repeated measurements N per target", "units": "1"},
    "n_targets": {"long_name": "targets K", "units": "1"},
    "sigma_phi_rad": {"long_name": "azimuth spread σ_φ", "units": "rad"},
    "prior_std": {"long_name": "prior standard deviation of Q", "units": "1"},
    "prior_mean": {"long_name": "prior mean of Q", "units": "1"},
    "Q_true": {"long_name": "true Q", "units": "1"},
    "Q": {"long_name": "radar health Q", "units": "1"},
    "delta_L": {"long_name": "grid step ΔL of the loss", "units": "1"},
    "estimator": {"long_name": "estimator"},
}


def _case(ds) -> str:
    """The quantities a sweep holds fixed, for its figure's title."""
    parts = []
    for key, text in (("snr_db", "SNR {:g} dB"), ("n_repeats", "N = {:g}"),
                      ("sigma_phi_rad", "σ_φ = {:g}°"), ("Q_true", "Q = {:g}")):
        v = ds.attrs.get(key)
        if v is not None and key not in ds.dims:
            try:
                v = float(v)
            except (TypeError, ValueError):
                continue
            parts.append(text.format(v / DEG if key == "sigma_phi_rad" else v))
    return ", ".join(parts)


def _label(ds, kind: str, x: str, variables: str, caption: str, yscale: str = "linear",
           ylabel: str = "squared error of Q̂ [1]", title: str = ""):
    ds.attrs.update(figure_kind=kind, figure_x=x, figure_vars=variables, caption=caption,
                    figure_yscale=yscale, figure_ylabel=ylabel)
    case = _case(ds)
    ds.attrs["figure_title"] = (title or caption.split(":")[0]) + (f" ({case})" if case else "")
    for name, (label, role) in LEGEND.items():
        if name in ds:
            ds[name].attrs["label"] = label
            if role:
                ds[name].attrs["role"] = role
    for name, attrs in COORDS.items():
        if name in ds.coords:
            ds[name].attrs.update({k: v for k, v in attrs.items()
                                   if k not in ds[name].attrs or k == "long_name"})
    return ds


def _loss():
    from validation.estimators.loss_distributions import thesis_azimuth_loss

    return thesis_azimuth_loss(SIGMA_PHI_RAD)


def _beta_moments(loss) -> tuple[float, float, float]:
    """(E[L], Var(L), excess kurtosis of L) from scipy's beta, not from the code under test."""
    mean, var, kurt = scipy.stats.beta(loss.alpha, loss.beta).stats(moments="mvk")
    return float(mean), float(var), float(kurt)


def _mse_ratio_check(name, err, reference, *, source, note):
    """mean(err²)/reference = 1 within 4 SE, SE = std(err²)/(√n · reference) from the trials."""
    err = np.asarray(err, float)
    err = err[np.isfinite(err)]
    n = err.size
    sq = err**2
    se = float(sq.std(ddof=1)) / math.sqrt(n) / reference
    return check_close(name, float(sq.mean()) / reference, 1.0, N_SE * se, unit="1",
                       source=source,
                       note=f"4 SE of the MSE estimate, SE = std(err²)/√n = {se:.3f} from the "
                            f"{n} trials themselves. " + note)


# --------------------------------------------------------------------------------------------
# Method of moments (noise-free, N independent targets, §4.2)


def mom_checks(rng, n_mean: int = 250, n_skew: int = 8000, reps_mean: int = 4000,
               reps_skew: int = 1000) -> list:
    """ȳ/E[L] against its exact variance; eq. (4.13) against the delta method at large N."""
    from validation.estimators.moments import mom_vectorized, predicted_variance

    loss = _loss()
    mean_l, var_l, _ = _beta_moments(loss)
    y = Q_TRUE * loss.rvs((reps_mean, n_mean), rng)
    exact = Q_TRUE**2 * var_l / (n_mean * mean_l**2)
    out = [_mse_ratio_check(
        f"MoM ȳ/E[L]: MSE / exact variance Q² Var(L)/(N E[L]²) at N = {n_mean} (noise-free)",
        mom_vectorized("mom-mean", y, loss) - Q_TRUE, exact,
        source="linear estimator: Var(ȳ)/E[L]² exactly; Var, E of scipy.stats.beta",
        note=f"{reps_mean} repetitions, σ_φ = 3°, Q = {Q_TRUE:g}.")]
    y = Q_TRUE * loss.rvs((reps_skew, n_skew), rng)
    out.append(_mse_ratio_check(
        f"MoM skewness (4.13): MSE / delta-method variance at N = {n_skew} (noise-free)",
        mom_vectorized("mom-skewness", y, loss) - Q_TRUE,
        predicted_variance("mom-skewness", loss, Q_TRUE, n_skew),
        source="eqs. 4.13, 4.15-4.18; delta method on the sample central moments",
        note=f"{reps_skew} repetitions. The delta method is the O(1/N) term; its O(1/N²) "
             "correction (−8 % at N = 2000) falls ~4× by N = 8000 and is not in the tolerance."))
    return out


# --------------------------------------------------------------------------------------------
# One target measured N times (§4.4): coverage, and the floor the seed does not see


def coverage_checks(snr) -> list:
    """95 % interval coverage of the one-target MLE at each SNR of ``snr``."""
    n_tr = snr.sizes["trial"]
    out = []
    for i, v in enumerate(snr.snr_db.values):
        cov = float(snr.coverage.isel(snr_db=i))
        se = math.sqrt(0.95 * 0.05 / n_tr)
        out.append(check_close(
            f"MLE 95 % interval coverage, one target, SNR {v:g} dB", cov, 0.95, N_SE * se,
            unit="1", source=SRC4 + " (eq. 4.38); exact Neyman interval of the ȳ cdf",
            note=f"4 binomial SE, √(0.95·0.05/n) = {se:.3f} at n = {n_tr} trials"))
    return out


def floor_checks(ds, method: str = "mle") -> list:
    """One target, many repeats: bias → −Q(1 − E[L]) (the seed: E[Q_err] ≈ 0)."""
    loss = _loss()
    mean_l, _, _ = _beta_moments(loss)
    i = int(np.argmax(ds.n_repeats.values))
    n_rep = int(ds.n_repeats.values[i])
    err = np.asarray(ds.Q_err.isel(n_repeats=i).values, float)
    err = err[np.isfinite(err)]
    n = err.size
    s = float(ds.attrs.get("Q_true", Q_TRUE)) * 10 ** (-float(ds.attrs["snr_db"]) / 20)
    sd_ybar = s / math.sqrt(n_rep)
    se = float(err.std(ddof=1)) / math.sqrt(n)
    floor_bias = -Q_TRUE * (1.0 - mean_l)
    bias = float(err.mean())
    name = f"{method.upper()}, one target, N = {n_rep} repeats: bias"
    check = check_close(
        f"{name} vs the single-target floor −Q(1 − E[L])", bias, floor_bias,
        N_SE * se + sd_ybar, unit="1",
        source="one target identifies only Q·L: Q̂ → ȳ = Q L as N → ∞ (β < 1, mode at L = 1); "
               "E[L] of scipy.stats.beta",
        note=f"4 SE of the mean error (SE = std/√n = {se:.1e}, n = {n}) + s/√N = "
             f"{sd_ybar:.1e}: the noise smoothing of the beta's singular mode moves the "
             "maximum above ȳ by a fraction of one noise sd of ȳ")
    seen = finding(
        f"{name} (the seed: E[Q_err] ≈ 0, falling variance with N)", bias, 0.0, unit="1",
        source="seed §4.3-4.4, Figs. 4.9, 4.12",
        note=f"one target's loss is a constant the repeats cannot average: the error tends to "
             f"Q(L − 1), bias −Q(1 − E[L]) = {floor_bias:.4f} ({abs(floor_bias) / se:.0f} SE "
             f"from 0) and variance Q² Var(L), not to zero; the seed's figures stop at N = 500, "
             "where the floor already dominates")
    return [check, seen]


# --------------------------------------------------------------------------------------------
# Many targets (eq. 4.29)


def per_target_scores(ybar: np.ndarray, n_repeats: int, loss, noise_std: float,
                      q: float = Q_TRUE, dq: float = 1e-5) -> np.ndarray:
    """∂_Q log p(ȳ_i | Q) at ``q`` for every target (central difference of the exact marginal)."""
    var = noise_std**2 / n_repeats
    return (loss.log_marginal(ybar, var, q + dq) - loss.log_marginal(ybar, var, q - dq)) \
        / (2 * dq)


def multi_target_checks(rng, n_targets: int = 20, n_trials: int = 300) -> list:
    """Information identity and MLE efficiency for K targets × N repeats (eq. 4.29)."""
    from validation.estimators.bayes import estimate
    from validation.estimators.measurement_model import (
        TargetData,
        fisher_information,
        noise_std_from_snr,
        simulate,
    )

    loss = _loss()
    s = noise_std_from_snr(SNR_DB, Q_TRUE)
    info = fisher_information(loss, Q_TRUE, s, N_REPEATS)
    crb = 1.0 / (n_targets * info)
    y = simulate(rng, Q_TRUE, loss, s, n_targets, N_REPEATS, size=(n_trials,))
    score = per_target_scores(y.mean(axis=-1), N_REPEATS, loss, s)
    s2 = score.ravel() ** 2
    se_i = float(s2.std(ddof=1)) / math.sqrt(s2.size) / info
    setting = (f"K = {n_targets} targets × N = {N_REPEATS} repeats, SNR {SNR_DB:g} dB, "
               f"σ_φ = 3°, {n_trials} trials")
    out = [check_close(
        "Fisher information of one target (N = 10, SNR 30 dB): Monte Carlo E[S²] / quadrature "
        "I(Q)", float(s2.mean()) / info, 1.0, N_SE * se_i, unit="1",
        source="information identity E[(∂_Q log p(ȳ|Q))²] = I(Q), sampled vs the ȳ quadrature "
               "of fisher_information",
        note=f"4 SE = 4·std(S²)/(√n I), SE = {se_i:.3f} over n = {s2.size} simulated targets")]
    err = np.array([estimate(TargetData.from_matrix(y[t]), loss, s, None,
                             with_interval=False).Q_hat for t in range(n_trials)]) - Q_TRUE
    u = score.sum(axis=1) / (n_targets * info)  # E[u²] = CRB by the identity above
    d = err**2 - u**2
    se = float(d.std(ddof=1)) / math.sqrt(n_trials) / crb
    raw_se = float((err**2).std(ddof=1)) / math.sqrt(n_trials) / crb
    out.append(check_close(
        f"multi-target MLE (4.29): MSE / Cramér–Rao bound at K = {n_targets} targets",
        1.0 + float(d.mean()) / crb, 1.0, N_SE * se, unit="1",
        source="asymptotic efficiency of the MLE: MSE → 1/(K I(Q)); eq. 4.29 solved exactly",
        note=f"{setting}. MSE estimated with the score control variate u = ΣS/(K I), "
             f"E[u²] = CRB (checked above), corr(err, u) = {np.corrcoef(err, u)[0, 1]:.3f}: "
             f"4 SE = 4·std(err² − u²)/(√n CRB), SE = {se:.3f} (plain mean(err²)/CRB = "
             f"{float((err**2).mean()) / crb:.3f} ± {raw_se:.3f}); the MLE's own O(1/K) "
             "excess over the bound is not in the tolerance"))
    return out


def pooled_mean_check(rng, n_targets: int = 10, n_trials: int = 20000) -> list:
    """The pooled ȳ/E[L] of K targets × N repeats against its exact MSE (its closed form).

    Holds the multi-target measurement model (one L per target, fixed over its repeats, and
    independent noise per repeat) to (Q² Var(L) + s²/N)/(K E[L]²).
    """
    from validation.estimators.measurement_model import noise_std_from_snr, simulate

    loss = _loss()
    mean_l, var_l, _ = _beta_moments(loss)
    s = noise_std_from_snr(SNR_DB, Q_TRUE)
    y = simulate(rng, Q_TRUE, loss, s, n_targets, N_REPEATS, size=(n_trials,))
    err = y.mean(axis=(-2, -1)) / mean_l - Q_TRUE
    exact = (Q_TRUE**2 * var_l + s**2 / N_REPEATS) / (n_targets * mean_l**2)
    return [_mse_ratio_check(
        f"K targets × N repeats model: pooled ȳ/E[L] MSE / exact variance at K = {n_targets}",
        err, exact, source="(Q² Var(L) + s²/N)/(K E[L]²), Var, E of scipy.stats.beta",
        note=f"K = {n_targets} × N = {N_REPEATS}, SNR {SNR_DB:g} dB, {n_trials} trials; a loss "
             "redrawn per repeat would give Var(L)/(K N) instead (−90 %).")]


# --------------------------------------------------------------------------------------------


@suite("estimators", "Radar health Q: method of moments, MAP, MLE, multi-target (chapter 4)")
def run(profile: str) -> SuiteResult:
    from validation.estimators import evaluation as ev

    quick = profile == "quick"
    ss = np.random.SeedSequence(SEED)
    seeds = [int(s.generate_state(1)[0]) for s in ss.spawn(7)]
    if quick:
        datasets = {
            "fig4_2": ev.mom_mse_vs_n(seeds[0], n_rep=400),
            "mle_vs_snr": ev.single_target_sweep("mle", "snr_db", (10, 20, 30), seeds[1], 300),
            "multi_target_gain": ev.multi_target_gain(seeds[2], n_targets=(1, 5, 10),
                                                      n_trials=80),
        }
    else:
        datasets = ev.run_all(seed=SEED, n_trials=500)
    datasets["mle_floor"] = ev.single_target_sweep("mle", "n_repeats", (500,), seeds[3], 400)
    for ds in datasets.values():
        ds.attrs["seed"] = str(ds.attrs.get("seed", SEED))

    checks = mom_checks(np.random.default_rng(seeds[4]))
    _label(datasets["fig4_2"], "line", "n_obs", "mse,predicted_variance",
           "Fig. 4.2: MSE of the method-of-moments estimators (4.12, 4.13, and ȳ/E[L]) against "
           "the number of observations, noise-free, with the delta-method variance", "log")

    snr = datasets["mle_vs_snr"]
    _label(snr, "line", "snr_db", "mse,crb,variance",
           "Figs. 4.6/4.10: MLE of one target against SNR: MSE, variance and the Cramér–Rao "
           "bound; one target's MSE stops at the floor Q² Var(L) (its loss is unknown)", "log")
    checks += coverage_checks(snr)
    checks += floor_checks(datasets["mle_floor"])
    _label(datasets["mle_floor"], "line", "n_repeats", "mse,variance",
           "MLE of one target measured N = 500 times: the error stays at the floor Q² Var(L)",
           "log")

    checks += multi_target_checks(np.random.default_rng(seeds[5]))
    gain = datasets["multi_target_gain"]
    _label(gain, "line", "n_targets", "mse,crb,mse_pooled_single,mse_mom_mean",
           "The seed's open problem (4.29): exact multi-target MLE (K targets × 10 repeats, "
           "SNR 30 dB) against the mean of single-target MLEs, the pooled moment estimator and "
           "the Cramér–Rao bound", "log")
    checks += pooled_mean_check(np.random.default_rng(seeds[6]))
    if not quick:
        for name in ("map_vs_snr", "map_vs_sigma_phi", "map_vs_n", "mle_vs_sigma_phi",
                     "mle_vs_n"):
            ds = datasets[name]
            x = next(d for d in ds.dims if d != "trial")
            words = COORDS.get(x, {}).get("long_name", x)
            _label(ds, "line", x, "mse,variance,crb" if "crb" in ds else "mse,variance",
                   f"{ds.attrs.get('method', '').upper()} of one target against {words}: read "
                   "how far the mean squared error of Q̂ stays above the Cramér–Rao bound "
                   "and where it meets the floor Q² Var(L) of one target's unknown loss",
                   "log", title=f"{ds.attrs.get('method', '').upper()} of one target against "
                                f"{words}")
        checks += floor_checks(datasets["map_vs_n"], "map")  # the seed's Fig. 4.9
        prior = datasets["map_vs_prior"]
        _label(prior, "line", "prior_std", "mse",
               "Fig. 4.8: MAP error against the prior width, per prior mean: read that a prior "
               "centred off the true Q costs more as it narrows", "log")
        fig41 = datasets["fig4_1"]
        _label(fig41, "line", "Q_true", "Q_hat,Q_hat_sd",
               "Fig. 4.1: method-of-moments estimates of Q against the true Q, noise-free, one "
               "line per estimator: read that the mean estimate follows the diagonal and how "
               "its spread (dashed) grows with Q", ylabel="estimate Q̂ and its spread [1]",
               title="Fig. 4.1: method-of-moments Q̂ against the true Q")
        fig41.attrs["figure_series"] = "estimator"
        fig435 = datasets["fig4_3_5"]
        _label(fig435, "line", "Q", "likelihood_exact,posterior",
               "Figs. 4.3-4.5: likelihood (exact integral over L) and posterior of Q for one "
               "target, peak-normalized, one line per SNR: read how the curve narrows as the "
               "SNR grows", ylabel="peak-normalized density of Q [1]",
               title="Figs. 4.3-4.5: likelihood and posterior of Q")
        fig435.attrs["figure_series"] = "snr_db"
    return SuiteResult(checks, datasets)

"""Radar health Q from a drive: the multi-target MLE (seed eq. 4.29) and the CUSUM decision,
under the thesis's measurement model and under the extended one.

Measurements: σ'_ij = σ_measured,ij / σ_ideal (eq. 4.10), reflector i, frame j.

**The thesis's model** (eqs. 4.21, 4.29, 4.30): σ'_ij = Q L_i + n'_ij with F = 1, L_i fixed over
a target's repeats and drawn from the loss distribution of the population (here: σ_true/σ_ideal
of a random frame of a free-space pass: manufacturing, installation and vehicle-position loss),
n' ~ N(0, s²) with one s (the median over the detected frames). On a road it is wrong twice:
the aspect (hence σ_true) changes within a pass, and the road bounce multiplies every frame by
F⁴ ∈ [0, 16], whose mean over a pass is far from 1 (≈ 1 + 4|Γ|² + |Γ|⁴ over uniform phases).

**The extended model** uses what the radar knows: its range and angle to each reflector (hence
the nominal reflector's σ_nominal at that aspect), the road geometry (radar and reflector heights,
hence the two-ray F⁴ with the literature permittivity), the atmosphere, its own SNR per m²::

    σ'_ij = Q L_i g_ij + n_ij,   g_ij = σ_nominal,ij F⁴_ij A_ij / σ_ideal,
    Var n_ij = (2 SNR_ij + 1) / (SNR₁,ij σ_ideal)²   (power of an echo in Gaussian noise),

with L_i the reflector's deviation from the nominal pattern (manufacturing and installation),
fixed over its pass. Dividing by the known g_ij and averaging with weights w_ij = g_ij²/Var n_ij
gives the sufficient statistic x̄_i ~ N(Q L_i, 1/Σ_j w_ij), and eq. (4.29) with one variance per
target (the estimators' ``TargetData`` with n_i = Σ_j w_ij, s = 1). Only frames whose predicted
SNR (Q = q_nominal, L = 1) is ``snr_margin_db`` above the detection threshold are used: they are
detected with probability ≈ 1, so the selection does not depend on the noise (no censoring
bias), and the deep multipath fades, where g is small and uncertain, drop out. SNR_ij in the
variance is the prediction at Q = q_nominal (weights independent of the data: no bias from
data-dependent weights). L_i's distribution is the same weighted pass mean of σ_true/σ_nominal
over a Monte Carlo of the manufacturer's population (:func:`simulate.calibration_samples`: its
own manufactured reflectors, drawn independently of the road's, with fresh installation poses).

**Rain** (:mod:`validation.driveby.weather`). In rain every echo is multiplied by the
reflector's wet factor W (its film, its aspect) and the wet radome's 10^(−L_rad/10). The
estimators above know nothing of it (``weather="ignore"``, what they always did): they read it
as a radar that lost sensitivity, Q̂ ≈ Q · 10^(−L_rad/10) · E[W̄] on a fully rainy drive (scale
equivariance of eq. 4.29: Q and L enter only as Q L_i). :data:`WEATHER_MODES` adds two that know
which frames are in rain, L_rad and the film distribution (not each reflector's film):

- ``"drop"``: rain frames are left out (the wipers are on); unbiased, at the cost of the data;
- ``"correct"`` (extended model): each rain frame's predicted σ is multiplied by the nominal
  reflector's expected wet factor E_h[W] at its aspect and by 10^(−L_rad/10)
  (:func:`weather_arrays`), and the targets seen in rain take the loss distribution widened by
  the film distribution (:func:`validation.driveby.simulate.wet_calibration_samples`); a pass
  that is partly wet keeps its frames of the weather that carries most of its weight. Dry and
  wet targets together: one likelihood with two loss models (:class:`GroupedLoss`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from validation.estimators.bayes import estimate
from validation.estimators.loss_distributions import EmpiricalLoss
from validation.estimators.measurement_model import TargetData
from validation.estimators.sequential import cusum_statistic, per_target_llr

MODELS = ("extended", "thesis")
WEATHER_MODES = ("ignore", "drop", "correct")


def pass_weights(sigma_nominal, f4_predicted, atm, snr1, sigma_ideal, threshold, est: dict,
                 q_variance: float | None = None):
    """(w_ij, used_ij): extended-likelihood weights g²/Var n and the frames it uses."""
    q = est["q_nominal"] if q_variance is None else q_variance
    gain = np.asarray(sigma_nominal) * f4_predicted * atm / sigma_ideal
    snr_pred = q * np.asarray(sigma_nominal) * f4_predicted * atm * snr1
    var = (2.0 * snr_pred + 1.0) / (snr1 * sigma_ideal) ** 2
    used = est["q_nominal"] * np.asarray(sigma_nominal) * f4_predicted * atm * snr1 \
        >= threshold * 10 ** (est["snr_margin_db"] / 10.0)
    return gain**2 / var, used


def _by_reflector(refl):
    order = np.argsort(refl, kind="stable")
    r = refl[order]
    starts = np.flatnonzero(np.r_[True, r[1:] != r[:-1]])
    return order, starts, r[starts]


def target_statistics(arrays: dict, sigma_measured, detected, model: str = "extended"):
    """Per-target (ids, ybar (..., K), var (..., K)); samples on the last axis.

    ``arrays``: per-sample ``reflector_index``, ``sigma_nominal``, ``F4_predicted``,
    ``atmosphere``, ``snr_per_m2`` and scalars ``sigma_ideal_m2``, ``detection_threshold``,
    ``estimation`` (dict). Targets without a usable frame get ybar NaN, var inf.
    """
    refl = np.asarray(arrays["reflector_index"])
    sig_i = arrays["sigma_ideal_m2"]
    x = np.asarray(sigma_measured, float) / sig_i
    det = np.asarray(detected, bool) & np.isfinite(x)
    order, starts, ids = _by_reflector(refl)
    x, det = x[..., order], det[..., order]
    if model == "extended":
        w, used = pass_weights(np.asarray(arrays["sigma_nominal"])[order],
                               np.asarray(arrays["F4_predicted"])[order],
                               np.asarray(arrays["atmosphere"])[order],
                               np.asarray(arrays["snr_per_m2"])[order], sig_i,
                               arrays["detection_threshold"], arrays["estimation"],
                               arrays.get("q_variance"))
        gain = (np.asarray(arrays["sigma_nominal"]) * arrays["F4_predicted"]
                * arrays["atmosphere"])[order] / sig_i
        weff = np.where(det & used, w, 0.0)
        xt = np.where(weff > 0, x / gain, 0.0)
        sw = np.add.reduceat(weff, starts, axis=-1)
        swx = np.add.reduceat(weff * xt, starts, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return ids, np.where(sw > 0, swx / sw, np.nan), np.where(sw > 0, 1.0 / sw, np.inf)
    if model == "thesis":
        cnt = np.add.reduceat(det.astype(float), starts, axis=-1)
        sx = np.add.reduceat(np.where(det, x, 0.0), starts, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            snr = np.asarray(arrays["snr_true"])[order] if "snr_true" in arrays else None
            snr1 = np.asarray(arrays["snr_per_m2"])[order]
            # the thesis's single noise std: the median over the detected frames, from the SNR
            # the radar measures (|z|² - 1 = σ_measured SNR₁)
            snr_meas = x * sig_i * snr1 if snr is None else snr
            sd = np.sqrt(2.0 * np.maximum(snr_meas, 0) + 1.0) / (snr1 * sig_i)
            s = np.nanmedian(np.where(det, sd, np.nan), axis=-1)
            return ids, np.where(cnt > 0, sx / cnt, np.nan), \
                np.where(cnt > 0, s[..., None] ** 2 / cnt, np.inf)
    raise ValueError(f"model must be one of {MODELS}")


def loss_for(model: str, samples) -> EmpiricalLoss:
    """The kernel-smoothed loss distribution of the model's calibration draws."""
    return EmpiricalLoss(np.asarray(samples, float))


def estimate_q(ybar, var, loss, conf: float = 0.95, with_interval: bool = True):
    """Eq. (4.29) MLE from per-target means and variances (targets with no data dropped)."""
    ok = np.isfinite(ybar) & np.isfinite(var)
    data = TargetData(np.asarray(ybar)[ok], 1.0 / np.asarray(var)[ok], np.zeros(int(ok.sum())))
    return estimate(data, loss, 1.0, None, conf, "multi-target", with_interval=with_interval)


class GroupedLoss:
    """Per-target loss distributions in one eq. (4.29) likelihood: target k (the last axis of
    ``y``, in the order of the targets kept) follows ``losses[labels[k]]``.

    For :func:`validation.estimators.bayes.estimate`'s multi-target path: ``log_marginal``
    dispatches every target to its own distribution; ``ppf``, ``mean`` and ``bandwidth``
    (used only to bracket the maximum) take the widest of the distributions.
    """

    def __init__(self, losses, labels):
        self.losses = list(losses)
        self.labels = np.asarray(labels, int)
        self.bandwidth = max(float(getattr(x, "bandwidth", 0.0)) for x in self.losses)

    def log_marginal(self, y, var, Q, kind="pdf"):
        y, var, Q = np.broadcast_arrays(np.asarray(y, float), np.asarray(var, float),
                                        np.asarray(Q, float))
        if y.shape[-1] != self.labels.size:
            raise ValueError(f"{y.shape[-1]} targets, {self.labels.size} labels")
        out = np.empty(y.shape)
        for g, loss in enumerate(self.losses):
            cols = self.labels == g
            if cols.any():
                out[..., cols] = loss.log_marginal(y[..., cols], var[..., cols], Q[..., cols],
                                                   kind)
        return out

    def ppf(self, u):
        vals = [np.asarray(x.ppf(u), float) for x in self.losses]
        return np.maximum.reduce(vals) if np.all(np.asarray(u) >= 0.5) else \
            np.minimum.reduce(vals)

    def mean(self) -> float:
        return min(x.mean() for x in self.losses)


def weather_from_dataset(ds) -> dict | None:
    """Per sample what the radar knows of the weather — ``rain`` (bool), ``wet_expected``
    (E_h[W] at the nominal aspect), ``radome`` (10^(−L_rad/10) in rain) — or None (dry)."""
    if "rain" not in ds:
        return None
    fi = ds["frame_index"].values
    return {"rain": ds["rain"].values.astype(bool)[fi],
            "wet_expected": ds["wet_loss_expected"].values,
            "radome": ds["radome_transmission"].values}


def weather_arrays(arrays: dict, detected, weather: dict | None, mode: str):
    """(arrays, detected, wet_target) for the weather mode ``mode`` (:data:`WEATHER_MODES`).

    ``ignore`` (or no weather): unchanged, wet_target None. ``drop``: rain frames undetected
    for the estimator. ``correct``: ``sigma_nominal`` × E_h[W] × 10^(−L_rad/10) in rain frames
    (gain, weights and the frames used then follow the rainy prediction), and per target the
    frames of its majority weather by Σ w over used frames; ``wet_target`` (per target, in
    :func:`target_statistics`' order of ids): the target's weather."""
    if mode not in WEATHER_MODES:
        raise ValueError(f"weather mode must be one of {WEATHER_MODES}")
    det = np.asarray(detected, bool)
    if weather is None or mode == "ignore":
        return arrays, det, None
    rain = np.asarray(weather["rain"], bool)
    if mode == "drop":
        return arrays, det & ~rain, None
    out = dict(arrays)
    out["sigma_nominal"] = np.asarray(arrays["sigma_nominal"]) * np.where(
        rain, np.asarray(weather["wet_expected"]) * np.asarray(weather["radome"]), 1.0)
    w, used = pass_weights(out["sigma_nominal"], out["F4_predicted"], out["atmosphere"],
                           out["snr_per_m2"], out["sigma_ideal_m2"],
                           out["detection_threshold"], out["estimation"])
    refl = np.asarray(arrays["reflector_index"])
    order, starts, ids = _by_reflector(refl)
    wu = np.where(used, w, 0.0)[order]
    wet_w = np.add.reduceat(np.where(rain[order], wu, 0.0), starts)
    dry_w = np.add.reduceat(np.where(rain[order], 0.0, wu), starts)
    wet_target = wet_w > dry_w
    pos = np.searchsorted(ids, refl)
    return out, det & (rain == wet_target[pos]), wet_target


def arrays_from_dataset(ds) -> dict:
    """The inputs of :func:`target_statistics` from a drive Dataset."""
    import json

    est = json.loads(ds.attrs["config_values_si"])["estimation"]
    return {
        "reflector_index": ds["reflector_index"].values,
        "sigma_nominal": ds["sigma_nominal"].values,
        "F4_predicted": ds["F4_predicted"].values,
        "atmosphere": ds["atmosphere"].values,
        "snr_per_m2": ds["snr_per_m2"].values,
        "sigma_ideal_m2": float(ds.attrs["sigma_ideal_m2"]),
        "detection_threshold": float(ds.attrs["detection_threshold"]),
        "estimation": est,
    }


def loss_mean_uncertainty(samples, members=None, n_units: int | None = None
                          ) -> tuple[float, float]:
    """(se(μ̂_L)/μ̂_L, its degrees of freedom): how well the loss model's mean is known.

    p(L) is estimated from ``n_units`` = K manufactured units (the calibration population),
    each drawn with fresh installation poses: a two-stage sample — units from the
    manufacturer's population, poses within a unit. With the unit means m_k (the draws of unit
    ``members == k``) the variance of the estimated mean is s₁²/K, s₁² the sample variance of
    the m_k, with K − 1 degrees of freedom (Cochran, *Sampling Techniques*, 3rd ed. 1977,
    ch. 10, two-stage sampling, first-stage fraction negligible: it carries the pose Monte
    Carlo noise at its right weight too). K = 1: the spread between units cannot be estimated
    from one unit: (inf, 0). Without ``members`` (draws not labelled by unit): sd(L)/√K, which
    counts the pose spread as if it were between units (larger in expectation).
    """
    raw = np.asarray(samples, float)
    ok = np.isfinite(raw)
    x = raw[ok]
    if members is None:
        k = int(n_units) if n_units is not None else int(x.size)
        if k < 2 or x.size < 2:
            return math.inf, 0.0
        return float(x.std(ddof=1) / math.sqrt(k) / x.mean()), float(k - 1)
    ids = np.asarray(members)[ok]
    unit_means = np.array([x[ids == u].mean() for u in np.unique(ids)])
    if unit_means.size < 2:
        return math.inf, 0.0
    return (float(unit_means.std(ddof=1) / math.sqrt(unit_means.size) / x.mean()),
            float(unit_means.size - 1))


def interval_with_loss_model(q_hat: float, interval_noise, rel_se_loss: float,
                             conf: float = 0.95, dof_loss: float = math.inf
                             ) -> tuple[float, float]:
    """Q̂'s interval with the uncertainty of the loss model's mean added (delta method).

    Q and L enter the likelihood only as the product Q L_i (eqs. 4.21, 4.29), so rescaling p(L)
    by c rescales Q̂ by 1/c exactly, and an error ε in the mean of p(L) moves ln Q̂ by −ε/μ_L to
    first order. The calibration draws are independent of the drive's noise, so the variances
    of ln Q̂ add — for a quotient the relative variances add (delta method: Casella & Berger,
    *Statistical Inference*, 2nd ed., Thm 5.5.24; GUM, JCGM 100:2008, §5.1.6):

        u_c² = u_noise² + u_L²,  u_noise = ln(Q̂/lo)/z (lower side; ln(hi/Q̂)/z upper side),
        u_L = se(μ̂_L)/μ̂_L,  z the normal quantile of ``conf``,

    each side of the noise-only (likelihood-ratio) interval on its own. u_L is estimated from
    K units (``dof_loss`` = K − 1 degrees of freedom), so the coverage factor is Student's t
    at the Welch–Satterthwaite effective degrees of freedom ν = u_c⁴ / (u_L⁴/dof_loss) (GUM
    Annex G.4, eq. G.2b; the noise part has ν = ∞): z when the noise dominates, t_{K−1} when
    the loss model does. Returns (Q̂ e^{−k u_c,lo}, Q̂ e^{k u_c,hi}); an infinite
    ``rel_se_loss`` gives [0, ∞), ``rel_se_loss = 0`` the noise-only interval.
    """
    from scipy.stats import norm, t

    lo, hi = (float(v) for v in interval_noise)
    if not (math.isfinite(q_hat) and q_hat > 0) or math.isnan(lo) or math.isnan(hi):
        return lo, hi
    if not math.isfinite(rel_se_loss):
        return 0.0, math.inf
    z = float(norm.ppf(0.5 + conf / 2.0))

    def side(ln_half: float) -> float:
        if not math.isfinite(ln_half):
            return math.inf
        u_n, u_l = ln_half / z, float(rel_se_loss)
        u_c2 = u_n**2 + u_l**2
        if u_l == 0.0 or not math.isfinite(dof_loss):
            return z * math.sqrt(u_c2)
        nu = u_c2**2 / (u_l**4 / dof_loss)
        return float(t.ppf(0.5 + conf / 2.0, nu)) * math.sqrt(u_c2)

    down = side(math.log(q_hat / lo) if lo > 0 else math.inf)
    up = side(math.log(hi / q_hat) if math.isfinite(hi) else math.inf)
    return q_hat * math.exp(-down), q_hat * math.exp(up)


def drive_loss_mean_uncertainty(ds, model: str) -> tuple[float, float]:
    """:func:`loss_mean_uncertainty` of a drive's loss draws of ``model``; (0, inf) when the
    road's reflectors are the calibration population itself (``road_pool = "calibration"``,
    the suite's correctly specified case: the estimator's p(L) is then exactly the road's)."""
    if ds.attrs.get("road_pool") == "calibration":
        return 0.0, math.inf
    member = f"loss_samples_{model}_member"
    members = ds[member].values if member in ds else None
    n_units = int(ds.sizes["calibration_pattern"]) if "calibration_pattern" in ds.sizes else None
    return loss_mean_uncertainty(ds[f"loss_samples_{model}"].values, members, n_units)


def estimate_drive(ds, model: str = "extended", conf: float | None = None,
                   weather: str = "ignore"):
    """Q̂ and its interval from a drive Dataset (:class:`validation.estimators.bayes.Estimate`).

    ``weather`` (:data:`WEATHER_MODES`): ``ignore`` (the default: the estimators as they were,
    rain read as radar loss), ``drop`` (rain frames left out) or ``correct`` (extended model:
    rain frames divided by the expected wet loss and L_rad, wet targets on the film-widened
    p(L)); on a dry drive all three are the same.

    The extended model is fitted twice: the second time with the noise variances evaluated at
    the first Q̂ (the weights stay independent of the data within each fit). ``interval`` is
    eq. 4.29's likelihood-ratio interval (the noise's) widened by the uncertainty of the loss
    model's mean (:func:`interval_with_loss_model`); ``extra``: ``interval_noise`` (p(L) taken
    as known) and ``loss_mean_rel_se``.
    """
    arrays = arrays_from_dataset(ds)
    conf = float(ds.attrs.get("confidence", 0.95)) if conf is None else conf
    samples = ds[f"loss_samples_{model}"].values
    loss = loss_for(model, samples)
    det, sig = ds["detected"].values, ds["sigma_measured"].values
    wx = weather_from_dataset(ds)
    if weather == "correct" and model != "extended" and wx is not None:
        raise ValueError("weather='correct' needs the extended model")
    arrays, det, wet_target = weather_arrays(arrays, det, wx, weather)
    groups = None
    if wet_target is not None:
        loss_wet = loss_for(model, ds["loss_samples_extended_wet"].values)
        groups = (loss, loss_wet, wet_target)
    _, yb, var = target_statistics(arrays, sig, det, model)
    e = estimate_q_weather(yb, var, loss, conf, groups)
    if model == "extended" and math.isfinite(e.Q_hat):
        arrays["q_variance"] = max(e.Q_hat, 1e-3)
        _, yb, var = target_statistics(arrays, sig, det, model)
        e = estimate_q_weather(yb, var, loss, conf, groups)
    rel, dof = drive_loss_mean_uncertainty(ds, model)
    if groups is not None and np.any(wet_target & np.isfinite(yb)):
        rel_w, dof_w = drive_loss_mean_uncertainty(ds, "extended_wet")
        if not np.any(~wet_target & np.isfinite(yb)) or rel_w > rel:
            rel, dof = rel_w, dof_w
    both = interval_with_loss_model(e.Q_hat, e.interval, rel, conf, dof)
    return dataclasses.replace(
        e, n=n_used(arrays, det, sig, model), interval=both,
        interval_kind=f"{e.interval_kind} and the loss model's mean (delta method)",
        extra={"interval_noise": e.interval, "loss_mean_rel_se": rel, "loss_mean_dof": dof})


def estimate_q_weather(ybar, var, loss, conf: float = 0.95, groups=None,
                       with_interval: bool = True):
    """:func:`estimate_q`, or with ``groups = (dry loss, wet loss, wet_target)`` each target
    on its weather's loss distribution (:class:`GroupedLoss` when both occur)."""
    ok = np.isfinite(ybar) & np.isfinite(var)
    if not ok.any():  # e.g. every frame in rain and dropped: nothing to estimate from
        from validation.estimators.bayes import Estimate

        return Estimate("multi-target", math.nan, (math.nan, math.nan), 0, 0, conf,
                        "none: no target with a usable frame")
    if groups is None:
        return estimate_q(ybar, var, loss, conf, with_interval)
    dry, wet, wet_target = groups
    labels = np.asarray(wet_target, bool)[ok]
    if labels.all():
        chosen = wet
    elif not labels.any():
        chosen = dry
    else:
        chosen = GroupedLoss([dry, wet], labels.astype(int))
    return estimate_q(np.asarray(ybar)[ok], np.asarray(var)[ok], chosen, conf, with_interval)


def n_used(arrays: dict, detected, sigma_measured, model: str) -> int:
    """How many measurements the model's estimate used (detected, and for the extended model
    with a predicted SNR above the margin)."""
    det = np.asarray(detected, bool) & np.isfinite(sigma_measured)
    if model == "thesis":
        return int(det.sum())
    _, used = pass_weights(arrays["sigma_nominal"], arrays["F4_predicted"], arrays["atmosphere"],
                           arrays["snr_per_m2"], arrays["sigma_ideal_m2"],
                           arrays["detection_threshold"], arrays["estimation"])
    return int((det & used).sum())


def threshold_per_target(false_alarms_per_1e6_km: float, spacing_m: float) -> float:
    """Lorden's h = log(1/r), r the false alarms per target: (alarms per 10⁶ km) × d / 10⁹ m."""
    r = false_alarms_per_1e6_km * spacing_m / 1e9
    return float(math.log(1.0 / r))


def cusum_drive(ds, model: str = "extended") -> dict:
    """Per-target LLR and CUSUM statistic along the drive, Lorden's threshold, the alarm."""
    arrays = arrays_from_dataset(ds)
    est = arrays["estimation"]
    loss = loss_for(model, ds[f"loss_samples_{model}"].values)
    ids, yb, var = target_statistics(arrays, ds["sigma_measured"].values,
                                     ds["detected"].values, model)
    ok = np.isfinite(yb)
    lam = per_target_llr(yb[ok], 1.0 / var[ok], loss, 1.0, est["q_nominal"], est["q_alarm"])
    w = cusum_statistic(lam)
    h = threshold_per_target(est["false_alarms_per_1e6_km"], float(ds.attrs["spacing_m"]))
    hit = np.flatnonzero(w >= h)
    return {"ids": ids[ok], "llr": lam, "W": w, "h": h,
            "alarm_reflector": int(ids[ok][hit[0]]) if hit.size else None}


def brook_evans_arl(llr_samples, h: float, n_states: int = 400) -> float:
    """Average run length of Page's CUSUM for i.i.d. increments (Brook & Evans 1972).

    The statistic W on [0, h) is discretised into ``n_states`` cells (state 0 = W = 0 exactly);
    transitions from the empirical distribution of the increments; ARL = ((I − P)⁻¹ 1)[0].
    Infinite when the increments can never carry W to h (the empirical distribution resolves
    no rate below ~1/len(llr_samples) per step: callers also report Lorden's bound).
    """
    lam = np.sort(np.asarray(llr_samples, float))
    width = h / (n_states - 0.5)
    centres = np.arange(n_states) * width
    upper = (np.arange(n_states) + 0.5) * width  # the last cell ends at h
    c = np.searchsorted(lam, upper[None, :] - centres[:, None], side="left") / lam.size
    P = np.diff(np.concatenate([np.zeros((n_states, 1)), c], axis=1), axis=1)
    try:
        arl = np.linalg.solve(np.eye(n_states) - P, np.ones(n_states))
    except np.linalg.LinAlgError:  # h unreachable with these increments: no false alarm ever
        return math.inf
    return float(arl[0]) if np.isfinite(arl[0]) and arl[0] > 0 else math.inf

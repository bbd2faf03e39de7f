"""Monte Carlo evaluation of the estimators: the seed's Figures 4.1–4.12 and more.

Every function returns an ``xarray.Dataset`` (named dimensions, a ``units`` attribute on every
variable, the seed and all settings in the attributes); :func:`draw_figures` renders them with
matplotlib into a folder. Angles are radians inside (``sigma_phi_rad``), SNR in dB is named
``snr_db`` (the seed's definition SNR = Q_true²/s², see :mod:`measurement_model`).

Defaults follow the seed: L_azi ~ Beta(1/(2Kσ_φ²)+1, 1/2) (eqs. 3.49/3.50, K = 3.33), σ_φ = 3°,
Q_true = 1, N = 10 repeats of one target, SNR = 30 dB, prior N(15, 10²), M = 500 trials.

=====================  ===========================================================
Figure (seed)          Function
=====================  ===========================================================
4.1                    :func:`mom_vs_true_q`
4.2                    :func:`mom_mse_vs_n`
4.3, 4.4, 4.5          :func:`likelihood_curves`
4.6 / 4.10 (SNR)       :func:`single_target_sweep` (method "map"/"mle", sweep "snr_db")
4.7 / 4.11 (σ_φ)       :func:`single_target_sweep` (sweep "sigma_phi_rad")
4.8 (prior)            :func:`prior_sweep`
4.9 / 4.12 (N)         :func:`single_target_sweep` (sweep "n_repeats")
new                    :func:`multi_target_gain` (K targets vs one), bias, coverage, CRB
=====================  ===========================================================
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from validation.estimators.bayes import estimate, thesis_riemann_log_likelihood
from validation.estimators.loss_distributions import BetaLoss, thesis_azimuth_loss
from validation.estimators.measurement_model import (
    TargetData,
    fisher_information,
    log_likelihood,
    noise_std_from_snr,
    simulate,
)
from validation.estimators.moments import mom_vectorized, predicted_variance
from validation.estimators.multi_target import pooled_single_target

__all__ = [
    "draw_figures",
    "likelihood_curves",
    "mom_mse_vs_n",
    "mom_vs_true_q",
    "multi_target_gain",
    "prior_sweep",
    "run_all",
    "single_target_sweep",
]

DEG = np.pi / 180.0
MOM_METHODS = ("mom-skewness", "mom-kurtosis", "mom-mean")


def _rng(seed):
    return np.random.default_rng(np.random.SeedSequence(seed))


def _attrs(seed, **kw):
    out = {"seed": str(seed), "generator": "numpy.random.default_rng(SeedSequence(seed))"}
    out.update({k: (str(v) if not isinstance(v, int | float | str) else v) for k, v in kw.items()})
    return out


# ----------------------------------------------------------------------------------------------
def mom_vs_true_q(
    seed=0,
    q_true=(0.2, 0.4, 0.6, 0.7, 0.8, 1.0),
    sigma_phi_rad=(1.0 * DEG, 3.0 * DEG, 6.285 * DEG),
    n_obs: int = 5000,
    n_rep: int = 20,
) -> xr.Dataset:
    """Figure 4.1: MoM estimate against the true Q, noise-free, N = ``n_obs`` targets.

    ``Q_hat`` is the mean over ``n_rep`` repetitions, ``Q_hat_sd`` their spread.
    """
    rng = _rng(seed)
    q_true, sp = np.asarray(q_true, float), np.asarray(sigma_phi_rad, float)
    est = np.full((len(MOM_METHODS), sp.size, q_true.size, n_rep), np.nan)
    for j, s in enumerate(sp):
        loss = thesis_azimuth_loss(s)
        for k, q in enumerate(q_true):
            y = q * loss.rvs((n_rep, n_obs), rng)
            for i, m in enumerate(MOM_METHODS):
                est[i, j, k] = mom_vectorized(m, y, loss)
    return xr.Dataset(
        {
            "Q_hat": (
                ("estimator", "sigma_phi_rad", "Q_true"),
                np.nanmean(est, -1),
                {"units": "1", "long_name": "mean estimate of Q over the repetitions"},
            ),
            "Q_hat_sd": (
                ("estimator", "sigma_phi_rad", "Q_true"),
                np.nanstd(est, -1),
                {"units": "1", "long_name": "spread (sd) of the estimates of Q"},
            ),
        },
        coords={
            "estimator": list(MOM_METHODS),
            "sigma_phi_rad": ("sigma_phi_rad", sp, {"units": "rad"}),
            "Q_true": ("Q_true", q_true, {"units": "1"}),
        },
        attrs=_attrs(seed, figure="4.1", n_obs=n_obs, n_rep=n_rep, noise_std=0.0),
    )


def mom_mse_vs_n(
    seed=0,
    n_obs=(10, 20, 50, 100, 150, 200, 250),
    n_rep: int = 20000,
    sigma_phi_rad: float = 3.0 * DEG,
    q_true: float = 0.7,
) -> xr.Dataset:
    """Figure 4.2: MSE (eq. 4.19) of the MoM estimators against the number of observations.

    Also the bias, the delta-method prediction of the variance and the fraction of samples where
    eq. (4.12) is undefined (negative root argument, NaN).
    """
    rng = _rng(seed)
    loss = thesis_azimuth_loss(sigma_phi_rad)
    n_obs = np.asarray(n_obs, int)
    shape = (len(MOM_METHODS), n_obs.size)
    mse, bias, var, pred, undefined = (np.full(shape, np.nan) for _ in range(5))
    for k, n in enumerate(n_obs):
        y = q_true * loss.rvs((n_rep, int(n)), rng)
        for i, m in enumerate(MOM_METHODS):
            q = mom_vectorized(m, y, loss)
            ok = np.isfinite(q)
            undefined[i, k] = 1 - ok.mean()
            err = q[ok] - q_true
            mse[i, k], bias[i, k], var[i, k] = np.mean(err**2), err.mean(), err.var()
            pred[i, k] = predicted_variance(m, loss, q_true, int(n))
    dims = ("estimator", "n_obs")
    return xr.Dataset(
        {
            "mse": (dims, mse, {"units": "1"}),
            "bias": (dims, bias, {"units": "1"}),
            "variance": (dims, var, {"units": "1"}),
            "predicted_variance": (dims, pred, {"units": "1", "description": "delta method"}),
            "undefined_fraction": (dims, undefined, {"units": "1"}),
        },
        coords={"estimator": list(MOM_METHODS), "n_obs": n_obs},
        attrs=_attrs(
            seed,
            figure="4.2",
            n_rep=n_rep,
            sigma_phi_rad=sigma_phi_rad,
            Q_true=q_true,
            loss=repr(loss),
        ),
    )


def likelihood_curves(
    seed=0,
    snr_db=(0.0, 10.0, 20.0, 30.0),
    delta_L=(1e-1, 1e-2, 1e-3),
    n_repeats: int = 10,
    sigma_phi_rad: float = 3.0 * DEG,
    q_true: float = 1.0,
    prior=(15.0, 10.0),
    n_trials: int = 200,
) -> xr.Dataset:
    """Figures 4.3–4.5: p(Σ|Q) exact vs the seed's Riemann sum (eq. 4.34), posteriors, and the
    relative error of the likelihood maximum's position against SNR (Figure 4.4).

    Curves are for one simulated data set per SNR (normalized to peak 1); the Figure 4.4 error
    |Q_max - Q_true|/Q_true is averaged over ``n_trials`` data sets, for the exact likelihood and
    for each δL. Note the seed's δL enters only the Riemann sum; the exact curve has no δL.
    """
    rng = _rng(seed)
    loss = thesis_azimuth_loss(sigma_phi_rad)
    snr_db, delta_L = np.asarray(snr_db, float), np.asarray(delta_L, float)
    q = np.linspace(0.5, 1.5, 1001)
    exact = np.empty((snr_db.size, q.size))
    riem = np.empty((snr_db.size, delta_L.size, q.size))
    post = np.empty((snr_db.size, q.size))
    relerr_exact = np.empty(snr_db.size)
    relerr_riem = np.empty((snr_db.size, delta_L.size))
    q0, sq = prior
    for i, snr in enumerate(snr_db):
        s = noise_std_from_snr(snr, q_true)
        y = simulate(rng, q_true, loss, s, 1, n_repeats)[0]
        ll = log_likelihood(q, TargetData.single(y), loss, s)
        exact[i] = np.exp(ll - ll.max())
        lp = ll - 0.5 * ((q - q0) / sq) ** 2
        post[i] = np.exp(lp - lp.max())
        for j, dl in enumerate(delta_L):
            r = thesis_riemann_log_likelihood(q, y, loss.alpha, loss.beta, s, int(round(1 / dl)))
            riem[i, j] = np.exp(r - r.max())
        errs_e, errs_r = [], []
        for _ in range(n_trials):
            y = simulate(rng, q_true, loss, s, 1, n_repeats)[0]
            errs_e.append(estimate(TargetData.single(y), loss, s, with_interval=False).Q_hat)
            rr = [
                q[
                    np.argmax(
                        thesis_riemann_log_likelihood(
                            q, y, loss.alpha, loss.beta, s, int(round(1 / dl))
                        )
                    )
                ]
                for dl in delta_L
            ]
            errs_r.append(rr)
        relerr_exact[i] = np.mean(np.abs(np.array(errs_e) - q_true)) / q_true
        relerr_riem[i] = np.mean(np.abs(np.array(errs_r) - q_true), axis=0) / q_true
    coords = {
        "snr_db": ("snr_db", snr_db, {"units": "dB"}),
        "Q": ("Q", q, {"units": "1"}),
        "delta_L": ("delta_L", delta_L, {"units": "1"}),
    }
    return xr.Dataset(
        {
            "likelihood_exact": (
                ("snr_db", "Q"),
                exact,
                {"units": "1", "description": "peak-normalized",
                 "long_name": "likelihood of Q, exact integral (peak-normalized)"},
            ),
            "likelihood_riemann": (("snr_db", "delta_L", "Q"), riem,
                                   {"units": "1", "long_name": "likelihood of Q, Riemann sum "
                                                               "over L (peak-normalized)"}),
            "posterior": (("snr_db", "Q"), post, {"units": "1", "description": "peak-normalized",
                                                  "long_name": "posterior of Q (peak-normalized)"}),
            "rel_error_max_exact": ("snr_db", relerr_exact, {"units": "1"}),
            "rel_error_max_riemann": (("snr_db", "delta_L"), relerr_riem, {"units": "1"}),
        },
        coords=coords,
        attrs=_attrs(
            seed,
            figure="4.3-4.5",
            n_repeats=n_repeats,
            sigma_phi_rad=sigma_phi_rad,
            Q_true=q_true,
            prior=prior,
            n_trials=n_trials,
        ),
    )


# ----------------------------------------------------------------------------------------------
def _summaries(err, lo, hi, q_true):
    ok = np.isfinite(err)
    n = ok.sum(-1)
    bias = np.nanmean(err, -1)
    var = np.nanvar(err, -1, ddof=1)
    cov = np.nanmean(((lo <= q_true) & (q_true <= hi)).astype(float), -1)
    return {
        "bias": bias,
        "bias_se": np.sqrt(var / n),
        "variance": var,
        "mse": np.nanmean(err**2, -1),
        "coverage": cov,
    }


def _dataset(sweep, values, err, lo, hi, extra, q_true, attrs, units):
    s = _summaries(err, lo, hi, q_true)
    dv = {
        "Q_err": ((sweep, "trial"), err, {"units": "1", "description": "Q_hat - Q_true"}),
        "interval_lo": ((sweep, "trial"), lo, {"units": "1"}),
        "interval_hi": ((sweep, "trial"), hi, {"units": "1"}),
    }
    for k, v in s.items():
        dv[k] = (sweep, v, {"units": "1"})
    for k, v in extra.items():
        dv[k] = (sweep, np.asarray(v, float), {"units": "1"})
    return xr.Dataset(
        dv, coords={sweep: (sweep, np.asarray(values), {"units": units})}, attrs=attrs
    )


def single_target_sweep(
    method: str = "mle",
    sweep: str = "snr_db",
    values=(0.0, 10.0, 20.0, 30.0),
    seed=0,
    n_trials: int = 500,
    n_repeats: int = 10,
    snr_db: float = 30.0,
    sigma_phi_rad: float = 3.0 * DEG,
    q_true: float = 1.0,
    prior=(15.0, 10.0),
    conf: float = 0.95,
) -> xr.Dataset:
    """Figures 4.6/4.7/4.9 (MAP) and 4.10/4.11/4.12 (MLE): error of one target's estimate.

    ``sweep`` is one of ``"snr_db"``, ``"sigma_phi_rad"``, ``"n_repeats"``. Adds bias (with its
    Monte Carlo standard error), interval coverage, the Cramér–Rao bound 1/I_N(Q) and the
    single-target floor Q² Var(L) (the limiting variance as N or SNR grows).
    """
    if sweep not in ("snr_db", "sigma_phi_rad", "n_repeats"):
        raise ValueError(sweep)
    rng = _rng(seed)
    values = np.asarray(values)
    err, lo, hi = (np.full((values.size, n_trials), np.nan) for _ in range(3))
    crb, floor, floor_bias = [], [], []
    for i, v in enumerate(values):
        snr, sp, N = snr_db, sigma_phi_rad, n_repeats
        if sweep == "snr_db":
            snr = float(v)
        elif sweep == "sigma_phi_rad":
            sp = float(v)
        else:
            N = int(v)
        loss = thesis_azimuth_loss(sp)
        s = noise_std_from_snr(snr, q_true)
        y = simulate(rng, q_true, loss, s, 1, N, size=(n_trials,))
        for t in range(n_trials):
            e = estimate(
                TargetData.single(y[t, 0]),
                loss,
                s,
                prior if method == "map" else None,
                conf,
                method,
            )
            err[i, t] = e.Q_hat - q_true
            lo[i, t], hi[i, t] = e.interval
        crb.append(1.0 / fisher_information(loss, q_true, s, N))
        floor.append(q_true**2 * loss.var())
        floor_bias.append(-q_true * (1 - loss.mean()))
    attrs = _attrs(
        seed,
        method=method,
        sweep=sweep,
        n_trials=n_trials,
        n_repeats=n_repeats,
        snr_db=snr_db,
        sigma_phi_rad=sigma_phi_rad,
        Q_true=q_true,
        prior=prior if method == "map" else "none",
        conf=conf,
        figure={
            "map": {"snr_db": "4.6", "sigma_phi_rad": "4.7", "n_repeats": "4.9"},
            "mle": {"snr_db": "4.10", "sigma_phi_rad": "4.11", "n_repeats": "4.12"},
        }[method][sweep],
    )
    units = {"snr_db": "dB", "sigma_phi_rad": "rad", "n_repeats": "1"}[sweep]
    return _dataset(
        sweep,
        values,
        err,
        lo,
        hi,
        {"crb": crb, "floor_variance": floor, "floor_bias": floor_bias},
        q_true,
        attrs,
        units,
    )


def prior_sweep(
    seed=0,
    q0=(1.0, 2.0, 15.0),
    sq=(0.1, 1.0, 5.0, 10.0),
    n_trials: int = 500,
    n_repeats: int = 10,
    snr_db: float = 30.0,
    sigma_phi_rad: float = 3.0 * DEG,
    q_true: float = 1.0,
    conf: float = 0.95,
) -> xr.Dataset:
    """Figure 4.8: MAP error for 3 prior means × 4 prior widths (the seed does not list its
    values; these are our choice). The same data sets are used for every prior."""
    rng = _rng(seed)
    loss = thesis_azimuth_loss(sigma_phi_rad)
    s = noise_std_from_snr(snr_db, q_true)
    y = simulate(rng, q_true, loss, s, 1, n_repeats, size=(n_trials,))
    q0, sq = np.asarray(q0, float), np.asarray(sq, float)
    err = np.full((q0.size, sq.size, n_trials), np.nan)
    lo, hi = err.copy(), err.copy()
    for a, m in enumerate(q0):
        for b, w in enumerate(sq):
            for t in range(n_trials):
                e = estimate(TargetData.single(y[t, 0]), loss, s, (m, w), conf, "map")
                err[a, b, t] = e.Q_hat - q_true
                lo[a, b, t], hi[a, b, t] = e.interval
    summ = _summaries(err, lo, hi, q_true)
    dims = ("prior_mean", "prior_std")
    dv = {"Q_err": (dims + ("trial",), err, {"units": "1"})}
    dv.update({k: (dims, v, {"units": "1"}) for k, v in summ.items()})
    return xr.Dataset(
        dv,
        coords={"prior_mean": q0, "prior_std": sq},
        attrs=_attrs(
            seed,
            figure="4.8",
            n_trials=n_trials,
            n_repeats=n_repeats,
            snr_db=snr_db,
            sigma_phi_rad=sigma_phi_rad,
            Q_true=q_true,
        ),
    )


def multi_target_gain(
    seed=0,
    n_targets=(1, 2, 5, 10, 20, 50),
    n_repeats: int = 10,
    snr_db: float = 30.0,
    sigma_phi_rad: float = 3.0 * DEG,
    q_true: float = 1.0,
    n_trials: int = 200,
    conf: float = 0.95,
    loss: BetaLoss | None = None,
) -> xr.Dataset:
    """The seed's open problem: K targets × N repeats. Exact multi-target MLE against
    (a) one target (K = 1, the seed's estimator), (b) the mean of the K single-target MLEs,
    (c) the pooled first-moment estimator mean(ȳ)/E[L]; with the CRB 1/(K I_N(Q)).

    ``gain`` = MSE of the single-target MLE (K = 1) / MSE of the multi-target MLE at K.
    """
    rng = _rng(seed)
    loss = loss or thesis_azimuth_loss(sigma_phi_rad)
    s = noise_std_from_snr(snr_db, q_true)
    Ks = np.asarray(n_targets, int)
    err, lo, hi = (np.full((Ks.size, n_trials), np.nan) for _ in range(3))
    err_pool, err_mean = err.copy(), err.copy()
    for i, K in enumerate(Ks):
        y = simulate(rng, q_true, loss, s, int(K), n_repeats, size=(n_trials,))
        for t in range(n_trials):
            d = TargetData.from_matrix(y[t])
            e = estimate(d, loss, s, None, conf)
            err[i, t] = e.Q_hat - q_true
            lo[i, t], hi[i, t] = e.interval
            err_pool[i, t] = pooled_single_target(d, loss, s) - q_true
            err_mean[i, t] = d.ybar.mean() / loss.mean() - q_true
    info = fisher_information(loss, q_true, s, n_repeats)
    mse = np.mean(err**2, -1)
    ds = _dataset(
        "n_targets",
        Ks,
        err,
        lo,
        hi,
        {
            "crb": 1.0 / (Ks * info),
            "mse_pooled_single": np.mean(err_pool**2, -1),
            "bias_pooled_single": err_pool.mean(-1),
            "mse_mom_mean": np.mean(err_mean**2, -1),
            "gain": mse[0] / mse if Ks[0] == 1 else np.full(Ks.size, np.nan),
        },
        q_true,
        _attrs(
            seed,
            n_repeats=n_repeats,
            snr_db=snr_db,
            sigma_phi_rad=sigma_phi_rad,
            Q_true=q_true,
            n_trials=n_trials,
            loss=repr(loss),
        ),
        "1",
    )
    return ds


# ----------------------------------------------------------------------------------------------
def _run_study(name: str, function: str, args: tuple, kwargs: dict) -> tuple[str, xr.Dataset]:
    """One study of :func:`run_all` by name (module-level, so a Dask worker can run it)."""
    return name, globals()[function](*args, **kwargs)


def run_all(seed: int = 0, n_trials: int = 500, quick: bool = False) -> dict[str, xr.Dataset]:
    """All studies. ``quick`` shrinks every Monte Carlo size (for smoke tests).

    The studies are independent (each has its own seed), so they run on the current campaign
    engine (:func:`validation.compute.current`: in-process unless ``report
    --workers/--scheduler`` made a Dask engine current); the results do not depend on it.
    """
    from validation import compute as engines

    ss = np.random.SeedSequence(seed)
    seeds = [int(c.generate_state(1)[0]) for c in ss.spawn(12)]
    M = 10 if quick else n_trials
    studies = [
        ("fig4_1", "mom_vs_true_q", (seeds[0],),
         {"n_obs": 500 if quick else 5000, "n_rep": 3 if quick else 20}),
        ("fig4_2", "mom_mse_vs_n", (seeds[1],), {"n_rep": 200 if quick else 20000}),
        ("fig4_3_5", "likelihood_curves", (seeds[2],), {"n_trials": 5 if quick else 100}),
    ]
    for k, method in enumerate(("map", "mle")):
        studies += [
            (f"{method}_vs_snr", "single_target_sweep",
             (method, "snr_db", (0, 10, 20, 30), seeds[3 + 3 * k], M), {}),
            (f"{method}_vs_sigma_phi", "single_target_sweep",
             (method, "sigma_phi_rad", np.array([0.1, 0.5, 1.0, 3.0]) * DEG, seeds[4 + 3 * k],
              M), {}),
            (f"{method}_vs_n", "single_target_sweep",
             (method, "n_repeats", (10, 100, 200, 500), seeds[5 + 3 * k], M), {}),
        ]
    studies += [
        ("map_vs_prior", "prior_sweep", (seeds[9],), {"n_trials": M}),
        ("multi_target_gain", "multi_target_gain", (seeds[10],),
         {"n_trials": 5 if quick else 200,
          "n_targets": (1, 2, 5) if quick else (1, 2, 5, 10, 20, 50)}),
    ]
    done = dict(r for _, r in engines.current().map_unordered(_run_study, studies))
    return {name: done[name] for name, *_ in studies}


def draw_figures(datasets: dict[str, xr.Dataset], folder) -> list[Path]:
    """Render the studies of :func:`run_all` as PNGs into ``folder``; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []

    def save(fig, name):
        p = folder / f"{name}.png"
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    if "fig4_1" in datasets:
        ds = datasets["fig4_1"]
        fig, ax = plt.subplots(1, ds.sizes["estimator"], figsize=(12, 4), sharey=True)
        for a, m in zip(np.atleast_1d(ax), ds.estimator.values, strict=True):
            for sp in ds.sigma_phi_rad.values:
                a.plot(
                    ds.Q_true,
                    ds.Q_hat.sel(estimator=m, sigma_phi_rad=sp),
                    "o-",
                    label=f"σφ={sp / DEG:.2f}°",
                )
            a.plot(ds.Q_true, ds.Q_true, "k--", lw=0.8)
            a.set(title=m, xlabel="true Q", ylabel="estimated Q")
            a.legend()
        save(fig, "fig4_1_mom_vs_true_q")
    if "fig4_2" in datasets:
        ds = datasets["fig4_2"]
        fig, ax = plt.subplots(figsize=(6, 4))
        for m in ds.estimator.values:
            ax.loglog(ds.n_obs, ds.mse.sel(estimator=m), "o-", label=f"{m} (MC)")
            ax.loglog(ds.n_obs, ds.predicted_variance.sel(estimator=m), "--", label=f"{m} (delta)")
        ax.set(xlabel="number of observations", ylabel="MSE")
        ax.legend(fontsize=7)
        save(fig, "fig4_2_mom_mse_vs_n")
    if "fig4_3_5" in datasets:
        ds = datasets["fig4_3_5"]
        fig, ax = plt.subplots(1, 3, figsize=(14, 4))
        for s in ds.snr_db.values:
            ax[0].plot(ds.Q, ds.likelihood_exact.sel(snr_db=s), label=f"{s:g} dB")
            ax[1].plot(ds.Q, ds.posterior.sel(snr_db=s), label=f"{s:g} dB")
        ax[0].set(title="p(Σ|Q) exact (4.3b)", xlabel="Q")
        ax[1].set(title="posterior (4.5)", xlabel="Q")
        ax[2].semilogy(ds.snr_db, ds.rel_error_max_exact, "ko-", label="exact")
        for dl in ds.delta_L.values:
            ax[2].semilogy(
                ds.snr_db,
                ds.rel_error_max_riemann.sel(delta_L=dl),
                "o--",
                label=f"Riemann δL={dl:g}",
            )
        ax[2].set(title="rel. error of the maximum (4.4)", xlabel="SNR (dB)")
        for a in ax:
            a.legend(fontsize=7)
        save(fig, "fig4_3_5_likelihood")
    for key, ds in datasets.items():
        sweep = next(
            (d for d in ("snr_db", "sigma_phi_rad", "n_repeats", "n_targets") if d in ds.dims), None
        )
        if sweep is None or "Q_err" not in ds:
            continue
        x = ds[sweep].values / (DEG if sweep == "sigma_phi_rad" else 1)
        fig, ax = plt.subplots(1, 2, figsize=(11, 4))
        for i in range(ds.sizes[sweep]):
            ax[0].hist(
                ds.Q_err.isel({sweep: i}).values, bins=40, histtype="step", label=f"{x[i]:g}"
            )
        ax[0].set(xlabel="Q_hat - Q_true", title=key)
        ax[0].legend(title=sweep, fontsize=7)
        ax[1].semilogy(x, ds.variance, "o-", label="variance (MC)")
        ax[1].semilogy(x, ds.mse, "s-", label="MSE (MC)")
        if "crb" in ds:
            ax[1].semilogy(x, ds.crb, "k--", label="Cramér–Rao bound")
        if "floor_variance" in ds:
            ax[1].semilogy(x, ds.floor_variance, "r:", label="single-target floor Q²Var(L)")
        if "mse_pooled_single" in ds:
            ax[1].semilogy(x, ds.mse_pooled_single, "^-", label="mean of single-target MLEs")
            ax[1].semilogy(x, ds.mse_mom_mean, "v-", label="pooled mean/E[L]")
        ax[1].set(
            xlabel=sweep.replace("_rad", " (deg)"),
            title=f"coverage {np.round(ds.coverage.values, 3)}",
        )
        ax[1].legend(fontsize=7)
        save(fig, key)
    if "map_vs_prior" in datasets:
        ds = datasets["map_vs_prior"]
        fig, ax = plt.subplots(figsize=(6, 4))
        for m in ds.prior_mean.values:
            ax.semilogy(ds.prior_std, ds.variance.sel(prior_mean=m), "o-", label=f"Q0={m:g}")
        ax.set(xlabel="prior std σ_Q", ylabel="error variance", title="MAP vs prior (4.8)")
        ax.legend()
        save(fig, "fig4_8_map_vs_prior")
    return paths

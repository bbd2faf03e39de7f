"""The fleet model and its robust joint fit: radar health q_i, reflector condition r_j, weather w.

**The model** (issue 20, item 1). For car i, reflector j and pass k, in dB::

    y_ijk = σ_model,k + q_i + r_j + w(b_k) + e_k,     e_k ~ N(0, sd_k²) (heavy tails allowed)

- ``σ_model,k`` (``model_db``): the solver's prediction of the pass for a healthy car, a nominal
  reflector and dry weather (pattern, range, two-ray F⁴, atmosphere: :mod:`validation.driveby`);
  only the residual z_k = y_k − σ_model,k enters the fit.
- q_i = 10 log10(Q_i / q_nominal): the car's radar health in dB, Q the thesis's healthiness
  ratio (eq. 4.6); Q̂_i = q_nominal · 10^(q̂_i/10).
- r_j: the reflector's condition in dB, 10 log10 of the thesis's loss factor L_j (eqs. 4.20,
  4.26): manufacturing and installation, plus dirt, wetness, misalignment. Its prior is
  N(μ_r, s_r²) in dB (the manufacturing loss distribution; default μ_r = −0.5 dB,
  s_r = 0.5 dB, :data:`R_PRIOR_DB`). ``loss_prior_db`` turns a thesis loss distribution
  (:mod:`validation.estimators.loss_distributions`) into that Gaussian in dB.
- w(b): the common weather term of the (day, hour) bin b (``weather_bin``), the same for every
  car and reflector in that hour (wet radome + mean film loss); prior N(0, τ²), τ = 3 dB
  (:data:`WEATHER_PRIOR_SD_DB`), so bins with few passes are shrunk towards dry (0 dB).
- e_k: the pass noise of the thesis's chapter 4 (eq. 4.10's n′ carried into dB by the delta
  method: Gaussian in dB is the pass-average approximation). ``sd_db`` is its std at the
  nominal level; at a level Δ = q + r + w dB below nominal the power-estimate noise in dB grows
  as 10^(−Δ/20) (1/√level), which the fit applies with its current Δ̂ (``noise_at_level``).

**Gauge** (the choice, stated). The data identify only q_i + r_j + w(b): (q + c, r − c) and
(r + c, w − c) fit equally well. We fix both directions robustly, per connected component:

1. *typical car healthy*: within each day's fit the median over the component's cars of
   q̂_i = 0 (relative to q_nominal); the sequential estimator (:mod:`.sequential`) then aligns
   every day to the days before (median of the changes m − b) and re-gauges the cumulative
   estimates so that their main mode — a biweight centre started at the shorth — is 0 dB.
   A median alone is moved by ≈ Φ⁻¹(1/(2(1 − ε)))·se when a fraction ε of cars is faulty
   (0.57 se at ε = 0.3); the redescending centre is not;
2. *median reflector as manufactured*: median over the component's reflectors of r̂_j = μ_r
   — most reflectors are clean.

The weather level is then free (dry hours come out at ≈ 0 dB when μ_r is right; a showery or
even all-day-rainy day needs no dry hour). A wrong μ_r moves every r̂_j and every ŵ(b) by the
same constant and leaves every q̂_i unchanged: car health rests on the first assumption only.
``gauge="prior"`` instead leaves q flat and anchors the level with the r prior alone (the
thesis's situation: one car, reflectors known only through p(L); :func:`single_car_fit`).

**Identifiability.** A pass links car i and reflector j; q and r are determined (given the
gauge) exactly within a connected component of this bipartite car–reflector graph
(:func:`components`, ``scipy.sparse.csgraph.connected_components``); the weather bins of the
component's passes are then determined too. Components too small for a median gauge
(fewer than ``min_component`` cars or reflectors) are left out of the fit of that batch
(``n_skipped``); every other component gets its own gauge. The fleet estimator
(:mod:`.estimator`) additionally requires the union over all days to be one component, or
raises :class:`IdentifiabilityError`.

**The fit** (:func:`fit_passes`, item 2): iteratively reweighted least squares with Huber
weights (c = 1.345, 95 % efficiency at the Gaussian) on the standardised residuals
u_k = (z_k − q_i − r_j − w_b)/(ŝ sd_k), ŝ = 1.4826 MAD(u)/√(1 − p/n) the robust scale (p
free parameters, n passes), solved by alternating weighted means (each block in closed form:
cars, gauge, reflectors, gauge, bins): O(passes) per sweep, no N × M matrix anywhere.

**Intervals.** The Huber M-estimate of a unit's offset, given the others, has the sandwich
variance Σψ²/(sd ŝ)² / (Σψ′/(sd ŝ)²)² ≈ κ / Σ_k ψ′_k/(sd_k ŝ)², κ = Σψ²/Σψ′ pooled over all
passes (weighted by 1/sd²): the per-pass "information" is g_k = ψ′_k/(κ ŝ² sd_k²) [1/dB²].
Passes are correlated within a (unit, hour) cluster (the film on one reflector in one rain hour,
a radome on one car): the pooled cluster-robust ratio φ = Σ_c S_c² / Σ_c Q_c (1 − P_c/P_u) ≥ 1
(S_c the cluster's score sum, Q_c its sum of squared scores, P_c/P_u the cluster's share of
its unit's information, which removes the fitted unit's own degree of freedom) inflates each
unit type's variance: var(q̂_i) = φ_car/Σ_k∈i g_k, var(r̂_j) = φ_refl/Σ_k∈j g_k. This is the
conditional information: the other offsets are taken as known. In a two-way layout with the
median gauges the exact variance of a unit's estimate differs from it by factors 1 − O(1/K)
(the unit's share of its partners' data) and 1 + (π/2 − 1)/K (the median), K the number of
cars (reflectors); the median gauge's own noise, (π/2)·median var/n_units, is added.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components

from geometry.errors import InputError

__all__ = [
    "DayFit",
    "HUBER_C",
    "IdentifiabilityError",
    "R_PRIOR_DB",
    "WEATHER_PRIOR_SD_DB",
    "components",
    "db_to_q",
    "fit_passes",
    "loss_prior_db",
    "q_to_db",
    "single_car_fit",
]

#: Manufacturing prior of the reflector condition r_j in dB: (mean μ_r, std s_r).
R_PRIOR_DB = (-0.5, 0.5)
#: Prior std of the weather term w(b) in dB (shrinkage of sparsely observed hours towards 0).
WEATHER_PRIOR_SD_DB = 3.0
#: The sweeps stop when no offset moves by more than this (dB) in a sweep: two orders below a
#: car's daily standard error (~0.01 dB for a car's 15-20 passes of ~0.05 dB). 1e-6 dB took
#: 2000 sweeps (20× the time) on the issue's 200 × 50 fleet and moved the daily estimates by
#: 0.002 dB, a fifth of that error (measured 2026-12-21).
FIT_TOL_DB = 1e-4
#: Huber's tuning constant (95 % asymptotic efficiency at the Gaussian).
HUBER_C = 1.345
#: 1.4826 · MAD estimates a Gaussian's std.
MAD_TO_SD = 1.482602218505602
DB = 10.0 / np.log(10.0)


class IdentifiabilityError(InputError):
    """The car–reflector graph is not connected: offsets of separate components cannot be
    compared (each would need its own gauge)."""

    def __init__(self, sizes):
        self.sizes = sizes
        super().__init__(
            "passes", "a connected car-reflector graph (every car linked to every other through "
            "shared reflectors), or on_disconnected='per_component'",
            f"{len(sizes)} components of (cars, reflectors) = {sizes[:10]}")


def q_to_db(Q, q_nominal: float = 1.0):
    """q = 10 log10(Q / q_nominal) in dB."""
    return 10.0 * np.log10(np.asarray(Q, float) / q_nominal)


def db_to_q(q_db, q_nominal: float = 1.0):
    """Q = q_nominal · 10^(q/10) (linear, dimensionless)."""
    return q_nominal * 10.0 ** (np.asarray(q_db, float) / 10.0)


def loss_prior_db(loss, n_nodes: int = 4000) -> tuple[float, float]:
    """(mean, std) of 10 log10 L in dB for a thesis loss distribution p(L) (eq. 4.26).

    Midpoint rule in probability: L_u = F⁻¹(u), u = (k − ½)/n — deterministic, no draws.
    """
    u = (np.arange(n_nodes) + 0.5) / n_nodes
    L = np.asarray(loss.ppf(u), float)
    L = L[L > 0]
    x = 10.0 * np.log10(L)
    return float(x.mean()), float(x.std())


def components(car, refl, n_cars: int, n_refl: int):
    """Connected components of the bipartite car–reflector graph of the passes.

    Returns (n_components, labels) with labels over the N + M nodes (cars first, then
    reflectors); nodes without passes are components of their own.
    """
    car = np.asarray(car, np.int64)
    refl = np.asarray(refl, np.int64)
    n = n_cars + n_refl
    g = sparse.coo_matrix((np.ones(car.size, np.int8), (car, n_cars + refl)), shape=(n, n))
    return connected_components(g.tocsr(), directed=False)


def _median_gauge(x, seen_idx_by_comp, target):
    for idx in seen_idx_by_comp:
        if idx.size:
            x[idx] -= np.median(x[idx]) - target


@dataclass
class DayFit:
    """One batch's (day's) joint fit. Unit arrays have the global sizes N, M: ``q``, ``r`` the
    joint posterior mode (dB), ``m_q``, ``m_r`` the data-only estimates given the others (dB,
    NaN where unseen), ``var_q``, ``var_r`` their variances (dB², inf where unseen; φ-inflated,
    gauge noise included); ``w`` (dB) and ``var_w`` per entry of ``bins``."""

    q: np.ndarray
    r: np.ndarray
    bins: np.ndarray
    w: np.ndarray
    m_q: np.ndarray
    m_r: np.ndarray
    var_q: np.ndarray
    var_r: np.ndarray
    var_w: np.ndarray
    scale: float
    kappa: float
    phi_car: float
    phi_refl: float
    sweeps: int
    converged: bool
    n_used: int
    n_skipped: int
    n_components: int
    F_car: float = 1.0
    F_refl: float = 1.0
    #: per-pass arrays of the passes used (car, refl, bin index into ``bins``, z, fit weight v)
    passes: dict = field(default_factory=dict, repr=False)


def fit_passes(car, refl, wbin, z, sd, n_cars: int, n_refl: int, *, gauge: str = "median",
               r_prior_db=R_PRIOR_DB, use_r_prior: bool = False, q_prior=None, r_prior=None,
               weather: bool = True, weather_prior_sd_db: float = WEATHER_PRIOR_SD_DB,
               robust: bool = True, huber_c: float = HUBER_C, noise_at_level: bool = True,
               min_component: int = 3, tol_db: float = None, max_sweeps: int = 2000,
               n_boot: int = 0, rng: np.random.Generator | None = None) -> DayFit:
    """Robust joint fit of q (N cars), r (M reflectors), w (bins) to residuals z = y − σ_model.

    Inputs per pass: car, reflector, weather bin IDs, z [dB], sd [dB] (noise std at the
    nominal level). Passes with non-finite z or sd ≤ 0 are dropped. ``gauge``: "median" (the
    module's default: median car q = 0, median reflector r = μ_r per component) or "prior"
    (q flat, the r prior anchors: requires ``use_r_prior``). ``use_r_prior``: add the prior
    N(μ_r, s_r²) on each r_j to the fit (the fleet estimator adds it once, to the cumulative
    estimate, instead). ``q_prior`` / ``r_prior``: optional (mean, precision) arrays of N / M
    (dB, 1/dB²; precision 0 = flat) — the sequential estimator's information from earlier days,
    which separates a bin's weather from the health of the cars that drove only in it.

    Returns a :class:`DayFit`: the joint posterior mode (``q``, ``r``, ``w``) and, per unit,
    the *data-only* estimate given the others (``m_q``: the car's weighted mean of
    z − r̂ − ŵ over its passes; ``m_r`` likewise) with its variance ``var_q`` / ``var_r``:
    these are independent of the priors' means and are what the day contributes.

    ``n_boot`` > 0 (with a seeded ``rng``): the design factor F of the variances by a
    parametric bootstrap of the linearised fit. The conditional variances take every other
    offset as known; when a car drove in only one or two hour bins its health and those
    hours' weather are estimated from each other, and the true variance is larger. The
    estimator at the final weights is linear in z, so its error is the estimator applied to
    the noise alone: e*_k ~ N(0, ŝ²/p_k), refit with the same weights and priors (means 0),
    the day's common shift removed (as the sequential alignment does); F = Σ_u Σ_b m*_u² /
    (n_boot Σ_u v_u^lin) per unit type, v^lin the conditional variance of the same linear
    estimator, and var is multiplied by max(F, 1). Cost: n_boot more fits at fixed weights.
    """
    if tol_db is None:
        tol_db = FIT_TOL_DB
    if gauge not in ("median", "prior"):
        raise InputError("gauge", "'median' or 'prior'", gauge)
    if gauge == "prior" and not use_r_prior:
        raise InputError("gauge", "'prior' needs use_r_prior=True", gauge)
    mu_r, s_r = (float(v) for v in r_prior_db)
    if not s_r > 0:
        raise InputError("r_prior_db", "(mean, std) with std > 0", r_prior_db)
    car = np.asarray(car, np.int64)
    refl = np.asarray(refl, np.int64)
    wbin = np.asarray(wbin, np.int64)
    z = np.asarray(z, float)
    sd = np.asarray(sd, float)
    ok = np.isfinite(z) & np.isfinite(sd) & (sd > 0)
    if ok.any() and (car[ok].min() < 0 or car[ok].max() >= n_cars
                     or refl[ok].min() < 0 or refl[ok].max() >= n_refl):
        raise InputError("car/reflector", f"IDs in 0..{n_cars - 1} / 0..{n_refl - 1}",
                         "out of range")

    # -- components: fit those big enough for the gauge --------------------------------------
    ncomp, labels = components(car[ok], refl[ok], n_cars, n_refl)
    lab = labels[car]
    cars_in = np.bincount(labels[:n_cars][np.bincount(car[ok], minlength=n_cars) > 0],
                          minlength=ncomp)
    refl_in = np.bincount(labels[n_cars:][np.bincount(refl[ok], minlength=n_refl) > 0],
                          minlength=ncomp)
    need = min_component if gauge == "median" else 1
    big = (cars_in >= need) & (refl_in >= (need if gauge == "median" else 1))
    use = ok & big[lab]
    n_skipped = int(ok.sum() - use.sum())
    car, refl, wbin, z, sd, lab = car[use], refl[use], wbin[use], z[use], sd[use], lab[use]
    n = z.size
    bins, b = np.unique(wbin, return_inverse=True)
    nb = bins.size
    comps = np.flatnonzero(big)
    seen_c = np.bincount(car, minlength=n_cars) > 0
    seen_r = np.bincount(refl, minlength=n_refl) > 0
    cars_by = [np.flatnonzero(seen_c & (labels[:n_cars] == c)) for c in comps]
    refl_by = [np.flatnonzero(seen_r & (labels[n_cars:] == c)) for c in comps]

    q = np.zeros(n_cars)
    r = np.full(n_refl, mu_r)
    w = np.zeros(nb)
    pq_m, pq_p = (np.zeros(n_cars), np.zeros(n_cars)) if q_prior is None else \
        (np.asarray(q_prior[0], float), np.asarray(q_prior[1], float))
    if r_prior is not None:
        pr_m, pr_p = np.asarray(r_prior[0], float), np.asarray(r_prior[1], float)
    elif use_r_prior:
        pr_m, pr_p = np.full(n_refl, mu_r), np.full(n_refl, 1.0 / s_r**2)
    else:
        pr_m, pr_p = np.full(n_refl, mu_r), np.zeros(n_refl)
    pi_r = pr_p
    pi_w = 1.0 / weather_prior_sd_db**2 if weather else np.inf
    p_par = int(seen_c.sum() + seen_r.sum() + (nb if weather else 0)
                - (2 * comps.size if gauge == "median" else 0))
    dof = max(1.0 - p_par / max(n, 1), 0.1)

    p0 = 1.0 / sd**2
    omega = np.ones(n)
    s = 1.0
    sweeps, converged = 0, False
    fit = q[car] + r[refl] + w[b]
    for sweeps in range(1, max_sweeps + 1):
        p = p0 * (10.0 ** (np.clip(fit, -20.0, 6.0) / 10.0) if noise_at_level else 1.0)
        if robust and sweeps > 1:
            u = (z - fit) * np.sqrt(p)
            s = MAD_TO_SD * float(np.median(np.abs(u))) / np.sqrt(dof) if n else 1.0
            s = max(s, 1e-6)
            au = np.abs(u) / s
            omega = np.where(au > huber_c, huber_c / np.maximum(au, 1e-300), 1.0)
        v = omega * p / s**2
        old_q, old_r, old_w = q.copy(), r.copy(), w.copy()
        vc = np.bincount(car, v, n_cars)
        q = np.where(vc > 0, (np.bincount(car, v * (z - r[refl] - w[b]), n_cars) + pq_p * pq_m)
                     / np.where(vc > 0, vc + pq_p, 1.0), 0.0)
        if gauge == "median":
            _median_gauge(q, cars_by, 0.0)
        vr = np.bincount(refl, v, n_refl)
        r = (np.bincount(refl, v * (z - q[car] - w[b]), n_refl) + pi_r * pr_m) \
            / np.where(vr + pi_r > 0, vr + pi_r, 1.0)
        r = np.where(vr > 0, r, np.where(pi_r > 0, pr_m, mu_r))
        if gauge == "median":
            _median_gauge(r, refl_by, mu_r)
        if weather:
            vw = np.bincount(b, v, nb)
            w = np.bincount(b, v * (z - q[car] - r[refl]), nb) / (vw + pi_w)
        fit = q[car] + r[refl] + w[b]
        change = max(np.max(np.abs(q - old_q), initial=0), np.max(np.abs(r - old_r), initial=0),
                     np.max(np.abs(w - old_w), initial=0))
        if change < tol_db and sweeps > 2:
            converged = True
            break

    # -- intervals --------------------------------------------------------------------------
    p = p0 * (10.0 ** (np.clip(fit, -20.0, 6.0) / 10.0) if noise_at_level else 1.0)
    u = (z - fit) * np.sqrt(p) / s
    c = huber_c if robust else np.inf
    psi = np.clip(u, -c, c)
    dpsi = (np.abs(u) <= c).astype(float)
    kappa = float(np.sum(p * psi**2) / max(np.sum(p * dpsi), 1e-300)) if n else 1.0
    g = p * dpsi / (s**2 * kappa)
    score = psi * np.sqrt(p) / s
    phi_car = _cluster_ratio(car, b, nb, score, g)
    phi_refl = _cluster_ratio(refl, b, nb, score, g)
    Jq = np.bincount(car, g, n_cars)
    Jr = np.bincount(refl, g, n_refl)
    vc = np.bincount(car, v, n_cars)
    vr = np.bincount(refl, v, n_refl)
    with np.errstate(invalid="ignore", divide="ignore"):
        m_q = np.where(vc > 0, np.bincount(car, v * (z - r[refl] - w[b]), n_cars) / vc, np.nan)
        m_r = np.where(vr > 0, np.bincount(refl, v * (z - q[car] - w[b]), n_refl) / vr, np.nan)
    with np.errstate(divide="ignore"):
        var_q = np.where(Jq > 0, phi_car / Jq, np.inf)
        var_r_data = np.where(Jr > 0, phi_refl / Jr, np.inf)
    var_r = var_r_data.copy()
    if gauge == "median":
        for idx in cars_by:
            if idx.size:
                var_q[idx] += np.pi / 2 * np.median(var_q[idx]) / idx.size
        for idx in refl_by:
            if idx.size:
                var_r[idx] += np.pi / 2 * np.median(var_r[idx]) / idx.size
    Jw = np.bincount(b, g, nb)
    var_w = 1.0 / (Jw + (pi_w if np.isfinite(pi_w) else 0.0))
    F_car = F_refl = 1.0
    if n_boot and n:
        if rng is None:
            raise InputError("rng", "a seeded numpy Generator when n_boot > 0", None)
        sig2 = s**2 / p  # noise variance of each pass at the final level and scale
        lin_q = np.bincount(car, v**2 * sig2, n_cars) / np.where(vc > 0, vc, 1.0) ** 2
        lin_r = np.bincount(refl, v**2 * sig2, n_refl) / np.where(vr > 0, vr, 1.0) ** 2
        acc_q = acc_r = 0.0
        for _ in range(int(n_boot)):
            e = rng.standard_normal(n) * np.sqrt(sig2)
            bq, br = _linear_fit(car, refl, b, e, v, n_cars, n_refl, nb, pq_p, pi_r, pi_w,
                                 weather, gauge, cars_by, refl_by, tol_db, max_sweeps)
            for est, idx_by in ((bq, cars_by), (br, refl_by)):
                for idx in idx_by:
                    if idx.size:
                        est[idx] -= np.median(est[idx])
            acc_q += float(np.sum(bq[vc > 0] ** 2))
            acc_r += float(np.sum(br[vr > 0] ** 2))
        F_car = max(1.0, acc_q / (n_boot * float(np.sum(lin_q[vc > 0]))))
        F_refl = max(1.0, acc_r / (n_boot * float(np.sum(lin_r[vr > 0]))))
        var_q = var_q * F_car
        var_r = var_r * F_refl
    return DayFit(q, r, bins, w, m_q, m_r, var_q, var_r, var_w, float(s), kappa, phi_car, phi_refl,
                  sweeps, converged, n, n_skipped, int(comps.size), F_car, F_refl,
                  passes={"car": car, "refl": refl, "b": b, "z": z, "v": v, "g": g})


def _linear_fit(car, refl, b, z, v, n_cars, n_refl, nb, pq_p, pi_r, pi_w, weather, gauge,
                cars_by, refl_by, tol_db, max_sweeps):
    """The fit at fixed weights v with zero prior means: the data-only estimates (m_q, m_r)."""
    q = np.zeros(n_cars)
    r = np.zeros(n_refl)
    w = np.zeros(nb)
    vc = np.bincount(car, v, n_cars)
    vr = np.bincount(refl, v, n_refl)
    vw = np.bincount(b, v, nb)
    for sweep in range(max_sweeps):
        old = np.concatenate([q, r, w])
        q = np.bincount(car, v * (z - r[refl] - w[b]), n_cars) / np.where(vc > 0, vc + pq_p, 1.0)
        if gauge == "median":
            _median_gauge(q, cars_by, 0.0)
        r = np.bincount(refl, v * (z - q[car] - w[b]), n_refl) / np.where(vr + pi_r > 0,
                                                                          vr + pi_r, 1.0)
        if gauge == "median":
            _median_gauge(r, refl_by, 0.0)
        if weather:
            w = np.bincount(b, v * (z - q[car] - r[refl]), nb) / (vw + pi_w)
        if np.max(np.abs(np.concatenate([q, r, w]) - old)) < tol_db and sweep > 1:
            break
    with np.errstate(invalid="ignore", divide="ignore"):
        m_q = np.where(vc > 0, np.bincount(car, v * (z - r[refl] - w[b]), n_cars) / vc, 0.0)
        m_r = np.where(vr > 0, np.bincount(refl, v * (z - q[car] - w[b]), n_refl) / vr, 0.0)
    return m_q, m_r


def _cluster_ratio(unit, b, nb, score, g) -> float:
    """Pooled cluster-robust variance ratio φ ≥ 1 of the (unit, hour-bin) clusters."""
    if unit.size == 0:
        return 1.0
    key = unit * nb + b
    ck, inv = np.unique(key, return_inverse=True)
    S = np.bincount(inv, score)
    Q = np.bincount(inv, score**2)
    P = np.bincount(inv, g)
    cu = ck // nb
    Pu = np.bincount(cu, P)[cu] if cu.size else P
    share = np.where(Pu > 0, P / np.where(Pu > 0, Pu, 1.0), 1.0)
    den = float(np.sum(Q * (1.0 - share)))
    if den <= 1e-12 * max(float(Q.sum()), 1e-300):
        return 1.0
    return max(1.0, float(np.sum(S**2 * (share < 1.0)) / den))


def single_car_fit(z_db, sd_db, reflector, r_prior_db=R_PRIOR_DB, robust: bool = False,
                   conf: float = 0.95) -> dict:
    """One car alone: the joint fit with w ≡ 0, the r prior as the only anchor (gauge "prior").

    For one car the Gaussian joint mode over (q, r_1…r_K) with the prior N(μ_r, s_r²) on each
    r_j and q flat equals the *marginal* ML of q with each r_j integrated over its prior
    (profiling a Gaussian random effect gives the generalised least squares estimate):

        p(z | q) = Π_j ∫ N(z̄_j; q + r, v_j) N(r; μ_r, s_r²) dr = Π_j N(z̄_j; q + μ_r, v_j + s_r²),
        q̂ = Σ_j (z̄_j − μ_r)/(v_j + s_r²) / Σ_j 1/(v_j + s_r²),  var q̂ = 1/Σ_j 1/(v_j + s_r²),

    which is the thesis's multi-target likelihood (eq. 4.29, its factorised form of
    :mod:`validation.estimators.multi_target`) with Q L_j written in dB (q + r_j) and the loss
    distribution p(L) replaced by its Gaussian in dB (:func:`loss_prior_db`). Returns q̂ [dB],
    its variance [dB²], the closed form [dB], Q̂ (linear, q_nominal = 1) and the interval.
    """
    from scipy.stats import norm

    refl = np.asarray(reflector)
    ids, j = np.unique(refl, return_inverse=True)
    K = ids.size
    z = np.asarray(z_db, float)
    sd = np.asarray(sd_db, float)
    f = fit_passes(np.zeros(z.size, np.int64), j, np.zeros(z.size, np.int64), z, sd, 1, K,
                   gauge="prior", r_prior_db=r_prior_db, use_r_prior=True, weather=False,
                   robust=robust, noise_at_level=False, tol_db=1e-10, max_sweeps=100000)
    mu_r, s_r = r_prior_db
    pj = np.bincount(j, 1.0 / sd**2, K)
    zbar = np.bincount(j, z / sd**2, K) / pj
    a = 1.0 / (1.0 / pj + s_r**2)
    closed = float(np.sum(a * (zbar - mu_r)) / np.sum(a))
    var = float(1.0 / np.sum(a))
    k = float(norm.ppf(0.5 + conf / 2))
    q = float(f.q[0])
    return {"q_db": q, "var_db2": var, "q_closed_form_db": closed, "Q_hat": float(db_to_q(q)),
            "interval": (float(db_to_q(q - k * np.sqrt(var))),
                         float(db_to_q(q + k * np.sqrt(var)))),
            "sweeps": f.sweeps}

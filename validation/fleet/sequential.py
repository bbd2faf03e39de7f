"""The sequential fleet estimator: per-unit sufficient statistics, level tests and CUSUMs by day.

**State** (:class:`FleetState`, memory O(N + M + bins), independent of the number of passes):
per car and per reflector the cumulative information A = Σ_d 1/var_d [1/dB²] and information
sum Σ_d m_d/var_d of the daily data-only estimates m_d (:func:`model.fit_passes`), a CUSUM
statistic, the day and kind of its first alarm; per weather bin ŵ and its variance. The
cumulative estimate is q̂_i = Σ m/var / Σ 1/var (flat prior on q, the thesis's MLE), r̂_j the
same combined once with the manufacturing prior N(μ_r, s_r²), var r̂_j = 1/(A_j + 1/s_r²) +
(π/2) s_r²/M (the median-reflector gauge rests on M manufacturing draws).

The next day's fit uses the state as its prior (q_i ~ N(q̂_i, 1/A_i + σ_drift²), likewise r_j,
σ_drift = :data:`DRIFT_SD_DB` per day, a random-walk allowance so that a step is not held back),
which is what separates a rain hour from the cars that drove only in it; the daily
estimates m_d themselves are data-only, so the cumulative sums use each day's data once.

**Calibration of the daily variances.** The daily variance var_d = φ_d v_d: v_d from the
conditional information (:mod:`.model`), φ_d ≥ 1 a robust day factor per unit type: the
median over units of (m_d − b)²/(v_d + var b) divided by 0.4549 (the median of χ²₁), b the
unit's estimate from the days before. It absorbs what the conditional information omits (the
errors of ŵ and of the partners' offsets, the gauge's noise) and real day-to-day variation
(wet radomes of different cars); a median is not moved by the few faulty units.

**Alarms** (item 3), each a one-sided test that the unit is *below its threshold*, not merely
different from healthy:

- level test, car i, every day d it has data: alarm when the upper confidence bound
  q̂_i + z_α √var q̂_i < q_a = 10 log10(q_alarm / q_nominal) (H0: Q_i ≥ q_alarm);
  reflector j: r̂_j + z_α √var r̂_j < reflector_alarm_db (H0: r_j ≥ threshold);
- CUSUM (Page), from a unit's second day of data: increment
  λ_d = log N(m_d; a, V) − log N(m_d; b, V) = (a − b)(2 m_d − a − b)/(2V),
  V = var_d + var b, b the estimate before day d (H0: unchanged), a = min(threshold, b − δ)
  (H1: dropped to the threshold, at least δ = :data:`MIN_SHIFT_DB`); W_d = max(0, W_{d−1} + λ_d),
  alarm when W_d ≥ h.

**Family-wise false-alarm rate** (:func:`thresholds`). With U = N + M units and D days, the
rate α is split in half. Level tests: at most D looks per unit, Bonferroni over U·D looks:
z_α = Φ⁻¹(1 − α/(2UD)); each look has probability ≤ α/(2UD) at the boundary Q = q_alarm (and
less for healthier units). CUSUM: W_d ≥ h means some SPRT started at a day s ≤ d crossed h,
and under H0 each crosses with probability ≤ e^{−h} (Ville's inequality for the likelihood
ratio martingale; Lorden's ARL₀ ≥ e^h); Bonferroni over U units and D starts:
h = log(2UD/α). Together P(any false alarm in D days) ≤ α. Scaling: both thresholds grow only
logarithmically with fleet size and days, z_α ≈ √(2 ln(2UD/α)), h = ln(2UD/α): the default
α = 0.01 for 200 cars × 50 reflectors × 30 days gives UD = 7500, z_α = 4.83, h = 14.2; for
10⁴ × 10³ × 30, UD = 3.3·10⁵, z_α = 5.66, h = 18.0. For a fixed per-test threshold instead,
the family-wise rate would grow linearly in U·D. The bounds are conservative: a healthy unit
far above its threshold false-alarms far less often than α/(2UD) per look.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from geometry.errors import InputError
from validation.fleet.model import R_PRIOR_DB, DayFit

__all__ = ["DRIFT_SD_DB", "robust_centre", "MIN_SHIFT_DB", "FleetState", "day_factor", "thresholds"]

#: Random-walk allowance of the day-to-day prior (dB per day): a unit may change this much.
DRIFT_SD_DB = 2.0
#: Smallest shift (dB) a CUSUM looks for when a unit is already near its threshold.
MIN_SHIFT_DB = 0.5
#: Median of the χ²₁ distribution.
CHI2_1_MEDIAN = float(stats.chi2.ppf(0.5, 1))
#: Healthy prior of q on a unit's first day (dB): only separates weather from cars the data
#: cannot (a car that drove in one hour bin only); the daily estimates are data-only.
FIRST_DAY_Q_PRIOR_SD_DB = 3.0
#: Biweight tuning constant of the gauge's centre, in units of the shorth scale (a cut at 3σ:
#: ≈ 85 % efficiency at the Gaussian; the gauge's noise is ~1/N of a unit's variance anyway).
BIWEIGHT_C = 3.0


def thresholds(n_units: int, n_days: int, family_rate: float = 0.01, coverage: float = 0.95,
               split: float = 0.5) -> dict:
    """Per-test thresholds for a family-wise false-alarm probability ``family_rate`` over
    ``n_units`` units and ``n_days`` days (see the module docstring)."""
    if not (0 < family_rate < 1):
        raise InputError("family_rate", "must be in (0, 1)", family_rate)
    if not (0 < coverage < 1):
        raise InputError("coverage", "must be in (0, 1)", coverage)
    UD = max(int(n_units), 1) * max(int(n_days), 1)
    a_level = family_rate * split / UD
    a_cusum = family_rate * (1 - split) / UD
    return {"family_rate": family_rate, "n_units": int(n_units), "n_days": int(n_days),
            "alpha_per_look": a_level, "z_level": float(stats.norm.isf(a_level)),
            "alpha_per_cusum_start": a_cusum, "h_cusum": float(np.log(1.0 / a_cusum)),
            "z_interval": float(stats.norm.ppf(0.5 + coverage / 2)), "coverage": coverage}


def day_factor(m, b, v, vb, min_units: int = 5) -> float:
    """Robust day factor φ ≥ 1: median((m − b)²/(v + vb)) / median(χ²₁) over units with both."""
    ok = np.isfinite(m) & np.isfinite(b) & np.isfinite(v) & np.isfinite(vb)
    if ok.sum() < min_units:
        return 1.0
    t = (m[ok] - b[ok]) ** 2 / (v[ok] + vb[ok])
    return max(1.0, float(np.median(t)) / CHI2_1_MEDIAN)


def robust_centre(x, c: float = BIWEIGHT_C, n_iter: int = 100) -> float:
    """Location of the main mode of ``x``: Tukey's biweight M-estimate (tuning ``c``) started
    at the median of the shortest half of the data (the shorth), with the scale
    S = (length of the shortest half)/(2 · 0.6745) (= σ for a Gaussian). A redescending
    estimator: units further than c·S from the centre get no weight, so a minority of faulty
    units, however many standard errors away, does not move it (a median is moved by about
    Φ⁻¹(1/(2(1 − ε)))·σ when a fraction ε sits on one side)."""
    x = np.sort(np.asarray(x, float)[np.isfinite(x)])
    n = x.size
    if n == 0:
        return 0.0
    if n < 4:
        return float(np.median(x))
    k = (n + 1) // 2
    widths = x[k - 1:] - x[:n - k + 1]
    i0 = int(np.argmin(widths))
    mu = float(np.median(x[i0:i0 + k]))
    S = float(widths[i0]) / (2 * 0.6745)
    if S <= 0:
        return mu
    for _ in range(n_iter):
        u = (x - mu) / (c * S)
        w = np.where(np.abs(u) < 1, (1 - u**2) ** 2, 0.0)
        new = float(np.sum(w * x) / np.sum(w))
        if abs(new - mu) < 1e-13 * (1.0 + abs(mu)):
            return new
        mu = new
    return mu


class _Units:
    """Sufficient statistics and alarms of one unit type (cars or reflectors).

    ``info``, ``info_sum`` are kept in the *raw* gauge of the days' fits (each day's estimates
    aligned to the earlier days by the median of their changes m − b); ``offset`` re-gauges
    them every day: the biweight location of the units' cumulative estimates is set to the
    gauge's target (0 dB for cars, μ_r for reflectors)."""

    def __init__(self, n: int, threshold_db: float, target_db: float, prior=None,
                 mode_centre: bool = False):
        self.n = n
        self.mode_centre = mode_centre
        self.threshold = float(threshold_db)
        self.target = float(target_db)
        self.prior = prior  # (mean, precision) of the final combination, or None
        self.info = np.zeros(n)
        self.info_sum = np.zeros(n)
        self.offset = 0.0
        self.W = np.zeros(n)
        self.alarm_day = np.full(n, -1, np.int32)
        self.alarm_kind = np.zeros(n, np.int8)  # 1 level, 2 CUSUM
        self.n_days_seen = np.zeros(n, np.int32)

    def raw(self):
        with np.errstate(invalid="ignore", divide="ignore"):
            return (np.where(self.info > 0, self.info_sum / np.where(self.info > 0, self.info, 1),
                             np.nan), np.where(self.info > 0, 1.0 / np.where(
                                 self.info > 0, self.info, 1), np.inf))

    def estimate(self, with_prior: bool = True):
        """(estimate, variance) in dB, dB², in the reported gauge; units without data: the
        prior (or NaN, inf)."""
        est, var = self.raw()
        est = est - self.offset
        if with_prior and self.prior is not None:
            pm, pp = self.prior
            info = np.where(np.isfinite(var), 1.0 / var, 0.0) + pp
            s = np.where(np.isfinite(est), est / var, 0.0) + pp * pm
            est, var = s / info, 1.0 / info
        return est, var

    def update(self, day: int, m, var_day, z_level: float, h: float, extra_var: float = 0.0):
        """Add one day's data-only estimates; returns (new alarm IDs, λ, φ, alignment)."""
        b_raw, vb = self.raw()
        seen = np.isfinite(m) & np.isfinite(var_day)
        has_b = seen & (self.info > 0)
        align = float(np.median(m[has_b] - b_raw[has_b])) if has_b.sum() >= 3 else 0.0
        m = np.where(seen, m - align, np.nan)
        phi = day_factor(m, np.where(has_b, b_raw, np.nan), var_day, np.where(has_b, vb, np.nan))
        var = phi * var_day
        lam = np.zeros(self.n)
        if has_b.any():
            bb = b_raw[has_b] - self.offset
            mm = m[has_b] - self.offset
            a = np.minimum(self.threshold, bb - MIN_SHIFT_DB)
            V = var[has_b] + vb[has_b]
            lam[has_b] = (a - bb) * (2 * mm - a - bb) / (2 * V)
        self.W = np.where(has_b, np.maximum(0.0, self.W + lam), self.W)
        self.info = self.info + np.where(seen, 1.0 / var, 0.0)
        self.info_sum = self.info_sum + np.where(seen, m / var, 0.0)
        self.n_days_seen += seen
        raw, _ = self.raw()
        centre = robust_centre if self.mode_centre else np.median
        self.offset = float(centre(raw[self.info > 0])) - self.target if np.any(self.info > 0) \
            else 0.0
        est, v = self.estimate(with_prior=True)
        ucb = est + z_level * np.sqrt(v + extra_var)
        level = seen & (ucb < self.threshold)
        cusum = has_b & (self.W >= h)
        new = (self.alarm_day < 0) & (level | cusum)
        self.alarm_day[new] = day
        self.alarm_kind[new] = np.where(level[new], 1, 2)
        return np.flatnonzero(new), lam, phi, align

    def arrays(self):
        return [self.info, self.info_sum, self.W, self.alarm_day, self.alarm_kind,
                self.n_days_seen]


class FleetState:
    """Everything the sequential estimator keeps between days: O(N + M + bins) numbers."""

    def __init__(self, n_cars: int, n_refl: int, n_bins: int, q_alarm_db: float,
                 reflector_alarm_db: float, r_prior_db=R_PRIOR_DB, drift_sd_db=DRIFT_SD_DB):
        mu_r, s_r = (float(v) for v in r_prior_db)
        self.n_cars, self.n_refl = int(n_cars), int(n_refl)
        self.r_prior_db = (mu_r, s_r)
        self.drift = float(drift_sd_db)
        self.cars = _Units(self.n_cars, q_alarm_db, 0.0, mode_centre=True)
        self.refl = _Units(self.n_refl, reflector_alarm_db, mu_r,
                           prior=(np.full(self.n_refl, mu_r), np.full(self.n_refl, 1 / s_r**2)))
        self.w = np.full(int(n_bins), np.nan)
        self.var_w = np.full(int(n_bins), np.nan)
        #: union-find of the car–reflector graph so far: component label of each node
        self.labels = np.arange(self.n_cars + self.n_refl, dtype=np.int32)
        self.seen_node = np.zeros(self.n_cars + self.n_refl, bool)
        self.days_done = 0
        self.phi = []  # (day, φ_car, φ_refl): O(days), a few numbers a day

    def gauge_var_r(self) -> float:
        """(π/2) s_r²/M_seen: the median-reflector gauge rests on M manufacturing draws."""
        m_seen = max(int(self.seen_node[self.n_cars:].sum()), 1)
        return np.pi / 2 * self.r_prior_db[1] ** 2 / m_seen

    def priors(self):
        """(q_prior, r_prior) for the next day's fit: the state's estimates with a random-walk
        allowance; cars never seen get the weak healthy prior, reflectors the manufacturing."""
        q, vq = self.cars.estimate(with_prior=False)
        q_m = np.where(np.isfinite(q), q, 0.0)
        q_p = np.where(np.isfinite(q), 1.0 / (vq + self.drift**2),
                       1.0 / FIRST_DAY_Q_PRIOR_SD_DB**2)
        r, vr = self.refl.estimate(with_prior=True)
        seen = self.refl.info > 0
        r_p = np.where(seen, 1.0 / (vr + self.drift**2), 1.0 / self.r_prior_db[1] ** 2)
        return (q_m, q_p), (r, r_p)

    def update(self, day: int, fit: DayFit, th: dict) -> dict:
        """Fold one day's fit in; returns the alarms first raised that day."""
        car, refl = fit.passes["car"], fit.passes["refl"]
        self.seen_node[car] = True
        self.seen_node[self.n_cars + refl] = True
        new_c, lam_c, phi_c, _ = self.cars.update(day, fit.m_q, fit.var_q, th["z_level"],
                                                  th["h_cusum"])
        new_r, lam_r, phi_r, _ = self.refl.update(day, fit.m_r, fit.var_r, th["z_level"],
                                               th["h_cusum"], extra_var=self.gauge_var_r())
        ok = np.isfinite(fit.w)
        self.w[fit.bins[ok]] = fit.w[ok]
        self.var_w[fit.bins[ok]] = fit.var_w[ok]
        # connectivity of the union graph: today's edges plus an edge from every node to the
        # first node of its earlier component
        node = np.arange(self.labels.size)
        first = np.full(self.labels.size, -1)
        first[self.labels[::-1]] = node[::-1]
        rep = first[self.labels]
        n = self.labels.size
        ec = np.concatenate([car, node])
        er = np.concatenate([self.n_cars + refl, rep])
        self.labels = components_from_edges(ec, er, n).astype(np.int32)
        self.days_done += 1
        self.phi.append((day, phi_c, phi_r))
        return {"cars": new_c, "reflectors": new_r, "lam_car": lam_c, "lam_refl": lam_r,
                "phi_car": phi_c, "phi_refl": phi_r}

    def union_components(self):
        """Component sizes (cars, reflectors) of the union graph over the nodes seen so far,
        largest first, and the label of each node."""
        lab = self.labels
        seen = self.seen_node
        ids = np.unique(lab[seen])
        sizes = [(int(((lab[:self.n_cars] == c) & seen[:self.n_cars]).sum()),
                  int(((lab[self.n_cars:] == c) & seen[self.n_cars:]).sum())) for c in ids]
        order = np.argsort([-(a + b) for a, b in sizes], kind="stable")
        return [sizes[k] for k in order], [int(ids[k]) for k in order]

    def nbytes(self) -> int:
        """Bytes of every array the state keeps (the memory test's measure)."""
        arrs = self.cars.arrays() + self.refl.arrays() + list(self.refl.prior) + [
            self.w, self.var_w, self.labels, self.seen_node]
        return int(sum(a.nbytes for a in arrs))


def components_from_edges(a, b, n: int) -> np.ndarray:
    """Connected-component labels of an undirected graph on n nodes with edges (a_k, b_k)."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components

    g = sparse.coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(n, n)).tocsr()
    return connected_components(g, directed=False)[1]

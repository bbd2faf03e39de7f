"""Manufacturing tolerance table: the largest error spread that keeps the RCS loss within budget.

Question (issue 6): for a trihedral of leg ``l``, how large may the spread σ of one kind of
error be so that a manufactured (or installed) reflector loses at most ``budget`` dB of its RCS,
at every frequency of the radar band, with probability at least ``confidence``?

Error families (each searched separately, the others held at zero; SI inside):

=================== ==========================================================================
family              realization i with spread σ (z_i fixed standard normals, see below)
=================== ==========================================================================
``dihedral``        δ = σ (z₁, z₂, z₃): the three dihedral angles err **independently**, each
                    N(0, σ²) (CONVENTIONS.md δ_xy_yz, δ_yz_zx, δ_zx_xy) — a manufacturer's
                    per-angle tolerance
``dihedral_common`` δ = σ z (z, z, z): one error common to the three angles, the seed's
                    "threefold angular error" of (3.58) and Table 3.1
``leg``             l = l₀ + σ z (one error for the three legs, the seed's 3.55; or one per leg
                    with ``leg_mode="independent"``)
``orientation``     installation pose: incidence (θ₀ + σ z_θ, φ₀ + σ z_φ), σ_θ = σ_φ = σ
                    (the vehicle-position spread of section 3.2.4 is *not* included: it is the
                    road, not a tolerance)
=================== ==========================================================================

Loss of a realization: ``L_i = min_f σ_i(f) / σ_ideal(f)`` over the band's frequencies
(``band_points`` equally spaced, edges included: "within budget across the band" means at every
one of them), each σ solved by the PO-SBR solver (:func:`rcs_solver.campaign.solve_slots`, all
frequencies in one trace), the ideal being the perfect reflector of the nominal leg at
boresight, same frequency, polarization and settings. A realization is *within budget* when
``L_i ≥ 10^(−budget/10)``.

Statistical meaning. For a spread σ the quantity of interest is
``P(σ) = P(L ≥ 10^(−budget/10))`` over the error distribution. With ``n`` realizations,
``P̂(σ) = k(σ)/n``. The tolerance σ* is the largest σ with ``k(σ) ≥ m`` where
``m = ⌈confidence · n⌉`` (default: the empirical confidence reaches the target), or, with
``conservative=True``, the smallest ``m`` whose one-sided Clopper–Pearson lower bound at level
``cp_level`` is ≥ confidence (then ``P(σ*) ≥ confidence`` holds with that probability). Either
way the record reports ``P̂(σ*)``, its binomial standard error √(P̂(1−P̂)/n) and the
Clopper–Pearson lower bound. Without ``conservative`` the true P(σ*) is below the target about
half the time; the 1 % tail needs n ≳ 1000 at confidence 0.99 to hold ≈ 10 failures.

Common random numbers. Every σ uses the *same* standard normals ``z_i`` (realization i's stream
of :func:`validation.montecarlo.campaign.standard_draws`, so the campaign and this search share
draws for one seed) scaled by σ. ``k(σ)`` is then a deterministic step function of σ, and it is
non-increasing when each realization's loss is non-increasing along its own ray ``σ·z_i`` — true
for the main lobe of every family (sinc⁴ main lobe, GO quadratic loss, (l/l₀)⁴), up to the
solver's ray-grid noise (±0.3 % in σ at 10 rays/λ) and the small PO ripples of docs/montecarlo.md.

Search (per leg and family): a full evaluation at an analytic first guess (sinc⁴ law, GO
curvature, (l/l₀)⁴), expanded by extrapolating the critical realization's loss (quadratic in σ)
until one σ passes and one fails; then bisection to ``rtol`` relative. Inside the bracket only
the *undecided* realizations are solved (those that passed at a smaller σ only and failed at a
larger σ only); the others are inferred from the monotonicity above. With ``verify=True``
(default) every realization is finally solved at σ* itself, so ``k(σ*)`` and the reported
confidence are exact for the sample; realizations whose inference was wrong are counted
(``monotonicity_violations``) and, if σ* then fails, the search continues from there with full
evaluations. A spread that still passes at the family's upper limit (2° dihedral, 3 % of the leg,
10° orientation: the limits of the campaign) is reported as that limit with ``at_limit=True``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
import scipy.stats

from geometry.errors import InputError
from geometry.frame import BORESIGHT_PHI_RAD, BORESIGHT_THETA_RAD
from validation.compute import cached, current, prepare_worker
from validation.montecarlo import defect_limits
from validation.montecarlo.realizations import (
    MAX_SIGMA_DIHEDRAL_RAD,
    MAX_SIGMA_LEG_FRACTION,
    MAX_SIGMA_THETA_RAD,
    check_count_and_seed,
    standard_draws,
)

FAMILIES = ("dihedral", "dihedral_common", "leg", "orientation")
#: Table 3.1 of the seed: leg (m) -> largest σ_δ without a second peak (deg), common δ.
TABLE_3_1_SECOND_PEAK_DEG = {0.1: 0.50, 0.2: 0.25, 0.3: 0.20}
DEFAULT_REALIZATIONS = 1000
BRACKET_FACTOR = 1.3


@dataclass(frozen=True)
class ToleranceConfig:
    """Settings of one tolerance table (SI)."""

    legs_m: tuple[float, ...]
    band_hz: tuple[float, float] = (76e9, 77e9)
    loss_budget_db: float = 1.0
    confidence: float = 0.99
    realizations: int = DEFAULT_REALIZATIONS
    seed: int = 0
    band_points: int = 3
    families: tuple[str, ...] = FAMILIES
    leg_mode: str = "common"
    conservative: bool = False
    cp_level: float = 0.95
    rtol: float = 0.01
    verify: bool = True
    polarization: str = "VV"
    rays_per_wavelength: float = 10.0
    max_bounces: int = 5
    orders: str = "1,2,3,4"
    #: engine of the flat-plate families (issue 21): "auto" (= beams: the realizations are
    #: flat-plate trihedrals), "beams" or "rays"
    method: str = "auto"

    def validate(self) -> ToleranceConfig:
        """Raise :class:`InputError` (named after the CLI option) for any bad parameter."""
        legs = tuple(self.legs_m)
        if not legs:
            raise InputError("--leg", "needs at least one leg length in m", legs)
        for leg in legs:
            if not (isinstance(leg, (int, float)) and math.isfinite(leg) and leg > 0):
                raise InputError("--leg", "leg lengths must be positive (m)", leg)
            if not 0.005 <= leg <= 2.0:
                raise InputError("--leg", "leg lengths must be within [0.005, 2] m", leg)
        lo, hi = self.band_hz
        if not (math.isfinite(lo) and math.isfinite(hi) and 1e9 <= lo <= hi <= 300e9):
            raise InputError("--band", "must be LO-HI in GHz with 1 <= LO <= HI <= 300",
                             f"{lo / 1e9:g}-{hi / 1e9:g}")
        b = self.loss_budget_db
        if not (math.isfinite(b) and b > 0):
            raise InputError("--loss-budget-db", "must be a loss budget > 0 dB", b)
        c = self.confidence
        if not (math.isfinite(c) and 0 < c < 1):
            raise InputError("--confidence", "must be a probability in (0, 1)", c)
        check_count_and_seed(self.realizations, self.seed)
        if int(self.band_points) != self.band_points or not 1 <= self.band_points <= 64:
            raise InputError("--band-points", "must be a whole number in [1, 64]",
                             self.band_points)
        bad = [f for f in self.families if f not in FAMILIES]
        if bad or not self.families:
            raise InputError("--families", f"a comma list of {','.join(FAMILIES)}",
                             ",".join(self.families))
        if self.leg_mode not in ("common", "independent"):
            raise InputError("--leg-mode", "must be common or independent", self.leg_mode)
        if not 0 < self.cp_level < 1:
            raise InputError("cp_level", "must be in (0, 1)", self.cp_level)
        if not 0 < self.rtol < 0.5:
            raise InputError("rtol", "must be in (0, 0.5)", self.rtol)
        if self.polarization not in ("VV", "HH"):
            raise InputError("--polarization", "must be VV or HH", self.polarization)
        from rcs_solver.api import validate_settings

        validate_settings(self.rays_per_wavelength, self.max_bounces, self.order_list())
        from rcs_solver.api import validate_method

        validate_method(self.method)
        # enough realizations to prove the confidence?
        required_passes(int(self.realizations), c, self.conservative, self.cp_level)
        return self

    def order_list(self) -> list[int]:
        try:
            return [int(o) for o in str(self.orders).split(",")]
        except ValueError:
            raise InputError("--orders", "takes bounce orders among 1, 2, 3, 4",
                             self.orders) from None

    @property
    def threshold(self) -> float:
        """The smallest loss ratio within budget, 10^(−budget/10)."""
        return 10.0 ** (-self.loss_budget_db / 10.0)

    def frequencies_hz(self) -> np.ndarray:
        lo, hi = self.band_hz
        if self.band_points == 1 or lo == hi:
            return np.array([0.5 * (lo + hi)])
        return np.linspace(lo, hi, int(self.band_points))


# --- statistics ------------------------------------------------------------------------------

def clopper_pearson_lower(k: int, n: int, level: float = 0.95) -> float:
    """One-sided Clopper–Pearson lower bound of a binomial proportion (k successes of n)."""
    if k <= 0:
        return 0.0
    return float(scipy.stats.beta.ppf(1.0 - level, k, n - k + 1))


def required_passes(n: int, confidence: float, conservative: bool = False,
                    cp_level: float = 0.95) -> int:
    """Realizations within budget needed out of ``n`` (see the module docs)."""
    if not conservative:
        return min(n, int(math.ceil(confidence * n - 1e-9)))
    for m in range(int(math.floor(confidence * n)), n + 1):
        if clopper_pearson_lower(m, n, cp_level) >= confidence:
            return m
    k_all = clopper_pearson_lower(n, n, cp_level)
    need = int(math.ceil(math.log(1.0 - cp_level) / math.log(confidence)))
    raise InputError("--realizations", f"--conservative needs at least {need} realizations at "
                     f"this confidence (with {n} even all within budget only proves "
                     f"{k_all:.4f})", n)


def binomial_se(k: int, n: int) -> float:
    p = k / n
    return math.sqrt(max(p * (1 - p), 0.0) / n)


# --- the solver side -------------------------------------------------------------------------

def family_limit(family: str, leg_m: float, corr_m: float = 5e-3) -> float:
    """Largest σ searched for a family (the campaign's limits), SI."""
    if family in ("flatness", "roughness", "seam"):  # plate defects (defect_tolerance.py)
        return defect_limits.family_limit(family, leg_m, corr_m)
    if family in ("dihedral", "dihedral_common"):
        return MAX_SIGMA_DIHEDRAL_RAD
    if family == "leg":
        return MAX_SIGMA_LEG_FRACTION * leg_m
    return MAX_SIGMA_THETA_RAD


def first_guess(family: str, leg_m: float, threshold: float, confidence: float,
                freq_max_hz: float) -> float:
    """A first σ from the seed's laws (sinc⁴, GO curvature, (l/l₀)⁴); only a starting point."""
    if family in ("flatness", "roughness", "seam"):  # plate defects (defect_tolerance.py)
        return defect_limits.first_guess(family, leg_m, threshold, freq_max_hz)
    from validation.laws.non_orth import inverse_main_lobe

    if family in ("dihedral", "dihedral_common"):
        d = float(inverse_main_lobe([threshold], leg_m, freq_max_hz)[0])
        if family == "dihedral":  # δ_rms = σ √(χ²₃/3) is the law's argument
            return d / math.sqrt(scipy.stats.chi2.ppf(confidence, 3) / 3.0)
        return d / scipy.stats.norm.ppf(0.5 + 0.5 * confidence)
    if family == "leg":
        return leg_m * (1.0 - threshold**0.25) / scipy.stats.norm.ppf(confidence)
    # orientation: L ≈ 1 − N Δθ² − K Δφ² (N = 5, K = 10/3); use their mean for both
    return math.sqrt((1.0 - threshold) / (4.17 * scipy.stats.chi2.ppf(confidence, 2)))


class BandEvaluator:
    """Worst-over-band loss factors of one leg's realizations, solved with PO-SBR.

    ``z``: (n, 9) standard draws of :func:`~validation.montecarlo.campaign.standard_draws`.
    :meth:`losses` returns (n_sel, n_freq) loss ratios for the selected rows at spread σ.
    """

    def __init__(self, leg_m: float, freqs_hz, *, polarization: str = "VV",
                 rays_per_wavelength: float = 10.0, max_bounces: int = 5,
                 orders=(1, 2, 3, 4), leg_mode: str = "common", variant: str | None = None,
                 method: str = "auto"):
        from geometry.fast_mesh import trihedral_mesh
        from rcs_solver.campaign import SlotScene, realization_method, solve_realizations
        from rcs_solver.variant import select_variant

        self.leg_m = float(leg_m)
        self.freqs_hz = np.atleast_1d(np.asarray(freqs_hz, float))
        self.leg_mode = leg_mode
        self.variant = select_variant(variant)
        self._solve = solve_realizations
        self._mesh = trihedral_mesh
        self._SlotScene = SlotScene
        perfect = trihedral_mesh((self.leg_m,) * 3)
        self.faces = np.asarray(perfect.faces)
        self.method = realization_method(len(self.faces), method)
        self.settings = {"rays_per_wavelength": rays_per_wavelength,
                         "max_bounces": max_bounces, "orders": list(orders),
                         "method": self.method}
        self.channel = (0, 0) if polarization == "VV" else (1, 1)
        v = np.asarray(perfect.vertices)
        self.perfect_vertices_m = v
        self.r_nom = float(np.linalg.norm(v - 0.5 * (v.min(0) + v.max(0)), axis=1).max())
        self.single = SlotScene(self.faces, len(v), 1, self.r_nom * 1.0001)
        self.single.set_vertices(v[None])
        ideal = self._sigma(solve_realizations(self.single, v, self.freqs_hz,
                                               [BORESIGHT_THETA_RAD], [BORESIGHT_PHI_RAD],
                                               **self.settings))
        self.sigma_ideal_m2 = ideal[0]  # (n_freq,)
        self._slots: dict[str, object] = {}
        self.solved = 0
        self.solve_seconds = 0.0

    def _sigma(self, sol) -> np.ndarray:
        return sol.sigma_m2(*self.channel)  # (n, n_freq)

    def _slot_scene(self, family: str):
        from rcs_solver.campaign import default_slot_count

        key = "leg" if family == "leg" else "dihedral"
        if key not in self._slots:
            grow = 8.0 * MAX_SIGMA_LEG_FRACTION if key == "leg" else 0.0
            bound = self.r_nom * (1.1 + grow)
            n = default_slot_count(bound, float(self.freqs_hz.max()),
                                   self.settings["rays_per_wavelength"]) \
                if self.method == "rays" else 1
            self._slots[key] = self._SlotScene(self.faces, 4, n, bound)
        return self._slots[key]

    def losses(self, family: str, sigma: float, z: np.ndarray) -> np.ndarray:
        """(n, n_freq) loss ratios σ/σ_ideal of the realizations of rows ``z`` at spread σ."""
        t0 = time.perf_counter()
        n = len(z)
        out = np.empty((n, len(self.freqs_hz)))
        if n == 0:
            return out
        if family == "orientation":
            th = BORESIGHT_THETA_RAD + sigma * z[:, 6]
            ph = BORESIGHT_PHI_RAD + sigma * z[:, 7]
            sol = self._solve(self.single, self.perfect_vertices_m, self.freqs_hz, th, ph,
                              **self.settings)
            out[:] = self._sigma(sol)
        else:
            verts = np.empty((n, 4, 3))
            for i in range(n):
                legs, dih = (self.leg_m,) * 3, (0.0, 0.0, 0.0)
                if family == "dihedral":
                    dih = tuple(sigma * z[i, 3:6])
                elif family == "dihedral_common":
                    dih = (sigma * z[i, 3],) * 3
                elif self.leg_mode == "common":
                    legs = (self.leg_m + sigma * z[i, 0],) * 3
                else:
                    legs = tuple(self.leg_m + sigma * z[i, 0:3])
                m = self._mesh(legs, dih)
                if m.faces.shape != self.faces.shape or (np.asarray(m.faces) != self.faces).any():
                    raise RuntimeError("the trihedral mesh changed topology")
                verts[i] = m.vertices
            sol = self._solve(self._slot_scene(family), verts, self.freqs_hz,
                              np.full(n, BORESIGHT_THETA_RAD), np.full(n, BORESIGHT_PHI_RAD),
                              **self.settings)
            out[:] = self._sigma(sol)
        self.solved += n
        self.solve_seconds += time.perf_counter() - t0
        return out / self.sigma_ideal_m2[None, :]


# --- the search ------------------------------------------------------------------------------

@dataclass
class FamilyResult:
    """The tolerance of one family at one leg (SI) and its statistics."""

    family: str
    sigma: float  # σ*: the largest spread found within budget at the confidence (SI)
    sigma_fail: float  # the smallest spread evaluated that fails (inf if none below the limit)
    at_limit: bool  # σ* is the family's upper limit and still passes
    passes: int  # k(σ*): realizations within budget at σ*
    required: int  # m
    realizations: int
    confidence: float  # k/n at σ*
    confidence_se: float
    confidence_cp_lower: float
    exact: bool  # every realization was solved at σ* (verify)
    monotonicity_violations: int
    evaluations: dict = field(default_factory=dict)  # σ -> realizations solved there
    solved: int = 0
    seconds: float = 0.0
    worst_loss_db_at_sigma: float = math.nan  # the (n − m + 1)-th smallest worst-band loss, dB


def search_family(evaluator: BandEvaluator, family: str, z: np.ndarray, threshold: float,
                  required: int, *, confidence: float, cp_level: float = 0.95,
                  rtol: float = 0.01, verify: bool = True,
                  progress: Callable[[int], None] | None = None) -> FamilyResult:
    """Largest σ of ``family`` with at least ``required`` of the rows ``z`` within budget."""
    t0 = time.perf_counter()
    n = len(z)
    solved0 = evaluator.solved
    limit = family_limit(family, evaluator.leg_m, getattr(evaluator, "corr_m", 5e-3))
    freq_max = float(evaluator.freqs_hz.max())
    floor = 1e-4 * first_guess(family, evaluator.leg_m, threshold, confidence, freq_max)
    pass_at = np.zeros(n)  # largest σ at which the realization was solved and passed
    fail_at = np.full(n, np.inf)  # smallest σ at which it was solved and failed
    evals: dict[float, int] = {}
    worst_at: dict[float, np.ndarray] = {}  # σ -> worst-band loss (NaN where not solved)

    def solve(sigma: float, rows: np.ndarray) -> None:
        L = evaluator.losses(family, sigma, z[rows]).min(axis=1)
        ok = L >= threshold
        pass_at[rows[ok]] = np.maximum(pass_at[rows[ok]], sigma)
        fail_at[rows[~ok]] = np.minimum(fail_at[rows[~ok]], sigma)
        evals[sigma] = evals.get(sigma, 0) + len(rows)
        w = worst_at.setdefault(sigma, np.full(n, np.nan))
        w[rows] = L
        if progress is not None:
            progress(len(rows))

    def count(sigma: float, full: bool) -> int:
        """k(σ): solve the undecided (all when ``full``), infer the rest by monotonicity."""
        known_pass = pass_at >= sigma
        known_fail = fail_at <= sigma
        if full:
            todo = np.flatnonzero(np.isnan(worst_at.get(sigma, np.full(n, np.nan))))
        else:  # undecided, or contradictory observations: solve
            todo = np.flatnonzero(known_pass == known_fail)
        solve(sigma, todo)
        w = worst_at[sigma]
        if full:
            return int((w >= threshold).sum())
        return int((known_pass & ~known_fail).sum() + (w[todo] >= threshold).sum())

    def extrapolate(sigma: float) -> float:
        """σ at which the critical realization's loss reaches the threshold (1 − L ∝ σ²)."""
        w = worst_at[sigma]
        w = w[np.isfinite(w)]
        if len(w) < n:
            return sigma * BRACKET_FACTOR
        crit = np.sort(w)[n - required]  # the realization that decides k ≥ m
        deficit = max(1.0 - crit, 1e-6)
        ratio = math.sqrt((1.0 - threshold) / deficit)
        return sigma * min(max(ratio, 1.0 / 3.0), 3.0)

    # 1. bracket with full evaluations (above) and screened ones (below a full failure)
    sigma = min(first_guess(family, evaluator.leg_m, threshold, confidence, freq_max), limit)
    lo, hi = 0.0, math.inf
    full = True
    while True:
        k = count(sigma, full)
        if k >= required:
            lo = sigma
            if sigma >= limit or hi < math.inf:
                break
            nxt = extrapolate(sigma) * 1.05
            sigma = min(limit, max(nxt, sigma * 1.05))
        else:
            hi = sigma
            full = False
            if lo > 0:
                break
            if sigma <= floor:
                lo = 0.0
                break
            nxt = extrapolate(sigma) / 1.05 if sigma in worst_at and \
                np.isfinite(worst_at[sigma]).all() else sigma / BRACKET_FACTOR
            sigma = max(floor, min(nxt, sigma / 1.05))
    # 2. bisection (screened inside the bracket)
    violations = 0
    screened = True
    while True:
        while hi < math.inf and lo > 0 and (hi - lo) > rtol * lo:
            mid = 0.5 * (lo + hi)
            if count(mid, full=not screened) >= required:
                lo = mid
            else:
                hi = mid
        if not verify or lo <= 0 or not screened:
            break
        # 3. verification: solve every realization at σ*
        solved_now = np.isnan(worst_at[lo])
        inferred_pass = (pass_at >= lo) & ~(fail_at <= lo)
        k = count(lo, full=True)
        actual_pass = worst_at[lo] >= threshold
        violations = int((solved_now & (inferred_pass != actual_pass)).sum())
        if k >= required:
            break
        screened = False  # inference was wrong: continue from here with full evaluations
        hi = lo
        lo = 0.0
        sigma = hi / BRACKET_FACTOR
        while sigma > floor:
            if count(sigma, full=True) >= required:
                lo = sigma
                break
            hi, sigma = sigma, sigma / BRACKET_FACTOR
        if lo <= 0:
            break

    at_limit = lo >= limit and hi == math.inf
    if lo > 0:
        w = worst_at[lo]
        exact = bool(np.isfinite(w).all())
        k = int((w >= threshold).sum()) if exact else \
            int(((pass_at >= lo) & ~np.isfinite(w)).sum() + (w[np.isfinite(w)] >= threshold).sum())
        worst_db = 10 * math.log10(max(float(np.sort(w)[n - required]), 1e-30)) if exact \
            else math.nan
    else:
        exact, k, worst_db = True, n, 0.0  # σ = 0: the perfect reflector
    return FamilyResult(
        family=family, sigma=float(lo), sigma_fail=float(hi), at_limit=bool(at_limit),
        passes=k, required=required, realizations=n, confidence=k / n,
        confidence_se=binomial_se(k, n),
        confidence_cp_lower=clopper_pearson_lower(k, n, cp_level), exact=exact,
        monotonicity_violations=violations,
        evaluations={float(s): int(c) for s, c in sorted(evals.items())},
        solved=evaluator.solved - solved0, seconds=time.perf_counter() - t0,
        worst_loss_db_at_sigma=worst_db)


def second_peak_sinc4_rad(leg_m: float, freq_hz: float, draws: int = 10_000,
                          seed: int = 1) -> float:
    """The seed's Table 3.1 criterion recomputed on its own formula Monte Carlo (3.58).

    Common δ ~ N(0, σ²), sinc⁴ law at ``freq_hz``, :func:`criteria.second_peak` (50 bins, 4σ),
    sweep in steps of 0.5 % of the first null δ₀ (0.014° at l = 0.1 m, 77 GHz).
    """
    from validation.laws.non_orth import sinc4_loss
    from validation.montecarlo import criteria

    d0 = criteria.first_null_rad(leg_m, freq_hz)
    z = np.random.default_rng(seed).standard_normal(draws)
    sweep = np.arange(0.02, 0.5, 0.005) * d0
    best, _ = criteria.largest_allowable_sigma(
        sweep, lambda s: sinc4_loss(s * z, leg_m, freq_hz))
    return best


def tolerance_table(config: ToleranceConfig, *,
                    progress: Callable[[str, int], None] | None = None,
                    variant: str | None = None, engine=None) -> list[dict]:
    """One record per leg (see :func:`record_fields`), SI values plus the edge units.

    ``engine`` (default :func:`validation.compute.current`): on a Dask engine every
    (leg, family) search runs at once, its solves split into chunks of realizations on the
    workers (:func:`distributed_tolerance_table`); same records.
    """
    config.validate()
    eng = engine if engine is not None else current()
    if eng.distributed:
        return distributed_tolerance_table(eng, config, progress=progress, variant=variant)
    n = int(config.realizations)
    z = standard_draws(config.seed, 0, n)
    required = required_passes(n, config.confidence, config.conservative, config.cp_level)
    freqs = config.frequencies_hz()
    records = []
    for leg in config.legs_m:
        t0 = time.perf_counter()
        ev = BandEvaluator(leg, freqs, polarization=config.polarization,
                           rays_per_wavelength=config.rays_per_wavelength,
                           max_bounces=config.max_bounces, orders=config.order_list(),
                           leg_mode=config.leg_mode, variant=variant, method=config.method)
        results = {}
        for fam in config.families:
            cb = None if progress is None else (lambda k, fam=fam, leg=leg:
                                                progress(f"l={leg:g} m {fam}", k))
            results[fam] = search_family(ev, fam, z, config.threshold, required,
                                         confidence=config.confidence,
                                         cp_level=config.cp_level, rtol=config.rtol,
                                         verify=config.verify, progress=cb)
        rec = _record(config, leg, freqs, results, required, ev)
        rec["seconds"] = time.perf_counter() - t0
        records.append(rec)
    return records


_UNIT = {"dihedral": ("sigma_dihedral_deg", 180 / math.pi),
         "dihedral_common": ("sigma_dihedral_common_deg", 180 / math.pi),
         "leg": ("sigma_leg_mm", 1e3),
         "orientation": ("sigma_orientation_deg", 180 / math.pi)}


def _record(config, leg, freqs, results, required, ev) -> dict:
    rec: dict = {"leg_m": float(leg)}
    for fam in FAMILIES:
        key, scale = _UNIT[fam]
        r = results.get(fam)
        rec[key] = None if r is None else r.sigma * scale
    rec["thesis_second_peak_deg"] = TABLE_3_1_SECOND_PEAK_DEG.get(round(float(leg), 6))
    rec["second_peak_sinc4_deg"] = math.degrees(
        second_peak_sinc4_rad(leg, float(np.max(freqs))))
    rec.update({"realizations": int(config.realizations), "seed": int(config.seed),
                "required_within_budget": int(required),
                "loss_budget_db": float(config.loss_budget_db),
                "confidence_target": float(config.confidence),
                "band_ghz": [config.band_hz[0] / 1e9, config.band_hz[1] / 1e9],
                "freqs_ghz": [float(f) / 1e9 for f in freqs],
                "conservative": bool(config.conservative), "cp_level": float(config.cp_level),
                "leg_mode": config.leg_mode, "dihedral_mode": "independent",
                "polarization": config.polarization,
                "rays_per_wavelength": float(config.rays_per_wavelength),
                "max_bounces": int(config.max_bounces), "orders": config.orders,
                "method": str(getattr(ev, "method", config.method)),
                "sigma_ideal_dbsm": [10 * math.log10(s) for s in ev.sigma_ideal_m2]})
    for fam, r in results.items():
        d = asdict(r)
        key, scale = _UNIT[fam]
        d["sigma_fail"] = None if not math.isfinite(r.sigma_fail) else r.sigma_fail * scale
        d.pop("sigma")
        d.pop("family")
        d["evaluations"] = [[s * scale, c] for s, c in r.evaluations.items()]
        for name, value in d.items():
            rec[f"{fam}_{name}"] = value
    return rec


# --- on a Dask engine: the workers' tasks, and every search at once ---------------------------

def _band_evaluator(params: dict, variant: str | None):
    key = ("band", tuple(sorted((k, repr(v)) for k, v in params.items())), variant)
    return cached(key, lambda: BandEvaluator(variant=variant, **params))


def band_setup(params: dict, variant: str | None = None, ctx: dict | None = None) -> dict:
    """σ_ideal per frequency and the slot counts of one leg's evaluator (on a worker)."""
    ev = _band_evaluator(params, variant)
    prepare_worker(ctx)
    return {"sigma_ideal_m2": [float(s) for s in ev.sigma_ideal_m2],
            "n_slots": {fam: int(ev._slot_scene(fam).n_slots) for fam in ("leg", "dihedral")},
            "mitsuba_variant": str(ev.variant), "method": str(ev.method)}


def band_losses(params: dict, family: str, sigma: float, z, variant: str | None = None,
                ctx: dict | None = None):
    """(n, n_freq) loss ratios of rows ``z`` at spread σ (:meth:`BandEvaluator.losses`)."""
    ev = _band_evaluator(params, variant)
    prepare_worker(ctx)
    return ev.losses(family, sigma, z)


class RemoteBandEvaluator:
    """:class:`BandEvaluator`'s interface on an engine.

    :meth:`losses` splits the rows into chunks (a multiple of the worker's slot count, so that
    the realizations share slot scenes exactly as in one process) and maps them on the engine.
    """

    def __init__(self, engine, leg_m: float, freqs_hz, *, polarization: str = "VV",
                 rays_per_wavelength: float = 10.0, max_bounces: int = 5,
                 orders=(1, 2, 3, 4), leg_mode: str = "common", variant: str | None = None,
                 chunk: int = 256, method: str = "auto"):
        self.engine = engine
        self.leg_m = float(leg_m)
        self.freqs_hz = np.atleast_1d(np.asarray(freqs_hz, float))
        self.params = {"leg_m": self.leg_m, "freqs_hz": [float(f) for f in self.freqs_hz],
                       "polarization": polarization,
                       "rays_per_wavelength": float(rays_per_wavelength),
                       "max_bounces": int(max_bounces), "orders": [int(o) for o in orders],
                       "leg_mode": leg_mode, "method": method}
        self.variant = variant
        self.ctx = engine.worker_context()
        setup = engine.map(band_setup, [(self.params, variant, self.ctx)])[0]
        self.sigma_ideal_m2 = np.asarray(setup["sigma_ideal_m2"])
        self.n_slots = setup["n_slots"]
        self.method = setup["method"]
        self.chunk = int(chunk)
        self.solved = 0
        self.solve_seconds = 0.0

    def _rows_per_task(self, family: str) -> int:
        if family == "orientation":
            return self.chunk
        k = self.n_slots["leg" if family == "leg" else "dihedral"]
        return max(k, (self.chunk // k) * k)

    def losses(self, family: str, sigma: float, z):
        t0 = time.perf_counter()
        n = len(z)
        if n == 0:
            return np.empty((0, len(self.freqs_hz)))
        step = self._rows_per_task(family)
        items = [(self.params, family, float(sigma), np.asarray(z[a:a + step]), self.variant,
                  self.ctx) for a in range(0, n, step)]
        out = np.concatenate(self.engine.map(band_losses, items), axis=0)
        self.solved += n
        self.solve_seconds += time.perf_counter() - t0
        return out


def distributed_tolerance_table(engine, config, *, progress=None,
                                variant: str | None = None) -> list[dict]:
    """:func:`tolerance_table` with every search at once.

    One client thread per (leg, family) search, each with its own
    :class:`RemoteBandEvaluator` (its counters are its own); the searches' solves are chunks on
    the engine's workers. The draws are the same ``standard_draws(seed, 0, n)``, and the chunks
    share slot scenes as one process does, so the records equal the in-process ones (to the
    solver's float round-off). ``seconds`` of a leg: the wall time until its last search ended.
    Progress: one line, label ``"tolerance"``.
    """
    import copy
    import threading
    from concurrent.futures import ThreadPoolExecutor

    n = int(config.realizations)
    z = standard_draws(config.seed, 0, n)
    required = required_passes(n, config.confidence, config.conservative, config.cp_level)
    freqs = config.frequencies_hz()
    t0 = time.perf_counter()
    base = {leg: RemoteBandEvaluator(engine, leg, freqs, polarization=config.polarization,
                                     rays_per_wavelength=config.rays_per_wavelength,
                                     max_bounces=config.max_bounces,
                                     orders=config.order_list(), leg_mode=config.leg_mode,
                                     variant=variant, method=config.method)
            for leg in config.legs_m}
    lock = threading.Lock()

    def cb(k: int) -> None:
        if progress is not None:
            with lock:
                progress("tolerance", k)

    def one(leg, fam):
        ev = copy.copy(base[leg])
        ev.solved, ev.solve_seconds = 0, 0.0
        r = search_family(ev, fam, z, config.threshold, required,
                              confidence=config.confidence, cp_level=config.cp_level,
                              rtol=config.rtol, verify=config.verify, progress=cb)
        return r, time.perf_counter() - t0

    jobs = [(leg, fam) for leg in config.legs_m for fam in config.families]
    pool = ThreadPoolExecutor(max_workers=len(jobs))
    try:
        done = dict(zip(jobs, pool.map(lambda j: one(*j), jobs), strict=True))
    except BaseException:  # Ctrl-C or a failed search: stop the others' chunks, do not wait
        pool.shutdown(wait=False, cancel_futures=True)
        engine.cancel_all()
        raise
    pool.shutdown()
    records = []
    for leg in config.legs_m:
        results = {fam: done[(leg, fam)][0] for fam in config.families}
        rec = _record(config, leg, freqs, results, required, base[leg])
        rec["seconds"] = max(done[(leg, fam)][1] for fam in config.families)
        records.append(rec)
    return records

"""Tolerance tables in a drawing's units: angles, legs, orientation, flatness, roughness, seams.

For each leg and defect, the largest limit that keeps the worst RCS loss across the band within
the budget **with a guarantee**: the limit holds when the one-sided ``cp_level`` (95 %)
Clopper–Pearson lower bound of the fraction of realizations within budget reaches the
confidence (so the number of realizations is raised to the least that can prove it, n ≥
ln(1 − 0.95)/ln(confidence): 299 at 0.99). The other defects are nominal. Defects and what a
realization i draws at limit X (SI inside; common random numbers: the same draws for every X):

============ ================================================================================
defect       realization i at limit X
============ ================================================================================
dihedral     three independent dihedral errors X·(z₄, z₅, z₆) (X a standard deviation)
leg          one leg error X·z₁ common to the three legs (X a standard deviation)
orientation  incidence (θ₀ + X z₇, φ₀ + X z₈) (X a standard deviation)
flatness     every plate deformed to fill a zone of width X (ISO 1101). The row's limit is the
             **smooth-shape limit** of :func:`flatness_limits`: every named shape of the
             flatness family (:data:`geometry.defects.FLATNESS_FAMILY`, both signs) within
             budget, and the random six-mode shapes of realization i at the confidence
             (``limit_random``, the random-shape quantile); beside it ``limit_any_surface``,
             the zone whose proved phase bound (:mod:`validation.laws.flatness_bound`) meets
             the budget for any surface inside it. None of them is "the worst a drawing allows":
             the smooth limit covers the family, the bound every surface under its assumptions
roughness    Gaussian random plates of Rq = X and correlation length ``corr_m`` (surface of
             realization i); Ra = Rq √(2/π) beside it
seam         each plate X short of every fold line: deterministic (the worst part a gap limit X
             allows; the GO aperture shrinks monotonically with the gap), one solve per limit
============ ================================================================================

The search is :func:`validation.montecarlo.tolerance.search_family` (common random numbers,
bracketing, bisection, verification at the limit). Then

- **combined**: all defects at once at their table values, solved on an *independent* sample
  (seed + 1): the loss quantile at the confidence (it exceeds the budget: every defect alone
  already spends it), and the common scale factor s ≤ 1 of all limits whose combined loss meets
  the budget with the same Clopper–Pearson guarantee (bisection on s, same independent draws);
- **classes**: ISO 2768-1 general tolerances of angular dimensions (classes f, m, c, v) and
  ISO 2768-2 general tolerances of flatness (classes H, K, L), from the standards' published
  tables (below): an angle class meets the budget when the eight corners of its box ±a on the
  three dihedral angles do (the worst part it allows: the loss grows with |δ| on the main lobe);
  a flatness class when its zone is within the smooth-shape limit and, solved at the class's
  zone, every family shape and the random shapes (Clopper–Pearson) are within budget.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from geometry.errors import InputError
from geometry.frame import BORESIGHT_PHI_RAD, BORESIGHT_THETA_RAD
from validation.compute import cached, current, prepare_worker
from validation.montecarlo.defect_limits import (  # noqa: F401 - part of this module's API
    DEFAULT_CORR_M,
    NEW_FAMILIES,
    family_limit,
    first_guess,
)
from validation.montecarlo.realizations import (
    MAX_REALIZATIONS,
    standard_draws,
)
from validation.montecarlo.tolerance import (
    BandEvaluator,
    clopper_pearson_lower,
    search_family,
)

DEFECTS = ("dihedral", "leg", "orientation", "flatness", "roughness", "seam")
ARCMIN_PER_RAD = 60.0 * 180.0 / math.pi

#: ISO 2768-1:1989, Table 3 "Permissible deviations for angular dimensions", by the length of
#: the shorter side of the angle (mm): (upper bound of the range, {class: deviation in degrees}).
#: Classes f (fine) and m (medium) share one column; c (coarse); v (very coarse).
ISO_2768_1_ANGLES = (
    (10.0, {"f": 1.0, "m": 1.0, "c": 1.5, "v": 3.0}),
    (50.0, {"f": 0.5, "m": 0.5, "c": 1.0, "v": 2.0}),
    (120.0, {"f": 20 / 60, "m": 20 / 60, "c": 0.5, "v": 1.0}),
    (400.0, {"f": 10 / 60, "m": 10 / 60, "c": 15 / 60, "v": 0.5}),
    (math.inf, {"f": 5 / 60, "m": 5 / 60, "c": 10 / 60, "v": 20 / 60}),
)
#: ISO 2768-2:1989, Table 1 "General tolerances on straightness and flatness" (mm), by the
#: nominal length (mm; for flatness the longer side of the surface): (upper bound, {class: mm}).
ISO_2768_2_FLATNESS = (
    (10.0, {"H": 0.02, "K": 0.05, "L": 0.1}),
    (30.0, {"H": 0.05, "K": 0.1, "L": 0.2}),
    (100.0, {"H": 0.1, "K": 0.2, "L": 0.4}),
    (300.0, {"H": 0.2, "K": 0.4, "L": 0.8}),
    (1000.0, {"H": 0.3, "K": 0.6, "L": 1.2}),
    (3000.0, {"H": 0.4, "K": 0.8, "L": 1.6}),
)


def iso_angle_deviation_deg(shorter_side_mm: float) -> dict:
    """ISO 2768-1 permissible angular deviation (±deg) per class for a side length."""
    for top, row in ISO_2768_1_ANGLES:
        if shorter_side_mm <= top:
            return dict(row)
    raise AssertionError("unreachable")


def iso_flatness_mm(longer_side_mm: float) -> dict:
    """ISO 2768-2 general flatness tolerance (mm) per class for a nominal length."""
    for top, row in ISO_2768_2_FLATNESS:
        if longer_side_mm <= top:
            return dict(row)
    raise InputError("--leg", "ISO 2768-2 tabulates flatness up to 3000 mm",
                     longer_side_mm)


def min_realizations(confidence: float, cp_level: float = 0.95) -> int:
    """Least n for which all n within budget proves ``confidence`` at ``cp_level``."""
    return int(math.ceil(math.log(1.0 - cp_level) / math.log(confidence) - 1e-9))


def cp_required(n: int, confidence: float, cp_level: float = 0.95) -> int:
    """Least k out of n whose Clopper–Pearson lower bound reaches ``confidence``."""
    for m in range(int(math.floor(confidence * n)), n + 1):
        if clopper_pearson_lower(m, n, cp_level) >= confidence:
            return m
    raise InputError("--realizations", f"needs at least {min_realizations(confidence, cp_level)}"
                     " realizations at this confidence", n)


# --- the solver side -----------------------------------------------------------------------------

class DefectBandEvaluator(BandEvaluator):
    """:class:`BandEvaluator` that also solves flatness, roughness, seam and combined draws.

    ``z`` rows carry the realization index in column 9 (the shape of realization i: its own
    seeded stream, :mod:`geometry.defects`)."""

    def __init__(self, leg_m: float, freqs_hz, *, seed: int, corr_m: float, **kw):
        super().__init__(leg_m, freqs_hz, **kw)
        self.seed = int(seed)
        self.corr_m = float(corr_m)
        self._defect_slots: dict[int, object] = {}
        self.combined_limits: dict[str, float] = {}

    def _defects(self, family: str, x: float, index: int):
        from geometry.defects import Defects

        if family == "flatness":
            return Defects(flatness_m=x, seed=self.seed, realization=index)
        if family == "roughness":
            return Defects(roughness_rq_m=x, corr_m=self.corr_m, seed=self.seed,
                           realization=index)
        return Defects(seam_gap_m=x)

    def _scene_for(self, faces: np.ndarray, n_vertices: int, radius_m: float = 0.0):
        """The slot scene of one mesh topology, its slot radius at least ``radius_m`` (the true
        bounding radius of the realizations to load: a larger one rebuilds the scene)."""
        from rcs_solver.campaign import SlotScene, default_slot_count

        key = (len(faces), n_vertices)
        have = self._defect_slots.get(key)
        if have is None or have.radius_m < radius_m:
            bound = max(self.r_nom * 1.15, radius_m * 1.05)
            n = default_slot_count(bound, float(self.freqs_hz.max()),
                                   self.settings["rays_per_wavelength"])
            self._defect_slots[key] = SlotScene(faces, n_vertices, n, bound)
        return self._defect_slots[key]

    @property
    def sigma_ideal_defect_m2(self) -> np.ndarray:
        """σ_ideal (n_freq,) m² of the perfect reflector solved by rays, the engine of the
        defect meshes (faceted curved plates): their loss ratios divide by it, so that a flat
        defect mesh gives 1 to float rounding (same ray grid: the same projected hull)."""
        if self.method == "rays":
            return self.sigma_ideal_m2
        if getattr(self, "_sigma_ideal_rays", None) is None:
            settings = {**self.settings, "method": "rays"}
            self._sigma_ideal_rays = self._sigma(self._solve(
                self.single, self.perfect_vertices_m, self.freqs_hz, [BORESIGHT_THETA_RAD],
                [BORESIGHT_PHI_RAD], **settings))[0]
        return self._sigma_ideal_rays

    def _solve_meshes(self, verts: list[np.ndarray], faces: np.ndarray, th, ph) -> np.ndarray:
        """σ (n, n_freq) m² of defect meshes (rays: faceted free-form plates)."""
        v = np.stack(verts)
        centre = 0.5 * (v.min(axis=1) + v.max(axis=1))
        radius = float(np.linalg.norm(v - centre[:, None, :], axis=2).max())
        scene = self._scene_for(faces, len(verts[0]), radius)
        sol = self._solve(scene, v, self.freqs_hz, th, ph, **{**self.settings, "method": "rays"})
        return self._sigma(sol)

    def losses(self, family: str, sigma: float, z: np.ndarray) -> np.ndarray:
        if family not in NEW_FAMILIES and family != "combined":
            return super().losses(family, sigma, z)
        from geometry.defects import defect_arrays
        from geometry.targets import Trihedral

        t0 = time.perf_counter()
        n = len(z)
        if n == 0:
            return np.empty((0, len(self.freqs_hz)))
        verts, faces = [], None
        th = np.full(n, BORESIGHT_THETA_RAD)
        ph = np.full(n, BORESIGHT_PHI_RAD)
        for r in range(n):
            idx = int(z[r, 9])
            if family == "combined":
                target, d = self._combined(sigma, z[r], idx)
                lim = self.combined_limits
                th[r] += sigma * lim.get("orientation", 0.0) * z[r, 6]
                ph[r] += sigma * lim.get("orientation", 0.0) * z[r, 7]
            else:
                target, d = Trihedral((self.leg_m,) * 3), self._defects(family, sigma, idx)
            v, f, _ = defect_arrays(target, d, self._subdivisions(d.roughness_rq_m > 0))
            verts.append(v)
            faces = f
        out = self._solve_meshes(verts, faces, th, ph)
        self.solved += n
        self.solve_seconds += time.perf_counter() - t0
        return out / self.sigma_ideal_defect_m2[None, :]

    def member_losses(self, pairs) -> np.ndarray:
        """Worst-band loss ratios (n,) of flatness-family members ``pairs`` = [((name, sign),
        zone_m), ...] (:data:`geometry.defects.FLATNESS_FAMILY`), at boresight, in one batch."""
        from geometry.defects import defect_arrays, family_member
        from geometry.targets import Trihedral

        t0 = time.perf_counter()
        n = len(pairs)
        if n == 0:
            return np.empty(0)
        target = Trihedral((self.leg_m,) * 3)
        verts, faces = [], None
        for (name, sign), zone in pairs:
            v, faces, _ = defect_arrays(target, family_member(name, sign, zone),
                                        self._subdivisions(False))
            verts.append(v)
        th = np.full(n, BORESIGHT_THETA_RAD)
        ph = np.full(n, BORESIGHT_PHI_RAD)
        out = self._solve_meshes(verts, faces, th, ph) / self.sigma_ideal_defect_m2[None, :]
        self.solved += n
        self.solve_seconds += time.perf_counter() - t0
        return out.min(axis=1)

    def _subdivisions(self, rough: bool) -> int:
        """The grid (fixed topology per family): the roughness rule for rough plates, else the
        smooth-defect default (:func:`geometry.defects.subdivisions_for`)."""
        from geometry.defects import Defects, subdivisions_for
        from geometry.targets import Trihedral

        d = Defects(roughness_rq_m=1e-9, corr_m=self.corr_m) if rough else Defects()
        return subdivisions_for(Trihedral((self.leg_m,) * 3), d)

    def _combined(self, scale: float, zrow: np.ndarray, idx: int):
        from geometry.defects import Defects
        from geometry.targets import Trihedral

        lim = self.combined_limits
        legs = (self.leg_m + scale * lim.get("leg", 0.0) * zrow[0],) * 3
        dih = tuple(scale * lim.get("dihedral", 0.0) * zrow[3:6])
        d = Defects(flatness_m=scale * lim.get("flatness", 0.0),
                    roughness_rq_m=scale * lim.get("roughness", 0.0),
                    corr_m=self.corr_m if lim.get("roughness", 0.0) > 0 else 0.0,
                    seam_gap_m=scale * lim.get("seam", 0.0), seed=self.seed + 1,
                    realization=idx)
        return Trihedral(legs, dih), d


# --- the flatness limits ------------------------------------------------------------------------

#: Ladder factor of the flatness-family bracket (every member is solved on the ladder T₀·1.5^k
#: from the any-surface limit T₀ until it fails; a limit is the last rung below which every
#: rung passed, then bisected to ``rtol``).
LADDER = 1.5


def _member_search(ev, threshold: float, t0: float, t_max: float, rtol: float,
                   progress) -> dict:
    """Per deterministic member of the flatness family: its limit (the largest zone that passes,
    every rung of the ladder from ``t0`` up to it passing too) and the worst-band loss there."""
    from geometry.defects import FLATNESS_FAMILY

    members = list(FLATNESS_FAMILY)
    lo = dict.fromkeys(members, 0.0)
    lo_loss = dict.fromkeys(members, 1.0)
    hi = dict.fromkeys(members, math.inf)
    at_t0: dict = {}

    def solve(pairs):
        loss = ev.member_losses(pairs) if pairs else np.empty(0)
        if progress is not None and pairs:
            progress(len(pairs))
        return loss

    # rungs up from t0 (members failing at t0 go down the ladder instead)
    up = members
    t = t0
    while up:
        loss = solve([(m, t) for m in up])
        still = []
        for m, x in zip(up, loss, strict=True):
            if t == t0:
                at_t0[m] = float(x)
            if x >= threshold:
                lo[m], lo_loss[m] = t, float(x)
                if t < t_max:
                    still.append(m)
            else:
                hi[m] = t
        up = still
        t = min(t_max, t * LADDER)
    down = [m for m in members if lo[m] == 0.0]
    t = t0 / LADDER
    while down and t > 1e-3 * t0:
        loss = solve([(m, t) for m in down])
        still = []
        for m, x in zip(down, loss, strict=True):
            if x >= threshold:
                lo[m], lo_loss[m] = t, float(x)
            else:
                hi[m] = t
                still.append(m)
        down = still
        t /= LADDER
    # bisection, only for members that can still decide the smallest limit
    while True:
        best_hi = min(hi.values())
        todo = [m for m in members if lo[m] > 0 and hi[m] < math.inf and lo[m] < best_hi
                and hi[m] - lo[m] > rtol * lo[m]]
        if not todo:
            break
        mids = [(m, 0.5 * (lo[m] + hi[m])) for m in todo]
        for (m, x_t), x in zip(mids, solve(mids), strict=True):
            if x >= threshold:
                lo[m], lo_loss[m] = x_t, float(x)
            else:
                hi[m] = x_t
    return {m: {"limit_m": lo[m], "fail_m": hi[m], "worst_loss": lo_loss[m],
                "loss_at_any_surface_limit": at_t0.get(m, math.nan),
                "at_limit": bool(hi[m] == math.inf)} for m in members}


def flatness_limits(leg_m: float, freqs_hz, loss_budget_db: float, confidence: float = 0.99,
                    *, seed: int = 0, rays_per_wavelength=None, progress=None,
                    evaluator=None, random_result=None, rtol: float = 0.02,
                    cp_level: float = 0.95) -> dict:
    """The three flatness limits of a trihedral of leg ``leg_m`` (SI metres), see docs/defects.md.

    - ``limit`` (the **smooth-shape limit**): the largest zone T such that every member of the
      flatness family (:data:`geometry.defects.FLATNESS_FAMILY`: the pillow bow of both signs,
      cylindrical bends about each plate edge, saddle, twist, lifted edge and lifted corner,
      each of both signs, the same shape on the three plates, filling the zone on every plate)
      stays within ``loss_budget_db`` at every frequency of ``freqs_hz`` (boresight, all bounce
      orders, one solve per shape and zone; each member's limit is the last passing rung of
      the ladder T₀·1.5^k from the any-surface limit T₀ — every rung from T₀ up to it passing
      too; a member failing at T₀ walks down the ladder — bisected to ``rtol``), and the
      random six-mode shapes stay within it at ``confidence`` (``limit_random``). It covers
      parts whose plates have those shapes or random shapes of the six modes, any zone ≤ T —
      not every surface the zone admits.
    - ``limit_any_surface``: the largest T whose proved bound
      (:mod:`validation.laws.flatness_bound`: any surface inside the zone, within its
      phase-screen assumptions) meets the budget at the band's highest frequency.
    - ``limit_random``: the random-shape quantile, the largest T whose random six-mode shapes
      (seed ``seed``) stay within budget with the one-sided ``cp_level`` Clopper–Pearson lower
      bound of their fraction reaching ``confidence``
      (:func:`validation.montecarlo.tolerance.search_family`).

    ``deciding_shape`` names the member (``bow+`` inward, ``bow-`` outward, ``twist-``, ...; or
    ``random``) whose own limit is the smallest, ``deciding_loss_db`` its worst-band loss at the
    limit. ``members`` holds every member's limit and its loss at ``limit_any_surface``;
    ``findings`` the members whose solver loss at ``limit_any_surface`` is worse than the
    bound there (beam walk-off, outside the bound's assumptions). ``progress(k)`` is called
    with the number of solves after each batch. ``evaluator`` / ``random_result`` reuse a
    :class:`DefectBandEvaluator` of the same leg and band and an already searched random
    :class:`~validation.montecarlo.tolerance.FamilyResult` (the table does).
    """
    from geometry.defects import member_name
    from validation.laws.flatness_bound import any_surface_limit_m

    t_start = time.perf_counter()
    freqs = np.atleast_1d(np.asarray(freqs_hz, float))
    if not (math.isfinite(loss_budget_db) and loss_budget_db > 0):
        raise InputError("--loss-budget-db", "must be a loss budget > 0 dB", loss_budget_db)
    if not (math.isfinite(confidence) and 0 < confidence < 1):
        raise InputError("--confidence", "must be a probability in (0, 1)", confidence)
    threshold = 10.0 ** (-loss_budget_db / 10.0)
    rpw = 10.0 if rays_per_wavelength is None else float(rays_per_wavelength)
    ev = evaluator if evaluator is not None else DefectBandEvaluator(
        leg_m, freqs, seed=seed, corr_m=DEFAULT_CORR_M, rays_per_wavelength=rpw)
    solved0 = ev.solved
    t_any = any_surface_limit_m(loss_budget_db, freqs)
    t_max = family_limit("flatness", leg_m)
    members = _member_search(ev, threshold, min(t_any, t_max), t_max, rtol, progress)
    res = random_result
    if res is None:
        n = min_realizations(confidence, cp_level)
        required = cp_required(n, confidence, cp_level)
        res = search_family(ev, "flatness", _draws(seed, n), threshold, required,
                            confidence=confidence, cp_level=cp_level, rtol=rtol, verify=True,
                            progress=progress)
    name, best = min(((member_name(*m), r) for m, r in members.items()),
                     key=lambda item: item[1]["limit_m"])
    if res.sigma < best["limit_m"]:
        limit, deciding, loss_db = res.sigma, "random", res.worst_loss_db_at_sigma
    else:
        limit, deciding = best["limit_m"], name
        loss_db = 10.0 * math.log10(max(best["worst_loss"], 1e-30))
    bound_db = -loss_budget_db  # the bound at t_any is the budget itself
    out_members = {member_name(*m): {
        "limit_m": r["limit_m"], "fail_m": r["fail_m"], "at_limit": r["at_limit"],
        "loss_db_at_limit": 10.0 * math.log10(max(r["worst_loss"], 1e-30)),
        "loss_db_at_any_surface_limit": 10.0 * math.log10(max(r["loss_at_any_surface_limit"],
                                                              1e-30))}
        for m, r in members.items()}
    findings = [f"{k}: the solver loses {v['loss_db_at_any_surface_limit']:.2f} dB at the "
                f"any-surface limit {t_any * 1e3:.3f} mm, below the bound {bound_db:.2f} dB "
                "(rays walk off the triple-bounce aperture: outside the bound's phase-screen "
                "assumption)" for k, v in out_members.items()
                if v["loss_db_at_any_surface_limit"] < bound_db]
    return {"limit": float(limit), "limit_any_surface": float(t_any),
            "limit_random": float(res.sigma), "deciding_shape": deciding,
            "deciding_loss_db": float(loss_db), "members": out_members,
            "random": {"limit_m": float(res.sigma), "at_limit": bool(res.at_limit),
                       "passes": int(res.passes), "realizations": int(res.realizations),
                       "confidence_cp_lower": float(res.confidence_cp_lower),
                       "worst_loss_db": float(res.worst_loss_db_at_sigma)},
            "findings": findings, "loss_budget_db": float(loss_budget_db),
            "freqs_hz": [float(f) for f in freqs], "leg_m": float(leg_m),
            "solved": int(ev.solved - solved0), "seconds": time.perf_counter() - t_start}


# --- the table ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class DefectToleranceConfig:
    """Settings of a drawing-units tolerance table (SI)."""

    legs_m: tuple[float, ...]
    band_hz: tuple[float, float] = (76e9, 77e9)
    loss_budget_db: float = 1.0
    confidence: float = 0.99
    realizations: int = 0  # 0: the least that can prove the confidence
    seed: int = 0
    band_points: int = 3
    defects: tuple[str, ...] = DEFECTS
    corr_m: float = DEFAULT_CORR_M
    cp_level: float = 0.95
    rtol: float = 0.02
    combined: bool = True
    classes: bool = False
    polarization: str = "VV"
    rays_per_wavelength: float = 10.0
    max_bounces: int = 5
    orders: str = "1,2,3,4"
    extra: dict = field(default_factory=dict)
    #: engine of the flat-plate rows (orientation, legs, dihedral): "auto" = beams; the defect
    #: rows (curved, rough or gapped plates) are solved by rays whatever it says
    method: str = "auto"

    def engine_for(self, defect: str) -> str:
        """The engine that solves one row: ``method`` resolved for the flat-plate rows
        (orientation, leg, dihedral), rays for the curved, rough or gapped plates."""
        from geometry.fast_mesh import TRIHEDRAL_TRIANGLES
        from rcs_solver.campaign import realization_method

        flat = defect in ("orientation", "leg", "dihedral")
        return realization_method(TRIHEDRAL_TRIANGLES, self.method if flat else "rays")

    def spreads_config(self):
        """The :class:`~validation.montecarlo.tolerance.ToleranceConfig` of the same legs, band,
        budget, confidence and solver settings (its checks and band helpers are this one's)."""
        from validation.montecarlo.tolerance import ToleranceConfig

        return ToleranceConfig(legs_m=self.legs_m, band_hz=self.band_hz,
                               loss_budget_db=self.loss_budget_db, confidence=self.confidence,
                               realizations=max(1, int(self.realizations)), seed=self.seed,
                               band_points=self.band_points, polarization=self.polarization,
                               rays_per_wavelength=self.rays_per_wavelength,
                               max_bounces=self.max_bounces, orders=self.orders,
                               method=self.method)

    def validate(self) -> DefectToleranceConfig:
        bad = [d for d in self.defects if d not in DEFECTS]
        if bad or not self.defects:
            raise InputError("--defects", f"a comma list of {','.join(DEFECTS)}",
                             ",".join(self.defects))
        if not (math.isfinite(self.corr_m) and self.corr_m > 0):
            raise InputError("--corr-mm", "must be a correlation length > 0 mm",
                             self.corr_m * 1e3)
        n = self.realizations
        if isinstance(n, bool) or int(n) != n or not 0 <= int(n) <= MAX_REALIZATIONS:
            raise InputError("--realizations", f"must be a whole number in [0, "
                             f"{MAX_REALIZATIONS}] (0: the least that proves the confidence)", n)
        self.spreads_config().validate()
        if "roughness" in self.defects:
            from geometry.defects import Defects, subdivisions_for
            from geometry.targets import Trihedral

            for leg in self.legs_m:
                subdivisions_for(Trihedral((leg,) * 3),
                                 Defects(roughness_rq_m=1e-9, corr_m=self.corr_m))
        return self

    @property
    def threshold(self) -> float:
        """The smallest loss ratio within budget, 10^(−budget/10)."""
        return self.spreads_config().threshold

    def n_realizations(self) -> int:
        return max(int(self.realizations), min_realizations(self.confidence, self.cp_level))

    def frequencies_hz(self) -> np.ndarray:
        return self.spreads_config().frequencies_hz()


UNITS = {"dihedral": "arcmin", "leg": "mm", "orientation": "deg", "flatness": "mm",
         "roughness": "um", "seam": "mm"}
SCALE = {"dihedral": ARCMIN_PER_RAD, "leg": 1e3, "orientation": 180 / math.pi,
         "flatness": 1e3, "roughness": 1e6, "seam": 1e3}
STATISTIC = {"dihedral": "σ of each of the three dihedral errors (normal)",
             "leg": "σ of the common leg error (normal)",
             "orientation": "σ_θ = σ_φ of the installation (normal)",
             "flatness": "flatness zone T per plate (ISO 1101), filled",
             "roughness": "Rq per plate (Gaussian surface)",
             "seam": "gap G at every fold line (worst case)"}


def _draws(seed: int, n: int) -> np.ndarray:
    return np.column_stack([standard_draws(seed, 0, n), np.arange(n)])


def _row(config, leg, defect, res, n, required, deterministic=False) -> dict:
    scale = SCALE[defect]
    row = {"leg_m": float(leg), "defect": defect, "limit": res.sigma * scale,
           "unit": UNITS[defect], "statistic": STATISTIC[defect],
           "worst_loss_db": float(res.worst_loss_db_at_sigma),
           "confidence": 1.0 if deterministic else float(res.confidence_cp_lower),
           "confidence_target": float(config.confidence),
           "confidence_kind": "deterministic worst case" if deterministic else
           f"one-sided {config.cp_level:g} Clopper-Pearson lower bound",
           "fraction_within": float(res.confidence), "passes": int(res.passes),
           "realizations": 1 if deterministic else int(n),
           "required": 1 if deterministic else int(required),
           "at_limit": bool(res.at_limit), "seconds": float(res.seconds),
           "solved": int(res.solved),
           "method": config.engine_for(defect)}
    if defect == "dihedral":
        row["limit_deg"] = math.degrees(res.sigma)
    if defect == "roughness":
        row["limit_ra_um"] = res.sigma * 1e6 * math.sqrt(2.0 / math.pi)
        row["corr_mm"] = config.corr_m * 1e3
    return row


def _quantile_db(worst: np.ndarray, required: int) -> float:
    """The worst-band loss (dB) that ``required`` of the realizations stay above."""
    w = np.sort(worst)
    return 10.0 * math.log10(max(float(w[len(w) - required]), 1e-30))


def _evaluator(config, leg: float, variant: str | None):
    """The band evaluator of one leg, built once per process (a Dask worker keeps its own)."""
    def build():
        return DefectBandEvaluator(leg, config.frequencies_hz(), seed=config.seed,
                                   corr_m=config.corr_m, polarization=config.polarization,
                                   rays_per_wavelength=config.rays_per_wavelength,
                                   max_bounces=config.max_bounces,
                                   orders=[int(o) for o in str(config.orders).split(",")],
                                   leg_mode="common", variant=variant,
                                   method=config.method)

    return cached(("defect-band", repr(config), float(leg), variant), build)


def _defect_row(config, leg: float, defect: str, variant, progress, ctx) -> tuple:
    """The largest spread of one defect at one leg: (leg, defect, table row, limit)."""
    prepare_worker(ctx)
    n = config.n_realizations()
    required = cp_required(n, config.confidence, config.cp_level)
    z = _draws(config.seed, n)
    ev = _evaluator(config, leg, variant)
    cb = None if progress is None else (lambda k: progress(f"l={leg:g} m {defect}", k))
    det = defect == "seam"
    res = search_family(ev, defect, z[:1] if det else z, config.threshold,
                        1 if det else required, confidence=config.confidence,
                        cp_level=config.cp_level, rtol=config.rtol, verify=True, progress=cb)
    row = _row(config, leg, defect, res, n, required, det)
    if defect != "flatness":
        return leg, defect, row, res.sigma
    fl = _flatness(config, leg, ev, res, progress)
    return leg, defect, _flatness_row(row, fl), fl["limit"]


def _flatness(config, leg, ev, res, progress) -> dict:
    cb = None if progress is None else (lambda k: progress(f"l={leg:g} m flatness shapes", k))
    return flatness_limits(leg, config.frequencies_hz(), config.loss_budget_db,
                           config.confidence, seed=config.seed,
                           rays_per_wavelength=config.rays_per_wavelength, progress=cb,
                           evaluator=ev, random_result=res, rtol=config.rtol,
                           cp_level=config.cp_level)


def _flatness_row(row: dict, fl: dict) -> dict:
    """The flatness row: ``limit`` the smooth-shape limit; beside it the any-surface bound's
    limit and the random-shape quantile (mm, the row's unit), the deciding shape and its loss;
    ``worst_loss_db`` is the deciding shape's loss at ``limit``; the confidence fields are the
    random shapes' (at ``limit_random``)."""
    scale = SCALE["flatness"]
    out = dict(row)
    out.update({"limit": fl["limit"] * scale, "limit_any_surface": fl["limit_any_surface"] * scale,
                "limit_random": fl["limit_random"] * scale,
                "deciding_shape": fl["deciding_shape"],
                "deciding_loss_db": fl["deciding_loss_db"],
                "worst_loss_db": fl["deciding_loss_db"],
                "random_worst_loss_db": row["worst_loss_db"],
                "statistic": "flatness zone T per plate (ISO 1101), filled: smooth-shape limit "
                             "(every family shape of both signs, and the random shapes at the "
                             "confidence)",
                "at_limit": bool(fl["limit"] >= family_limit("flatness", row["leg_m"])),
                "shapes": {k: {"limit_mm": v["limit_m"] * scale,
                               "loss_db_at_limit": v["loss_db_at_limit"],
                               "loss_db_at_any_surface_limit":
                                   v["loss_db_at_any_surface_limit"],
                               "at_limit": v["at_limit"]} for k, v in fl["members"].items()},
                "findings": fl["findings"], "seconds": row["seconds"] + fl["seconds"],
                "solved": row["solved"] + fl["solved"]})
    return out


def defect_tolerance_table(config: DefectToleranceConfig, *,
                           progress: Callable[[str, int], None] | None = None,
                           variant: str | None = None) -> dict:
    """``{"rows": [...], "combined": [...], "classes": [...], "settings": {...}}`` (see the
    module docs); limits in the drawing's units (``unit`` of each row)."""
    config.validate()
    n = config.n_realizations()
    required = cp_required(n, config.confidence, config.cp_level)
    z = _draws(config.seed, n)
    z_indep = _draws(config.seed + 1, n)
    freqs = config.frequencies_hz()
    rows, combined, classes = [], [], []
    eng = current()
    ctx = eng.worker_context() if getattr(eng, "distributed", False) else None
    # every (leg, defect) search is independent: one task each on the current engine
    # (in-process by default; a Dask engine with --workers/--scheduler); the evaluator of a leg
    # is built once per process (cached), the draws are the same arrays on every engine
    tasks = [(config, leg, defect, variant, None if ctx else progress, ctx)
             for leg in config.legs_m for defect in config.defects]
    found = {}
    for _, (leg, defect, row, limit) in eng.map_unordered(_defect_row, tasks):
        found[(leg, defect)] = (row, limit)
    if config.classes:
        # the ISO 2768-2 verdicts use the smooth-shape limit: search it where the table did not
        for leg in config.legs_m:
            if (leg, "flatness") not in found:
                _, _, row, _ = _defect_row(config, leg, "flatness", variant, progress, None)
                found[(leg, "flatness-for-classes")] = (row, row["limit"] / SCALE["flatness"])
    for leg in config.legs_m:
        limits = {}
        for defect in config.defects:
            row, limits[defect] = found[(leg, defect)]
            rows.append(row)
        if config.combined and len(limits) > 1 or config.classes:
            ev = _evaluator(config, leg, variant)
        if config.combined and len(limits) > 1:
            combined.append(_combined(ev, config, leg, limits, z_indep, required, progress))
        if config.classes:
            fl_row = found.get((leg, "flatness"), found.get((leg, "flatness-for-classes")))[0]
            classes += _classes(ev, config, leg, z, required, progress, fl_row)
    return {"rows": rows, "combined": combined, "classes": classes,
            "settings": {"legs_m": list(config.legs_m), "band_ghz": [b / 1e9 for b in
                                                                      config.band_hz],
                         "freqs_ghz": [float(f) / 1e9 for f in freqs],
                         "loss_budget_db": config.loss_budget_db,
                         "confidence": config.confidence, "cp_level": config.cp_level,
                         "realizations": n, "realizations_asked": int(config.realizations),
                         "realizations_minimum": min_realizations(config.confidence,
                                                                  config.cp_level),
                         "required_within_budget": required, "seed": config.seed,
                         "combined_seed": config.seed + 1, "corr_mm": config.corr_m * 1e3,
                         "polarization": config.polarization, "orders": config.orders,
                         "rays_per_wavelength": config.rays_per_wavelength,
                         "method": config.method,
                         "ra_rq": "Ra = Rq·√(2/π) (Gaussian surface)"}}


def _combined(ev, config, leg, limits, z, required, progress) -> dict:
    """All defects at once at their limits (independent sample), and the scale that meets."""
    ev.combined_limits = dict(limits)
    cb = None if progress is None else (lambda k: progress(f"l={leg:g} m combined", k))

    def evaluate(scale):
        worst = ev.losses("combined", scale, z).min(axis=1)
        if cb is not None:
            cb(len(z))
        k = int((worst >= config.threshold).sum())
        return k, worst

    k1, w1 = evaluate(1.0)
    q1 = _quantile_db(w1, required)
    lo, hi = 0.0, 1.0
    k_lo, w_lo = len(z), None
    if k1 >= required:
        lo, k_lo, w_lo = 1.0, k1, w1
    else:
        s = 0.5
        for _ in range(8):  # bisection on the common scale to ~0.4 %
            k, w = evaluate(s)
            if k >= required:
                lo, k_lo, w_lo = s, k, w
            else:
                hi = s
            s = 0.5 * (lo + hi)
    out = {"leg_m": float(leg), "defects": list(limits),
           "limits": {d: v * SCALE[d] for d, v in limits.items()},
           "units": {d: UNITS[d] for d in limits},
           "loss_db_at_confidence": q1, "budget_db": -config.loss_budget_db,
           "exceeds_budget_by_db": max(0.0, -config.loss_budget_db - q1),
           "confidence": clopper_pearson_lower(k1, len(z), config.cp_level),
           "fraction_within": k1 / len(z), "realizations": len(z), "seed": config.seed + 1,
           "scale": lo,
           "scaled_limits": {d: v * SCALE[d] * lo for d, v in limits.items()},
           "scaled_loss_db_at_confidence": None if w_lo is None else
           _quantile_db(w_lo, required),
           "scaled_confidence": clopper_pearson_lower(k_lo, len(z), config.cp_level)}
    return out


def _classes(ev, config, leg, z, required, progress, fl_row: dict) -> list[dict]:
    """ISO 2768-1 angle classes (eight corners of the ±a box) and ISO 2768-2 flatness classes
    against the budget: a flatness class meets when its zone is within the smooth-shape limit
    of ``fl_row`` and, solved at the class's zone itself, every family shape and the random
    shapes (Clopper–Pearson) are within budget."""
    from geometry.fast_mesh import trihedral_mesh

    out = []
    leg_mm = leg * 1e3
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)],
                       float)
    for cls, a_deg in iso_angle_deviation_deg(leg_mm).items():
        a = math.radians(a_deg)
        if a > math.radians(10.0):
            continue
        verts = [np.asarray(trihedral_mesh((leg,) * 3, tuple(a * c)).vertices) for c in corners]
        faces = np.asarray(trihedral_mesh((leg,) * 3).faces)
        th = np.full(len(verts), BORESIGHT_THETA_RAD)
        ph = np.full(len(verts), BORESIGHT_PHI_RAD)
        sig = ev._solve_meshes(verts, faces, th, ph) / ev.sigma_ideal_defect_m2[None, :]
        worst = float(sig.min())
        out.append({"leg_m": float(leg), "standard": "ISO 2768-1", "class": cls,
                    "quantity": "dihedral angle", "value": a_deg * 60.0, "unit": "arcmin",
                    "worst_loss_db": 10 * math.log10(max(worst, 1e-30)),
                    "meets_budget": bool(worst >= config.threshold),
                    "basis": "8 corners of ±a on the three dihedral angles (worst case)"})
    longer_mm = leg_mm * math.sqrt(2.0)  # a triangular plate's longer side: the hypotenuse
    from geometry.defects import FLATNESS_FAMILY, member_name

    smooth_mm = fl_row["limit"]
    for cls, t_mm in iso_flatness_mm(longer_mm).items():
        worst = ev.losses("flatness", t_mm * 1e-3, z).min(axis=1)
        shapes = ev.member_losses([(m, t_mm * 1e-3) for m in FLATNESS_FAMILY])
        if progress is not None:
            progress(f"l={leg:g} m flatness class {cls}", len(z) + len(shapes))
        k = int((worst >= config.threshold).sum())
        cp = clopper_pearson_lower(k, len(z), config.cp_level)
        i_worst = int(np.argmin(shapes))
        shape_db = 10 * math.log10(max(float(shapes[i_worst]), 1e-30))
        random_db = _quantile_db(worst, required)
        shapes_ok = bool((shapes >= config.threshold).all())
        within = bool(t_mm <= smooth_mm)
        out.append({"leg_m": float(leg), "standard": "ISO 2768-2", "class": cls,
                    "quantity": "flatness", "value": t_mm, "unit": "mm",
                    "worst_loss_db": min(shape_db, random_db),
                    "meets_budget": bool(within and shapes_ok and cp >= config.confidence),
                    "confidence": cp, "smooth_limit_mm": smooth_mm,
                    "within_smooth_limit": within,
                    "worst_shape": member_name(*FLATNESS_FAMILY[i_worst]),
                    "worst_shape_loss_db": shape_db, "random_loss_db_at_confidence": random_db,
                    "basis": f"the smooth-shape limit {smooth_mm:.3g} mm (the class's zone "
                             "must not exceed it), checked at the class's zone: every family "
                             f"shape of both signs ({len(shapes)} solves) and {len(z)} random "
                             f"realizations (one-sided {config.cp_level:g} Clopper-Pearson "
                             "bound)"})
    return out

"""Chapter 3 with the solver: the seed's loss distributions and beta fits, solver-computed.

The seed's chapter-3 figures and tables (Figs. 3.8/3.9, 3.15–3.18, 3.21, 3.30, 3.31, Table 3.1,
sections 3.1.5, 3.2.4, 3.3.2, 3.4.2–3.4.3, 3.5.1–3.5.2) regenerated with PO-SBR losses in place
of the seed's formulas. Full profile only.

Campaigns (:data:`PLAN`; 77 GHz, VV, 10 rays/λ, 5 bounces, every seed in the datasets' attrs):

* l = 0.1 m, 2000 draws: σ_θ = 1.25°, σ_φ = 6.285°, vehicle spread, common δ with σ_δ = 0.5° →
  L_elev, L_azi, L_veh_pos, L_ori, L_non_orth, L_total (Figs. 3.8, 3.15, 3.17, 3.21, 3.30,
  3.31a).
* l = 0.1 m, 1000 draws each: σ_θ = 0.625° / 2.5° with σ_φ = 3.1425° / 9.4275° → the other
  curves of Figs. 3.9 and 3.16 (the seed does not print its σ values: ½×, 2× of 1.25° and ½×,
  1.5× of 6.285°, the campaign's σ_φ limit being 10°).
* l = 0.1 m, 2000 draws: σ_l = 2 mm (common leg error) and independent δ (σ_δ = 0.5°) →
  L_pro (Fig. 3.18, normal fit) and L_non_orth with one error per angle.
* l = 0.2 m, 1000 draws and l = 0.3 m, 500 draws: the orientation spreads above and common δ
  at Table 3.1's σ_δ = 0.25° / 0.2° → L_ori, L_non_orth, L_total (Fig. 3.31b, c); and the same
  legs with independent δ → L_non_orth.

Every campaign is solved **once** and both answers are kept: all bounce orders (the full PO-SBR
σ, as ``cornercal montecarlo``) and the order-3 bucket alone (``--orders 3``: the triple bounce,
the seed's GO model). :func:`solve_campaign` is :func:`validation.montecarlo.campaign.
run_campaign`'s chunk loop restricted to the factors asked for and keeping the bounce-order
split; the suite's first check holds it to ``run_campaign`` itself (temporary folder, both
``orders`` settings) on a small campaign.

Datasets: per quantity a ``line`` dataset (figures.py's histogram kind cannot overlay a pdf):
histogram densities of the solver samples (all orders, triple bounce) on common bins, the
fitted beta (normal for L_pro) pdfs of both and the seed's beta pdf (printed parameters where
the seed prints them, else its closed-form approximation) — every pdf averaged over each bin
(CDF differences / width), so Σ p·Δ is the probability inside the bins; and one ``table``
dataset ``chapter3_table`` "thesis vs cornercal".

Run time, measured on 2 CPU cores (LLVM): 374 s in all (≈ 6.2 min; solves 99, 14, 14, 44, 98,
54, 22, 21 s in plan order, cross-check 3.5 s, fits and datasets < 5 s). Statistical SE (beta
MLE, in the table): e.g. L_non_orth α ± 0.08 at l = 0.1 m (n = 2000), ± 0.11 at 0.2 m (1000),
± 0.12 at 0.3 m (500) — about 1.4×, 2× and 2.8× the seed's n = 10 000.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.stats
import xarray as xr

from validation.checks import SuiteResult, check_close, finding, suite
from validation.laws.non_orth import Q_VALID

DEG = math.pi / 180
FREQ_HZ = 77e9
SRC3 = "seed ch. 3"
SIGMA_THETA_RAD = 1.25 * DEG  # seed 3.1.5
SIGMA_PHI_RAD = 6.285 * DEG  # seed 3.2.4
TABLE_31 = {0.1: (0.5, 2.398, 0.489), 0.2: (0.25, 2.476, 0.491), 0.3: (0.2, 1.712, 0.491)}
THESIS_ORI = (20.9, 1.19)  # seed 3.5.1
#: Bound on the solver's ray-grid step noise in σ at 10 rays/λ: a perfect trihedral's boresight
#: σ moves by ±0.2–0.4 % at l = 0.1 m as the leg sweeps one ray spacing (the convergence study
#: in docs/montecarlo.md, "Solver accuracy the campaign inherits"). One cell in a leg of l/(λ/10)
#: cells: the step falls as 1/l, so 0.5 % also bounds l = 0.2 and 0.3 m.
GRID_NOISE = 5e-3
#: Seed's sample size for its fits (sections 3.1.5–3.5): the SE of its printed α, β.
THESIS_N = 10_000
#: |L_solver − L_exact PO| per draw: ±0.3 % grid noise on each σ of the ratio.
GRID_NOISE_L = 6e-3
THESIS_FACTORS = {"L_elev": (228.29, 0.546), "L_azi": (12.33, 0.492),
                  "L_veh_pos": (50.12, 0.668)}  # seed 3.1.5, 3.2.4 (inputs of its L_ori)
THESIS_PHI_VEH_DEG = (38.715, 51.285)  # seed 3.2.4, the vehicle-position azimuth range
BINS = 60


@dataclass(frozen=True)
class Campaign:
    """One solver campaign of the plan: its configuration and the loss factors kept."""

    key: str
    config: object  # CampaignConfig
    factors: tuple[str, ...]


def _cfg(n, seed, leg, **kw):
    from validation.montecarlo.campaign import CampaignConfig

    return CampaignConfig(realizations=n, seed=seed, leg_m=leg, freq_hz=FREQ_HZ,
                          chunk_size=512, **kw).validate()


def _ori(**kw):
    return {"sigma_theta_rad": SIGMA_THETA_RAD, "sigma_phi_rad": SIGMA_PHI_RAD,
            "vehicle_spread": True, **kw}


def default_plan() -> list[Campaign]:
    """The full-profile campaigns (docstring); realization counts fit ~15 min on 2 cores."""
    both = ("L_ori", "L_non_orth", "L_total")
    return [
        Campaign("l0.1", _cfg(2000, 2024, 0.1, **_ori(sigma_dihedral_rad=0.5 * DEG,
                                                     dihedral_mode="common")),
                 ("L_elev", "L_azi", "L_veh_pos") + both),
        Campaign("l0.1_half", _cfg(1000, 2025, 0.1, sigma_theta_rad=0.625 * DEG,
                                   sigma_phi_rad=3.1425 * DEG), ("L_elev", "L_azi")),
        Campaign("l0.1_wide", _cfg(1000, 2026, 0.1, sigma_theta_rad=2.5 * DEG,
                                   sigma_phi_rad=9.4275 * DEG), ("L_elev", "L_azi")),
        Campaign("l0.1_pro_indep", _cfg(2000, 2027, 0.1, sigma_leg_m=2e-3,
                                        sigma_dihedral_rad=0.5 * DEG,
                                        dihedral_mode="independent"), ("L_pro", "L_non_orth")),
        Campaign("l0.2", _cfg(1000, 2028, 0.2, **_ori(sigma_dihedral_rad=0.25 * DEG,
                                                     dihedral_mode="common")), both),
        Campaign("l0.3", _cfg(500, 2029, 0.3, **_ori(sigma_dihedral_rad=0.2 * DEG,
                                                    dihedral_mode="common")), both),
        Campaign("l0.2_indep", _cfg(1000, 2030, 0.2, sigma_dihedral_rad=0.25 * DEG,
                                    dihedral_mode="independent"), ("L_non_orth",)),
        Campaign("l0.3_indep", _cfg(500, 2031, 0.3, sigma_dihedral_rad=0.2 * DEG,
                                    dihedral_mode="independent"), ("L_non_orth",)),
    ]


# --------------------------------------------------------------------------------------------
# Solving: one solve, all orders and the triple bounce


def _ideal_sigmas(solver, freq_hz) -> tuple[float, float]:
    """|S|² of the perfect reflector at boresight: all orders and the order-3 bucket, m²."""
    del freq_hz  # the solver's own: its ideal solution is solved once, at the campaign's
    rx, tx = solver.channel
    ideal = solver.ideal_solution
    return abs(ideal.S[0, 0, rx, tx]) ** 2, abs(ideal.S_order[0, 0, 2, rx, tx]) ** 2


def solve_chunk(cfg, factors: tuple[str, ...], start: int, stop: int,
                ctx: dict | None = None) -> dict:
    """Losses of realizations ``start .. stop-1``: {factor: (all orders, order 3)} arrays.

    A module-level function of plain parameters, so that a Dask worker can run it
    (:mod:`validation.compute`): the worker builds (and caches) its own scenes.
    """
    from rcs_solver.campaign import solve_realizations
    from validation.compute import cached, prepare_worker
    from validation.montecarlo.campaign import CampaignSolver, directions, sample
    from validation.montecarlo.losses import needs_mesh

    solver = cached(("chapter3", cfg.fingerprint()), lambda: CampaignSolver(cfg))
    prepare_worker(ctx)
    rx, tx = solver.channel
    ideal_all, ideal_o3 = cached(("chapter3-ideal", cfg.fingerprint()),
                                 lambda: _ideal_sigmas(solver, cfg.freq_hz))
    pert = cfg.factors()
    n = stop - start
    res = {f: (np.full(n, np.nan), np.full(n, np.nan)) for f in factors}
    groups: dict[frozenset, list[str]] = {}
    for f in factors:
        groups.setdefault(pert[f], []).append(f)

    def keep(sol, names, lo, hi):
        for f in names:
            res[f][0][lo:hi] = abs(sol.S[:, 0, rx, tx]) ** 2 / ideal_all
            res[f][1][lo:hi] = abs(sol.S_order[:, 0, 2, rx, tx]) ** 2 / ideal_o3

    draws = sample(cfg, start, stop)
    for p, names in groups.items():
        th, ph = directions(p, draws)
        if not needs_mesh(p):
            sol = solve_realizations(solver.single, solver.perfect_vertices_m, cfg.freq_hz,
                                     th, ph, **solver.settings)
        else:
            sol = solve_realizations(solver.slots, solver.meshes(p, draws), cfg.freq_hz,
                                     th, ph, **solver.settings)
        keep(sol, names, 0, n)
    return {"start": start, "stop": stop, "losses": res, "ideal": (ideal_all, ideal_o3),
            "variant": str(solver.variant), "n_slots": int(solver.n_slots),
            "method": str(solver.method)}


def solve_campaign(config, factors=None) -> xr.Dataset:
    """Solve ``factors`` of ``config`` once; keep all orders (``L_x``) and order 3 (``L_x_o3``).

    The draws, layout and attrs are those of a ``run_campaign`` file
    (:func:`validation.montecarlo.store.new_dataset`) with ``orders = "1,2,3,4"``; ``L_x_o3`` is
    |S of the order-3 bucket|² over the same of the perfect reflector at boresight — what
    ``run_campaign`` gives with ``orders="3"``. Nothing is written to disk. The chunks run on
    the current campaign engine (:func:`validation.compute.current`: in-process unless
    ``report --workers/--scheduler`` made a Dask engine current); every chunk draws its own
    realizations' streams, so the numbers do not depend on the engine.
    """
    from validation import compute as engines
    from validation.montecarlo import store
    from validation.montecarlo.losses import DESCRIPTIONS

    t0 = time.perf_counter()
    cfg = dataclasses.replace(config, orders="1,2,3,4").validate()
    pert = cfg.factors()
    factors = tuple(pert) if factors is None else tuple(factors)
    missing = [f for f in factors if f not in pert]
    if missing:
        raise ValueError(f"factors {missing} have no active spread in this campaign")
    ds = store.new_dataset(cfg)
    ds = ds.drop_vars([f for f in pert if f not in factors])
    n = int(cfg.realizations)
    res = {f: (np.full(n, np.nan), np.full(n, np.nan)) for f in factors}
    eng = engines.current()
    ctx = eng.worker_context() if getattr(eng, "distributed", False) else None
    items = [(cfg, factors, *cfg.chunk_range(c), ctx) for c in range(cfg.n_chunks)]
    info = {}
    for _, out in eng.map_unordered(solve_chunk, items):
        lo, hi = out["start"], out["stop"]
        for f in factors:
            res[f][0][lo:hi], res[f][1][lo:hi] = out["losses"][f]
        info = out
    ideal_all, ideal_o3 = info["ideal"]
    for f in factors:
        common = {"units": "1", "perturbs": ",".join(sorted(pert[f]))}
        ds[f] = ("realization", res[f][0], {**common, "orders": "1,2,3,4",
                                            "long_name": DESCRIPTIONS[f] + ", all orders"})
        ds[f + "_o3"] = ("realization", res[f][1], {**common, "orders": "3",
                                                    "long_name": DESCRIPTIONS[f]
                                                    + ", triple bounce"})
    ds["done"].values[:] = 1
    ds.attrs.update({
        "loss_factors": ",".join(factors), "complete": 1, "sessions": 1,
        "elapsed_s": time.perf_counter() - t0, "sigma_ideal_m2": float(ideal_all),
        "sigma_ideal_o3_m2": float(ideal_o3), "mitsuba_variant": info["variant"],
        "n_slots": info["n_slots"], "method": info["method"], **eng.describe(),
        "orders_note": "one solve per realization: L_x sums bounce orders 1, 2, 3, 4+ "
                       "(cornercal montecarlo --orders 1,2,3,4); L_x_o3 is the order-3 bucket "
                       "alone over the perfect reflector's order-3 σ (--orders 3)"})
    return ds


# --------------------------------------------------------------------------------------------
# The seed's side: printed fits, closed-form approximations


class _ProDist:
    """L = (l/l₀)⁴ with l ~ N(l₀, σ_l²) (the seed's 3.57, normalized): cdf and ppf."""

    def __init__(self, sigma_leg_m, leg_m):
        self.s, self.l0 = sigma_leg_m, leg_m

    def cdf(self, x):
        x = np.clip(np.asarray(x, float), 0.0, None)
        return scipy.stats.norm.cdf((self.l0 * x**0.25 - self.l0) / self.s)

    def ppf(self, p):
        return ((self.l0 + self.s * scipy.stats.norm.ppf(p)) / self.l0) ** 4


def thesis_reference(factor: str, attrs) -> tuple[float, float, str] | None:
    """The seed's (α, β) for a factor of a campaign and where it comes from (None: no beta)."""
    from validation.montecarlo import analytic

    leg = round(float(attrs["cfg_leg_m"]), 6)
    st, sp = float(attrs["cfg_sigma_theta_rad"]), float(attrs["cfg_sigma_phi_rad"])
    sd = float(attrs["cfg_sigma_dihedral_rad"])
    if factor == "L_elev":
        if math.isclose(st, SIGMA_THETA_RAD):
            return 228.29, 0.546, "printed, 3.1.5 / Fig. 3.8"
        return (*analytic.beta_elev(st), "the seed's approximation (3.35); σ_θ not printed")
    if factor == "L_azi":
        if math.isclose(sp, SIGMA_PHI_RAD):
            return 12.33, 0.492, "printed, 3.2.4 / Fig. 3.15"
        return (*analytic.beta_azi(sp), "the seed's approximation (3.49); σ_φ not printed")
    if factor == "L_veh_pos":
        return 50.12, 0.668, "printed, 3.2.4 / Fig. 3.17"
    if factor == "L_ori":
        src = "printed, 3.5.1 / Fig. 3.30" if leg == 0.1 else \
            "3.5.1 at l = 0.1 m (GO orientation losses do not depend on l)"
        return (*THESIS_ORI, src)
    row = TABLE_31.get(leg)
    table = row is not None and math.isclose(sd, row[0] * DEG)
    if factor == "L_non_orth":
        if table:
            return row[1], row[2], "printed, Table 3.1"
        return (*analytic.beta_non_orth(sd, leg, FREQ_HZ), "the seed's approximation (3.77)")
    if factor == "L_total":
        non = (row[1], row[2]) if table else analytic.beta_non_orth(sd, leg, FREQ_HZ)
        a, b = analytic.product_of_betas([THESIS_ORI, non])
        return a, b, "(3.80) of the seed's printed L_ori and Table 3.1 fits (Fig. 3.31 " \
                     "prints its values only in the figure)"
    return None


EXPLAIN = {
    "L_elev": "GO loss tiny (N σ_θ²); all orders: the plates' single-bounce PO returns add in "
              "phase only at boresight and dephase within 0.5°, a real PO loss GO (3.3) lacks "
              "(β ≈ 1). Triple: loss comparable to the ray-grid noise, samples > 1 clipped to "
              "1 − 10⁻⁶ flatten β",
    "L_azi": "triple bounce is the seed's GO model; all orders shifts β > 1 (the boresight "
             "single-bounce peak)",
    "L_veh_pos": "triple bounce is the seed's GO model; the φ range is appendix A recomputed",
    "L_ori": "L_ori is solved with all errors at once (azimuth and vehicle position add in "
             "one angle φ_veh + Δφ), not as the product of independent factors the seed "
             "multiplies. All orders: the single-bounce peak again",
    "L_pro": "normal fit (mean, std) in the α, β columns; the seed prints the figure only. GO: "
             "L = (l/l₀)⁴; all orders: the single-bounce peak and a ripple in l",
    "L_non_orth": "sinc⁴ (3.58) is Robertson's approximation with δ the common error of the "
                  "three angles; the solver is the full PO-SBR and has no null at δ₀ "
                  "(docs/validation.md §3), so the tail beyond q = Q_VALID differs",
    "L_non_orth_indep": "one error per angle: the loss follows δ_rms = √(Σδᵢ²/3), whose spread "
                        "is smaller than a common δ of the same σ_δ: larger α, fewer deep "
                        "losses; the seed's model has only the common δ",
    "L_total": "solved as one reflector, not a product; the product (3.80) of our fitted "
               "L_ori and L_non_orth is in its own row. All orders: single-bounce peak",
}


def _db(x) -> float:
    return 10.0 * math.log10(max(float(x), 1e-30))


def explain(factor: str, ds: xr.Dataset, fits: dict) -> str:
    """EXPLAIN's physics plus the figures of this run (nothing fixed in advance)."""
    from validation.montecarlo import analytic

    a = ds.attrs
    mode = "_indep" if factor == "L_non_orth" and a["cfg_dihedral_mode"] == "independent" \
        else ""
    text = EXPLAIN[factor + mode]
    n = int(np.isfinite(np.asarray(ds[factor].values, float)).sum())
    if factor == "L_elev":
        text += (f" ({fits['o3'][5]} of {n} triple-bounce samples clipped; grid-noise bound "
                 f"±{GRID_NOISE:.1%})")
    elif factor == "L_veh_pos":
        lo, hi = float(a["cfg_phi_vehicle_min_rad"]), float(a["cfg_phi_vehicle_max_rad"])
        text += (f": {lo / DEG:.3f}°–{hi / DEG:.3f}° vs the seed's "
                 f"{THESIS_PHI_VEH_DEG[0]:.3f}°–{THESIS_PHI_VEH_DEG[1]:.3f}°")
    elif factor == "L_ori":
        pa, pb = analytic.product_of_betas(list(THESIS_FACTORS.values()))
        text += (f"; the seed's fit {THESIS_ORI} does not follow from its own factor fits: "
                 f"(3.80) of its printed L_elev, L_azi, L_veh_pos gives ({pa:.3g}, {pb:.3g})")
    elif factor == "L_pro":
        mean_go = float(np.mean((np.asarray(ds["legs_m"].values)[:, 0]
                                 / float(a["cfg_leg_m"])) ** 4))
        text += (f" (mean all orders {fits['all'][0] / mean_go - 1:+.1%} of GO). (3.57) as "
                 f"printed integrates to {_pro_thesis_mass(a):.3f}")
    elif factor == "L_non_orth" and not mode:
        text += "; " + _tail_figures(ds)
    return text


def _pro_thesis_mass(attrs) -> float:
    """∫ (3.57) dL as printed, by quadrature (1 for a pdf)."""
    import scipy.integrate

    from validation.montecarlo import analytic

    sl, leg = float(attrs["cfg_sigma_leg_m"]), float(attrs["cfg_leg_m"])
    lo, hi = max(((leg - 10 * sl) / leg) ** 4, 0.0), ((leg + 10 * sl) / leg) ** 4  # ±10 σ_l
    return float(scipy.integrate.quad(lambda x: analytic.pdf_pro_thesis(x, sl, leg), lo, hi,
                                      limit=200)[0])


def _tail_figures(ds: xr.Dataset) -> str:
    """This run's draws beyond the law's region: solver vs sinc⁴ on the same draws, in dB."""
    from validation.laws.non_orth import q_parameter, sinc4_loss

    leg = float(ds.attrs["cfg_leg_m"])
    delta = np.asarray(ds["dihedral_errors_rad"].values)[:, 0]
    q = np.abs(q_parameter(delta, leg, FREQ_HZ))
    tail = q > Q_VALID
    if not tail.any():
        return f"no draw beyond q = {Q_VALID:g} in this run (largest q {q.max():.2f})"
    sol = np.asarray(ds["L_non_orth"].values)[tail]
    law = sinc4_loss(delta[tail], leg, FREQ_HZ)
    return (f"{int(tail.sum())} of {q.size} draws beyond q = {Q_VALID:g} (largest q "
            f"{q.max():.2f}): solver median {_db(np.median(sol)):.1f} dB, lowest "
            f"{_db(sol.min()):.1f} dB; sinc⁴ on the same draws median "
            f"{_db(np.median(law)):.1f} dB, lowest {_db(law.min()):.1f} dB")


def _label(factor: str, attrs) -> str:
    leg = float(attrs["cfg_leg_m"])
    if factor == "L_elev":
        return f"L_elev, σ_θ = {float(attrs['cfg_sigma_theta_rad']) / DEG:g}°, l = {leg:g} m"
    if factor == "L_azi":
        return f"L_azi, σ_φ = {float(attrs['cfg_sigma_phi_rad']) / DEG:g}°, l = {leg:g} m"
    if factor == "L_veh_pos":
        return f"L_veh_pos, U(φ_min, φ_max), l = {leg:g} m"
    if factor == "L_pro":
        return f"L_pro, σ_l = {float(attrs['cfg_sigma_leg_m']) * 1e3:g} mm, l = {leg:g} m " \
               "(normal: mean, std)"
    sd = float(attrs["cfg_sigma_dihedral_rad"]) / DEG
    if factor == "L_non_orth":
        return f"L_non_orth, {attrs['cfg_dihedral_mode']} δ, σ_δ = {sd:g}°, l = {leg:g} m"
    if factor == "L_ori":
        return f"L_ori, σ_θ = {float(attrs['cfg_sigma_theta_rad']) / DEG:g}°, σ_φ = " \
               f"{float(attrs['cfg_sigma_phi_rad']) / DEG:g}° + vehicle, l = {leg:g} m"
    return f"L_total, σ_δ = {sd:g}° common + orientation, l = {leg:g} m"


def _key(factor: str, attrs) -> str:
    label = _label(factor, attrs).split(" (")[0]
    for a, b in (("σ_", "s"), ("°", "deg"), (" mm", "mm"), (" m", "m"), (", ", "_"),
                 (" = ", ""), (" + ", "_"), (" ", "_"), ("δ", "d"), ("(", ""), (")", ""),
                 ("θ", "theta"), ("φ", "phi"), ("l", "l")):
        label = label.replace(a, b)
    return "chapter3_" + label.replace(".", "p")


# --------------------------------------------------------------------------------------------
# Builders: overlay datasets and the table


def bin_edges(samples: list[np.ndarray], dists: list, bins: int = BINS,
              tail: float = 1e-5) -> np.ndarray:
    """Common bins covering every sample and all but ``tail`` of every distribution's mass."""
    lo = min(float(np.nanmin(x)) for x in samples)
    hi = max(1.0, max(float(np.nanmax(x)) for x in samples))
    for d in dists:
        lo = min(lo, float(d.ppf(tail)))
        hi = max(hi, float(d.ppf(1.0 - tail)))
    lo = max(lo, 0.0)
    return np.linspace(lo, hi, bins + 1)


def overlay_dataset(series: dict, curves: dict, *, caption: str, attrs: dict,
                    bins: int = BINS) -> xr.Dataset:
    """A ``line`` dataset on the bin centres ``L``: densities of ``series`` and bin-averaged pdfs.

    ``series``: name -> (samples, label); ``curves``: name -> (frozen distribution with cdf and
    ppf, label, role). A curve's value in bin i is (cdf(e_{i+1}) - cdf(e_i)) / Δ.
    """
    edges = bin_edges([s for s, _ in series.values()], [d for d, _, _ in curves.values()], bins)
    width = np.diff(edges)
    centres = 0.5 * (edges[1:] + edges[:-1])
    data = {}
    for name, (x, label) in series.items():
        x = np.asarray(x, float)
        x = x[np.isfinite(x)]
        counts, _ = np.histogram(x, bins=edges)
        data[name] = ("L", counts / (x.size * width),
                      {"units": "1", "long_name": "probability density", "label": label})
    for name, (dist, label, role) in curves.items():
        p = np.diff(dist.cdf(edges)) / width
        a = {"units": "1", "long_name": "probability density (averaged over the bin)",
             "label": label}
        if role:
            a["role"] = role
        data[name] = ("L", p, a)
    ds = xr.Dataset(data, coords={"L": ("L", centres, {"units": "1",
                                                       "long_name": "loss factor L"})})
    ds.attrs.update(attrs)
    ds.attrs.update({"figure_kind": "line", "figure_x": "L",
                     "figure_ylabel": "probability density", "caption": caption,
                     "bin_edges": edges, "n_bins": int(bins)})
    return ds


def _fmt(x, digits=4) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def _pm(x, se) -> str:
    return f"{_fmt(x)} ± {_fmt(se, 2)}"


TABLE_COLUMNS = ("quantity", "thesis α", "thesis β", "thesis source", "cornercal α ± SE",
                 "cornercal β ± SE", "triple-bounce α", "triple-bounce β", "difference",
                 "explanation")


def table_dataset(rows: list[dict], caption: str) -> xr.Dataset:
    """The ``table`` dataset: one row per quantity, the columns of :data:`TABLE_COLUMNS`."""
    data = {c: ("row", np.array([str(r.get(c, "")) for r in rows], dtype=object))
            for c in TABLE_COLUMNS}
    return xr.Dataset(data, coords={"row": np.arange(len(rows))},
                      attrs={"figure_kind": "table", "caption": caption})


def _fit(factor, x):
    from validation.montecarlo import fits

    if factor == "L_pro":
        f = fits.fit_normal(x)
        return f.mean, f.std, *f.stderr(), scipy.stats.norm(f.mean, f.std), 0
    f = fits.fit_beta(x)
    return f.alpha, f.beta, *f.stderr(), scipy.stats.beta(f.alpha, f.beta), f.n_clipped


def analyse_factor(factor: str, ds: xr.Dataset) -> tuple[xr.Dataset, dict, dict]:
    """Overlay dataset, table row and fit numbers of one factor of a solved campaign."""
    a = ds.attrs
    x_all = np.asarray(ds[factor].values, float)
    x_o3 = np.asarray(ds[factor + "_o3"].values, float)
    fa = _fit(factor, x_all)
    f3 = _fit(factor, x_o3)
    kind = "normal" if factor == "L_pro" else "beta"
    curves = {
        "fit_all": (fa[4], f"{kind} fit, all orders ({_fmt(fa[0])}, {_fmt(fa[1])})", ""),
        "fit_o3": (f3[4], f"{kind} fit, triple bounce ({_fmt(f3[0])}, {_fmt(f3[1])})", ""),
    }
    ref = thesis_reference(factor, a)
    if ref is not None:
        curves["thesis"] = (scipy.stats.beta(ref[0], ref[1]),
                            f"seed Beta({_fmt(ref[0])}, {_fmt(ref[1])}): {ref[2]}", "reference")
    elif factor == "L_pro":
        curves["thesis"] = (_ProDist(float(a["cfg_sigma_leg_m"]), float(a["cfg_leg_m"])),
                            "seed (3.57), prefactor corrected: L = (l/l₀)⁴", "reference")
    label = _label(factor, a)
    settings = {k: v for k, v in a.items() if k.startswith("cfg_") or k in (
        "seed", "fingerprint", "random_streams", "orientation_model", "sigma_ideal_m2",
        "sigma_ideal_o3_m2", "mitsuba_variant", "orders_note", "elapsed_s", "n_slots",
        "method")}
    settings.update({"factor": factor, "n": int(np.isfinite(x_all).sum()),
                     "fit_all": [fa[0], fa[1], fa[2], fa[3]],
                     "fit_o3": [f3[0], f3[1], f3[2], f3[3]],
                     "fit_kind": kind, "clipped_all": int(fa[5]), "clipped_o3": int(f3[5])})
    if ref is not None:
        settings.update({"thesis_alpha": ref[0], "thesis_beta": ref[1],
                         "thesis_source": ref[2]})
    overlay = overlay_dataset(
        {"hist_all": (x_all, "solver, all orders"), "hist_o3": (x_o3, "solver, triple bounce")},
        curves, attrs=settings,
        caption=f"{label}: histogram densities of {settings['n']} solver realizations (seed "
                f"{a['seed']}) with the fitted {kind} pdfs and the seed's pdf (dashed)")
    if ref is not None:
        diff = f"α {fa[0] - ref[0]:+.3g} ({(fa[0] - ref[0]) / fa[2]:+.1f} SE), β " \
               f"{fa[1] - ref[1]:+.3g} ({(fa[1] - ref[1]) / fa[3]:+.1f} SE); triple α " \
               f"{(f3[0] - ref[0]) / f3[2]:+.1f} SE, β {(f3[1] - ref[1]) / f3[3]:+.1f} SE"
    else:
        mean_go = float(np.mean((np.asarray(ds["legs_m"].values)[:, 0]
                                 / float(a["cfg_leg_m"])) ** 4))
        diff = f"GO (l/l₀)⁴ mean {mean_go:.4f}; mean all {fa[0] - mean_go:+.4f}, triple " \
               f"{f3[0] - mean_go:+.4f}"
    row = {"quantity": label,
           "thesis α": _fmt(ref[0]) if ref else "—", "thesis β": _fmt(ref[1]) if ref else "—",
           "thesis source": ref[2] if ref else "figure only (Fig. 3.18)",
           "cornercal α ± SE": _pm(fa[0], fa[2]), "cornercal β ± SE": _pm(fa[1], fa[3]),
           "triple-bounce α": _pm(f3[0], f3[2]), "triple-bounce β": _pm(f3[1], f3[3]),
           "difference": diff, "explanation": explain(factor, ds, {"all": fa, "o3": f3})}
    return overlay, row, {"all": fa, "o3": f3, "ref": ref}


# --------------------------------------------------------------------------------------------
# Checks


def _note_n(n):
    return f"n = {n} realizations"


def orientation_checks(factor, ds) -> list:
    """Triple-bounce mean of an orientation factor vs GO (3.3) on the same draws (grid noise)."""
    from validation.montecarlo.analytic import go_rcs_shape
    from validation.montecarlo.campaign import Draws, directions

    a = ds.attrs
    draws = Draws(ds["legs_m"].values, ds["dihedral_errors_rad"].values,
                  ds["d_theta_rad"].values, ds["d_phi_rad"].values, ds["phi_vehicle_rad"].values)
    th, ph = directions(frozenset(str(ds[factor].attrs["perturbs"]).split(",")), draws)
    go = go_rcs_shape(th, ph) / go_rcs_shape(math.acos(1 / math.sqrt(3)), math.pi / 4)
    x = ds[factor + "_o3"].values
    return [check_close(f"{_label(factor, a)}: triple-bounce solver mean vs GO (3.3), same "
                        "draws", float(x.mean()), float(go.mean()), GRID_NOISE,
                        source="seed 3.3 (Ruck)",
                        note=f"{_note_n(x.size)}, seed {a['seed']}; the draws are shared, so "
                             f"the tolerance is the solver's ray-grid noise (±{GRID_NOISE:.1%}: "
                             "convergence study, docs/montecarlo.md), not the sampling SE "
                             f"({float(go.std()) / math.sqrt(x.size):.1e})")]


def non_orth_checks(ds) -> list:
    """Triple-bounce L_non_orth per draw against exact PO of the same reflector
    (:mod:`validation.laws.aperture`, no solver code); the sinc⁴ law beside it as a finding."""
    from validation.laws import aperture
    from validation.laws.non_orth import q_parameter, sinc4_loss
    from validation.montecarlo import fits

    a = ds.attrs
    leg = float(a["cfg_leg_m"])
    dih = np.asarray(ds["dihedral_errors_rad"].values)
    x = np.asarray(ds["L_non_orth_o3"].values)
    label = _label("L_non_orth", a)
    model = aperture.non_orth_loss_many(leg, dih, FREQ_HZ, math.acos(1 / math.sqrt(3)),
                                        math.pi / 4)[:, 0]  # VV, the campaigns' channel
    worst = float(np.max(np.abs(x - model)))
    out = [check_close(f"{label}: triple-bounce solver vs exact PO of each drawn reflector, "
                       "max |ΔL| over the draws", worst, 0.0, GRID_NOISE_L,
                       source="validation.laws.aperture (polygon clipping, Gauss quadrature)",
                       note=f"{_note_n(x.size)}, seed {a['seed']}; ray-grid noise ±0.3 % of each "
                            "σ at 10 rays/λ, L a ratio of two: ±0.6 % (docs/validation.md §3)")]
    if a["cfg_dihedral_mode"] == "common":
        delta = dih[:, 0]
        law = sinc4_loss(delta, leg, FREQ_HZ)
        q_arg = "δ"
    else:
        delta = np.sqrt((dih**2).mean(axis=1))
        law = sinc4_loss(delta, leg, FREQ_HZ)
        q_arg = "δ_rms = √(Σδᵢ²/3)"
    fs, ff = fits.fit_beta(x), fits.fit_beta(law)
    beyond = int((np.abs(q_parameter(delta, leg, FREQ_HZ)) > Q_VALID).sum())
    out.append(finding(f"{label}: beta α, solver triple bounce vs the sinc⁴ law (3.58) of "
                       f"{q_arg} on the same draws", fs.alpha, ff.alpha, source="seed 3.58",
                       note=f"the law is not PO: mean L {x.mean():.4f} (solver) vs "
                            f"{law.mean():.4f} (sinc⁴); {beyond} of {x.size} draws beyond "
                            f"q = {Q_VALID:g}, where sinc⁴ leaves PO by more than 0.2 dB"))
    return out


def pro_checks(ds) -> list:
    """Triple-bounce L_pro normal fit vs (l/l₀)⁴ of the drawn legs."""
    from validation.montecarlo import fits

    a = ds.attrs
    go = (np.asarray(ds["legs_m"].values)[:, 0] / float(a["cfg_leg_m"])) ** 4
    f = fits.fit_normal(ds["L_pro_o3"].values)
    label = _label("L_pro", a)
    n = go.size
    return [check_close(f"{label}: triple-bounce normal-fit mean vs mean (l/l₀)⁴ of the draws",
                        f.mean, float(go.mean()), GRID_NOISE, source="seed 3.56 at boresight",
                        note=f"{_note_n(n)}, seed {a['seed']}; same draws: tolerance the grid "
                             f"noise (sampling SE {go.std() / math.sqrt(n):.1e} cancels)"),
            check_close(f"{label}: triple-bounce normal-fit std vs std (l/l₀)⁴ of the draws",
                        f.std, float(go.std()), GRID_NOISE * float(np.sqrt((go**2).mean())),
                        source="seed 3.56 at boresight",
                        note=f"{_note_n(n)}; |std(L(1+ε)) − std(L)| <= rms(ε L) <= 0.5 % "
                             "rms(L) for grid noise |ε| <= 0.5 %")]


def thesis_fit_findings(factor, ds, fr) -> list:
    """The seed's printed (α, β) beside cornercal's fit where they differ beyond statistics.

    Statistics: the SE of our fit and of the seed's (its n = 10 000 draws), added in quadrature;
    "beyond" is more than 4 combined SE for all orders or for the triple bounce. Agreement is
    left to the table (there is nothing to check a printed fit against but a fit).
    """
    ref = fr["ref"]
    if ref is None or not str(ref[2]).startswith("printed"):
        return []
    n = int(np.isfinite(np.asarray(ds[factor].values, float)).sum())
    label = _label(factor, ds.attrs)
    out = []
    for k, par in enumerate(("α", "β")):
        dist = {}
        for key in ("all", "o3"):
            val, se = fr[key][k], fr[key][2 + k]
            se_comb = se * math.sqrt(1.0 + n / THESIS_N)  # the seed's SE from its n draws
            dist[key] = (val - ref[k]) / se_comb
        if max(abs(v) for v in dist.values()) <= 4.0:
            continue
        out.append(finding(
            f"{label}: beta {par}, solver all orders vs the seed's printed fit",
            fr["all"][k], ref[k], source=f"seed {ref[2]}",
            note=f"all orders {fr['all'][k]:.4g} ± {fr['all'][2 + k]:.2g} "
                 f"({dist['all']:+.1f} combined SE), triple bounce {fr['o3'][k]:.4g} ± "
                 f"{fr['o3'][2 + k]:.2g} ({dist['o3']:+.1f}); combined SE = ours and the "
                 f"seed's (n = {THESIS_N}) in quadrature, n = {n}. "
                 + explain(factor, ds, fr)))
    return out


def product_findings(ds, fits_of) -> tuple[list, dict]:
    """(3.80) against L_total solved as one reflector: findings and the (3.80) table row.

    The seed multiplies independent factors (3.80) and prints L_total only as a figure
    (Fig. 3.31); its method on its printed L_ori and Table 3.1 fits is the thesis value here.
    cornercal solves L_total with every error at once; the product of its own fitted L_ori and
    L_non_orth and the per-realization L_total − L_ori·L_non_orth (same draws) say how far the
    factors are from multiplicative. Nothing here has an independent expectation with a
    tolerance, so these are findings, not checks.
    """
    from validation.montecarlo import analytic

    a = ds.attrs
    leg = float(a["cfg_leg_m"])
    ref = thesis_reference("L_total", a)
    parts = {}
    for key, suffix in (("all", ""), ("o3", "_o3")):
        x = np.asarray(ds["L_ori" + suffix].values)
        y = np.asarray(ds["L_non_orth" + suffix].values)
        z = np.asarray(ds["L_total" + suffix].values)
        ap, bp = analytic.product_of_betas([fits_of["L_ori"][key][:2],
                                            fits_of["L_non_orth"][key][:2]])
        ft = fits_of["L_total"][key]
        diff = z - x * y
        parts[key] = {
            "alpha": ap, "beta": bp,
            "text": f"fitted L_total ({ft[0]:.3g} ± {ft[2]:.2g}, {ft[1]:.3g} ± {ft[3]:.2g}) vs "
                    f"(3.80) of the fitted L_ori and L_non_orth ({ap:.3g}, {bp:.3g}): Δα = "
                    f"{ft[0] - ap:+.3g} ({(ft[0] - ap) / ft[2]:+.1f} SE), Δβ = {ft[1] - bp:+.3g} "
                    f"({(ft[1] - bp) / ft[3]:+.1f} SE); per realization L_total − "
                    f"L_ori·L_non_orth: mean {diff.mean():+.4f}, rms "
                    f"{np.sqrt((diff**2).mean()):.4f} ({_note_n(z.size)})"}
    out = []
    ft = fits_of["L_total"]["all"]
    for k, par in enumerate(("α", "β")):
        out.append(finding(
            f"l = {leg:g} m: L_total beta {par}, solved as one reflector (all orders) vs "
            "(3.80) of the seed's printed fits", ft[k], ref[k], source=f"seed {ref[2]}",
            note=f"all orders: {parts['all']['text']}; triple bounce: {parts['o3']['text']}. "
                 f"Seed {a['seed']}. " + EXPLAIN["L_total"]))
    row = {"quantity": f"L_total via (3.80): product of fitted L_ori, L_non_orth, l = {leg:g} m",
           "thesis α": _fmt(ref[0]), "thesis β": _fmt(ref[1]), "thesis source": ref[2],
           "cornercal α ± SE": _fmt(parts["all"]["alpha"]),
           "cornercal β ± SE": _fmt(parts["all"]["beta"]),
           "triple-bounce α": _fmt(parts["o3"]["alpha"]),
           "triple-bounce β": _fmt(parts["o3"]["beta"]),
           "difference": parts["all"]["text"] + " | triple bounce: " + parts["o3"]["text"],
           "explanation": "moment matching (3.80) for independent factors; L_total is solved "
                          "at once and not exactly the product; see the L_total row"}
    return out, row


def runner_check(n: int = 32, leg: float = 0.1) -> list:
    """:func:`solve_campaign` equals ``run_campaign`` (both ``orders``) on a small campaign."""
    from validation.montecarlo.campaign import run_campaign

    cfg = _cfg(n, 11, leg, **_ori(sigma_dihedral_rad=0.5 * DEG, dihedral_mode="common"))
    mine = solve_campaign(cfg)
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for orders, suffix in (("1,2,3,4", ""), ("3", "_o3")):
            ref = run_campaign(dataclasses.replace(cfg, orders=orders),
                               Path(tmp) / f"c{len(suffix)}.nc")
            for f in str(ref.attrs["loss_factors"]).split(","):
                r = np.asarray(ref[f].values)
                worst = max(worst, float(np.max(np.abs(mine[f + suffix].values - r) / r)))
    return [check_close("solve_campaign (one solve, orders split) vs run_campaign --orders "
                        "1,2,3,4 and --orders 3: largest relative difference", worst, 0.0, 1e-5,
                        source="validation.montecarlo.campaign.run_campaign",
                        note=f"{n} realizations, l = {leg:g} m, all six factors; same scenes "
                             "and draws; float32 rays and parallel float64 sums differ in "
                             "order only")]


# --------------------------------------------------------------------------------------------


def build(plan: list[Campaign], *, cross_check: bool = True) -> SuiteResult:
    """Solve ``plan`` and return the checks, overlay datasets and the table."""
    t0 = time.perf_counter()
    checks = runner_check() if cross_check else []
    datasets: dict[str, xr.Dataset] = {}
    rows = []
    timings = {}
    for camp in plan:
        ds = solve_campaign(camp.config, camp.factors)
        timings[camp.key] = float(ds.attrs["elapsed_s"])
        fits_of = {}
        for factor in camp.factors:
            overlay, row, fr = analyse_factor(factor, ds)
            overlay.attrs["campaign"] = camp.key
            datasets[_key(factor, ds.attrs)] = overlay
            rows.append(row)
            fits_of[factor] = fr
            checks += thesis_fit_findings(factor, ds, fr)
            if factor in ("L_elev", "L_azi", "L_veh_pos", "L_ori"):
                checks += orientation_checks(factor, ds)
            elif factor == "L_non_orth":
                checks += non_orth_checks(ds)
            elif factor == "L_pro":
                checks += pro_checks(ds)
        if {"L_ori", "L_non_orth", "L_total"} <= set(camp.factors):
            found, prow = product_findings(ds, fits_of)
            checks += found
            rows.append(prow)
    table = table_dataset(rows, "Chapter 3, thesis vs cornercal: beta fits (normal for L_pro) "
                                "of solver-computed losses, all bounce orders and triple bounce "
                                "(± one asymptotic SE of the MLE)")
    table.attrs.update({"campaigns": ",".join(c.key for c in plan),
                        "seeds": [int(c.config.seed) for c in plan],
                        "realizations": [int(c.config.realizations) for c in plan],
                        "solve_seconds": [timings[c.key] for c in plan],
                        "total_seconds": time.perf_counter() - t0})
    datasets["chapter3_table"] = table
    return SuiteResult(checks, datasets)


@suite("chapter3", "Chapter 3 with the solver: loss distributions and beta fits of imperfect "
                   "reflectors", profiles=("full",))
def run(profile: str) -> SuiteResult:
    return build(default_plan())

"""`cornercal tolerance` (issue 6): direct Monte Carlo confirmation, search facts, CLI contract."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from geometry.errors import InputError
from reports.commands import tolerance_cmd
from tests.conftest import isolated_cli
from validation.montecarlo.campaign import CampaignConfig, CampaignSolver, sample, standard_draws
from validation.montecarlo.tolerance import (
    BandEvaluator,
    ToleranceConfig,
    clopper_pearson_lower,
    required_passes,
    search_family,
    tolerance_table,
)


def test_direct_monte_carlo_confirms_the_confidence_at_the_reported_tolerance():
    """An independent campaign (other seed, the campaign's own solver path) at the reported
    tolerance is within budget with the stated confidence.

    Tolerance: 3 standard errors of the difference of two binomial proportions of n = 300
    each, 3·√2·√(p(1−p)/n) = 0.073 at p = 0.9 (one-sided false alarm 0.13 %): the search's own
    sample fixes P(σ*) only to one SE, the confirming sample adds another.
    """
    budget_db, conf, n = 1.0, 0.9, 300
    cfg = ToleranceConfig(legs_m=(0.1,), band_hz=(77e9, 77e9), band_points=1,
                          loss_budget_db=budget_db, confidence=conf, realizations=n, seed=3,
                          families=("dihedral", "orientation")).validate()
    rec = tolerance_table(cfg)[0]
    thr = 10 ** (-budget_db / 10)
    sigma_d = math.radians(rec["sigma_dihedral_deg"])
    sigma_o = math.radians(rec["sigma_orientation_deg"])
    assert rec["required_within_budget"] == math.ceil(conf * n)
    assert rec["dihedral_passes"] >= rec["required_within_budget"]
    assert rec["dihedral_exact"] and rec["orientation_exact"]
    tol = 3 * math.sqrt(2) * math.sqrt(conf * (1 - conf) / n)
    for kwargs, factor in (({"sigma_dihedral_rad": sigma_d}, "L_non_orth"),
                           ({"sigma_theta_rad": sigma_o, "sigma_phi_rad": sigma_o}, "L_ori")):
        mc = CampaignConfig(realizations=n, seed=9876, leg_m=0.1, freq_hz=77e9,
                            chunk_size=n, **kwargs).validate()
        L = CampaignSolver(mc).solve_chunk(sample(mc, 0, n))[factor]
        frac = float((L >= thr).mean())
        print(f"{factor}: fraction within {budget_db} dB = {frac:.4f} (target {conf}, "
              f"tolerance {tol:.4f})")
        assert frac >= conf - tol, (factor, frac)
    # and the tolerance is not absurdly conservative: 2x the spread fails clearly
    mc2 = CampaignConfig(realizations=n, seed=9876, leg_m=0.1, freq_hz=77e9, chunk_size=n,
                         sigma_dihedral_rad=2 * sigma_d).validate()
    L2 = CampaignSolver(mc2).solve_chunk(sample(mc2, 0, n))["L_non_orth"]
    frac2 = float((L2 >= thr).mean())
    print(f"L_non_orth at 2 sigma*: fraction within {budget_db} dB = {frac2:.4f}")
    assert frac2 < conf - tol


def _mth_largest(thresholds: np.ndarray, m: int) -> float:
    """σ* of a sample whose realization i is within budget exactly for σ ≤ thresholds[i]."""
    return float(np.sort(thresholds)[::-1][m - 1])


def _go_threshold_rad(z_theta: float, z_phi: float, thr: float, leg_m: float) -> float:
    """σ at which the exact GO loss (A_eff(θ₀ + σ z_θ, φ₀ + σ z_φ)/A_eff(θ₀, φ₀))² = thr."""
    from scipy.optimize import brentq

    from geometry.frame import BORESIGHT_PHI_RAD, BORESIGHT_THETA_RAD
    from validation.laws.ruck import go_effective_area

    a0 = float(go_effective_area(leg_m, BORESIGHT_THETA_RAD, BORESIGHT_PHI_RAD))

    def excess(s: float) -> float:
        a = float(go_effective_area(leg_m, BORESIGHT_THETA_RAD + s * z_theta,
                                    BORESIGHT_PHI_RAD + s * z_phi))
        return (a / a0) ** 2 - thr

    top = math.radians(30.0)
    return math.inf if excess(top) >= 0 else brentq(excess, 0.0, top, xtol=1e-12)


def test_triple_bounce_tolerances_follow_the_closed_laws_on_the_same_draws():
    """σ* of the triple bounce against the laws evaluated on the very same standard normals.

    With common random numbers the law's σ* is exact for the sample: realization i passes for
    σ ≤ σ_i, and σ* is the m-th largest σ_i (no sampling error). If the solver's loss of every
    realization follows the law within a factor, σ* does within the same factor. The factors
    were measured beforehand on other draws (seed 11, 200 draws, l = 0.1 m, 77 GHz, orders 3):

    - orientation, exact GO A_eff² (polygon clipping, validation/laws/ruck.py): solver/GO loss
      within −0.33 %…+0.66 %; at the 1-dB crossing 1 − L ∝ σ², so σ within ±0.7/(2·0.206) =
      ±1.7 %;
    - leg, PO σ ∝ l⁴, L = (l/l₀)⁴: solver within ±0.24 %, i.e. l within 0.24/3.37 = 0.07 % of
      l₀, against a crossing at 1 − 10^(−1/40) = 5.6 % of l₀: σ within ±1.3 %;
    - common dihedral error, sinc⁴ law (3.58): the solver's effective δ is 1.011…1.039 δ for
      obtuse and 0.944…0.974 δ for acute corners (docs/validation.md §3: the law is even in δ,
      the solver not), so σ within 1/1.039 … 1/0.944.

    The bisection adds up to rtol = 1 % below.
    """
    from validation.laws.non_orth import inverse_main_lobe

    leg, n, conf, budget_db, rtol = 0.1, 200, 0.99, 1.0, 0.01
    thr = 10 ** (-budget_db / 10)
    cfg = ToleranceConfig(legs_m=(leg,), band_hz=(77e9, 77e9), band_points=1,
                          loss_budget_db=budget_db, confidence=conf, realizations=n, seed=3,
                          families=("dihedral_common", "leg", "orientation"), orders="3",
                          rtol=rtol).validate()
    rec = tolerance_table(cfg)[0]
    z = standard_draws(3, 0, n)  # the draws tolerance_table uses (seed 3, realizations 0..n-1)
    m = required_passes(n, conf)
    assert m == math.ceil(conf * n - 1e-9)
    # common dihedral error: passes for σ|z| ≤ δ_1dB, the main-lobe δ with sinc⁴ = thr
    delta_1db = float(inverse_main_lobe([thr], leg, 77e9)[0])
    law_dihedral = _mth_largest(delta_1db / np.abs(z[:, 3]), m)
    # leg l₀ + σ z: passes for σ(−z) ≤ l₀ (1 − thr^(1/4)); a longer leg always passes
    shrink = leg * (1.0 - thr ** 0.25)
    with np.errstate(divide="ignore"):
        law_leg = _mth_largest(np.where(z[:, 0] < 0, shrink / -z[:, 0], np.inf), m)
    law_orientation = _mth_largest(
        np.array([_go_threshold_rad(zt, zp, thr, leg) for zt, zp in z[:, 6:8]]), m)
    cases = (
        ("dihedral_common", math.radians(rec["sigma_dihedral_common_deg"]), law_dihedral,
         (1 - rtol) / 1.039, 1 / 0.944),
        ("leg", rec["sigma_leg_mm"] * 1e-3, law_leg, (1 - rtol) * (1 - 0.013), 1 + 0.013),
        ("orientation", math.radians(rec["sigma_orientation_deg"]), law_orientation,
         (1 - rtol) * (1 - 0.017), 1 + 0.017),
    )
    for family, ours, law, lo, hi in cases:
        print(f"{family}: σ* = {ours:.6g}, law on the same draws {law:.6g}, ratio {ours / law:.4f}")
        assert rec[f"{family}_exact"] and not rec[f"{family}_at_limit"], family
        assert lo <= ours / law <= hi, (family, ours, law)


@pytest.fixture(scope="module")
def small():
    """A cheap evaluator: l = 0.05 m, 77 GHz only, 200 common draws."""
    ev = BandEvaluator(0.05, [77e9])
    return ev, standard_draws(7, 0, 200)


def _count(ev, family, sigma, z, thr):
    return int((ev.losses(family, sigma, z).min(axis=1) >= thr).sum())


@pytest.mark.parametrize("family", ["orientation", "dihedral_common"])
def test_search_brackets_the_empirical_quantile_with_common_random_numbers(small, family):
    ev, z = small
    conf = 0.9
    m = required_passes(len(z), conf)
    sig = {}
    for budget in (0.5, 1.0):
        thr = 10 ** (-budget / 10)
        r = search_family(ev, family, z, thr, m, confidence=conf, rtol=0.01)
        sig[budget] = r.sigma
        assert r.exact and not r.at_limit and r.sigma > 0
        assert r.sigma_fail <= r.sigma * 1.01 + 1e-15
        # solved afresh, every realization: k(σ*) ≥ m and k(σ_fail) < m (σ_fail ≤ 1.01 σ*)
        assert _count(ev, family, r.sigma, z, thr) >= m
        assert _count(ev, family, r.sigma_fail, z, thr) < m
        assert r.passes >= m and r.confidence == r.passes / len(z)
        assert r.confidence_cp_lower < r.confidence
    assert sig[1.0] >= sig[0.5]  # a larger budget never gives a smaller tolerance


def test_statistics_helpers():
    import scipy.stats

    # m = ⌈c·n⌉ (closed form)
    assert required_passes(1000, 0.99) == 990
    assert required_passes(300, 0.9) == 270
    # all n within budget: the one-sided CP bound is (1 − level)^(1/n)
    assert clopper_pearson_lower(100, 100, 0.95) == pytest.approx(0.05 ** 0.01, rel=1e-9)
    # independent algorithm: the CP lower bound p_L solves P(X ≥ k | n, p_L) = 1 − level
    # (binomial tail, not the beta quantile); 1e-9 is the root finder's precision
    for k, n in ((990, 1000), (270, 300), (7, 20)):
        p_lo = clopper_pearson_lower(k, n, 0.95)
        assert scipy.stats.binom.sf(k - 1, n, p_lo) == pytest.approx(0.05, abs=1e-9)
    # conservative m: the smallest m whose bound reaches 0.99, i.e. (tail monotone in p) the
    # smallest m with P(X ≥ m | n, 0.99) ≤ 0.05, found here by a direct scan of the tail
    expected_m = next(m for m in range(990, 1001) if scipy.stats.binom.sf(m - 1, 1000, 0.99)
                      <= 0.05)
    assert required_passes(1000, 0.99, conservative=True) == expected_m
    with pytest.raises(InputError, match="--realizations"):
        required_passes(100, 0.99, conservative=True)  # even 100/100 proves only 0.9705


@pytest.fixture
def run(monkeypatch, capsys):
    """The real cli.main on an app holding only the tolerance command (tests/conftest.py)."""
    return isolated_cli(monkeypatch, capsys, tolerance_cmd, "tolerance")


CHEAP = ("--band", "77-77", "--band-points", "1", "--realizations", "60", "--confidence", "0.8",
         "--no-progress", "--seed", "4")


def test_cli_json_keys_and_table_files(run, tmp_path):
    code, out, err = run("--leg", "0.05", "--families", "orientation,leg", *CHEAP, "--json")
    assert code in (0, None), err
    recs = json.loads(out)
    assert isinstance(recs, list) and len(recs) == 1
    rec = recs[0]
    for key in ("leg_m", "sigma_dihedral_deg", "sigma_dihedral_common_deg", "sigma_leg_mm",
                "sigma_orientation_deg", "thesis_second_peak_deg", "second_peak_sinc4_deg",
                "realizations", "seed", "loss_budget_db", "confidence_target", "band_ghz",
                "freqs_ghz", "orientation_confidence", "orientation_confidence_se",
                "orientation_confidence_cp_lower", "orientation_at_limit", "leg_at_limit",
                "orientation_monotonicity_violations", "seconds"):
        assert key in rec, key
    assert rec["seed"] == 4 and rec["realizations"] == 60 and rec["leg_m"] == 0.05
    assert rec["sigma_dihedral_deg"] is None and rec["sigma_orientation_deg"] > 0
    assert rec["thesis_second_peak_deg"] is None  # no Table 3.1 row for 0.05 m
    assert rec["orientation_confidence"] >= 0.8
    for name in ("t.md", "t.csv"):
        code, out, err = run("--leg", "0.05", "--families", "orientation", *CHEAP,
                             "--out", tmp_path / name)
        assert code in (0, None), err
        text = (tmp_path / name).read_text()
        assert "sigma_orientation_deg" in text if name.endswith("csv") else "seed 4" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv", "t.md"]  # no temporaries


def _expected_peak_score(sigma_rad: float, leg_m: float, freq_hz: float, n: int,
                         bins: int = 50) -> float:
    """The second-peak score of criteria.second_peak on *expected* histogram counts.

    Common δ ~ N(0, σ²) through the sinc⁴ law: bin i of L (main lobe, monotone) holds
    2[Φ(δ(L_i)/σ) − Φ(δ(L_{i+1})/σ)]; bin 0 also holds everything past the first null (the
    side lobes stay below 0.0023). Normal cdf and the law's inverse only, no sampling.
    """
    import scipy.stats

    from validation.laws.non_orth import first_null_rad, inverse_main_lobe

    edges = np.linspace(0.0, 1.0, bins + 1)
    delta = np.concatenate([[first_null_rad(leg_m, freq_hz)],
                            inverse_main_lobe(edges[1:], leg_m, freq_hz)])
    p = 2 * (scipy.stats.norm.cdf(delta[:-1] / sigma_rad)
             - scipy.stats.norm.cdf(delta[1:] / sigma_rad))
    p[0] = 2 * scipy.stats.norm.sf(delta[1] / sigma_rad)
    c = n * p
    right_min = np.minimum.accumulate(c[::-1])[::-1]
    return max((c[i] - right_min[i + 1]) / math.sqrt(c[i] + right_min[i + 1])
               for i in range(bins - 1) if c[i] >= 10)


def test_thesis_table_3_1_column():
    from scipy.optimize import brentq

    from validation.montecarlo.tolerance import TABLE_3_1_SECOND_PEAK_DEG, second_peak_sinc4_rad

    assert TABLE_3_1_SECOND_PEAK_DEG == {0.1: 0.50, 0.2: 0.25, 0.3: 0.20}  # as printed
    # The Monte Carlo criterion (10 000 draws, threshold 4 Poisson SD) against the same criterion
    # on expected counts: a sample is flagged once its score passes 4; its score is the expected
    # one plus noise of about 1 SD for the bin itself and down to −2.3 SD for the minimum over
    # up to 49 bins to its right (expected minimum of 49 standard normals). So detection is
    # unlikely before the expected score reaches 4 − 4 = 0 and all but certain (3 SD) once it
    # reaches 4 + 3 = 7: the MC σ must lie between those two expected-count σ.
    for leg in (0.1, 0.3):
        def score_minus(target, leg=leg):
            return lambda s: _expected_peak_score(s, leg, 77e9, 10_000) - target

        lo_deg = math.degrees(brentq(score_minus(0.0), math.radians(0.5 * 0.1 / leg),
                                     math.radians(0.84 * 0.1 / leg)))
        hi_deg = math.degrees(brentq(score_minus(7.0), math.radians(0.7 * 0.1 / leg),
                                     math.radians(1.2 * 0.1 / leg)))
        mc_deg = math.degrees(second_peak_sinc4_rad(leg, 77e9))
        print(f"l = {leg} m: MC {mc_deg:.3f} deg, expected-count bracket [{lo_deg:.3f}, "
              f"{hi_deg:.3f}] deg")
        assert lo_deg <= mc_deg <= hi_deg


def test_cli_bad_input_one_line_exit_2(run, tmp_path):
    ok = ["--leg", "0.05", *CHEAP]
    cases = [
        (["--leg=-0.1"], "--leg"),
        (["--leg", "0"], "--leg"),
        (["--leg", "0.1,abc"], "--leg"),
        (["--leg", "0.1", "--band", "76"], "--band"),
        (["--leg", "0.1", "--band", "77-76"], "--band"),
        (["--leg", "0.1", "--band", "0.5-77"], "--band"),
        (["--leg", "0.1", "--band", "76-400"], "--band"),
        (["--leg", "0.1", "--loss-budget-db", "0"], "--loss-budget-db"),
        (["--leg", "0.1", "--loss-budget-db=-1"], "--loss-budget-db"),
        (["--leg", "0.1", "--confidence", "1"], "--confidence"),
        (["--leg", "0.1", "--confidence", "0"], "--confidence"),
        (["--leg", "0.1", "--realizations", "0"], "--realizations"),
        (["--leg", "0.1", "--conservative", "--realizations", "100"], "--realizations"),
        (["--leg", "0.1", "--families", "dihedral,bogus"], "--families"),
        (ok + ["--out", tmp_path / "missing" / "t.csv"], "--out"),
        (ok + ["--out", tmp_path / "t.txt"], "--out"),
        (ok + ["--out", tmp_path], "--out"),
    ]
    for args, needle in cases:
        code, out, err = run(*args)
        assert code == 2, (args, out, err)
        assert err.count("\n") == 1 and err.startswith("error:") and needle in err, (args, err)
        assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # nothing written, nothing half-written


# --- isolation of the slot scenes (issue 19, item 2) -------------------------------------------

def test_every_defect_at_its_largest_accepted_size_solves(monkeypatch):
    """Each defect of the tables at the largest size its search accepts (flatness zone, Rq at
    the slope rule, seam gap, dihedral/leg/orientation σ with draws out to ±3σ), few
    realizations and rays: every solve runs (no isolation error) and gives finite losses in
    [0, 4]: a defect never more than doubles the amplitude of the perfect reflector — a loss
    above 4 would mean a neighbour's reflector was added in."""
    from validation.montecarlo.defect_tolerance import DefectBandEvaluator, family_limit
    from validation.montecarlo.tolerance import family_limit as spread_limit

    leg = 0.05
    ev = DefectBandEvaluator(leg, [77e9], seed=3, corr_m=5e-3, rays_per_wavelength=4)
    z = np.column_stack([standard_draws(3, 0, 4), np.arange(4)])
    z[0, :9] = 3.0  # the extreme draws
    z[1, :9] = -3.0
    for family in ("flatness", "roughness", "seam"):
        loss = ev.losses(family, family_limit(family, leg, 5e-3), z)
        assert np.isfinite(loss).all() and (loss >= 0).all() and (loss <= 4).all(), family
    for family in ("dihedral", "leg", "orientation"):
        loss = ev.losses(family, spread_limit(family, leg), z)
        assert np.isfinite(loss).all() and (loss >= 0).all() and (loss <= 4).all(), family


def test_slot_scene_resolves_crossing_directions_alone():
    """Rough plates at the largest accepted Rq scatter rays sideways into neighbouring slots:
    those directions are solved again alone, so every realization's σ equals its standalone
    one-slot solve. Tolerance 1 %: the float32 rounding of the shifted coordinates and the ray
    grid moved by it (±0.3 % ray-grid noise of a solve at 10 rays/λ, about 3σ)."""
    from geometry.defects import Defects, defect_arrays, subdivisions_for
    from geometry.frame import BORESIGHT_PHI_RAD, BORESIGHT_THETA_RAD
    from geometry.targets import Trihedral
    from rcs_solver.campaign import SlotScene, solve_slots

    leg, lc = 0.05, 5e-3
    t = Trihedral((leg,) * 3)
    d0 = Defects(roughness_rq_m=0.1 * lc / math.sqrt(2), corr_m=lc, seed=2)
    n_sub = subdivisions_for(t, d0)
    verts = [defect_arrays(t, d0.replace(realization=i), n_sub) for i in range(6)]
    v = np.stack([a[0] for a in verts])
    faces = verts[0][1]
    centre = 0.5 * (v.min(axis=1) + v.max(axis=1))
    radius = float(np.linalg.norm(v - centre[:, None], axis=2).max()) * 1.01
    scene = SlotScene(faces, v.shape[1], 6, radius)
    scene.set_vertices(v)
    th, ph = np.full(6, BORESIGHT_THETA_RAD), np.full(6, BORESIGHT_PHI_RAD)
    sol = solve_slots(scene, [77e9], np.arange(6), th, ph)
    assert sol.stats["isolated_resolves"] >= 1  # the path is exercised: rays did cross
    single = SlotScene(faces, v.shape[1], 1, radius)
    for i in range(6):
        single.set_vertices(v[i:i + 1])
        alone = solve_slots(single, [77e9], [0], th[:1], ph[:1])
        assert alone.stats["isolated_resolves"] == 0
        assert sol.sigma_m2()[i, 0] == pytest.approx(alone.sigma_m2()[0, 0], rel=0.01), i


def test_crossing_directions_of_a_lattice():
    """Hand geometry: slots at (±D/2, 0, 0) (two slots, D = 6 R). Looking straight down
    (r̂ = ẑ) no line passes the other slot; looking along +x from slot 0 the line runs through
    slot 1's centre (distance 0 < 2 R); from slot 1 along +x it runs away (t ≥ −R)."""
    from rcs_solver.campaign import SlotScene, crossing_directions

    tri = np.array([[0, 1, 2]])
    scene = SlotScene(tri, 3, 2, 0.1)
    r_hat = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert list(crossing_directions(scene, np.array([0, 0, 1]), r_hat)) == [1]

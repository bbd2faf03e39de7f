"""What a campaign is: its parameters, the random draws of its realizations, one chunk's solve.

The lower half of :mod:`validation.montecarlo.campaign` (which re-exports every name here and
adds :func:`~validation.montecarlo.campaign.run_campaign`); the store and the worker task build on
this module, the campaign runner on them.

A Monte Carlo campaign: sample reflectors and their installation, solve every loss factor.

Parameters (:class:`CampaignConfig`, SI): nominal leg ``leg_m``, frequency, polarization, and
the spreads of the seed's chapter 3 — leg error σ_l (normal; one error common to the three legs
as in the seed's 3.55, or independent per leg), dihedral errors σ_δ (normal; independent per
angle, or one error common to all three as in the seed's "threefold angular error" of 3.58),
orientation errors σ_θ, σ_φ (normal, seed 3.20 and 3.46) and the vehicle position (uniform in
the azimuth incidence φ over the highway range of appendix A, [φ_min, φ_max] from
:func:`geometry.highway.configuration`, 38.717°..51.283° with the seed's road).

Random draws: realization ``i`` draws from its own stream
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))`` (the i-th child of
``SeedSequence(seed).spawn``; :func:`validation.compute.seeds.stream`): eight standard normals
and one uniform, always in the same order and always all of them, so a realization's draws
depend neither on the chunking, nor on where a run was interrupted, nor on which spreads are
switched on (a spread only scales its normals).

Solving: every loss factor of :mod:`validation.montecarlo.losses` is computed with the PO-SBR
solver, never with the seed's formulas. Orientation-only factors are the perfect reflector seen
from perturbed directions: one scene, all directions of a chunk in one call. Factors that change
the reflector use :class:`rcs_solver.campaign.SlotScene`: up to 64 realizations side by side in
one scene whose vertex buffer is rewritten in place for each group.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass, field

import numpy as np

from geometry.errors import InputError
from geometry.frame import BORESIGHT_PHI_RAD, BORESIGHT_THETA_RAD
from validation.compute.engine import FORMAT_VERSION  # bump: a stored sample's meaning changed
from validation.compute.seeds import stream
from validation.montecarlo import DEFAULT_CHUNK
from validation.montecarlo.losses import active_factors, needs_mesh

MAX_REALIZATIONS = 10_000_000
MAX_SIGMA_DIHEDRAL_RAD = math.radians(2.0)  # the mesh generator accepts |δ| <= 10° (5σ)
MAX_SIGMA_THETA_RAD = math.radians(10.0)
MAX_SIGMA_PHI_RAD = math.radians(10.0)
MAX_SIGMA_LEG_FRACTION = 0.03  # σ_l <= 3 % of the leg: realizations stay within the slot
DRAWS_PER_REALIZATION = 9


def check_count_and_seed(realizations, seed) -> None:
    """Refuse (:class:`InputError` naming the CLI option) a realization count outside
    [1, :data:`MAX_REALIZATIONS`] or a seed that is not a whole number ≥ 0."""
    n = realizations
    if isinstance(n, bool) or int(n) != n or not 1 <= int(n) <= MAX_REALIZATIONS:
        raise InputError("--realizations", f"must be a whole number in [1, "
                         f"{MAX_REALIZATIONS}]", n)
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise InputError("--seed", "must be a whole number >= 0", seed)


def _vehicle_range() -> tuple[float, float]:
    from geometry.highway import configuration

    hw = configuration()
    return hw.phi_min_rad, hw.phi_max_rad


@dataclass(frozen=True)
class CampaignConfig:
    """Everything that defines a campaign's result (the fingerprint covers all fields)."""

    realizations: int
    seed: int
    leg_m: float = 0.1
    freq_hz: float = 77e9
    sigma_leg_m: float = 0.0
    sigma_dihedral_rad: float = 0.0
    sigma_theta_rad: float = 0.0
    sigma_phi_rad: float = 0.0
    vehicle_spread: bool = False
    # plate defects (issue 13, geometry.defects): the same sizes on every realization, each
    # with its own seeded flatness / roughness shape; 0 = off (absent from the fingerprint)
    bow_m: tuple = (0.0, 0.0, 0.0)
    flatness_m: float = 0.0
    roughness_rq_m: float = 0.0
    corr_m: float = 0.0
    seam_gap_m: float = 0.0
    leg_mode: str = "common"  # "common" (seed 3.55) or "independent"
    dihedral_mode: str = "independent"  # "independent" or "common" (seed 3.58)
    polarization: str = "VV"
    rays_per_wavelength: float = 10.0
    max_bounces: int = 5
    orders: str = "1,2,3,4"  # bounce orders summed into S ("3": the triple bounce alone)
    # engine (issue 21): "auto" = the exact beam engine for flat-plate realizations, rays where
    # plate defects make them curved; the engine that runs is in the fingerprint when it is
    # beams (campaigns solved by rays keep the fingerprint they had before the option)
    method: str = "auto"
    # layers on the plates (issue 24): a coating spec (geometry.materials.parse_coating), the
    # plates it covers ("" = all) and the layers' temperature; "" = bare metal (absent from
    # the fingerprint). Every realization carries it; the ideal stays the bare perfect
    # reflector, so the loss factors include the layers' loss.
    coating: str = ""
    coating_plates: str = ""
    temperature_c: float = 20.0
    chunk_size: int = DEFAULT_CHUNK
    phi_vehicle_min_rad: float = field(default_factory=lambda: _vehicle_range()[0])
    phi_vehicle_max_rad: float = field(default_factory=lambda: _vehicle_range()[1])

    def validate(self) -> CampaignConfig:
        """Raise :class:`InputError` (named after the CLI option) for any bad parameter."""
        check_count_and_seed(self.realizations, self.seed)
        if not (math.isfinite(self.leg_m) and 0.005 <= self.leg_m <= 2.0):
            raise InputError("--leg", "must be within [0.005, 2] m", self.leg_m)
        if not (math.isfinite(self.freq_hz) and 1e9 <= self.freq_hz <= 1e12):
            raise InputError("--freq-ghz", "must be within [1, 1000] GHz", self.freq_hz / 1e9)
        limits = (
            ("--sigma-leg-mm", self.sigma_leg_m, MAX_SIGMA_LEG_FRACTION * self.leg_m, 1e3,
             "mm"),
            ("--sigma-dihedral-deg", self.sigma_dihedral_rad, MAX_SIGMA_DIHEDRAL_RAD,
             180 / math.pi, "deg"),
            ("--sigma-theta-deg", self.sigma_theta_rad, MAX_SIGMA_THETA_RAD, 180 / math.pi,
             "deg"),
            ("--sigma-phi-deg", self.sigma_phi_rad, MAX_SIGMA_PHI_RAD, 180 / math.pi, "deg"),
        )
        for opt, value, top, scale, unit in limits:
            if not math.isfinite(value) or value < 0:
                raise InputError(opt, "must be a finite spread >= 0", f"{value * scale:g} {unit}")
            if value > top:
                raise InputError(opt, f"must be <= {top * scale:g} {unit}",
                                 f"{value * scale:g} {unit}")
        if self.leg_mode not in ("common", "independent"):
            raise InputError("--leg-mode", "must be common or independent", self.leg_mode)
        if self.dihedral_mode not in ("common", "independent"):
            raise InputError("--dihedral-mode", "must be common or independent",
                             self.dihedral_mode)
        if self.polarization not in ("VV", "HH"):
            raise InputError("--polarization", "must be VV or HH", self.polarization)
        if not (0 < self.phi_vehicle_min_rad < self.phi_vehicle_max_rad < math.pi / 2):
            raise InputError("vehicle range", "needs 0 < φ_min < φ_max < 90°",
                             (self.phi_vehicle_min_rad, self.phi_vehicle_max_rad))
        if int(self.chunk_size) < 1:
            raise InputError("chunk_size", "must be >= 1", self.chunk_size)
        if self.plate_defects().active:
            from geometry.defects import check_defects
            from geometry.targets import Trihedral

            check_defects(Trihedral((self.leg_m,) * 3), self.plate_defects())
        if not self.active_sources():
            raise InputError("spreads", "at least one of --sigma-leg-mm, --sigma-dihedral-deg, "
                             "--sigma-theta-deg, --sigma-phi-deg, --vehicle-spread, --bow-mm, "
                             "--flatness-mm, --roughness-um, --seam-gap-mm must be "
                             "switched on", "all zero")
        from rcs_solver.api import validate_settings

        try:
            orders = [int(o) for o in str(self.orders).split(",")]
        except ValueError:
            raise InputError("--orders", "takes bounce orders among 1, 2, 3, 4",
                             self.orders) from None
        validate_settings(self.rays_per_wavelength, self.max_bounces, orders)
        if self.coating:
            from geometry.materials import parse_coating, resolve_layers

            resolve_layers(parse_coating(self.coating), [self.freq_hz], self.temperature_c)
        elif self.coating_plates:
            raise InputError("--coating-plates", "needs --coating (the layers to put on them)",
                             self.coating_plates)
        self.engine()
        return self

    def coating_for(self, vertices_m, faces, loose: bool = False):
        """The :class:`geometry.coating.Coating` of a realization mesh (the nominal trihedral's
        plates name its triangles), or None without a coating."""
        if not self.coating:
            return None
        from geometry.coating import coat_plates
        from geometry.materials import parse_coating
        from geometry.targets import Trihedral

        plates = [p.strip() for p in self.coating_plates.split(",") if p.strip()] or None
        return coat_plates(vertices_m, faces, parse_coating(self.coating),
                           Trihedral((self.leg_m,) * 3).plates(), plates, self.temperature_c,
                           self.coating, loose=loose)

    def engine(self) -> str:
        """The solver engine this campaign runs: "beams" or "rays" (``method`` resolved by
        :func:`rcs_solver.campaign.realization_method`; plate defects make curved plates)."""
        from geometry.fast_mesh import TRIHEDRAL_TRIANGLES
        from rcs_solver.campaign import realization_method

        return realization_method(TRIHEDRAL_TRIANGLES, self.method,
                                  free_form=self.plate_defects().active)

    def active_sources(self) -> tuple[str, ...]:
        on = []
        if self.sigma_theta_rad > 0:
            on.append("theta")
        if self.sigma_phi_rad > 0:
            on.append("phi")
        if self.vehicle_spread:
            on.append("vehicle")
        if self.sigma_leg_m > 0:
            on.append("legs")
        if self.sigma_dihedral_rad > 0:
            on.append("dihedral")
        if self.plate_defects().active:
            on.append("plates")
        return tuple(on)

    def plate_defects(self, realization: int = 0):
        """The plate defects of realization ``realization`` (:class:`geometry.defects.Defects`;
        its shapes from the campaign seed and the realization index)."""
        from geometry.defects import Defects

        return Defects(bow_m=tuple(self.bow_m), flatness_m=self.flatness_m,
                       roughness_rq_m=self.roughness_rq_m, corr_m=self.corr_m,
                       seam_gap_m=self.seam_gap_m, seed=self.seed, realization=realization)

    def factors(self) -> dict[str, frozenset[str]]:
        return active_factors(self.active_sources())

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["vehicle_spread"] = int(bool(d["vehicle_spread"]))
        d["bow_m"] = [float(v) for v in d["bow_m"]]
        if not self.plate_defects().active:  # campaigns without defects keep their fingerprint
            for key in ("bow_m", "flatness_m", "roughness_rq_m", "corr_m", "seam_gap_m"):
                d.pop(key)
        d.pop("method")
        if not self.coating:  # bare campaigns keep the fingerprint they had
            for key in ("coating", "coating_plates", "temperature_c"):
                d.pop(key)
        if self.engine() == "beams":  # rays campaigns keep the fingerprint they had
            d["engine"] = "beams"
        return d

    def fingerprint(self) -> str:
        """SHA-256 over every field (floats by exact repr) and the format version."""
        payload = {"format_version": FORMAT_VERSION, **self.as_dict()}
        text = json.dumps(payload, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def n_chunks(self) -> int:
        return -(-int(self.realizations) // int(self.chunk_size))

    def chunk_range(self, chunk: int) -> tuple[int, int]:
        start = chunk * int(self.chunk_size)
        return start, min(int(self.realizations), start + int(self.chunk_size))


def realization_stream(seed: int, index: int) -> np.random.Generator:
    """The generator of realization ``index``: child ``index`` of ``SeedSequence(seed)``."""
    return stream(seed, index)


def standard_draws(seed: int, start: int, stop: int) -> np.ndarray:
    """(stop - start, 9) raw draws: z_leg(3), z_dihedral(3), z_theta, z_phi, u_vehicle."""
    out = np.empty((stop - start, DRAWS_PER_REALIZATION))
    for row, i in enumerate(range(start, stop)):
        rng = realization_stream(seed, i)
        out[row, :8] = rng.standard_normal(8)
        out[row, 8] = rng.random()
    return out


@dataclass
class Draws:
    """The sampled parameters of realizations ``start .. stop-1`` (SI)."""

    legs_m: np.ndarray  # (n, 3)
    dihedral_errors_rad: np.ndarray  # (n, 3)
    d_theta_rad: np.ndarray  # (n,)
    d_phi_rad: np.ndarray  # (n,)
    phi_vehicle_rad: np.ndarray  # (n,)
    index: np.ndarray | None = None  # (n,) realization indices (plate-defect shapes)

    def __len__(self) -> int:
        return len(self.d_theta_rad)


def sample(config: CampaignConfig, start: int, stop: int) -> Draws:
    """Scale the raw draws of realizations ``start .. stop-1`` by the configured spreads."""
    z = standard_draws(config.seed, start, stop)
    n = len(z)
    zl = np.repeat(z[:, :1], 3, axis=1) if config.leg_mode == "common" else z[:, 0:3]
    zd = np.repeat(z[:, 3:4], 3, axis=1) if config.dihedral_mode == "common" else z[:, 3:6]
    legs = config.leg_m + config.sigma_leg_m * zl
    dih = config.sigma_dihedral_rad * zd
    if config.vehicle_spread:
        lo, hi = config.phi_vehicle_min_rad, config.phi_vehicle_max_rad
        phi_veh = lo + (hi - lo) * z[:, 8]
    else:
        phi_veh = np.full(n, BORESIGHT_PHI_RAD)
    return Draws(legs, dih, config.sigma_theta_rad * z[:, 6], config.sigma_phi_rad * z[:, 7],
                 phi_veh, np.arange(start, stop))


def directions(perturbation: frozenset[str], draws: Draws) -> tuple[np.ndarray, np.ndarray]:
    """Incidence (θ, φ) in the reflector frame for a factor's perturbation set."""
    n = len(draws)
    theta = np.full(n, BORESIGHT_THETA_RAD)
    phi = np.full(n, BORESIGHT_PHI_RAD)
    if "theta" in perturbation:
        theta = theta + draws.d_theta_rad
    if "vehicle" in perturbation:
        phi = draws.phi_vehicle_rad.copy()
    if "phi" in perturbation:
        phi = phi + draws.d_phi_rad
    return theta, phi


class CampaignSolver:
    """The scenes of one campaign (built once) and the solve of one chunk."""

    def __init__(self, config: CampaignConfig, variant: str | None = None):
        from geometry.fast_mesh import trihedral_mesh
        from rcs_solver.campaign import SlotScene, default_slot_count, solve_realizations
        from rcs_solver.variant import select_variant

        self.config = config
        self.variant = select_variant(variant)
        self.method = config.engine()
        self._solve = solve_realizations
        self._mesh = trihedral_mesh
        perfect = trihedral_mesh((config.leg_m,) * 3)
        self.faces = np.asarray(perfect.faces)
        v = np.asarray(perfect.vertices)
        self.perfect_vertices_m = v
        r_nom = float(np.linalg.norm(v - 0.5 * (v.min(0) + v.max(0)), axis=1).max())
        self.single = SlotScene(self.faces, len(v), 1, r_nom * 1.0001)
        self.single.set_vertices(v[None])
        self.channel = (0, 0) if config.polarization == "VV" else (1, 1)
        self.settings = {"rays_per_wavelength": config.rays_per_wavelength,
                         "max_bounces": config.max_bounces,
                         "orders": [int(o) for o in str(config.orders).split(",")],
                         "method": self.method}
        ideal = solve_realizations(self.single, v, config.freq_hz, [BORESIGHT_THETA_RAD],
                                   [BORESIGHT_PHI_RAD], **self.settings)  # bare: the ideal
        # every realization carries the coating (issue 24); the defect meshes get theirs below
        self.coating = config.coating_for(v, self.faces)
        self.ideal_solution = ideal
        self.sigma_ideal_m2 = float(ideal.sigma_m2(*self.channel)[0, 0])
        self.slots = None
        if any(needs_mesh(p) for p in config.factors().values()):
            bound = r_nom * (1.1 + 8.0 * config.sigma_leg_m / config.leg_m)
            n_slots = default_slot_count(bound, config.freq_hz, config.rays_per_wavelength) \
                if self.method == "rays" else 1
            self.slots = SlotScene(self.faces, len(v), n_slots, bound)
            self.slots_bound = bound * 1.05
        self.solve_seconds = 0.0
        self.rays = 0

    @property
    def n_slots(self) -> int:
        return self.slots.n_slots if self.slots is not None else 1

    def _sigma(self, sol) -> np.ndarray:
        return sol.sigma_m2(*self.channel)[:, 0]

    def _plate_scene(self):
        """The slot scene of the plate-defect meshes (their own fixed grid topology)."""
        if getattr(self, "plate_slots", None) is None:
            from geometry.defects import defect_arrays
            from geometry.targets import Trihedral
            from rcs_solver.campaign import SlotScene

            cfg = self.config
            v, f, _ = defect_arrays(Trihedral((cfg.leg_m,) * 3), cfg.plate_defects(0))
            self.plate_faces = f
            self.plate_slots = SlotScene(f, len(v), self.slots.n_slots, self.slots_bound)
        return self.plate_slots

    def meshes(self, perturbation: frozenset[str], draws: Draws) -> np.ndarray:
        """(n, V, 3) vertices of the realizations' reflectors for a perturbation set (V = 4,
        or the defect grid's vertex count when plate defects are on)."""
        n = len(draws)
        nominal = (self.config.leg_m,) * 3
        if "plates" in perturbation:
            from geometry.defects import defect_arrays
            from geometry.targets import Trihedral

            rows = []
            for i in range(n):
                legs = tuple(draws.legs_m[i]) if "legs" in perturbation else nominal
                dih = tuple(draws.dihedral_errors_rad[i]) if "dihedral" in perturbation \
                    else (0.0, 0.0, 0.0)
                idx = int(draws.index[i]) if draws.index is not None else i
                rows.append(defect_arrays(Trihedral(legs, dih),
                                          self.config.plate_defects(idx))[0])
            return np.stack(rows)
        out = np.empty((n, 4, 3))
        for i in range(n):
            legs = tuple(draws.legs_m[i]) if "legs" in perturbation else nominal
            dih = tuple(draws.dihedral_errors_rad[i]) if "dihedral" in perturbation \
                else (0.0, 0.0, 0.0)
            if min(legs) <= 0:
                raise InputError("--sigma-leg-mm", "drew a non-positive leg; lower the spread",
                                 f"{min(legs):g} m")
            m = self._mesh(legs, dih)
            if m.faces.shape != self.faces.shape or (np.asarray(m.faces) != self.faces).any():
                raise RuntimeError("the trihedral mesh changed topology; cannot update in place")
            out[i] = m.vertices
        return out

    def solve_chunk(self, draws: Draws) -> dict[str, np.ndarray]:
        """Loss factors of one chunk of realizations, each solved (shared where identical)."""
        t0 = time.perf_counter()
        cfg = self.config
        groups: dict[frozenset[str], list[str]] = {}
        for name, pert in cfg.factors().items():
            groups.setdefault(pert, []).append(name)
        n = len(draws)
        out: dict[str, np.ndarray] = {}
        orient = [p for p in groups if not needs_mesh(p)]
        if orient:
            th = np.concatenate([directions(p, draws)[0] for p in orient])
            ph = np.concatenate([directions(p, draws)[1] for p in orient])
            sol = self._solve(self.single, self.perfect_vertices_m, cfg.freq_hz, th, ph,
                              **self.settings, coating=self.coating)
            self.rays += sol.stats["rays"]
            sig = self._sigma(sol) / self.sigma_ideal_m2
            for k, p in enumerate(orient):
                for name in groups[p]:
                    out[name] = sig[k * n:(k + 1) * n].copy()
        for p in (p for p in groups if needs_mesh(p)):
            verts = self.meshes(p, draws)
            th, ph = directions(p, draws)
            scene = self._plate_scene() if "plates" in p else self.slots
            coat = self.coating if "plates" not in p or self.coating is None else \
                cfg.coating_for(verts[0], scene.faces, loose=True)
            sol = self._solve(scene, verts, cfg.freq_hz, th, ph, **self.settings, coating=coat)
            self.rays += sol.stats["rays"]
            res = self._sigma(sol) / self.sigma_ideal_m2
            for name in groups[p]:
                out[name] = res.copy()
        self.solve_seconds += time.perf_counter() - t0
        return out


def solver_info(solver) -> dict:
    """Provenance of a :class:`CampaignSolver` (plain types)."""
    import drjit as dr
    import mitsuba as mi

    from rcs_solver.api import git_commit, package_version

    return {"sigma_ideal_m2": float(solver.sigma_ideal_m2), "package_version": package_version(),
            "git_commit": git_commit(), "mitsuba_variant": str(solver.variant),
            "mitsuba_version": mi.__version__, "drjit_version": dr.__version__,
            "n_slots": int(solver.n_slots), "method": str(solver.method)}

"""The defects of real reflector plates: bow, flatness zone, surface roughness, seam gaps.

A :class:`Defects` record (SI inside) is applied to a zero-thickness :class:`Trihedral`
(triangular or square) by :func:`defect_mesh`, which meshes each plate on a regular grid and
moves every grid vertex along the plate's lit normal n (the reflector's inside) by w(p):

- **bow** ``bow_m = (H_xy, H_yz, H_zx)`` (plate order of CONVENTIONS.md): triangular plate
  w = H · 27 b₀ b₁ b₂ (b the barycentric coordinates of the plate: H is the sagitta at the
  centroid, w = 0 on the three edges, so edges stay straight and joined); square plate
  w = H sin(πu) sin(πv) with (u, v) ∈ [0, 1]² along its two edges. H > 0 bows towards the inside.
- **flatness zone** ``flatness_m = T``: per plate a random smooth deformation of six low-order
  modes, w = b₁ b₂ Σ c_k m_k(b₁, b₂) (m_k ∈ {1, b₁, b₂, b₁², b₁b₂, b₂²}; square:
  u v Σ c_k m_k(u, v)),
  which vanishes on the two fold lines (plates stay joined) and is scaled so that its peak to
  valley about its least-squares best-fit plane is exactly T (the flatness tolerance zone of
  ISO 1101, evaluated on a 97 × 97 barycentric grid). c_k ~ N(0, 1) from the seeded stream.
  With ``zone_shape`` set to one of :data:`ZONE_SHAPES` the zone is filled by that named smooth
  shape (times ``zone_sign`` = ±1) instead of the random one, scaled the same way; every named
  shape lies in the span of the six modes (so it also vanishes on the fold lines and builds
  everywhere the random shapes build: meshes, :func:`defect_arrays`, STEP). The **flatness
  family** of :data:`FLATNESS_FAMILY` (named shapes of both signs, the pillow bow of both signs
  as ``bow_m`` = ±T, and the random shapes) is what the smooth-shape flatness limit of
  :mod:`validation.montecarlo.defect_tolerance` covers.
- **roughness** ``roughness_rq_m = Rq``, ``corr_m = LC``: a Gaussian random surface of rms Rq
  and Gaussian autocorrelation Rq² exp(−r²/LC²): white noise on a grid of pitch LC/8 (a margin
  of 3 LC around the plate) filtered with a Gaussian kernel of standard deviation LC/2,
  normalized by the kernel's exact discrete norm, interpolated bilinearly at the vertices.
  **Mesh rule**: edge length along the legs ≤ LC/4 (so a correlation length spans four
  facets and the facet normals follow the slopes), and never coarser than the smooth-defect
  default of l/32.
- **seam gap** ``seam_gap_m = G``: each plate stops G short of the fold lines (the lines where
  it would meet its neighbours), measured in its own plane perpendicular to the line: the plate
  is the polygon offset inward by G from its two fold-line edges (outer edges unchanged), no
  metal in the gap. The plates stay in the perfect reflector's planes.

Every plate has its own vertices (neighbours are not welded), so the mesh topology depends only
on the grid (``subdivisions``), never on the defect sizes: a Monte Carlo campaign rewrites the
vertices of one scene in place (:class:`rcs_solver.campaign.SlotScene`). Random shapes come from
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(realization, plate, kind)))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from geometry.errors import InputError
from geometry.targets import Plate, Trihedral

#: Grid subdivisions along each leg for smooth defects (bow, flatness, seams): piecewise-linear
#: sagitta error of a bow ≈ H (π/32)²/8 ≈ 1e-3 H.
DEFAULT_SUBDIVISIONS = 32
#: Largest grid subdivisions along a leg (3 plates × 2 × 400² = 960 000 triangles).
MAX_SUBDIVISIONS = 400
#: Roughness mesh rule: facet edge ≤ LC / FACETS_PER_CORRELATION.
FACETS_PER_CORRELATION = 4
#: The surface slope anywhere must stay below tan(30°): two plates meeting at a fold line each
#: bowing inward by 30° still leave 30° between them (no self-intersection of the corner).
MAX_SLOPE = math.tan(math.radians(30.0))
#: rms slope √2 Rq/LC of a rough plate at most 0.1 (its peaks, ~4.5 × rms, stay below 30°).
MAX_RMS_SLOPE = 0.1
#: Flatness modes per plate and the evaluation grid that fixes the zone.
N_FLATNESS_MODES = 6
ZONE_GRID = 96
KIND_FLATNESS, KIND_ROUGHNESS = 1, 2

#: Named smooth shapes of a flatness zone: coefficients on the six modes
#: u v · {1, u, v, u², u v, v²} ((u, v) along the plate's two fold-line edges from the apex:
#: the plate's first and last edges; w = 0 on both fold lines, so plates stay joined).
#: Each is scaled to fill the zone T (peak to valley about its best-fit plane), then signed.
ZONE_SHAPES = {
    # cylindrical bend about fold line a (v = 0): w ∝ v² across it (held at fold line b by u)
    "bend_a": (0.0, 0.0, 1.0, 0.0, 0.0, 0.0),           # u v²
    # cylindrical bend about fold line b (u = 0): w ∝ u² across it (held at fold line a by v)
    "bend_b": (0.0, 1.0, 0.0, 0.0, 0.0, 0.0),           # u² v
    # cylindrical bend about the outer edge (axis along it): w ∝ (u + v)², held on the folds
    "bend_outer": (0.0, 0.0, 0.0, 1.0, 2.0, 1.0),       # u v (u + v)²
    # saddle: up towards tip a, down towards tip b
    "saddle": (0.0, 1.0, -1.0, 0.0, 0.0, 0.0),          # u v (u − v)
    # twist (hyperbolic paraboloid about the two fold lines)
    "twist": (1.0, 0.0, 0.0, 0.0, 0.0, 0.0),            # u v
    # lifted outer edge: rises linearly towards the outer edge
    "lifted_edge": (0.0, 1.0, 1.0, 0.0, 0.0, 0.0),      # u v (u + v)
    # lifted corner: concentrated at tip a's end of the outer edge (square: the far corner)
    "lifted_corner": (0.0, 0.0, 0.0, 1.0, 0.0, 0.0),    # u³ v
}
#: The deterministic members of the flatness family: (name, sign). "bow" is the pillow bow of
#: ``bow_m`` (its zone is |H|: the bow is symmetric, so its best-fit plane is parallel to the
#: plate); the others are :data:`ZONE_SHAPES` with ``zone_sign``. Sign +1 towards the inside.
FLATNESS_FAMILY = tuple((name, sign) for name in ("bow", *ZONE_SHAPES) for sign in (1, -1))


def family_member(name: str, sign: int, zone_m: float) -> Defects:
    """The :class:`Defects` of family member (``name``, ``sign``) filling a zone ``zone_m``
    on every plate (see :data:`FLATNESS_FAMILY`)."""
    if name == "bow":
        return Defects(bow_m=(sign * zone_m,) * 3)
    return Defects(flatness_m=zone_m, zone_shape=name, zone_sign=sign)


def member_name(name: str, sign: int) -> str:
    """``bow+`` (inward), ``bow-`` (outward), ``twist+``, ..."""
    return f"{name}{'+' if sign > 0 else '-'}"


@dataclass(frozen=True)
class Defects:
    """Plate defects of one reflector (SI): bow sagittas per plate, flatness zone, roughness,
    seam gap, and the seed of the random shapes."""

    bow_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    flatness_m: float = 0.0
    roughness_rq_m: float = 0.0
    corr_m: float = 0.0
    seam_gap_m: float = 0.0
    seed: int = 0
    realization: int = 0
    zone_shape: str = "random"
    zone_sign: int = 1
    kind: str = field(default="defects", init=False)

    def __post_init__(self) -> None:
        bow = tuple(float(v) for v in np.asarray(self.bow_m, dtype=float).ravel())
        if len(bow) == 1:
            bow = bow * 3
        if len(bow) != 3:
            raise InputError("--bow-mm", "takes one sagitta H or three H1,H2,H3 in mm", bow)
        for v in bow:
            if not math.isfinite(v):
                raise InputError("--bow-mm", "must be finite sagittas in mm", v * 1e3)
        object.__setattr__(self, "bow_m", bow)
        for opt, value, scale in (("--flatness-mm", self.flatness_m, 1e3),
                                  ("--roughness-um", self.roughness_rq_m, 1e6),
                                  ("--corr-mm", self.corr_m, 1e3),
                                  ("--seam-gap-mm", self.seam_gap_m, 1e3)):
            v = float(value)
            if not math.isfinite(v) or v < 0:
                raise InputError(opt, "must be a finite size >= 0", v * scale)
        if self.roughness_rq_m > 0 and self.corr_m <= 0:
            raise InputError("--corr-mm", "a correlation length LC > 0 mm is needed with "
                             "--roughness-um", self.corr_m * 1e3)
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise InputError("--seed", "must be a whole number >= 0", self.seed)
        if self.zone_shape != "random" and self.zone_shape not in ZONE_SHAPES:
            raise InputError("zone_shape", f"one of random, {', '.join(ZONE_SHAPES)}",
                             self.zone_shape)
        if self.zone_sign not in (1, -1):
            raise InputError("zone_sign", "must be +1 (inward) or -1 (outward)", self.zone_sign)

    @property
    def active(self) -> bool:
        return bool(any(self.bow_m) or self.flatness_m > 0 or self.roughness_rq_m > 0
                    or self.seam_gap_m > 0)

    def replace(self, **changes) -> Defects:
        import dataclasses

        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """Report units: mm and µm."""
        return {"bow_mm": [v * 1e3 for v in self.bow_m], "flatness_mm": self.flatness_m * 1e3,
                "roughness_rq_um": self.roughness_rq_m * 1e6, "corr_mm": self.corr_m * 1e3,
                "seam_gap_mm": self.seam_gap_m * 1e3, "seed": int(self.seed),
                **({} if self.zone_shape == "random" else
                   {"zone_shape": member_name(self.zone_shape, self.zone_sign)})}


# --- plate geometry ------------------------------------------------------------------------------

def _line_intersection(p1, d1, p2, d2) -> np.ndarray:
    """Intersection of the coplanar lines p1 + s d1 and p2 + t d2 (least squares)."""
    a = np.stack([d1, -d2], axis=1)
    st = np.linalg.lstsq(a, p2 - p1, rcond=None)[0]
    return p1 + st[0] * d1


def seam_plate(plate: Plate, gap_m: float) -> Plate:
    """The plate stopped ``gap_m`` short of its two fold-line edges (those through the apex,
    vertex 0): each offset inward by ``gap_m`` in the plate's plane; outer edges unchanged."""
    if gap_m == 0:
        return plate
    v = plate.vertices_m
    n = plate.normal
    apex = v[0]
    ua = (v[1] - apex) / np.linalg.norm(v[1] - apex)
    ub = (v[-1] - apex) / np.linalg.norm(v[-1] - apex)
    ma = np.cross(n, ua)
    ma = ma if ma @ ub > 0 else -ma  # inward normal of fold line a, in the plane
    mb = np.cross(n, ub)
    mb = mb if mb @ ua > 0 else -mb
    pa = apex + gap_m * ma  # a point of the offset line a
    pb = apex + gap_m * mb
    new_apex = _line_intersection(pa, ua, pb, ub)
    # vertex next to the tip of a: offset line a ∩ the outer edge leaving that tip
    tip_a = _line_intersection(pa, ua, v[1], v[2] - v[1])
    tip_b = _line_intersection(pb, ub, v[-1], v[-2] - v[-1])
    verts = np.array([new_apex, tip_a, tip_b]) if len(v) == 3 else \
        np.array([new_apex, tip_a, v[2], tip_b])
    return Plate(verts, plate.normal, plate.name)


def _plate_area(verts: np.ndarray) -> float:
    s = np.zeros(3)
    for k in range(1, len(verts) - 1):
        s += np.cross(verts[k] - verts[0], verts[k + 1] - verts[0])
    return 0.5 * float(np.linalg.norm(s))


def defect_plates(target: Trihedral, defects: Defects) -> list[Plate]:
    """The plates of ``target`` with the seam gaps cut out (planar polygons, lit normals)."""
    plates = target.plates()
    if defects.seam_gap_m <= 0:
        return plates
    g = defects.seam_gap_m
    out = []
    for p in plates:
        sp = seam_plate(p, g)
        if not _seam_ok(p, sp):
            lmin = min(target.legs_m)
            raise InputError("--seam-gap-mm", f"must leave metal on every plate: [0, "
                             f"{_max_seam_gap(target) * 1e3:.3g}) mm for legs of "
                             f"{lmin * 1e3:g} mm", g * 1e3)
        out.append(sp)
    return out


def _seam_ok(plate: Plate, cut: Plate) -> bool:
    """The cut plate keeps metal: its fold-line edges still run from the new apex towards the
    tips (not past them) and it keeps at least 0.1 % of the area."""
    v, c = plate.vertices_m, cut.vertices_m
    ua, ub = v[1] - v[0], v[-1] - v[0]
    return bool((c[1] - c[0]) @ ua > 0 and (c[-1] - c[0]) @ ub > 0
                and _plate_area(c) > 1e-3 * _plate_area(v))


def _max_seam_gap(target: Trihedral) -> float:
    """Gap at which the smallest plate vanishes (bisection on the offset polygon's area)."""
    lo, hi = 0.0, max(target.legs_m)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        ok = True
        for p in target.plates():
            if not _seam_ok(p, seam_plate(p, mid)):
                ok = False
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


# --- grids ---------------------------------------------------------------------------------------

def grid_params(n: int, square: bool) -> tuple[np.ndarray, np.ndarray]:
    """Grid parameters (u, v) of an n-subdivided plate and its faces.

    Triangular plate: u = i/n, v = j/n with i + j ≤ n, the point apex + u (P₁ − P₀) + v (P₂ − P₀)
    (barycentrics b₀ = 1 − u − v, b₁ = u, b₂ = v). Square plate: i, j ∈ 0..n, bilinear in the
    four corners (apex, tip a, far corner, tip b). Faces wound like the plate polygon.
    """
    if square:
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        uv = np.stack([i.ravel(), j.ravel()], axis=1) / n
        idx = lambda a, b: a * (n + 1) + b  # noqa: E731
        ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        ii, jj = ii.ravel(), jj.ravel()
        f1 = np.stack([idx(ii, jj), idx(ii + 1, jj), idx(ii + 1, jj + 1)], axis=1)
        f2 = np.stack([idx(ii, jj), idx(ii + 1, jj + 1), idx(ii, jj + 1)], axis=1)
        return uv, np.concatenate([f1, f2])
    pts = [(i, j) for i in range(n + 1) for j in range(n + 1 - i)]
    index = {p: k for k, p in enumerate(pts)}
    faces = []
    for i in range(n):
        for j in range(n - i):
            faces.append((index[(i, j)], index[(i + 1, j)], index[(i, j + 1)]))
            if i + j < n - 1:
                faces.append((index[(i + 1, j)], index[(i + 1, j + 1)], index[(i, j + 1)]))
    return np.array(pts, dtype=float) / n, np.array(faces, dtype=np.int64)


def param_to_point(plate: Plate, uv: np.ndarray) -> np.ndarray:
    """Points (m) of grid parameters ``uv`` on a (flat) plate, see :func:`grid_params`."""
    v = plate.vertices_m
    u, w = uv[:, :1], uv[:, 1:2]
    if len(v) == 3:
        return v[0] + u * (v[1] - v[0]) + w * (v[2] - v[0])
    return ((1 - u) * (1 - w) * v[0] + u * (1 - w) * v[1] + u * w * v[2]
            + (1 - u) * w * v[3])


def point_to_param(plate: Plate, points_m: np.ndarray) -> np.ndarray:
    """Inverse of :func:`param_to_point` for points in the plate's plane (parallelograms and
    triangles are affine in (u, v))."""
    v = plate.vertices_m
    a, b = v[1] - v[0], v[-1] - v[0]
    m = np.stack([a, b], axis=1)  # 3 x 2
    return np.linalg.lstsq(m, (np.asarray(points_m) - v[0]).T, rcond=None)[0].T


# --- displacements w (m, along the lit normal) ---------------------------------------------------

def _stream(seed: int, realization: int, plate: int, kind: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(
        int(seed), spawn_key=(int(realization), int(plate), int(kind))))


def bow_w(uv: np.ndarray, sagitta_m: float, square: bool) -> np.ndarray:
    """Bow displacement: 27 H b₀ b₁ b₂ (triangle) or H sin(πu) sin(πv) (square)."""
    u, v = uv[:, 0], uv[:, 1]
    if square:
        return sagitta_m * np.sin(np.pi * u) * np.sin(np.pi * v)
    return sagitta_m * 27.0 * (1.0 - u - v) * u * v


def _flatness_modes(uv: np.ndarray) -> np.ndarray:
    u, v = uv[:, 0], uv[:, 1]
    base = u * v
    return np.stack([base, base * u, base * v, base * u * u, base * u * v, base * v * v], axis=1)


def _zone_uv(square: bool) -> np.ndarray:
    return grid_params(ZONE_GRID, square)[0]


def zone_pv(points_m: np.ndarray, w_m: np.ndarray, normal: np.ndarray) -> float:
    """Peak to valley (m) of the surface points + w n about their least-squares plane."""
    p = points_m + w_m[:, None] * normal
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    d = (p - c) @ vt[2]
    return float(d.max() - d.min())


def flatness_coefficients(plate: Plate, plate_index: int, defects: Defects,
                          square: bool) -> np.ndarray:
    """Mode coefficients (m) scaled so the plate's zone (PV about the best-fit plane) is T."""
    if defects.flatness_m <= 0:
        return np.zeros(N_FLATNESS_MODES)
    if defects.zone_shape == "random":
        c = _stream(defects.seed, defects.realization, plate_index,
                    KIND_FLATNESS).standard_normal(N_FLATNESS_MODES)
    else:
        c = defects.zone_sign * np.asarray(ZONE_SHAPES[defects.zone_shape], dtype=float)
    uv = _zone_uv(square)
    pts = param_to_point(plate, uv)
    w = _flatness_modes(uv) @ c
    # the zone of a deformation of 1e-6 of the plate (linear regime) fixes the scale
    size = float(np.linalg.norm(plate.vertices_m[1] - plate.vertices_m[0]))
    unit = 1e-6 * size / max(float(np.abs(w).max()), 1e-300)
    pv = zone_pv(pts, unit * w, plate.normal)
    return c * unit * defects.flatness_m / pv


def roughness_field(plate: Plate, plate_index: int, defects: Defects):
    """A callable points (m, in the plate plane) -> w (m): the plate's Gaussian random surface."""
    from scipy.interpolate import RegularGridInterpolator
    from scipy.ndimage import gaussian_filter

    lc, rq = defects.corr_m, defects.roughness_rq_m
    v = plate.vertices_m
    e1 = (v[1] - v[0]) / np.linalg.norm(v[1] - v[0])
    e2 = np.cross(plate.normal, e1)
    local = (v - v[0]) @ np.stack([e1, e2], axis=1)
    pitch = lc / 8.0
    margin = 3.0 * lc
    lo = local.min(axis=0) - margin
    hi = local.max(axis=0) + margin
    shape = tuple(int(math.ceil(s)) + 1 for s in (hi - lo) / pitch)
    if shape[0] * shape[1] > 6e7:
        raise InputError("--corr-mm", "must be large enough for the roughness grid (at most "
                         "6e7 points per plate)", lc * 1e3)
    rng = _stream(defects.seed, defects.realization, plate_index, KIND_ROUGHNESS)
    white = rng.standard_normal(shape)
    s_px = (lc / 2.0) / pitch
    field_ = gaussian_filter(white, s_px, mode="constant", truncate=4.0)
    delta = np.zeros((int(8 * s_px) + 1,) * 2)
    delta[len(delta) // 2, len(delta) // 2] = 1.0
    norm = math.sqrt(float((gaussian_filter(delta, s_px, mode="constant",
                                            truncate=4.0) ** 2).sum()))
    field_ *= rq / norm
    axes = [lo[k] + pitch * np.arange(shape[k]) for k in range(2)]
    interp = RegularGridInterpolator(axes, field_, method="linear", bounds_error=False,
                                     fill_value=0.0)

    def w(points_m: np.ndarray) -> np.ndarray:
        q = (np.asarray(points_m) - v[0]) @ np.stack([e1, e2], axis=1)
        return interp(q)

    return w


@dataclass
class PlateDeformation:
    """The displacement w(p) of one plate: bow + flatness modes (analytic) + roughness (grid)."""

    plate: Plate
    square: bool
    bow_m: float
    flatness_c: np.ndarray
    rough: object | None

    def w(self, points_m: np.ndarray) -> np.ndarray:
        """w (m, along the lit normal) at points of the plate's flat plane."""
        uv = point_to_param(self.plate, points_m)
        out = bow_w(uv, self.bow_m, self.square) + _flatness_modes(uv) @ self.flatness_c
        if self.rough is not None:
            out = out + self.rough(points_m)
        return out

    def smooth_w(self, uv: np.ndarray) -> np.ndarray:
        return bow_w(uv, self.bow_m, self.square) + _flatness_modes(uv) @ self.flatness_c


def deformations(target: Trihedral, defects: Defects) -> list[PlateDeformation]:
    """Per plate (xy, yz, zx) its flat (seam-cut) polygon and displacement field."""
    square = bool(target.square)
    out = []
    for k, plate in enumerate(defect_plates(target, defects)):
        c = flatness_coefficients(plate, k, defects, square)
        rough = roughness_field(plate, k, defects) if defects.roughness_rq_m > 0 else None
        out.append(PlateDeformation(plate, square, defects.bow_m[k], c, rough))
    return out


def subdivisions_for(target: Trihedral, defects: Defects, subdivisions: int | None = None
                     ) -> int:
    """Grid subdivisions along a leg: the roughness rule (edge ≤ LC/4), else the default."""
    if subdivisions is not None:
        n = int(subdivisions)
        if not 1 <= n <= MAX_SUBDIVISIONS:
            raise InputError("subdivisions", f"must be within [1, {MAX_SUBDIVISIONS}]", n)
        return n
    n = DEFAULT_SUBDIVISIONS
    if defects.roughness_rq_m > 0:
        lmax = max(target.legs_m) * (math.sqrt(2.0) if target.square else 1.0)
        need = int(math.ceil(lmax * FACETS_PER_CORRELATION / defects.corr_m))
        if need > MAX_SUBDIVISIONS:
            lc_min = lmax * FACETS_PER_CORRELATION / MAX_SUBDIVISIONS
            raise InputError("--corr-mm", f"must be >= {lc_min * 1e3:.3g} mm for this leg (the "
                             f"mesh needs facets <= LC/{FACETS_PER_CORRELATION}, at most "
                             f"{MAX_SUBDIVISIONS} per leg)", defects.corr_m * 1e3)
        n = max(n, need)
    return n


def check_defects(target: Trihedral, defects: Defects) -> None:
    """Refuse defects that make plates intersect (slopes), or rough plates beyond the rules."""
    if not isinstance(target, Trihedral):
        raise InputError("--bow-mm/--flatness-mm/--roughness-um/--seam-gap-mm",
                         "apply to --target trihedral or square-trihedral only", target.kind)
    if target.thickness_m > 0:
        raise InputError("--thickness", "must be 0 with plate defects (zero-thickness plates "
                         "are bowed, rough or cut)", target.thickness_m)
    lmin = min(target.legs_m)
    if defects.roughness_rq_m > 0:
        if defects.roughness_rq_m > lmin / 100.0:
            raise InputError("--roughness-um", f"must be <= {lmin / 100 * 1e6:g} µm (1 % of the "
                             "smallest leg: rougher plates cut into their neighbours)",
                             defects.roughness_rq_m * 1e6)
        slope = math.sqrt(2.0) * defects.roughness_rq_m / defects.corr_m
        if slope > MAX_RMS_SLOPE:
            raise InputError("--roughness-um", f"gives an rms slope √2·Rq/LC = {slope:.3g}; at "
                             f"most {MAX_RMS_SLOPE:g}, i.e. Rq <= "
                             f"{MAX_RMS_SLOPE * defects.corr_m / math.sqrt(2) * 1e6:.4g} µm at "
                             f"LC = {defects.corr_m * 1e3:g} mm (steeper plates fold over and "
                             "intersect their neighbours)", defects.roughness_rq_m * 1e6)
    subdivisions_for(target, defects)
    plates = defect_plates(target, defects)
    if not (any(defects.bow_m) or defects.flatness_m > 0):
        return
    square = bool(target.square)
    uv = _zone_uv(square)
    h = 1.0 / ZONE_GRID
    for k, plate in enumerate(plates):
        c = flatness_coefficients(plate, k, defects, square)
        dfm = PlateDeformation(plate, square, defects.bow_m[k], c, None)
        a, b = plate.vertices_m[1] - plate.vertices_m[0], plate.vertices_m[-1] - \
            plate.vertices_m[0]
        dwu = (dfm.smooth_w(uv + [h, 0]) - dfm.smooth_w(uv - [h, 0])) / (2 * h)
        dwv = (dfm.smooth_w(uv + [0, h]) - dfm.smooth_w(uv - [0, h])) / (2 * h)
        # gradient in the plane from the derivatives along the edges (metric of a, b)
        g = np.array([[a @ a, a @ b], [a @ b, b @ b]])
        grad = np.linalg.solve(g, np.stack([dwu, dwv]))
        slope2 = np.einsum("in,ij,jn->n", grad, g, grad)
        slope = float(np.sqrt(slope2.max()))
        if slope > MAX_SLOPE:
            opt = "--bow-mm" if defects.bow_m[k] else "--flatness-mm"
            raise InputError(opt, f"bends plate {plate.name} to a slope of "
                             f"{math.degrees(math.atan(slope)):.1f}°; at most 30° (steeper "
                             "plates intersect their neighbours)",
                             (defects.bow_m[k] if opt == "--bow-mm" else defects.flatness_m)
                             * 1e3)


def defect_arrays(target: Trihedral, defects: Defects, subdivisions: int | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices_m, faces, plate_of_face) of the deformed reflector (numpy only)."""
    check_defects(target, defects)
    n = subdivisions_for(target, defects, subdivisions)
    square = bool(target.square)
    uv, faces = grid_params(n, square)
    verts, all_faces, owner = [], [], []
    for k, dfm in enumerate(deformations(target, defects)):
        pts = param_to_point(dfm.plate, uv)
        w = dfm.smooth_w(uv)
        if dfm.rough is not None:
            w = w + dfm.rough(pts)
        verts.append(pts + w[:, None] * dfm.plate.normal)
        all_faces.append(faces + k * len(uv))
        owner.append(np.full(len(faces), k))
    return np.concatenate(verts), np.concatenate(all_faces), np.concatenate(owner)


def defect_mesh(target: Trihedral, defects: Defects, subdivisions: int | None = None):
    """The trimesh (metres) of a trihedral with plate defects (see the module docs)."""
    import trimesh

    v, f, _ = defect_arrays(target, defects, subdivisions)
    return trimesh.Trimesh(v, f, process=False)


def ra_from_rq(rq: float) -> float:
    """Ra = Rq √(2/π): the mean absolute height of a Gaussian surface of rms height Rq."""
    return rq * math.sqrt(2.0 / math.pi)

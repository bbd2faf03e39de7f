"""Ray-tube grids: one grid of parallel rays per incidence direction, batched for streaming.

For a radar direction r̂(θ, φ) (CONVENTIONS.md) the incident plane wave travels along -r̂. Its
rays start on the *launch plane*, perpendicular to r̂ at distance ``R_off`` (just beyond the
bounding sphere) from the target's bounding-sphere centre c, so every path length is measured
from a plane through (near) the target and stays small (float32-safe). The grid axes on that
plane are the polarization unit vectors θ̂ (V) and φ̂ (H) of CONVENTIONS.md.

The cells lie on the bounding rectangle (in θ̂, φ̂ coordinates) of the target's projection. Its
spacing is at most ``λ_min / rays_per_wavelength``; it is shrunk per axis so that a whole number
of cells fills the rectangle exactly (``du = width / ceil(width / Δ)``). Each ray is the centre
of a rectangular ray tube ``du × dv``; the tubes tile the rectangle without gap or overlap, so a
face seen square-on is covered exactly (up to the tiny :data:`GRID_SHIFT`).

Only the cells that can meet the target are launched: in each grid column (fixed u) the rays
span the v-interval of the column line inside an outer polygon of the target's projection (the
intersection of :data:`HULL_NORMALS` half-planes of its support function, widened by
:data:`HULL_MARGIN_CELLS` cells), so a ray whose tube could touch the target is never dropped and
a solve gives the same sums as on the whole rectangle (to float64 summation order). A triangular
trihedral fills half of its bounding rectangle at every aspect: half of its primary rays missed.

All of a batch's rays are generated on the device from a handful of per-column numbers (no
per-ray host data): a ray's column index comes from a prefix sum of start markers, its cell from
the column's first cell. Direction-dependent values are Dr.Jit arrays, never kernel literals, so
one compiled kernel serves every angle.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, fields

import numpy as np

#: Shift of the grid off the projection's centre, in cells (u, v). A target symmetric about
#: its centre (a dihedral's fold, a trihedral's edges at boresight) would otherwise put a row of
#: rays exactly on an edge, where a ray cannot tell which plate it hit first and is lost. The
#: shift translates every tube footprint by ~1 % of a cell: it changes no |S| of a plate seen
#: square-on and the phase by at most 2k·0.014·Δ ≈ 0.02 rad at grazing, 10 rays/λ.
GRID_SHIFT = (0.0137, 0.0071)


#: Largest (directions × points) block of projections formed at once when planning: 2^20
#: float64 = 8 MiB per block, so planning needs O(directions) memory plus a fixed few tens of
#: MiB, independent of the mesh size.
PLAN_BLOCK_ELEMENTS = 1 << 20


def radar_basis(theta_rad: np.ndarray, phi_rad: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r̂, θ̂ (= V) and φ̂ (= H) of CONVENTIONS.md for flat arrays of angles, each (n, 3)."""
    st, ct = np.sin(theta_rad), np.cos(theta_rad)
    sp, cp = np.sin(phi_rad), np.cos(phi_rad)
    r_hat = np.stack([st * cp, st * sp, ct], axis=1)
    theta_hat = np.stack([ct * cp, ct * sp, -st], axis=1)
    phi_hat = np.stack([-sp, cp, np.zeros_like(sp)], axis=1)
    return r_hat, theta_hat, phi_hat


def projection_extent(axis: np.ndarray, points_m: np.ndarray,
                      max_elements: int = PLAN_BLOCK_ELEMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest coordinate ``axis[i]·p`` over the points p, for each direction i.

    ``axis``: (n, 3) unit vectors; ``points_m``: (k, 3). The (n, k) products are formed in blocks
    of at most ``max_elements`` (whole rows), so the memory is bounded by the block whatever the
    number of points (a finely meshed sphere has every vertex on its hull) or of directions.
    """
    a = np.asarray(axis, dtype=np.float64)
    pts_t = np.ascontiguousarray(np.asarray(points_m, dtype=np.float64).T)  # (3, k)
    rows = max(1, int(max_elements) // max(1, pts_t.shape[1]))
    lo = np.empty(len(a))
    hi = np.empty(len(a))
    for i0 in range(0, len(a), rows):
        block = a[i0:i0 + rows] @ pts_t  # (rows, k)
        lo[i0:i0 + rows] = block.min(axis=1)
        hi[i0:i0 + rows] = block.max(axis=1)
    return lo, hi



#: In-plane normals of the outer polygon of the target's projection: n̂_k = cos α_k θ̂ + sin α_k φ̂,
#: α_k = 2πk/K. The support values h_k = max_p n̂_k·p of the projection points bound it by the
#: K half-planes n̂_k·x ≤ h_k; k = 0, K/4, K/2, 3K/4 give the bounding rectangle itself. K = 12
#: loses little to the corners of a triangle or hexagon and costs K/2 projections when planning.
HULL_NORMALS = 12
#: Widening of the outer polygon, in cells (the larger of du, dv): every ray whose whole tube
#: (half-diagonal ≤ 0.71 cell) could touch the projection is launched, so the sums are those of
#: the whole rectangle; a target seen edge-on (zero width) keeps its one grazing column.
HULL_MARGIN_CELLS = 0.75
#: Most (directions × points × oblique axes) products spent on the polygon's oblique normals
#: when planning (2^28: about a second of numpy); beyond, the grid is the bounding rectangle.
POLYGON_PLANNING_PRODUCTS = 1 << 28


@dataclass
class DirectionPlan:
    """Per-direction grid parameters (numpy, float64; directions flattened in C order).

    ``r_hat``, ``theta_hat``, ``phi_hat``: (n, 3) unit vectors. ``u0_m``, ``v0_m``: coordinates
    of the first cell centre of the bounding rectangle along θ̂ and φ̂ on the launch plane;
    ``du_m``, ``dv_m``: cell sizes; ``n_u``, ``n_v``: cells of the rectangle per axis;
    ``support_m``: (n, :data:`HULL_NORMALS`) support values of the projection along n̂_k, in the
    same (u, v) frame as ``u0_m``, ``v0_m``; ``n_rays``: rays launched (the cells of the
    rectangle inside the outer polygon, :func:`direction_columns`); ``first_ray``: global index
    of the direction's first ray (int64, cumulative).
    """

    r_hat: np.ndarray
    theta_hat: np.ndarray
    phi_hat: np.ndarray
    u0_m: np.ndarray
    v0_m: np.ndarray
    du_m: np.ndarray
    dv_m: np.ndarray
    n_u: np.ndarray
    n_v: np.ndarray
    support_m: np.ndarray
    n_rays: np.ndarray
    first_ray: np.ndarray

    @property
    def n_directions(self) -> int:
        return int(len(self.r_hat))

    @property
    def total_rays(self) -> int:
        return int(self.n_rays.sum())


def hull_normals_uv() -> tuple[np.ndarray, np.ndarray]:
    """(cos α_k, sin α_k) of the :data:`HULL_NORMALS` in-plane normals (exact zeros on the axes)."""
    k = np.arange(HULL_NORMALS)
    alpha = 2.0 * np.pi * k / HULL_NORMALS
    c, s = np.cos(alpha), np.sin(alpha)
    quarter = HULL_NORMALS // 4
    c[[quarter, 3 * quarter]] = 0.0
    s[[0, 2 * quarter]] = 0.0
    return c, s


def support_values(theta_hat: np.ndarray, phi_hat: np.ndarray, points_m: np.ndarray
                   ) -> np.ndarray:
    """(n, K) support values h_k = max_p n̂_k·p of the points' projection for each direction.

    Opposite normals share one projection (h_{k+K/2} = -min_p n̂_k·p), so K/2 blocked
    projections (:func:`projection_extent`) give all K values. When the oblique normals would
    take more than :data:`POLYGON_PLANNING_PRODUCTS` products (a finely meshed sphere, all of
    whose vertices are on its hull, on a 8281-direction pattern), only the rectangle's four are
    computed and the others are +inf: the grid is then the whole rectangle, as before.
    """
    c, s = hull_normals_uv()
    half = HULL_NORMALS // 2
    quarter = HULL_NORMALS // 4
    h = np.full((len(theta_hat), HULL_NORMALS), np.inf)  # +inf: no constraint
    oblique = len(theta_hat) * len(points_m) * (half - 2) <= POLYGON_PLANNING_PRODUCTS
    for k in range(half):
        if not oblique and k not in (0, quarter):
            continue
        axis = c[k] * theta_hat + s[k] * phi_hat
        lo, hi = projection_extent(axis, points_m)
        h[:, k] = hi
        h[:, k + half] = -lo
    return h


def plan_from_support(r_hat: np.ndarray, theta_hat: np.ndarray, phi_hat: np.ndarray,
                      support_m: np.ndarray, spacing_m: float,
                      shift_uv_m: tuple[np.ndarray, np.ndarray] | None = None) -> DirectionPlan:
    """The plan of directions whose projections have the support values ``support_m`` (n, K).

    The bounding rectangle is ``-h(π) ≤ u ≤ h(0)``, ``-h(3π/2) ≤ v ≤ h(π/2)``. ``shift_uv_m``:
    optional per-direction translation (u, v) of the whole grid and of its polygon (the slot
    scenes of :mod:`rcs_solver.campaign` plan on a slot's local vertices, then move there).
    """
    quarter = HULL_NORMALS // 4
    umax, vmax = support_m[:, 0], support_m[:, quarter]
    umin, vmin = -support_m[:, 2 * quarter], -support_m[:, 3 * quarter]
    wu = umax - umin
    wv = vmax - vmin
    n_u = np.maximum(1, np.ceil(wu / spacing_m - 1e-9)).astype(np.int64)
    n_v = np.maximum(1, np.ceil(wv / spacing_m - 1e-9)).astype(np.int64)
    # A zero-width projection (a plate seen edge-on) keeps a nominal cell: its rays graze.
    du = np.where(wu > 0, wu / n_u, spacing_m)
    dv = np.where(wv > 0, wv / n_v, spacing_m)
    u0 = 0.5 * (umin + umax) - (0.5 * (n_u - 1) - GRID_SHIFT[0]) * du
    v0 = 0.5 * (vmin + vmax) - (0.5 * (n_v - 1) - GRID_SHIFT[1]) * dv
    support = np.array(support_m, dtype=np.float64)
    if shift_uv_m is not None:
        su, sv = (np.asarray(a, dtype=np.float64) for a in shift_uv_m)
        u0, v0 = u0 + su, v0 + sv
        c, s = hull_normals_uv()
        support = support + su[:, None] * c[None, :] + sv[:, None] * s[None, :]
    if (n_u * n_v).max() >= 2**31:
        from geometry.errors import InputError

        raise InputError("--rays-per-wavelength", "gives more than 2^31 rays for one direction; "
                         "lower the density or the frequency", int((n_u * n_v).max()))
    plan = DirectionPlan(r_hat, theta_hat, phi_hat, u0, v0, du, dv, n_u, n_v, support,
                         np.zeros(len(r_hat), dtype=np.int64), np.zeros(len(r_hat), np.int64))
    n_rays = np.zeros(len(r_hat), dtype=np.int64)
    for d0, d1 in _direction_blocks(plan, 0, len(r_hat)):
        cols = direction_columns(plan, d0, d1)
        n_rays[d0:d1] = np.bincount(cols.direction - d0, weights=cols.count,
                                    minlength=d1 - d0).astype(np.int64)
    plan.n_rays = n_rays
    plan.first_ray = np.concatenate([[0], np.cumsum(n_rays)[:-1]]).astype(np.int64)
    return plan


def plan_directions(theta_rad: np.ndarray, phi_rad: np.ndarray, points_m: np.ndarray,
                    spacing_m: float) -> DirectionPlan:
    """Grid parameters for each direction (flat arrays ``theta_rad``, ``phi_rad`` of equal size).

    ``points_m``: (k, 3) centred points whose projection covers the target's projection;
    ``spacing_m``: the largest allowed ray spacing Δ = λ_min / rays_per_wavelength.
    """
    r_hat, theta_hat, phi_hat = radar_basis(np.ravel(theta_rad), np.ravel(phi_rad))
    support = support_values(theta_hat, phi_hat, points_m)
    return plan_from_support(r_hat, theta_hat, phi_hat, support, spacing_m)


@dataclass
class Columns:
    """The non-empty grid columns of some directions, in launch order (direction, then u).

    ``direction``: global direction index; ``iu``: column (cell index along θ̂); ``iv0``: first
    cell along φ̂ in the column; ``count``: cells (rays) in the column (≥ 1). int64 arrays.
    """

    direction: np.ndarray
    iu: np.ndarray
    iv0: np.ndarray
    count: np.ndarray


def _direction_blocks(plan: DirectionPlan, d0: int, d1: int):
    """Ranges of directions whose columns × K products fit in :data:`PLAN_BLOCK_ELEMENTS`."""
    per_block = max(1, PLAN_BLOCK_ELEMENTS // (4 * HULL_NORMALS))
    cum = np.concatenate([[0], np.cumsum(plan.n_u[d0:d1])])
    start = d0
    while start < d1:
        stop = int(np.searchsorted(cum, cum[start - d0] + per_block, side="right")) - 1 + d0
        stop = min(d1, max(stop, start + 1))
        yield start, stop
        start = stop


def direction_columns(plan: DirectionPlan, d0: int, d1: int) -> Columns:
    """The non-empty columns of directions ``d0 .. d1-1`` (host numpy, O(columns × K)).

    Column iu of direction j is the line u = u0 + iu du; the outer polygon
    {x : n̂_k·x ≤ h_k + m}, m = :data:`HULL_MARGIN_CELLS` × max(du, dv), cuts it in
    v ∈ [v_lo, v_hi]: for s_k = sin α_k > 0 the half-plane gives v ≤ (h_k + m - c_k u)/s_k, for
    s_k < 0 v ≥ that bound, for s_k = 0 it keeps or drops the whole column. The cells with
    centres v0 + iv dv in [v_lo, v_hi] (clipped to the rectangle) are the column's rays.
    """
    n_u = plan.n_u[d0:d1]
    direction = np.repeat(np.arange(d0, d1, dtype=np.int64), n_u)
    starts = np.concatenate([[0], np.cumsum(n_u)[:-1]])
    iu = np.arange(len(direction), dtype=np.int64) - np.repeat(starts, n_u)
    du, dv = plan.du_m[direction], plan.dv_m[direction]
    u = plan.u0_m[direction] + iu * du
    margin = HULL_MARGIN_CELLS * np.maximum(du, dv)
    c, s = hull_normals_uv()
    v_lo = np.full(len(direction), -np.inf)
    v_hi = np.full(len(direction), np.inf)
    keep = np.ones(len(direction), dtype=bool)
    for k in range(HULL_NORMALS):
        rhs = plan.support_m[direction, k] + margin - c[k] * u
        if s[k] > 0:
            np.minimum(v_hi, rhs / s[k], out=v_hi)
        elif s[k] < 0:
            np.maximum(v_lo, rhs / s[k], out=v_lo)
        else:
            keep &= rhs >= 0
    v0 = plan.v0_m[direction]
    n_v = plan.n_v[direction]
    iv_lo = np.maximum(np.ceil((v_lo - v0) / dv - 1e-9), 0)
    iv_hi = np.minimum(np.floor((v_hi - v0) / dv + 1e-9), n_v - 1)
    count = np.where(keep, np.maximum(iv_hi - iv_lo + 1, 0), 0).astype(np.int64)
    nonempty = count > 0
    return Columns(direction[nonempty], iu[nonempty], iv_lo[nonempty].astype(np.int64),
                   count[nonempty])


@dataclass
class Batch:
    """A contiguous slice of the global ray index space ``[ray_start, ray_stop)``.

    It touches directions ``dir_start .. dir_stop-1``; a direction, and a grid column, may
    straddle two batches (:func:`batch_directions` starts a straddling column where the batch
    starts).
    """

    ray_start: int
    ray_stop: int
    dir_start: int
    dir_stop: int

    @property
    def n_rays(self) -> int:
        return self.ray_stop - self.ray_start

    @property
    def n_dirs(self) -> int:
        return self.dir_stop - self.dir_start


def batches(plan: DirectionPlan, max_rays: int) -> Iterator[Batch]:
    """Split the plan's rays into batches of at most ``max_rays`` (memory bound)."""
    total = plan.total_rays
    ends = plan.first_ray + plan.n_rays
    start = 0
    while start < total:
        stop = min(total, start + max_rays)
        d0 = int(np.searchsorted(ends, start, side="right"))
        d1 = int(np.searchsorted(plan.first_ray, stop, side="left"))
        yield Batch(start, stop, d0, d1)
        start = stop


@dataclass
class BatchDirections:
    """Device (Dr.Jit) copies of the per-direction and per-column values of one batch.

    Per direction (local index j): ``r_hat``, ``theta_hat``, ``phi_hat``, ``u0_m``, ``v0_m``,
    ``du_m``, ``dv_m``. Per column of the batch (local index c): ``col_dir`` (its j), ``col_iu``,
    ``col_iv`` (first cell along φ̂ of the column's first ray in this batch) and ``col_first``
    (local index of that ray).
    """

    r_hat: object
    theta_hat: object
    phi_hat: object
    u0_m: object
    v0_m: object
    du_m: object
    dv_m: object
    col_dir: object
    col_iu: object
    col_iv: object
    col_first: object


@dataclass
class DirectionValues:
    """The per-direction values of a set of rays (lazy Dr.Jit gathers, made once per kernel
    and shared by the tracer and the radiation); each field gathers the :class:`BatchDirections`
    array of the same name."""

    r_hat: object
    theta_hat: object
    phi_hat: object
    u0_m: object
    v0_m: object
    du_m: object
    dv_m: object


def direction_values(dirs: BatchDirections, j) -> DirectionValues:
    """r̂, θ̂, φ̂, u0, v0, du, dv of local directions ``j`` (lazy gathers)."""
    import drjit as dr

    # the fields of DirectionValues are BatchDirections' per-direction arrays, by name
    return DirectionValues(**{f.name: dr.gather(type(getattr(dirs, f.name)),
                                                getattr(dirs, f.name), j)
                              for f in fields(DirectionValues)})


def column_values(dirs: BatchDirections, col):
    """(j, iu, iv, first) of columns ``col`` (lazy gathers)."""
    import drjit as dr
    import mitsuba as mi

    return (dr.gather(mi.UInt32, dirs.col_dir, col), dr.gather(mi.UInt32, dirs.col_iu, col),
            dr.gather(mi.UInt32, dirs.col_iv, col), dr.gather(mi.UInt32, dirs.col_first, col))


def _vec3(mi, a: np.ndarray):
    a32 = np.ascontiguousarray(a, dtype=np.float32)
    return mi.Vector3f(mi.Float(a32[:, 0]), mi.Float(a32[:, 1]), mi.Float(a32[:, 2]))


def batch_directions(plan: DirectionPlan, batch: Batch) -> BatchDirections:
    """Upload the per-direction and per-column numbers of ``batch`` (O(columns) host work)."""
    import mitsuba as mi

    s = slice(batch.dir_start, batch.dir_stop)
    cols = direction_columns(plan, batch.dir_start, batch.dir_stop)
    # global first ray of every column (columns are in launch order from the batch's first
    # direction on), then the columns that overlap [ray_start, ray_stop)
    col_first = plan.first_ray[batch.dir_start] + np.cumsum(cols.count) - cols.count
    col_stop = col_first + cols.count
    use = (col_stop > batch.ray_start) & (col_first < batch.ray_stop)
    skip = np.maximum(batch.ray_start - col_first[use], 0)
    f32 = np.float32
    return BatchDirections(
        r_hat=_vec3(mi, plan.r_hat[s]),
        theta_hat=_vec3(mi, plan.theta_hat[s]),
        phi_hat=_vec3(mi, plan.phi_hat[s]),
        u0_m=mi.Float(plan.u0_m[s].astype(f32)),
        v0_m=mi.Float(plan.v0_m[s].astype(f32)),
        du_m=mi.Float(plan.du_m[s].astype(f32)),
        dv_m=mi.Float(plan.dv_m[s].astype(f32)),
        col_dir=mi.UInt32((cols.direction[use] - batch.dir_start).astype(np.uint32)),
        col_iu=mi.UInt32(cols.iu[use].astype(np.uint32)),
        col_iv=mi.UInt32((cols.iv0[use] + skip).astype(np.uint32)),
        col_first=mi.UInt32((col_first[use] + skip - batch.ray_start).astype(np.uint32)),
    )


def column_index(batch: Batch, dirs: BatchDirections):
    """Local column index of every ray of ``batch`` (UInt32, evaluated).

    An inclusive prefix sum of markers placed at each column's first local ray.
    """
    import drjit as dr
    import mitsuba as mi

    marks = dr.zeros(mi.UInt32, batch.n_rays)
    n_cols = dr.width(dirs.col_first)
    if n_cols > 1:
        rest = dr.arange(mi.UInt32, 1, n_cols)
        dr.scatter(marks, mi.UInt32(1), dr.gather(mi.UInt32, dirs.col_first, rest))
    dr.eval(marks)
    col = dr.prefix_reduce(dr.ReduceOp.Add, marks, exclusive=False)
    dr.eval(col)
    return col


def column_direction(col, dirs: BatchDirections):
    """Local direction index of the rays of columns ``col`` (lazy gather)."""
    import drjit as dr
    import mitsuba as mi

    return dr.gather(mi.UInt32, dirs.col_dir, col)


def launch_rays(ray, col, dirs: BatchDirections, launch_offset_m, values=None):
    """Origins (centred frame) of the rays with local indices ``ray`` in columns ``col``.

    ``values``: the :class:`DirectionValues` of the columns' directions when the caller has
    them already (else they are gathered here).
    ``launch_offset_m`` (an opaque Dr.Jit Float): distance R_off of the launch plane from the
    bounding-sphere centre along r̂. The ray direction is ``-r̂[j]``, j the column's direction.
    Pure arithmetic on the per-column and per-direction arrays (lazy: it fuses into whichever
    kernel uses it).
    """
    import mitsuba as mi

    j, iu, iv, first = column_values(dirs, col)
    iv = iv + (ray - first)
    vals = direction_values(dirs, j) if values is None else values
    u = vals.u0_m + mi.Float(iu) * vals.du_m
    v = vals.v0_m + mi.Float(iv) * vals.dv_m
    return mi.Point3f(vals.r_hat * launch_offset_m + vals.theta_hat * u + vals.phi_hat * v)

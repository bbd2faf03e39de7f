"""Shooting and bouncing rays: trace a batch of ray tubes through up to ``max_bounces`` PEC hits.

Method (Ling, Chou & Lee, "Shooting and bouncing rays: calculating the RCS of an arbitrarily
shaped cavity", IEEE Trans. AP-37(2), 1989): each ray is the axis of a narrow tube of
parallel rays. At a perfectly conducting facet with unit normal n̂ the ray and its field follow
geometric optics:

* direction  d' = d - 2 (n̂·d) n̂                       (specular reflection);
* field      E' = -E + 2 (n̂·E) n̂ = -(I - 2 n̂ n̂ᵀ) E   (tangential E reverses on a PEC);
* path       s' = s + |x_{m+1} - x_m|                  (phase e^{-jks}, e^{+jωt} convention).

Because every PEC reflection is a real linear map, the field of a tube launched with unit
polarization ê stays real up to the path phase: after m-1 reflections it is (-1)^(m-1) H ê with
H the product of the Householder matrices (I - 2 n̂ n̂ᵀ). The tube's cross-section edges
a₁ = du θ̂ and a₂ = dv φ̂ transform with the same H. The tracer therefore carries only the unit
vectors u₁ = H θ̂ and u₂ = H φ̂: they are at once the tube's edge directions and the (sign-
corrected) fields for transmit V and transmit H, so both transmit polarizations ride on one ray.
Only u₁ is stored between bounces: H is orthogonal with det H = (-1)^(m-1), so u₁ × u₂ =
(-1)^m d̂ (θ̂ × φ̂ = r̂ = -d̂ at launch) and u₂ = (-1)^m d̂ × u₁ is rebuilt at each hit (less
memory traffic per ray; the same u₂ to float32 rounding).

At each hit the tracer hands a :class:`Hits` record to a callback (the physical-optics
re-radiation of :mod:`rcs_solver.radiation`), including whether the hit point sees the radar
(shadow ray toward r̂). Rays are compacted after every cast (only rays that hit go on).

Casts go through :mod:`rcs_solver.casts`: Mitsuba's ``ray_intersect_preliminary`` (closest hit)
and ``ray_test`` (any hit), or for a scene of a few triangles on the CPU an exhaustive test of
every triangle fused into the same kernels.

Visibility rules (a shadow ray is an any-hit cast from the hit, offset by ``offset_m`` on
the lit side, toward r̂):

* first hits see the radar by construction (the ray arrived along -r̂ unobstructed);
* if the reflected ray already points back at the radar (|d' - r̂| < 1e-5, e.g. the third
  bounce of a corner reflector), the next bounce's cast along d' *is* the shadow ray;
* otherwise a separate any-hit cast is made; a hit whose lit side faces away from r̂ is dark.

Float32 precision: the scene is centred on the bounding sphere (|x| <= radius), path lengths
start on a launch plane just outside the bounding sphere and are accumulated in float64; the
origin offset used to avoid self-intersection is added back to the path exactly.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from rcs_solver import ray_layers
from rcs_solver.casts import any_hit, any_hit_is_cheaper, closest_hit
from rcs_solver.grid import (
    Batch,
    BatchDirections,
    column_index,
    column_values,
    direction_values,
    launch_rays,
)
from rcs_solver.scene import TargetScene

#: |d' - r̂|² below which the reflected ray is taken as the shadow ray (angle < 1e-5 rad: the
#: two rays part by < 10 µm over 1 m, far below a ray spacing).
SAME_DIRECTION_TOL2 = 1e-10
#: Bounce casts and shadow tests are traced as coherent packets (Embree's coherent traversal):
#: the rays of one direction that met the same facets are parallel and, after compaction (which
#: keeps their order), neighbours in memory. 7 % less CPU time on the l = 0.1 m cut, 16 % on the
#: 5,043-triangle STL; S equal to 2e-14 m on the 3-triangle trihedral, and on the fine mesh as
#: close to the 3-triangle result as before (3 hits in 10.6 M differ at shared edges).
COHERENT_BOUNCES = True
#: A bounce cast is made occlusion-first (``ray_test`` for all, the closest-hit cast only for the
#: lanes that hit) when fewer than this fraction of the last leg's rays hit again: break-even
#: is near 2/3 (an any-hit query costs a third of a closest-hit one on Embree, measured), so
#: 0.6 keeps a margin. Same hits either way; a speed choice only.
OCCLUSION_FIRST_BELOW = 0.6
#: The hit fraction of a leg is estimated from 1/SAMPLE_STRIDE of its rays, in runs of
#: SAMPLE_RUN consecutive rays (an any-hit cast of 1/256 of the leg, ~0.3 % of its time; a
#: leg of 4 M rays gives ~490 runs, so the fraction is known to a few hundredths, enough for a
#: choice between fractions that sit near 0.05, 0.5 and 0.9 on corner reflectors), for legs
#: of at least SAMPLE_MIN_RAYS rays.
SAMPLE_STRIDE = 256
SAMPLE_RUN = 32
SAMPLE_MIN_RAYS = 1 << 15


@dataclass
class Hits:
    """The ray tubes of one batch that hit a facet at bounce ``order`` (all arrays compacted).

    ``dir_index``: local direction index (UInt32); ``x_m``: hit point, centred frame (Point3f);
    ``d``: incoming ray direction; ``n``: unit normal on the lit side (n̂·d < 0); ``u1``, ``u2``:
    carried tube-edge/polarization unit vectors (see module docstring); ``path_m``: path length
    from the launch plane to the hit (Float64); ``visible``: the hit sees the radar (Bool).
    """

    order: int
    dir_index: object
    x_m: object
    d: object
    n: object
    u1: object
    u2: object
    path_m: object
    visible: object
    #: :class:`rcs_solver.grid.DirectionValues` of ``dir_index`` (gathered once by the tracer)
    dir_values: object
    #: coated solves (issue 24, :mod:`rcs_solver.ray_layers`): (M, Γ_TE, Γ_TM) at the hit —
    #: the carried field matrix on arrival (8 Floats) and the stack's coefficients (pairs);
    #: None on bare-metal solves
    material: object = None

    @property
    def count(self) -> int:
        import drjit as dr

        return int(dr.width(self.dir_index))


def _reflect(v, n):
    import drjit as dr

    return v - 2.0 * dr.dot(n, v) * n


#: The counters :func:`trace_batch` returns (summed over batches by the solvers).
TRACE_COUNTERS = ("casts", "shadow_tests", "hits", "occlusion_first_casts", "exhaustive_casts")
#: Parts of a solve that ``trace_batch(..., skip=...)`` can leave out (profiling only).
SKIPPABLE = ("shadow_tests", "radiation")
#: The stages of a solve timed by ``trace_batch(..., timings=...)`` (the profile split).
PROFILE_STAGES = ("primary_casts", "compaction_gathers", "bounce_casts", "shadow_tests",
                  "po_radiation_accumulation")


def _masked_copy(value, lane, active):
    """A buffer holding ``value`` in the ``active`` lanes only (a masked scatter; the other
    lanes are never written nor read)."""
    import drjit as dr

    buffer = dr.empty(type(value), dr.width(lane))
    dr.scatter(buffer, value, lane, active=active)
    return buffer


class _StageClock:
    """Evaluates and times one stage at a time (profiling only: unfused kernels are slower
    than the fused ones of a normal solve, so the split is a share, not an exact sum)."""

    def __init__(self, timings: dict | None):
        self.timings = timings
        self.t = time.perf_counter()

    def lap(self, stage: str, *values) -> None:
        if self.timings is None:
            return
        import drjit as dr

        dr.eval(*values)
        dr.sync_thread()
        now = time.perf_counter()
        self.timings[stage] = self.timings.get(stage, 0.0) + now - self.t
        self.t = now


def trace_batch(target: TargetScene, batch: Batch, dirs: BatchDirections, max_bounces: int,
                on_hits: Callable[[Hits], None], launch_offset_m, offset_m,
                timings: dict | None = None, skip: tuple[str, ...] = (),
                material=None) -> dict:
    """Trace one batch; call ``on_hits`` once per bounce order with that order's hits.

    ``launch_offset_m`` and ``offset_m`` are opaque Dr.Jit Floats (scene constants kept out of
    the compiled kernels). ``on_hits`` may queue its work lazily (Dr.Jit scatters): the tracer
    evaluates it together with the next leg, so one bounce is one fused kernel (hit geometry,
    next cast, shadow test, PO radiation, accumulation) plus a compaction. Returns counters:
    ``casts`` (closest-hit rays), ``shadow_tests`` (any-hit rays, upper bound), ``hits``,
    ``occlusion_first_casts`` and ``exhaustive_casts`` (closest-hit rays cast by the small
    scene's exhaustive test, :mod:`rcs_solver.casts`).
    ``timings``: a dict to receive seconds per stage of :data:`PROFILE_STAGES` (profiling: each
    stage is then evaluated on its own, which makes the whole slower). ``skip`` (profiling
    only; the result is then wrong) leaves parts of :data:`SKIPPABLE` out of the fused kernels,
    so that the benchmark can measure what each costs where it normally runs.
    ``material``: a :class:`rcs_solver.ray_layers.RayMaterial` (one frequency) for targets
    under layer stacks: every ray then also carries its complex field matrix, updated at each
    hit with the hit triangle's Γ, and the hits carry it to ``on_hits`` (``Hits.material``).
    """
    import drjit as dr
    import mitsuba as mi

    clock = _StageClock(timings)
    col_all = column_index(batch, dirs)
    clock.lap("compaction_gathers", col_all)
    # Primary rays: only (t, prim, valid) are stored; the launch state is recomputed from the
    # ray index after compaction (it is a function of the index and its grid column).
    ray_all = dr.arange(mi.UInt32, batch.n_rays)
    values_all = direction_values(dirs, column_values(dirs, col_all)[0])
    t, prim, valid = closest_hit(
        target, mi.Ray3f(launch_rays(ray_all, col_all, dirs, launch_offset_m, values_all),
                         -values_all.r_hat), coherent=True)
    dr.eval(t, prim, valid)
    clock.lap("primary_casts", t, prim, valid)
    stats = dict.fromkeys(TRACE_COUNTERS, 0) | {"casts": batch.n_rays}
    state = None  # (origin, d, u1, path, j) of the rays that hit, after the first bounce

    def leg(order, idx, state, t, prim):
        """The hit geometry of the rays ``idx`` (compacted indices into the last leg's arrays)
        and their outgoing rays, as lazy expressions (one kernel evaluates them)."""
        if state is None:
            col = dr.gather(mi.UInt32, col_all, idx)
            j = column_values(dirs, col)[0]
            values = direction_values(dirs, j)
            origin = launch_rays(idx, col, dirs, launch_offset_m, values)
            d = -values.r_hat
            u1 = values.theta_hat
            u2 = values.phi_hat
            path = dr.zeros(mi.Float64, dr.width(idx))
            m_in = ray_layers.identity() if material is not None else None
        else:
            origin, d, u1, path, j = (dr.gather(type(v), v, idx) for v in state[:5])
            m_in = tuple(dr.gather(mi.Float, v, idx) for v in state[5:]) or None
            values = direction_values(dirs, j)
            # u₂ is not carried: u₁ × u₂ = (-1)^order d̂ after order-1 reflections (θ̂ × φ̂ = r̂
            # = -d̂ at launch; each reflection flips the handedness), so u₂ = ±d̂ × u₁.
            u2 = dr.cross(d, u1) if order % 2 == 0 else -dr.cross(d, u1)
        t = dr.gather(mi.Float, t, idx)
        prim = dr.gather(mi.UInt32, prim, idx)
        x = mi.Point3f(origin + t * d)
        path = path + mi.Float64(t)
        n = dr.gather(mi.Vector3f, target.normals, prim)
        n = dr.select(dr.dot(n, d) > 0, -n, n)  # two-sided: normal toward the incoming ray
        start = mi.Point3f(x + offset_m * n)
        coated = None
        if material is not None:
            gte, gtm, _ = ray_layers.lookup(material, prim, -dr.dot(n, d))
            coated = (m_in, gte, gtm, ray_layers.update(m_in, gte, gtm, d, n, u1, u2))
        return (j, values, x, d, n, u1, u2, path, start, _reflect(d, n), _reflect(u1, n),
                coated)

    def _hit_fraction(order, idx, n_hits, state, t, prim):
        """Fraction of a sample of the rays ``idx`` whose outgoing ray hits the target (an
        any-hit cast of 1/SAMPLE_STRIDE of them; 1.0 when the leg is too small to sample)."""
        if (n_hits < SAMPLE_MIN_RAYS or OCCLUSION_FIRST_BELOW <= 0.0
                or not any_hit_is_cheaper(target)):
            return 1.0
        # runs of SAMPLE_RUN consecutive rays, one run per SAMPLE_STRIDE × SAMPLE_RUN rays
        # (consecutive rays share cache lines: a strided sample would miss on every read)
        k = dr.arange(mi.UInt32, max(1, n_hits // SAMPLE_STRIDE))
        pick = dr.gather(mi.UInt32, idx, (k // SAMPLE_RUN) * (SAMPLE_STRIDE * SAMPLE_RUN)
                         + k % SAMPLE_RUN)
        *_, start_s, d_out_s, _, _ = leg(order, pick, state, t, prim)
        hit = any_hit(target, mi.Ray3f(start_s, d_out_s), COHERENT_BOUNCES)
        return dr.count(hit)[0] / dr.width(pick)

    for order in range(1, max_bounces + 1):
        idx = dr.compress(valid)
        n_hits = int(dr.width(idx))
        if n_hits == 0:
            break
        j, values, x, d, n, u1, u2, path, start, d_out, u1_out, coated = leg(
            order, idx, state, t, prim)
        r_hat = values.r_hat
        clock.lap("compaction_gathers", x, path, n, d_out, u1_out, start, r_hat, j, d, u1, u2)

        last = order == max_bounces
        if not last:
            ray_out = mi.Ray3f(start, d_out)
            # Occlusion first where most rays are expected to leave the target: a
            # ``ray_test`` costs a third of a ``ray_intersect_preliminary`` here (Embree's
            # any-hit query), so the closest-hit cast is made only by the lanes that hit
            # something. The fraction that hits is estimated from a sample of the leg.
            if _hit_fraction(order, idx, n_hits, state, t, prim) < OCCLUSION_FIRST_BELOW:
                hit_any = any_hit(target, ray_out, COHERENT_BOUNCES)
                t_next, prim_next, valid_next = closest_hit(
                    target, ray_out, COHERENT_BOUNCES, active=hit_any)
                stats["occlusion_first_casts"] += n_hits
            else:
                t_next, prim_next, valid_next = closest_hit(target, ray_out, COHERENT_BOUNCES)
            stats["casts"] += n_hits
            clock.lap("bounce_casts", t_next, prim_next, valid_next)
        if order == 1:
            visible = mi.Bool(True)
        else:
            faces_radar = dr.dot(n, r_hat) > 0
            if last:
                reuse = mi.Bool(False)
                blocked_next = reuse
            else:
                reuse = dr.squared_norm(d_out - r_hat) < SAME_DIRECTION_TOL2
                blocked_next = valid_next
            need = faces_radar & ~reuse
            if "shadow_tests" in skip:
                blocked = mi.Bool(False)
            else:
                blocked = any_hit(target, mi.Ray3f(start, r_hat), COHERENT_BOUNCES,
                                  active=need)
            visible = faces_radar & dr.select(reuse, ~blocked_next, ~blocked)
            stats["shadow_tests"] += n_hits  # upper bound: masked lanes included
        clock.lap("shadow_tests", visible)
        stats["hits"] += n_hits
        if not last:
            # The next leg starts at the offset point; add the offset's projection on d' so
            # that the path keeps measuring the distance between true hit points.
            path_next = path + mi.Float64(offset_m * dr.dot(n, d_out))
            state = (start, d_out, u1_out, path_next, j) + (coated[3] if coated else ())
            t, prim, valid = t_next, prim_next, valid_next
            # Only the rays that go on store their state (masked stores into fresh buffers,
            # instead of evaluating the state of every lane); the next leg reads them back by
            # index. 10-20 % less time on the l = 0.1 m cut, near boresight and on the
            # 5,043-triangle mesh (measured, interleaved in one process), even on legs where
            # most rays go on.
            lane = dr.arange(mi.UInt32, n_hits)
            state = tuple(_masked_copy(v, lane, valid) for v in state)
            t, prim = _masked_copy(t, lane, valid), _masked_copy(prim, lane, valid)
            # Scheduled, not yet evaluated: whichever evaluation comes first (the radiation's
            # own for long sweeps, else the one below) computes them in the same kernel.
            dr.schedule(state, t, prim, valid)
        if "radiation" not in skip:
            on_hits(Hits(order, j, x, d, n, u1, u2, path, visible, values,
                         coated[:3] if coated else None))
        dr.eval()
        clock.lap("po_radiation_accumulation")
        if last:
            break
    if target.triangles is not None:  # every cast of this batch was the exhaustive test
        stats["exhaustive_casts"] = stats["casts"]
    return stats


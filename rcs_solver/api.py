"""Public entry point: monostatic PO-SBR RCS of a PEC mesh over frequencies and directions.

:func:`solve` validates the input, builds the Mitsuba scene once, plans one ray grid per
direction, traces the grids in memory-bounded batches (many directions per launch), and sums the
physical-optics re-radiation of every hit for every frequency from the same traced rays (trace
once, sum per frequency). See :mod:`rcs_solver.tracer` and :mod:`rcs_solver.radiation` for the
physics and :mod:`rcs_solver.dataset` for the result's layout.
"""

from __future__ import annotations

import functools
import math
import os
import subprocess
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from geometry.errors import InputError
from rcs_solver import radiation
from rcs_solver import variant as variant_mod
from rcs_solver.dataset import make_dataset, records_from_arrays, total_amplitude
from rcs_solver.grid import batch_directions, batches, plan_directions
from rcs_solver.radiation import Accumulator
from rcs_solver.ray_layers import RayMaterial
from rcs_solver.scene import TargetScene, build_scene, check_mesh_kept
from rcs_solver.tracer import TRACE_COUNTERS, trace_batch

if TYPE_CHECKING:  # xarray and trimesh are imported only where a Dataset or a mesh is made
    import trimesh
    import xarray as xr

#: Speed of light in vacuum (m/s), exact by the SI definition of the metre (= scipy.constants.c;
#: written out so that a solve does not import scipy).
C0_M_PER_S = 299_792_458.0
DEFAULT_RAYS_PER_WAVELENGTH = 10.0
DEFAULT_MAX_BOUNCES = 5
MAX_RAYS_PER_WAVELENGTH = 200.0
MAX_BOUNCES_LIMIT = 50
#: Rays traced per launch (memory bound; about 250 bytes of host memory per ray at the peak on
#: the CPU). Smaller launches cost more per ray (each batch is traced from Python again and
#: launches its own kernels): 2^19 took 30 % more CPU time than 2^22 on the l = 0.3 m cut. The
#: first solve of a process pays for faulting in the fresh memory, which Dr.Jit's allocator
#: then keeps; :func:`rcs_solver.variant.select_variant` turns transparent huge pages off for
#: the process, which cut that from 1.5-2.6 s to 0.2-0.4 s at 2^22 (docs/benchmarks.md).
DEFAULT_MAX_RAYS_LLVM = 1 << 22
DEFAULT_MAX_RAYS_CUDA = 1 << 24
#: On the CPU a solve of fewer than FULL_BATCHES_FROM × 2^22 rays launches smaller batches,
#: halving down to SMALL_BATCH_LLVM rays: its peak memory, which a fresh process faults in
#: page by page, shrinks with the launch. On the 91-direction cut of the l = 0.1 m trihedral
#: (5.06 M rays) 2^20 rays per launch took the first solve of a process from 0.49-0.51 s to
#: 0.37 s (peak RSS 578 → 244 MB), warm solves unchanged (0.30-0.32 s); on the l = 0.3 m cut
#: (45 M rays, 2.6 s) the extra launches cost 7 %, so large solves keep 2^22 (2-vCPU AMD EPYC,
#: docs/benchmarks.md).
FULL_BATCHES_FROM = 4
SMALL_BATCH_LLVM = 1 << 20


def default_rays_per_batch(total_rays: int, cuda: bool) -> int:
    """Rays per launch when the caller gives none: 2^24 on a GPU; on the CPU 2^22, halved
    (down to :data:`SMALL_BATCH_LLVM`) while the solve has fewer than
    :data:`FULL_BATCHES_FROM` launches' worth of rays."""
    if cuda:
        return DEFAULT_MAX_RAYS_CUDA
    size = DEFAULT_MAX_RAYS_LLVM
    while size > SMALL_BATCH_LLVM and total_rays < FULL_BATCHES_FROM * size:
        size //= 2
    return size


def _as_array(values, parameter: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(values, dtype=np.float64)).ravel()
    if arr.size == 0:
        raise InputError(parameter, "needs at least one value", "nothing")
    if not np.isfinite(arr).all():
        raise InputError(parameter, "values must be finite", arr.tolist())
    return arr


def validate_frequencies(freq_hz) -> np.ndarray:
    """Finite, strictly positive frequencies in Hz."""
    f = _as_array(freq_hz, "--freq")
    if (f <= 0).any():
        raise InputError("--freq", "must be > 0 Hz", float(f[f <= 0][0]))
    return f


def validate_angles(theta_rad, phi_rad) -> tuple[np.ndarray, np.ndarray]:
    """θ in [0, π] and φ in [-2π, 2π] (radians)."""
    th = _as_array(theta_rad, "--theta-deg")
    ph = _as_array(phi_rad, "--phi-deg")
    tol = 1e-12
    if (th < -tol).any() or (th > math.pi + tol).any():
        bad = th[(th < -tol) | (th > math.pi + tol)][0]
        raise InputError("--theta-deg", "must be within [0, 180] degrees",
                         f"{math.degrees(bad):g}")
    if (np.abs(ph) > 2 * math.pi + tol).any():
        bad = ph[np.abs(ph) > 2 * math.pi + tol][0]
        raise InputError("--phi-deg", "must be within [-360, 360] degrees",
                         f"{math.degrees(bad):g}")
    return np.clip(th, 0.0, math.pi), ph


def validate_settings(rays_per_wavelength: float, max_bounces: int,
                      orders: Iterable[int] | None) -> tuple[float, int, tuple[int, ...]]:
    """Check the ray density, bounce limit and the selected bounce-order buckets."""
    rpw = float(rays_per_wavelength)
    if not math.isfinite(rpw) or rpw <= 0:
        raise InputError("--rays-per-wavelength", "must be > 0", rays_per_wavelength)
    if rpw > MAX_RAYS_PER_WAVELENGTH:
        raise InputError("--rays-per-wavelength", f"must be <= {MAX_RAYS_PER_WAVELENGTH:g}",
                         rpw)
    if isinstance(max_bounces, bool) or int(max_bounces) != max_bounces:
        raise InputError("--bounces", "must be a whole number", max_bounces)
    mb = int(max_bounces)
    if not 1 <= mb <= MAX_BOUNCES_LIMIT:
        raise InputError("--bounces", f"must be within [1, {MAX_BOUNCES_LIMIT}]", mb)
    if orders is None:
        sel = (1, 2, 3, 4)
    else:
        sel = tuple(sorted({int(o) for o in orders}))
        if not sel or any(o < 1 or o > 4 for o in sel):
            raise InputError("--orders", "takes bounce orders among 1, 2, 3, 4 (4 = four or "
                             "more bounces)", list(orders))
        if min(sel) > mb:
            raise InputError("--orders", f"asks for orders above --bounces {mb}", list(sel))
    return rpw, mb, sel


#: Bytes per (direction, frequency) a solve holds at its peak: the raw sums, the scaled S of
#: :func:`rcs_solver.radiation.finish`, the Dataset's S_order copy (each 4 buckets × 2 × 2
#: complex128 = 256 B) and the Dataset's S, σ, dBsm and per-order σ (≈ 2 × 256 B more).
RESULT_BYTES_PER_DIR_FREQ = 5 * 4 * 2 * 2 * 16
#: Bytes per direction: the ray-grid plan (17 float64/int64), the θ × φ mesh grid and the
#: per-direction temporaries of the plan and of the phase-reference factor.
PLAN_BYTES_PER_DIR = 40 * 8
#: Fixed planning memory: the bounded projection blocks of :func:`rcs_solver.grid.plan_directions`.
PLAN_FIXED_BYTES = 4 * 8 * (1 << 20)
#: Share of the available memory a request may use (the rest: Mitsuba, Dr.Jit, the OS).
MEMORY_FRACTION = 0.8
GIB = float(1 << 30)


def available_memory_bytes() -> float | None:
    """Memory this process may still allocate: MemAvailable of /proc/meminfo (else the free
    physical pages), capped by the cgroup's memory.max − memory.current where one is set.
    ``None`` when the platform says nothing."""
    avail = None
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = float(line.split()[1]) * 1024.0
                    break
    except OSError:
        pass
    if avail is None:
        try:
            avail = float(os.sysconf("SC_AVPHYS_PAGES")) * float(os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            avail = None
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            used = float(Path("/sys/fs/cgroup/memory.current").read_text().strip())
            room = float(limit) - used
            avail = room if avail is None else min(avail, room)
    except (OSError, ValueError):
        pass
    return avail


def request_memory_bytes(n_directions: int, n_freq: int, max_rays_per_batch: int) -> float:
    """Estimated peak memory of a solve (bytes), before anything is allocated.

    Result arrays: directions × frequencies × :data:`RESULT_BYTES_PER_DIR_FREQ`; planning:
    directions × :data:`PLAN_BYTES_PER_DIR` + :data:`PLAN_FIXED_BYTES`; the accumulator of one
    batch (at most ``max_rays_per_batch`` directions, float64 sums and their host copy). The
    rays themselves are streamed in batches and need no memory that grows with the request.
    """
    n_dir = float(n_directions)
    n_f = float(n_freq)
    batch_dirs = min(n_dir, float(max_rays_per_batch))
    return (n_dir * n_f * RESULT_BYTES_PER_DIR_FREQ + n_dir * PLAN_BYTES_PER_DIR
            + PLAN_FIXED_BYTES + 2.0 * batch_dirs * n_f * 4 * 2 * 2 * 16)


def check_request_memory(n_theta: int, n_phi: int, n_freq: int, max_rays_per_batch: int,
                         available_bytes: float | None = None) -> float:
    """Refuse (:class:`InputError` on ``--theta-deg/--phi-deg``) a request whose estimated
    memory exceeds :data:`MEMORY_FRACTION` of the available memory; return the estimate."""
    need = request_memory_bytes(n_theta * n_phi, n_freq, max_rays_per_batch)
    avail = available_memory_bytes() if available_bytes is None else float(available_bytes)
    if avail is not None and need > MEMORY_FRACTION * avail:
        raise InputError(
            "--theta-deg/--phi-deg",
            f"the request needs about {need / GIB:.3g} GiB and this machine has "
            f"{avail / GIB:.3g} GiB available (at most {MEMORY_FRACTION:.0%} may be used): "
            "ask for fewer directions or frequencies, or split the pattern",
            f"{n_theta} θ × {n_phi} φ × {n_freq} frequencies")
    return need


@functools.cache
def git_commit() -> str:
    """The repository's commit, or 'unknown' (not a git checkout, no commits yet); asked once
    per process."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


@functools.cache
def package_version() -> str:
    try:
        from importlib.metadata import version

        return version("cornercal")
    except Exception:
        return "unknown"


@dataclass
class Solution:
    """The numbers of a solve before they become a Dataset (numpy only, no xarray).

    ``s_order``: complex (order bucket 1, 2, 3, 4+; freq; theta; phi; rx; tx) scattering
    amplitudes in m; ``orders``: the buckets summed into ``S``; ``n_rays``: (theta, phi) ray
    tubes launched; ``attrs``: provenance attributes. :meth:`dataset` gives the xarray Dataset
    of :func:`solve`, :meth:`records` the JSON records of ``cornercal rcs --json`` (the same
    numbers: both go through :func:`rcs_solver.dataset.total_amplitude`).

    ``s_edge`` (issue 22): None (no edge model: everything as before), or the fringe field of
    the free edges (``edges="mec"``) in the layout of ``s_order``, bucketed by the bounce order
    of the field that lights the edge. It is a bucket of its own: ``s_order`` stays the PO,
    and ``S`` = PO + edge over the selected orders.
    """

    freq_hz: np.ndarray
    theta_rad: np.ndarray
    phi_rad: np.ndarray
    s_order: np.ndarray
    orders: tuple[int, ...]
    n_rays: np.ndarray
    attrs: dict
    s_edge: np.ndarray | None = None

    def total(self) -> np.ndarray:
        """S (freq, theta, phi, rx, tx): the selected orders' PO plus, with an edge model, their
        edge bucket."""
        s = total_amplitude(self.s_order, self.orders)
        return s if self.s_edge is None else s + total_amplitude(self.s_edge, self.orders)

    def dataset(self) -> xr.Dataset:
        """The Dataset, its provenance completed (package version and git commit are looked
        up here, not in the solve: ``rcs --json`` needs neither, and the lookup costs start-up
        time)."""
        attrs = {key: (package_version() if key == "package_version" else git_commit()
                       if key == "git_commit" else value) for key, value in self.attrs.items()}
        return make_dataset(self.freq_hz, self.theta_rad, self.phi_rad, self.s_order,
                            self.orders, self.n_rays, attrs, s_edge=self.s_edge)

    def records(self) -> list[dict]:
        """The JSON records, each saying which engine ran (``"method"``: rays or beams).

        With an edge model (``s_edge``), ``<ch>_dbsm``/``<ch>_m2`` are PO + edge, and each record
        adds ``"edges"``, the edge bucket alone (``edge_<ch>_dbsm``, ``edge_<ch>_m2``) and the PO
        alone (``po_<ch>_dbsm``, ``po_<ch>_m2``); without one the records are as before."""
        method = self.attrs.get("method")
        po = total_amplitude(self.s_order, self.orders)
        if self.s_edge is None:
            sigma = np.abs(po) ** 2
            return [{**rec, "method": method} for rec in
                    records_from_arrays(self.freq_hz, self.theta_rad, self.phi_rad, sigma)]
        edge = total_amplitude(self.s_edge, self.orders)
        args = (self.freq_hz, self.theta_rad, self.phi_rad)
        out = []
        for rec, rec_po, rec_edge in zip(records_from_arrays(*args, np.abs(po + edge) ** 2),
                                         records_from_arrays(*args, np.abs(po) ** 2),
                                         records_from_arrays(*args, np.abs(edge) ** 2),
                                         strict=True):
            extra = {"edges": self.attrs.get("edges", "mec")}
            for key in ("dbsm", "m2"):
                for ch in ("VV", "HH", "VH", "HV"):
                    extra[f"edge_{ch}_{key}"] = rec_edge[f"{ch}_{key}"]
                for ch in ("VV", "HH", "VH", "HV"):
                    extra[f"po_{ch}_{key}"] = rec_po[f"{ch}_{key}"]
            out.append({**rec, "method": method, **extra})
        return out


def solve(mesh: trimesh.Trimesh | TargetScene, freq_hz, theta_rad, phi_rad, *,
          rays_per_wavelength: float = DEFAULT_RAYS_PER_WAVELENGTH,
          max_bounces: int = DEFAULT_MAX_BOUNCES, orders: Sequence[int] | None = None,
          variant: str | None = None, max_rays_per_batch: int | None = None,
          target_attrs: dict | None = None, stats: dict | None = None,
          timings: dict | None = None) -> xr.Dataset:
    """Monostatic scattering matrix of a PEC mesh on the grid ``theta_rad × phi_rad``.

    The xarray Dataset of :func:`solve_arrays` (same arguments; see there).
    """
    return solve_arrays(mesh, freq_hz, theta_rad, phi_rad,
                        rays_per_wavelength=rays_per_wavelength, max_bounces=max_bounces,
                        orders=orders, variant=variant, max_rays_per_batch=max_rays_per_batch,
                        target_attrs=target_attrs, stats=stats, timings=timings).dataset()


def solve_arrays(mesh, freq_hz, theta_rad, phi_rad, *,
                 rays_per_wavelength: float = DEFAULT_RAYS_PER_WAVELENGTH,
                 max_bounces: int = DEFAULT_MAX_BOUNCES, orders: Sequence[int] | None = None,
                 variant: str | None = None, max_rays_per_batch: int | None = None,
                 target_attrs: dict | None = None, stats: dict | None = None,
                 timings: dict | None = None, skip: tuple[str, ...] = (),
                 coating=None) -> Solution:
    """Monostatic scattering matrix of a PEC mesh on the grid ``theta_rad × phi_rad``, as a
    :class:`Solution` (numpy; no xarray import, for the command line's JSON path).

    Parameters
    ----------
    mesh: target mesh, vertices in metres in the reflector frame: a trimesh, any object with
        ``vertices`` (n, 3) and ``faces`` (m, 3) arrays (:class:`rcs_solver.scene.MeshArrays`),
        or a prebuilt scene.
    freq_hz: frequency or frequencies (Hz, > 0). Rays are traced once and summed per frequency.
    theta_rad, phi_rad: radar directions r̂(θ, φ) (CONVENTIONS.md); the result has both dims.
    rays_per_wavelength: ray-tube density at the highest frequency (rays per λ_min, each axis).
    max_bounces: most PEC reflections followed per ray.
    orders: bounce-order buckets (1, 2, 3, 4 = four or more) summed into ``S``; all by default.
        ``S_order`` always holds every bucket.
    variant: Mitsuba variant (default: :func:`rcs_solver.variant.select_variant`).
    max_rays_per_batch: rays per launch (memory bound), default 2^22 (LLVM; 2^20 to 2^21 for
        small solves, :func:`default_rays_per_batch`) / 2^24 (CUDA).
    target_attrs: extra provenance attributes (target parameters) copied into the Dataset.
    stats: if a dict is given, it receives counters (rays, casts, shadow tests, hits, seconds).
    timings: if a dict is given, the solve is profiled: it receives seconds per stage
        (:data:`rcs_solver.tracer.PROFILE_STAGES` plus ``host_planning`` and ``host_finish``),
        each stage evaluated on its own (slower than a normal solve; for the benchmark's split).
    skip: profiling only (the result is then wrong): parts of the fused kernels to leave out,
        among :data:`rcs_solver.tracer.SKIPPABLE`.
    coating: a :class:`geometry.coating.Coating` of the mesh's triangles (issue 24): hits on
        coated triangles reflect and radiate with their stack's Γ (:mod:`rcs_solver.ray_layers`).
        The rays are then traced once per frequency (Γ depends on it), not once for all.
    """
    freq = validate_frequencies(freq_hz)
    theta, phi = validate_angles(theta_rad, phi_rad)
    rpw, mb, sel = validate_settings(rays_per_wavelength, max_bounces, orders)
    chosen = variant_mod.select_variant(variant)
    cuda = variant_mod.is_cuda(chosen)
    chosen_batch = max_rays_per_batch
    if max_rays_per_batch is None:
        max_rays_per_batch = DEFAULT_MAX_RAYS_CUDA if cuda else DEFAULT_MAX_RAYS_LLVM
    if int(max_rays_per_batch) < 1:
        raise InputError("max_rays_per_batch", "must be >= 1", max_rays_per_batch)
    check_request_memory(len(theta), len(phi), len(freq), int(max_rays_per_batch))

    import drjit as dr
    import mitsuba as mi

    t_start = time.perf_counter()
    target = mesh if isinstance(mesh, TargetScene) else build_scene(mesh)
    face_stack = None
    if coating is not None and coating.any:
        if isinstance(mesh, TargetScene):
            face_stack = np.asarray(coating.face_stack)
        else:
            face_stack = np.asarray(coating.kept(check_mesh_kept(mesh)[2]).face_stack)
        if len(face_stack) != target.n_faces:
            raise InputError("coating", f"has {len(face_stack)} triangle stacks for a mesh of "
                             f"{target.n_faces} triangles", len(face_stack))
        resolved = coating.resolved(freq)
    spacing_m = C0_M_PER_S / float(freq.max()) / rpw
    th_grid, ph_grid = np.meshgrid(theta, phi, indexing="ij")
    plan = plan_directions(th_grid.ravel(), ph_grid.ravel(), target.projection_points_m,
                           spacing_m)
    if chosen_batch is None:
        max_rays_per_batch = default_rays_per_batch(plan.total_rays, cuda)
    k = 2.0 * math.pi * freq / C0_M_PER_S
    launch_offset = 1.05 * target.radius_m + 10.0 * target.offset_m
    launch_offset_dev = dr.opaque(mi.Float, launch_offset)
    offset_dev = dr.opaque(mi.Float, target.offset_m)

    sums = np.zeros((plan.n_directions, len(freq), 4, 2, 2), dtype=np.complex128)
    counters = {"rays": 0, **dict.fromkeys(TRACE_COUNTERS, 0), "batches": 0}
    if timings is not None:
        timings["host_planning"] = time.perf_counter() - t_start
    # bare metal: one trace for every frequency; coated: one trace per frequency (its Γ table)
    passes = [(slice(None), None)] if face_stack is None else [
        (slice(f, f + 1), RayMaterial.build(face_stack, at_frequency(resolved, f), freq[f]))
        for f in range(len(freq))]
    for batch in batches(plan, int(max_rays_per_batch)):
        for freqs, material in passes:
            t_host = time.perf_counter()
            dirs = batch_directions(plan, batch)
            acc = Accumulator(batch.n_dirs, k[freqs], cuda)
            if timings is not None:
                timings["host_planning"] += time.perf_counter() - t_host

            def on_hits(hits, acc=acc):
                acc.add_hits(hits, launch_offset_dev)

            result = trace_batch(target, batch, dirs, mb, on_hits, launch_offset_dev,
                                 offset_dev, timings=timings, skip=tuple(skip),
                                 material=material)
            t_host = time.perf_counter()
            sums[batch.dir_start:batch.dir_stop, freqs] += acc.to_numpy()
            if timings is not None:
                timings["host_finish"] = timings.get("host_finish", 0.0) + \
                    time.perf_counter() - t_host
            for key in TRACE_COUNTERS:
                counters[key] += result[key]
        counters["rays"] += batch.n_rays
        counters["batches"] += 1
    t_host = time.perf_counter()
    s_dir = radiation.finish(sums, k, plan.r_hat, target.center_m)
    # (dir, freq, bucket, rx, tx) -> (bucket, freq, theta, phi, rx, tx)
    s_order = s_dir.reshape(len(theta), len(phi), len(freq), 4, 2, 2).transpose(3, 2, 0, 1, 4, 5)
    elapsed = time.perf_counter() - t_start
    if timings is not None:
        timings["host_finish"] = timings.get("host_finish", 0.0) + \
            time.perf_counter() - t_host
    counters["seconds"] = elapsed
    if stats is not None:
        stats.update(counters)

    attrs = solution_attrs(
        "rays", "shooting and bouncing rays with physical-optics re-radiation at every hit "
        "(Ling, Chou & Lee 1989), exact footprint integral, shadow rays",
        mb, sel, target.n_faces, elapsed, target_attrs, title="cornercal PO-SBR monostatic RCS",
        mitsuba_variant=chosen, mitsuba_version=mi.__version__, drjit_version=dr.__version__,
        rays_per_wavelength=rpw, ray_spacing_m=spacing_m,
        max_rays_per_batch=int(max_rays_per_batch), rays_total=counters["rays"],
        hits_total=counters["hits"], **(coating.attrs() if face_stack is not None else {}))
    n_rays = plan.n_rays.reshape(len(theta), len(phi))
    return Solution(freq, theta, phi, s_order, sel, n_rays, attrs)


def at_frequency(resolved_stacks, f: int) -> list:
    """Resolved stacks (:meth:`geometry.coating.Coating.resolved`) cut to frequency ``f``."""
    return [([(eps[f:f + 1], mu[f:f + 1], thickness, sheet)
              for eps, mu, thickness, sheet in layers], half) for layers, half in resolved_stacks]


def solution_attrs(method: str, description: str, max_bounces: int, orders, n_faces: int,
                   solve_seconds: float, target_attrs: dict | None, *,
                   title: str = "cornercal PO monostatic RCS", **engine_attrs) -> dict:
    """The attributes every :class:`Solution` carries, whichever engine made it: the engine
    (``method``: "rays" or "beams", and one sentence of what it does), the conventions
    (CONVENTIONS.md: exp(+jωt), phase at the frame's origin, V = θ̂ and H = φ̂), the bounce
    limit and orders kept, the mesh's face count, the solve's wall seconds, the engine's own
    keys (``engine_attrs``), and each ``target_attrs`` item as ``target_<key>`` (non-scalars
    as text). ``package_version`` and ``git_commit`` are filled in by :meth:`Solution.dataset`.
    """
    attrs = {
        "title": title,
        "method": method,
        "method_description": description,
        "package_version": None,
        "git_commit": None,
        "max_bounces": int(max_bounces),
        "orders": ",".join(str(o) for o in orders),
        "time_convention": "exp(+j omega t)",
        "phase_reference": "origin of the reflector frame",
        "polarization_basis": "V=theta_hat, H=phi_hat (rx and tx)",
        "n_faces": int(n_faces),
        **engine_attrs,
        "solve_seconds": float(solve_seconds),
    }
    for key, value in (target_attrs or {}).items():
        attrs[f"target_{key}"] = value if isinstance(value, str | int | float) else str(value)
    return attrs


#: The engines a caller may ask for (``--method``); ``auto`` picks one per target.
METHODS = ("rays", "beams", "auto")
DEFAULT_METHOD = "auto"


def validate_method(method) -> str:
    """``rays``, ``beams`` or ``auto`` (the ``--method`` option)."""
    if method not in METHODS:
        raise InputError("--method", f"must be one of {', '.join(METHODS)}", method)
    return str(method)


#: Relative grid of :func:`distinct_planes_bound` (far coarser than the 1e-9 coplanarity
#: tolerance of :mod:`rcs_solver.beams_faces`, so one plane is never split by rounding noise).
PLANE_KEY_REL = 1e-6
#: One plane's triangles can fall into at most 2⁴ cells of that grid (3 normal components and
#: the offset each on either side of a cell boundary), twice more for the sign of n̂ where n̂ is
#: nearly perpendicular to the reference vector: so more than 32 × the part limit of cells
#: proves more planes than parts allowed.
PLANE_KEY_SLACK = 32


def distinct_planes_bound(vertices_m: np.ndarray, faces: np.ndarray) -> int:
    """Number of distinct (n̂, n̂·x) cells, on a grid of :data:`PLANE_KEY_REL`, that the
    triangles' planes fall in: at most :data:`PLANE_KEY_SLACK` × the number of planes, and at
    least the number of planes at 1e-6 resolution. A cheap screen (one ``np.unique``) before
    the exact merge of :func:`rcs_solver.beams_faces.planar_parts`, which costs seconds on a
    curved mesh of 10⁴ triangles."""
    tri = np.asarray(vertices_m, float)[np.asarray(faces)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n *= np.where(n @ np.array([1.0, math.pi / 10.0, math.e / 100.0]) < 0, -1.0, 1.0)[:, None]
    size = max(float(np.ptp(tri.reshape(-1, 3), axis=0).max()), 1e-300)
    h = np.einsum("ij,ij->i", n, tri[:, 0]) / size
    keys = np.round(np.column_stack([n, h]) / PLANE_KEY_REL).astype(np.int64)
    return int(len(np.unique(keys, axis=0)))


def beam_parts(mesh, free_form: bool = False, coating=None):
    """``(parts, None)`` when the exact beam engine (:mod:`rcs_solver.beams`) applies to
    ``mesh``, else ``(None, reason)``: why not, one phrase.

    It applies to a mesh (vertices in m, not a prebuilt :class:`TargetScene`) whose triangles
    merge into at most :data:`rcs_solver.beams.MAX_PARTS` convex flat plate parts
    (:func:`rcs_solver.beams_faces.planar_parts`) and that stands for no free-form surface:
    ``free_form`` is the caller's word that the facets only approximate a curved one (plate
    bow, flatness zone, roughness), for which the ray engine's faceted model is the one meant.
    A sphere or any curved mesh has one part per triangle and fails the part count. A
    ``coating`` (:class:`geometry.coating.Coating`) must give each flat part one stack.
    """
    if free_form:
        return None, ("does not apply to a free-form surface (bow, flatness, roughness): its "
                      "facets only approximate the curved plates")
    if isinstance(mesh, TargetScene):
        return None, "needs the target's mesh, not a prebuilt ray-tracing scene"
    from rcs_solver.beams import MAX_PARTS
    from rcs_solver.beams_faces import part_labels, part_refusal, planar_parts

    vertices, faces, keep = check_mesh_kept(mesh)
    planes = distinct_planes_bound(vertices, faces)
    if planes > PLANE_KEY_SLACK * MAX_PARTS:  # clearly curved: spare planar_parts' cost
        return None, (f"takes at most {MAX_PARTS} flat convex plate parts and this target's "
                      f"{len(faces)} triangles lie in about {planes} planes: a curved surface "
                      "has one per triangle")
    parts = planar_parts(vertices, faces)
    reason = part_refusal(parts, MAX_PARTS)
    if reason is None and coating is not None and coating.any:
        if part_labels(parts, vertices, faces, coating.kept(keep).face_stack) is None:
            reason = "needs one layer stack per flat plate part, and a part here carries two"
    return (None, reason) if reason is not None else (parts, None)


def resolve_method(mesh, method: str = DEFAULT_METHOD, free_form: bool = False,
                   coating=None):
    """``(engine, parts)``: the engine that solves ``mesh`` under ``method`` ("rays" or
    "beams") and, for beams, the planar parts it traces (else None).

    ``auto``: beams where :func:`beam_parts` says it applies, rays otherwise; ``beams`` on a
    target it does not apply to is refused (:class:`InputError` naming ``--method`` and why).
    """
    method = validate_method(method)
    if method == "rays":
        return "rays", None
    parts, reason = beam_parts(mesh, free_form, coating)
    if parts is not None:
        return "beams", parts
    if method == "beams":
        raise InputError("--method", f"beams {reason}; use --method rays or auto", "beams")
    return "rays", None


def solve_method(mesh, freq_hz, theta_rad, phi_rad, *, method: str = DEFAULT_METHOD,
                 free_form: bool = False,
                 rays_per_wavelength: float = DEFAULT_RAYS_PER_WAVELENGTH,
                 max_bounces: int = DEFAULT_MAX_BOUNCES, orders: Sequence[int] | None = None,
                 variant: str | None = None, max_rays_per_batch: int | None = None,
                 target_attrs: dict | None = None, stats: dict | None = None,
                 threads: int | None = None, coating=None, edges: str = "none") -> Solution:
    """The :class:`Solution` of the engine ``method`` picks (:func:`resolve_method`):
    :func:`rcs_solver.beams.solve_beams` (exact, flat plates; ``rays_per_wavelength``,
    ``variant`` and ``max_rays_per_batch`` do not apply and are ignored) or
    :func:`solve_arrays` (``threads`` is then ignored: Dr.Jit has its own). Either way
    ``attrs["method"]`` names the engine that ran. ``coating``: layer stacks on the plates
    (:class:`geometry.coating.Coating`, issue 24), for either engine. ``edges``: "none" or
    "mec" (equivalent edge currents of the free plate edges, issue 22; beams only — the rays
    refuse it, :func:`check_edges_engine`)."""
    edges = validate_edges(edges)
    engine, parts = resolve_method(mesh, method, free_form, coating)
    check_edges_engine(edges, engine)
    if engine == "beams":
        from rcs_solver.beams import solve_beams

        return solve_beams(mesh, freq_hz, theta_rad, phi_rad, max_bounces=max_bounces,
                           orders=orders, target_attrs=target_attrs, stats=stats, parts=parts,
                           threads=threads, coating=coating, edges=edges)
    return solve_arrays(mesh, freq_hz, theta_rad, phi_rad,
                        rays_per_wavelength=rays_per_wavelength, max_bounces=max_bounces,
                        orders=orders, variant=variant, max_rays_per_batch=max_rays_per_batch,
                        target_attrs=target_attrs, stats=stats, coating=coating)


def validate_edges(edges) -> str:
    """``none`` or ``mec`` (the ``--edges`` option; :mod:`rcs_solver.edges`)."""
    from rcs_solver.edges import validate_edges as check

    return check(edges)


def check_edges_engine(edges: str, engine: str) -> None:
    """Refuse ``--edges mec`` where the engine that runs is the rays (no edge currents there
    yet): :class:`InputError` naming ``--edges``."""
    if edges == "mec" and engine != "beams":
        raise InputError("--edges", "mec needs the beam engine (flat-plate targets, --method "
                         "beams or auto); the ray engine has no edge currents yet", edges)


def solve_deg(mesh, freq_hz, theta_deg, phi_deg, **kwargs) -> xr.Dataset:
    """:func:`solve` with the angles in degrees (for scripts and the command line)."""
    return solve(mesh, freq_hz, np.radians(np.asarray(theta_deg, float)),
                 np.radians(np.asarray(phi_deg, float)), **kwargs)

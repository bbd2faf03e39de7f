"""`cornercal rcs`, `cornercal pattern` and `cornercal bench`: the PO-SBR solver at the edge.

Degrees, GHz-free Hz values and ranges live here; :mod:`rcs_solver` gets SI. Every geometry
option of `cornercal geometry` applies (shared from :mod:`reports.commands.target_options`);
``--mesh FILE --unit mm`` replaces ``--target`` for a user's model.

Value lists: ``--freq``, ``--theta-deg`` and ``--phi-deg`` take one number, a comma list
(``76e9,77e9``) or an inclusive range ``START:STOP:STEP`` (``0:90:1`` is 91 values).

``rcs --batch requests.jsonl`` answers many requests in one process (one JSON object per line,
keys = the options of ``rcs``; :mod:`reports.commands.rcs_batch`). Start-up matters here (CI
calls cornercal hundreds of times): numpy, Mitsuba and the solver are imported inside the
commands, never at module level, and a generated zero-thickness target is meshed with numpy
alone (:func:`geometry.fast_mesh.plate_arrays`), without trimesh; ``rcs`` prints its JSON
without building an xarray Dataset.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from geometry.errors import InputError
from reports.commands.coating_options import (
    CoatingOpt,
    CoatingPlatesOpt,
    CoverDistanceOpt,
    CoverOpt,
    CoverSizeOpt,
    CoverTiltOpt,
    PoolOpt,
    TemperatureOpt,
    coating_request,
    cover_request,
)
from reports.commands.engine_options import (
    SchedulerOpt,
    WorkersOpt,
    check_engine_options,
    engine_for,
)
from reports.commands.progress import QuietOpt, Reporter
from reports.commands.quantities import ANGLE, FREQUENCY, value_list
from reports.commands.target_options import (
    BowOpt,
    CorrOpt,
    DefectSeedOpt,
    FlatnessOpt,
    FoldOpt,
    LegOpt,
    LegsOpt,
    MeshOpt,
    PoseOpt,
    RadiusOpt,
    RoughnessOpt,
    SeamOpt,
    SizeOpt,
    SkewOpt,
    TargetOpt,
    ThicknessOpt,
    UnitOpt,
    defects_from_options,
    target_from_options,
)

if TYPE_CHECKING:
    import numpy as np

BORESIGHT_THETA_DEG = "54.7356103172"

FreqOpt = Annotated[str, typer.Option(
    "--freq", help="Frequency: bare numbers in Hz (77e9) or with a unit (77GHz; Hz, kHz, MHz, "
                   "GHz): value, comma list or START:STOP:STEP (inclusive, 76GHz:81GHz:1GHz).")]
ThetaOpt = Annotated[str, typer.Option(
    "--theta-deg", help="θ from +z: bare numbers in degrees, or with a unit (deg, rad, mrad, "
                        "arcmin): value, comma list or START:STOP:STEP.")]
PhiOpt = Annotated[str, typer.Option(
    "--phi-deg", help="φ from +x: bare numbers in degrees, or with a unit (deg, rad, mrad, "
                      "arcmin): value, comma list or START:STOP:STEP.")]
RpwOpt = Annotated[float, typer.Option(
    "--rays-per-wavelength", help="Ray-tube density per wavelength at the highest frequency "
                                  "(rays only: ignored when beams run, which have no ray "
                                  "grid).")]
MethodOpt = Annotated[str, typer.Option(
    "--method", help="Engine: rays (shooting and bouncing rays, any mesh), beams (exact "
                     "polygon beams: flat-plate targets of at most 64 convex plate parts, no "
                     "bow, flatness or roughness) or auto (beams where they apply, else "
                     "rays). The JSON records and the dataset's 'method' say which ran.")]
BouncesOpt = Annotated[int, typer.Option(
    "--bounces", help="Most reflections followed per ray or beam (1 to 50).")]
OrdersOpt = Annotated[str | None, typer.Option(
    "--orders", help="Keep only these bounce orders, e.g. 3 or 2,3 (4 = four or more; "
                     "default: all).")]
EdgesOpt = Annotated[str, typer.Option(
    "--edges", help="Edge diffraction: none (PO only, as before) or mec (Michaeli's fringe "
                    "equivalent edge currents on the lit free plate edges; beams only, bare "
                    "metal, no --cover). With mec the JSON records add the edge term alone "
                    "(edge_VV_dbsm, ...) and the PO alone (po_VV_dbsm, ...); VV_dbsm etc. are "
                    "then PO + edge.")]
VariantOpt = Annotated[str | None, typer.Option(
    "--variant", help="Mitsuba variant of the rays: llvm_ad_rgb (CPU) or cuda_ad_rgb (GPU); "
                      "default: $CORNERCAL_VARIANT, else cuda_ad_rgb if a GPU works, else "
                      "llvm_ad_rgb; the beams need none.")]


#: The unit of each value-list option's bare numbers (reports.commands.quantities).
VALUE_UNITS = {"--freq": (FREQUENCY, "Hz"), "--theta-deg": (ANGLE, "deg"),
               "--phi-deg": (ANGLE, "deg")}
#: Smallest target, in wavelengths at the lowest frequency, that PO applies to: below this
#: the request is refused (it is almost always a unit slip, ``--freq 77`` meant as GHz).
MIN_SIZE_WAVELENGTHS = 2.0


def parse_values(parameter: str, text: str) -> np.ndarray:
    """One value, a comma list, or an inclusive ``START:STOP:STEP`` range, as floats in the
    option's bare unit (Hz, degrees); values may carry units (``77GHz``, ``1deg``)."""
    import numpy as np

    dim, bare = VALUE_UNITS.get(parameter, (FREQUENCY, "Hz"))
    return np.array(value_list(parameter, text, dim, bare), dtype=float)


def _short(x: float) -> str:
    """``3.9e6`` rather than ``3.9e+06``."""
    return f"{x:.2g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def check_electrical_size(radius_m: float, freq_hz, freq_text: str) -> None:
    """Refuse a target smaller than :data:`MIN_SIZE_WAVELENGTHS` wavelengths at the lowest
    frequency (``radius_m``: its bounding-sphere radius), with a hint at the likely unit slip."""
    from rcs_solver.api import C0_M_PER_S  # = scipy.constants.c, without scipy's import time

    f_min = float(min(freq_hz))
    wavelength = C0_M_PER_S / f_min
    size = 2.0 * radius_m
    if size >= MIN_SIZE_WAVELENGTHS * wavelength:
        return
    hint = "physical optics needs a target of at least 2 wavelengths"
    if f_min < 1e6:
        hint += f"; did you mean {f_min:g}GHz?"
    raise InputError("--freq", f"at {f_min:.4g} Hz λ = {_short(wavelength)} m, and the target is "
                     f"{size:.3g} m across (< {MIN_SIZE_WAVELENGTHS:g} λ); {hint}", freq_text)


def parse_orders(text: str | None) -> list[int] | None:
    if text is None:
        return None
    try:
        return [int(v) for v in text.split(",")]
    except ValueError:
        raise InputError("--orders", "takes bounce orders among 1, 2, 3, 4, e.g. 3 or 2,3",
                         text) from None


#: Scenes of the targets solved in this process (``rcs --batch``: each target built once).
_SCENES: dict = {}


def _scene_cache():
    from rcs_solver.scene import SceneCache

    if "cache" not in _SCENES:
        _SCENES["cache"] = SceneCache()
    return _SCENES["cache"]


def _solver_mesh(choice):
    """The mesh handed to the solver: bare numpy arrays for a generated zero-thickness target
    other than the sphere (no trimesh import), else the target's mesh (CAD, icosphere, file)."""
    spec = choice.target
    if spec is not None and choice.defects is not None:  # bowed, flat-zone, rough, seam-cut
        from geometry.defects import defect_arrays
        from rcs_solver.scene import MeshArrays

        return MeshArrays(*defect_arrays(spec, choice.defects)[:2])
    if spec is not None and choice.kind != "sphere" and spec.thickness_m == 0:
        from geometry.fast_mesh import plate_arrays
        from rcs_solver.scene import MeshArrays

        return MeshArrays(*plate_arrays(spec.plates()))
    return choice.mesh()


#: Beam-engine plans of the targets seen in this process (``rcs --batch``), by target key.
_PLANS: dict = {}
MAX_PLANS = 8


def _target_key(target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg, radius, mesh,
                unit, defects=None):
    """(key, choice): the cache key of the target the options describe (None: not cached) and,
    unless the key names a mesh file, its validated :class:`TargetChoice`."""
    from reports.commands.target_options import TARGETS

    if (mesh is not None and defects is None and target in TARGETS and unit is not None
            and Path(mesh).is_file()):
        st = Path(mesh).stat()
        return ("mesh", str(Path(mesh).resolve()), unit, st.st_size, st.st_mtime_ns,
                target), None
    choice = target_from_options(target, leg, legs, skew_deg, thickness, pose_deg, size,
                                 fold_deg, radius, mesh, unit, defects=defects)
    if choice.target is None:  # a mesh read without a declared unit (STEP carries its own)
        return None, choice
    return ("target", choice.kind, repr(choice.target), choice.source, repr(defects)), choice


def _free_form(defects) -> bool:
    """Whether the plate defects make the plates curved (bow, flatness zone, roughness; a seam
    gap only trims them flat)."""
    return defects is not None and (any(h != 0 for h in defects.bow_m)
                                    or defects.flatness_m != 0 or defects.roughness_rq_m != 0)


def _beam_plan(method, target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg,
               radius, mesh, unit, defects=None):
    """``None`` when ``method`` ("beams" or "auto") falls to the rays, else (mesh, planar
    parts, bounding radius in m, provenance attrs) for :func:`rcs_solver.beams.solve_beams`;
    cached per target. ``--method beams`` on a target beams do not apply to: InputError."""
    import numpy as np

    from rcs_solver.api import beam_parts
    from rcs_solver.scene import bounding_sphere

    key, choice = _target_key(target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg,
                              radius, mesh, unit, defects)
    plan = _PLANS.get(key) if key is not None else None
    if plan is None:
        if choice is None:
            choice = target_from_options(target, leg, legs, skew_deg, thickness, pose_deg,
                                         size, fold_deg, radius, mesh, unit, defects=defects)
        solver_mesh = _solver_mesh(choice)
        parts, reason = beam_parts(solver_mesh, _free_form(defects))
        attrs = {"kind": choice.kind, "source": choice.source}
        if choice.target is not None:
            attrs["spec"] = repr(choice.target)
        radius_m = bounding_sphere(np.asarray(solver_mesh.vertices, float))[1] \
            if parts is not None else None
        plan = (solver_mesh, parts, reason, radius_m, attrs)
        if key is not None:
            if len(_PLANS) >= MAX_PLANS:
                _PLANS.pop(next(iter(_PLANS)))
            _PLANS[key] = plan
    solver_mesh, parts, reason, radius_m, attrs = plan
    if parts is None:
        if method == "beams":
            raise InputError("--method", f"beams {reason}; use --method rays or auto", "beams")
        return None
    return solver_mesh, parts, radius_m, attrs


def _target_scene(target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg, radius,
                  mesh, unit, chosen_variant: str, defects=None):
    """(scene, provenance attrs) of the target the options describe, from the process's cache
    when the same target (parameters; or file, unit, size and modification time) was solved
    before under the same variant."""
    from rcs_solver.scene import build_scene

    def build(choice):
        attrs = {"kind": choice.kind, "source": choice.source}
        if choice.target is not None:
            attrs["spec"] = repr(choice.target)
        return build_scene(_solver_mesh(choice)), attrs

    key, choice = _target_key(target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg,
                              radius, mesh, unit, defects)
    if key is None:
        return build(choice)
    if choice is None:  # a mesh file: read only when its scene is not cached
        return _scene_cache().get(key, chosen_variant, lambda: build(target_from_options(
            target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg, radius, mesh,
            unit)))
    return _scene_cache().get(key, chosen_variant, lambda: build(choice))


def _join(parts: list, axis: int):
    """The :class:`rcs_solver.api.Solution` of chunks solved along θ (``axis`` 0) or φ (1):
    arrays joined in order, counters summed, every other attribute the first chunk's."""
    import numpy as np

    from rcs_solver.api import Solution

    if len(parts) == 1:
        return parts[0]
    first = parts[0]
    attrs = dict(first.attrs)
    for key in ("solve_seconds", "rays_total", "hits_total", "beam_pieces_total"):
        if key in attrs:
            attrs[key] = type(attrs[key])(sum(p.attrs[key] for p in parts))
    theta = np.concatenate([p.theta_rad for p in parts]) if axis == 0 else first.theta_rad
    phi = np.concatenate([p.phi_rad for p in parts]) if axis == 1 else first.phi_rad
    s_edge = None if first.s_edge is None else \
        np.concatenate([p.s_edge for p in parts], axis=2 + axis)
    if "edge_segments_total" in attrs:
        attrs["edge_segments_total"] = int(sum(p.attrs["edge_segments_total"] for p in parts))
    return Solution(first.freq_hz, theta, phi,
                    np.concatenate([p.s_order for p in parts], axis=2 + axis), first.orders,
                    np.concatenate([p.n_rays for p in parts], axis=axis), attrs, s_edge=s_edge)


def _chunked(solve_chunk, theta_rad, phi_rad, seconds: float, what: str, reporter, name: str,
             dirs_per_chunk: int):
    """``solve_chunk(theta, phi)`` on the whole grid, or, when the estimate ``seconds``
    reaches :data:`reports.commands.progress.SHOW_FROM_S`, on chunks of whole θ rows (or φ
    columns, whichever axis is longer) of about ``dirs_per_chunk`` directions, one bar step
    each. Every direction is solved on its own, so the chunks join into the same result (to
    float64 round-off of the ray batches, 1e-14); the chunking depends on the request alone,
    never on ``--quiet``. ``reporter`` prints the estimate line ``what: about N s`` and the bar
    when the estimate reaches :func:`reports.commands.progress.show_from_s`."""
    from reports.commands.progress import SHOW_FROM_S, Reporter, show_from_s

    if reporter is None or seconds < show_from_s():
        reporter = Reporter(quiet=True)
    if seconds < SHOW_FROM_S and reporter.quiet:
        return solve_chunk(theta_rad, phi_rad)
    reporter.estimate(what, seconds)
    axis = 0 if len(theta_rad) >= len(phi_rad) else 1
    along = theta_rad if axis == 0 else phi_rad
    across = len(phi_rad) if axis == 0 else len(theta_rad)
    step = max(1, int(dirs_per_chunk) // max(across, 1))
    parts = []
    with reporter.bar(len(theta_rad) * len(phi_rad), name, "dir") as bar:
        for a in range(0, len(along), step):
            block = along[a:a + step]
            parts.append(solve_chunk(block, phi_rad) if axis == 0 else
                         solve_chunk(theta_rad, block))
            bar.update(len(block) * across)
    return _join(parts, axis)


def _rays_estimate(scene, freq_hz, theta_rad, phi_rad, rays_per_wavelength, cuda: bool):
    """(seconds, rays in all, rays per direction) of a rays solve: the ray tubes of up to 64
    directions sampled evenly over the grid, planned exactly, times the cost model's rate."""
    import numpy as np

    from rcs_solver.api import C0_M_PER_S
    from rcs_solver.grid import plan_directions
    from reports.commands.progress import rays_seconds

    n_dir = len(theta_rad) * len(phi_rad)
    pick = np.unique(np.linspace(0, n_dir - 1, min(n_dir, 64)).round().astype(np.int64))
    th = np.asarray(theta_rad, float)[pick // len(phi_rad)]
    ph = np.asarray(phi_rad, float)[pick % len(phi_rad)]
    spacing = C0_M_PER_S / float(np.max(freq_hz)) / float(rays_per_wavelength)
    per_dir = float(plan_directions(th, ph, scene.projection_points_m, spacing).total_rays) \
        / len(pick)
    total = per_dir * n_dir
    return rays_seconds(total, cuda), total, per_dir


def _coated_solution(choice, mesh, freq_hz, freq, theta_rad, phi_rad, rays_per_wavelength,
                     bounces, order_list, variant, defects, method, reporter, name, coating):
    """:func:`_solution` for plates under layer stacks (issue 24): the coating of the options
    (``coating``, a :class:`reports.commands.coating_options.CoatingRequest`) or of the mesh
    file's sidecar, on the target's plates; either engine, as ``method`` picks. Not cached
    (every coated request builds its mesh and scene)."""
    import numpy as np

    from rcs_solver import variant as variant_mod
    from rcs_solver.api import check_request_memory, resolve_method
    from rcs_solver.scene import bounding_sphere
    from reports.commands.coating_options import mesh_coating, with_pool
    from reports.commands.progress import beams_seconds

    solver_mesh = _solver_mesh(choice)
    plates = choice.target.plates() if choice.target is not None and \
        hasattr(choice.target, "plates") else None
    coat = mesh_coating(coating, mesh, solver_mesh, plates, _free_form(defects))
    solver_mesh, coat = with_pool(coating, choice.target, solver_mesh, coat)
    attrs = {"kind": choice.kind, "source": choice.source}
    if choice.target is not None:
        attrs["spec"] = repr(choice.target)
    if defects is not None:
        attrs["defects"] = json.dumps(defects.as_dict())
    check_electrical_size(bounding_sphere(np.asarray(solver_mesh.vertices, float))[1],
                          freq_hz, freq)
    check_request_memory(len(theta_rad), len(phi_rad), len(freq_hz), 1)
    engine, parts = resolve_method(solver_mesh, method, _free_form(defects), coat)
    n_dir = len(theta_rad) * len(phi_rad)
    if engine == "beams":
        from rcs_solver.beams import solve_beams

        seconds = beams_seconds(n_dir, bounces)
        what = f"{name}: {n_dir} directions × {bounces} bounce orders (beams, coated)"
        per_chunk = max(256, int(n_dir / max(seconds, 1e-9)))
        return _chunked(lambda th, ph: solve_beams(
            solver_mesh, freq_hz, th, ph, max_bounces=bounces, orders=order_list,
            target_attrs=attrs, parts=parts, coating=coat), theta_rad, phi_rad, seconds, what,
            reporter, name, per_chunk)
    from rcs_solver.api import solve_arrays
    from rcs_solver.scene import build_scene, check_mesh_kept
    from reports.commands.progress import RAYS_PER_S_PER_CORE, count

    chosen = variant_mod.select_variant(variant)
    scene = build_scene(solver_mesh)
    kept = coat.kept(check_mesh_kept(solver_mesh)[2])
    seconds, total, per_dir = _rays_estimate(scene, freq_hz, theta_rad, phi_rad,
                                             rays_per_wavelength, variant_mod.is_cuda(chosen))
    seconds *= len(freq_hz)  # coated: one trace per frequency
    what = (f"{name}: {n_dir} directions × {count(total)} rays × {len(freq_hz)} "
            "frequencies (rays, coated: one trace each)")
    per_chunk = max(1, int(max(4 * RAYS_PER_S_PER_CORE, 1 << 22) / max(per_dir, 1.0)
                           / len(freq_hz)))
    return _chunked(lambda th, ph: solve_arrays(
        scene, freq_hz, th, ph, rays_per_wavelength=rays_per_wavelength, max_bounces=bounces,
        orders=order_list, variant=chosen, target_attrs=attrs, coating=kept), theta_rad,
        phi_rad, seconds, what, reporter, name, per_chunk)


def _solution(target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg, radius, mesh,
              unit, freq, theta_deg, phi_deg, rays_per_wavelength, bounces, orders, variant,
              defects=None, method="auto", reporter=None, name="rcs", coating=None,
              cover=None, edges="none"):
    """:func:`_bare_solution` and, with ``cover`` (a :class:`reports.commands.coating_options.
    CoverRequest`), the same seen through the cover in front of the target's boresight.
    ``edges``: "none" or "mec" (:func:`rcs_solver.api.solve_method`); mec is refused with a
    cover or a coating (not modelled yet)."""
    from rcs_solver.api import validate_edges

    edges = validate_edges(edges)
    if edges == "mec" and cover is not None:
        raise InputError("--edges", "mec is not available with --cover yet (the cover's "
                         "passes act on the PO buckets only); use --edges none", edges)
    sol = _bare_solution(target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg,
                         radius, mesh, unit, freq, theta_deg, phi_deg, rays_per_wavelength,
                         bounces, orders, variant, defects, method, reporter, name, coating,
                         edges)
    if cover is None:
        return sol
    import numpy as np

    from geometry.frame import direction
    from reports.commands.coating_options import covered

    choice = target_from_options(target, leg, legs, skew_deg, thickness, pose_deg, size,
                                 fold_deg, radius, mesh, unit, defects=defects)
    spec = choice.target
    th0, ph0 = spec.boresight_rad if spec is not None and hasattr(spec, "boresight_rad") \
        else (np.arccos(1.0 / np.sqrt(3.0)), np.pi / 4)
    vertices = np.asarray(_solver_mesh(choice).vertices, float)
    temperature = coating.temperature_c if coating is not None else 20.0
    return covered(sol, cover, vertices, direction(th0, ph0), temperature)


def _bare_solution(target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg, radius,
                   mesh, unit, freq, theta_deg, phi_deg, rays_per_wavelength, bounces, orders,
                   variant, defects=None, method="auto", reporter=None, name="rcs",
                   coating=None, edges="none"):
    """Parse and check every option (before any meshing), then solve with the engine
    ``method`` picks (:func:`rcs_solver.api.resolve_method`'s rule; beams need neither Mitsuba
    nor a scene): a :class:`rcs_solver.api.Solution` (numpy, no xarray).

    ``reporter`` (:class:`reports.commands.progress.Reporter`; None: silent): the estimate
    line and a bar per chunk of directions when the solve is long (:func:`_chunked`).
    ``coating``: layers on the plates (:class:`reports.commands.coating_options.
    CoatingRequest`; a ``--mesh`` file's coating sidecar is read without it), solved by
    :func:`_coated_solution`."""
    import numpy as np

    from rcs_solver import variant as variant_mod
    from rcs_solver.api import (
        solve_arrays,
        validate_angles,
        validate_frequencies,
        validate_method,
        validate_settings,
    )

    freq_hz = validate_frequencies(parse_values("--freq", freq))
    theta_rad, phi_rad = validate_angles(np.radians(parse_values("--theta-deg", theta_deg)),
                                         np.radians(parse_values("--phi-deg", phi_deg)))
    order_list = parse_orders(orders)
    validate_settings(rays_per_wavelength, bounces, order_list)  # fail before meshing
    method = validate_method(method)
    from reports.commands.coating_options import sidecar_path

    if coating is not None or (mesh is not None and sidecar_path(mesh).is_file()):
        if edges != "none":
            raise InputError("--edges", "mec is not available on coated plates yet (the edge "
                             "coefficients are those of a bare PEC half-plane); use --edges "
                             "none", edges)
        choice = target_from_options(target, leg, legs, skew_deg, thickness, pose_deg, size,
                                     fold_deg, radius, mesh, unit, defects=defects)
        return _coated_solution(choice, mesh, freq_hz, freq, theta_rad, phi_rad,
                                rays_per_wavelength, bounces, order_list, variant, defects,
                                method, reporter, name, coating)
    plan = None if method == "rays" else _beam_plan(
        method, target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg, radius, mesh,
        unit, defects=defects)
    if plan is not None:
        from rcs_solver.beams import solve_beams

        solver_mesh, parts, radius_m, attrs = plan
        check_electrical_size(radius_m, freq_hz, freq)
        if defects is not None:
            attrs = {**attrs, "defects": json.dumps(defects.as_dict())}
        from rcs_solver.api import check_request_memory
        from reports.commands.progress import beams_seconds

        n_dir = len(theta_rad) * len(phi_rad)
        check_request_memory(len(theta_rad), len(phi_rad), len(freq_hz), 1)  # before chunking
        seconds = beams_seconds(n_dir, bounces)
        what = (f"{name}: {n_dir} directions × {bounces} bounce orders"
                + (f" × {len(freq_hz)} frequencies" if len(freq_hz) > 1 else "") + " (beams)")
        per_chunk = max(256, int(n_dir / max(seconds, 1e-9)))  # about 1 s of work a chunk
        return _chunked(lambda th, ph: solve_beams(
            solver_mesh, freq_hz, th, ph, max_bounces=bounces, orders=order_list,
            target_attrs=attrs, parts=parts, edges=edges), theta_rad, phi_rad, seconds, what,
            reporter, name, per_chunk)
    from rcs_solver.api import check_edges_engine

    check_edges_engine(edges, "rays")
    chosen = variant_mod.select_variant(variant)
    scene, attrs = _target_scene(target, leg, legs, skew_deg, thickness, pose_deg, size,
                                 fold_deg, radius, mesh, unit, chosen, defects=defects)
    check_electrical_size(scene.radius_m, freq_hz, freq)
    if defects is not None:
        attrs = {**attrs, "defects": json.dumps(defects.as_dict())}
    from rcs_solver.api import check_request_memory
    from reports.commands.progress import RAYS_PER_S_PER_CORE, count

    check_request_memory(len(theta_rad), len(phi_rad), len(freq_hz), 1)  # before chunking
    seconds, total, per_dir = _rays_estimate(scene, freq_hz, theta_rad, phi_rad,
                                             rays_per_wavelength, variant_mod.is_cuda(chosen))
    n_dir = len(theta_rad) * len(phi_rad)
    what = (f"{name}: {n_dir} directions × {count(total)} rays"
            + (f" × {len(freq_hz)} frequencies" if len(freq_hz) > 1 else "") + " (rays)")
    per_chunk = max(1, int(max(4 * RAYS_PER_S_PER_CORE, 1 << 22) / max(per_dir, 1.0)))
    return _chunked(lambda th, ph: solve_arrays(
        scene, freq_hz, th, ph, rays_per_wavelength=rays_per_wavelength, max_bounces=bounces,
        orders=order_list, variant=chosen, target_attrs=attrs), theta_rad, phi_rad, seconds,
        what, reporter, name, per_chunk)


def _solve(target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg, radius, mesh, unit,
           freq, theta_deg, phi_deg, rays_per_wavelength, bounces, orders, variant,
           defects=None, method="auto", reporter=None, name="pattern", coating=None,
           cover=None, edges="none"):
    """:func:`_solution` as the xarray Dataset of :func:`rcs_solver.api.solve`."""
    return _solution(target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg, radius,
                     mesh, unit, freq, theta_deg, phi_deg, rays_per_wavelength, bounces, orders,
                     variant, defects=defects, method=method, reporter=reporter,
                     name=name, coating=coating, cover=cover, edges=edges).dataset()


def resolved_method(options: dict) -> str:
    """The engine ("rays" or "beams") that ``method`` in ``options`` (the keyword arguments of
    :func:`_solve`) picks for their target: a pattern on Dask resolves ``auto`` once, here,
    so that every block runs the same engine and ``--method beams`` on a target it does not
    apply to is refused before any cluster starts."""
    from rcs_solver.api import validate_method

    method = validate_method(options.get("method", "auto"))
    if method == "rays":
        return method
    keys = ("target", "leg", "legs", "skew_deg", "thickness", "pose_deg", "size", "fold_deg",
            "radius", "mesh", "unit")
    plan = _beam_plan(method, *(options[k] for k in keys), defects=options.get("defects"))
    return "rays" if plan is None else "beams"


def rcs(
    ctx: typer.Context,
    target: TargetOpt = "trihedral",
    leg: LegOpt = 0.1,
    legs: LegsOpt = None,
    skew_deg: SkewOpt = None,
    thickness: ThicknessOpt = 0.0,
    pose_deg: PoseOpt = None,
    size: SizeOpt = None,
    fold_deg: FoldOpt = None,
    radius: RadiusOpt = None,
    mesh: MeshOpt = None,
    unit: UnitOpt = None,
    freq: FreqOpt = "77e9",
    theta_deg: ThetaOpt = BORESIGHT_THETA_DEG,
    phi_deg: PhiOpt = "45",
    rays_per_wavelength: RpwOpt = 10.0,
    bounces: BouncesOpt = 5,
    orders: OrdersOpt = None,
    variant: VariantOpt = None,
    method: MethodOpt = "auto",
    edges: EdgesOpt = "none",
    bow_mm: BowOpt = None,
    flatness_mm: FlatnessOpt = None,
    roughness_um: RoughnessOpt = None,
    corr_mm: CorrOpt = None,
    seam_gap_mm: SeamOpt = None,
    seed: DefectSeedOpt = 0,
    coating: CoatingOpt = None,
    coating_plates: CoatingPlatesOpt = None,
    temperature_c: TemperatureOpt = 20.0,
    cover: CoverOpt = None,
    cover_tilt_deg: CoverTiltOpt = 0.0,
    cover_distance: CoverDistanceOpt = None,
    cover_size: CoverSizeOpt = None,
    pool_mm: PoolOpt = None,
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print one JSON record per (freq, theta, phi).")] = False,
    batch: Annotated[Path | None, typer.Option(
        "--batch", help="JSON-lines file of requests ('-' = stdin): one object per line whose "
                        "keys are these options without the dashes ('-' written '_'), e.g. "
                        '{"leg": 0.1, "theta_deg": "50:60:1"}; blank and # lines are '
                        "skipped; a relative mesh path is read from the file's folder; prints "
                        'one line per request: the --json records, each with "line": N, or '
                        '{"line": N, "error": ...}; options given here are '
                        "every request's defaults. Exit 0 if all succeed, 2 if one was "
                        "refused, 3 if one failed inside.")] = None,
    echo: Annotated[bool, typer.Option(
        "--echo", help="With --batch: repeat each request in its answer (key \"request\").")
    ] = False,
    quiet: QuietOpt = False,
) -> None:
    """Monostatic RCS (PO-SBR) of a target: σ per channel VV, HH, VH, HV in dBsm and m²."""
    if echo and batch is None:
        raise InputError("--echo", "applies with --batch only", None)
    if batch is not None:
        from reports.commands.rcs_batch import run_batch

        code = run_batch(batch, rcs, _batch_solve, ctx, echo=echo, quiet=quiet)
        if code:
            raise typer.Exit(code)
        return
    sol = _solution(target, leg, legs, skew_deg, thickness, pose_deg, size, fold_deg, radius,
                    mesh, unit, freq, theta_deg, phi_deg, rays_per_wavelength, bounces, orders,
                    variant, defects=defects_from_options(bow_mm, flatness_mm, roughness_um,
                                                          corr_mm, seam_gap_mm, seed),
                    method=method, reporter=Reporter(quiet), name="rcs",
                    coating=coating_request(coating, coating_plates, temperature_c,
                                            _freqs_or_none(freq), pool_mm),
                    cover=cover_request(cover, cover_tilt_deg, cover_distance, cover_size,
                                        temperature_c, _freqs_or_none(freq)), edges=edges)
    recs = sol.records()
    if as_json:
        typer.echo(json.dumps(recs))
        return
    from rich.console import Console
    from rich.table import Table

    engine = sol.attrs["method"]
    if "mitsuba_variant" in sol.attrs:
        engine += f", variant {sol.attrs['mitsuba_variant']}"
    if sol.s_edge is not None:
        engine += ", edges mec"
    table = Table(title=f"RCS, orders {sol.attrs['orders']}, {engine}")
    for col in ("freq GHz", "θ°", "φ°", "VV dBsm", "HH dBsm", "VH dBsm", "HV dBsm"):
        table.add_column(col, justify="right")
    for r in recs:
        table.add_row(f"{r['freq_hz'] / 1e9:.4f}", f"{r['theta_deg']:.4f}", f"{r['phi_deg']:.4f}",
                      *(f"{r[c + '_dbsm']:.3f}" for c in ("VV", "HH", "VH", "HV")))
    Console().print(table)


def _batch_solve(params: dict) -> list[dict]:
    """One request of ``rcs --batch``: the records of its ``rcs --json`` output (``params``:
    the converted options of ``rcs``, without ``as_json``, ``batch`` and ``echo``)."""
    params = dict(params)
    defect_keys = ("bow_mm", "flatness_mm", "roughness_um", "corr_mm", "seam_gap_mm", "seed")
    params["defects"] = defects_from_options(*(params.pop(k, None) for k in defect_keys[:-1]),
                                             params.pop("seed", 0) or 0)
    params["coating"] = coating_request(params.pop("coating", None),
                                        params.pop("coating_plates", None),
                                        params.pop("temperature_c", 20.0),
                                        _freqs_or_none(params.get("freq", "77e9")),
                                        params.pop("pool_mm", None))
    params["cover"] = cover_request(params.pop("cover", None),
                                    params.pop("cover_tilt_deg", 0.0) or 0.0,
                                    params.pop("cover_distance", None),
                                    params.pop("cover_size", None),
                                    params["coating"].temperature_c if params["coating"]
                                    else 20.0, _freqs_or_none(params.get("freq", "77e9")))
    return _solution(**params).records()


def _freqs_or_none(freq):
    """The frequencies of ``--freq`` in Hz for the coating's temperature check, or None when
    they do not parse (the solve then refuses them with its own message)."""
    try:
        return parse_values("--freq", freq)
    except InputError:
        return None


def pattern(
    out: Annotated[Path, typer.Option(
        "--out", help="netCDF file to write (.nc); an existing file is replaced only if "
                      "cornercal wrote it.")],
    target: TargetOpt = "trihedral",
    leg: LegOpt = 0.1,
    legs: LegsOpt = None,
    skew_deg: SkewOpt = None,
    thickness: ThicknessOpt = 0.0,
    pose_deg: PoseOpt = None,
    size: SizeOpt = None,
    fold_deg: FoldOpt = None,
    radius: RadiusOpt = None,
    mesh: MeshOpt = None,
    unit: UnitOpt = None,
    freq: FreqOpt = "77e9",
    theta_deg: ThetaOpt = "0:90:1",
    phi_deg: PhiOpt = "0:90:1",
    rays_per_wavelength: RpwOpt = 10.0,
    bounces: BouncesOpt = 5,
    orders: OrdersOpt = None,
    variant: VariantOpt = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    method: MethodOpt = "auto",
    edges: EdgesOpt = "none",
    bow_mm: BowOpt = None,
    flatness_mm: FlatnessOpt = None,
    roughness_um: RoughnessOpt = None,
    corr_mm: CorrOpt = None,
    seam_gap_mm: SeamOpt = None,
    seed: DefectSeedOpt = 0,
    coating: CoatingOpt = None,
    coating_plates: CoatingPlatesOpt = None,
    temperature_c: TemperatureOpt = 20.0,
    cover: CoverOpt = None,
    cover_tilt_deg: CoverTiltOpt = 0.0,
    cover_distance: CoverDistanceOpt = None,
    cover_size: CoverSizeOpt = None,
    pool_mm: PoolOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """RCS pattern over θ × φ (and frequency) written as an xarray Dataset in netCDF."""
    from rcs_solver.dataset import write_netcdf
    from reports.atomic import atomic_path, check_writable

    if Path(out).suffix.lower() != ".nc":
        raise InputError("--out", "must end in .nc (netCDF)", str(out))
    check_writable(out)
    check_engine_options(workers, scheduler)
    options = dict(target=target, leg=leg, legs=legs, skew_deg=skew_deg, thickness=thickness,
                   pose_deg=pose_deg, size=size, fold_deg=fold_deg, radius=radius, mesh=mesh,
                   unit=unit, freq=freq, theta_deg=theta_deg, phi_deg=phi_deg,
                   rays_per_wavelength=rays_per_wavelength, bounces=bounces, orders=orders,
                   variant=variant, method=method)
    defects = defects_from_options(bow_mm, flatness_mm, roughness_um, corr_mm, seam_gap_mm,
                                   seed)
    if defects is not None:  # plate defects (issue 13); absent otherwise
        options["defects"] = defects
    request = coating_request(coating, coating_plates, temperature_c, _freqs_or_none(freq),
                              pool_mm)
    if request is not None:  # layers on the plates (issue 24); absent otherwise
        options["coating"] = request
    slab = cover_request(cover, cover_tilt_deg, cover_distance, cover_size, temperature_c,
                         _freqs_or_none(freq))
    if slab is not None:  # a cover in front of the aperture (issue 24); absent otherwise
        options["cover"] = slab
    if edges != "none":  # edge currents (issue 22); absent otherwise (Dask tasks unchanged)
        options["edges"] = edges
    reporter = Reporter(quiet)
    if workers is None and scheduler is None:
        ds = _solve(**options, reporter=reporter, name="pattern")
    else:  # on Dask: blocks of θ rows (reports.commands.pattern_chunks)
        from reports.commands.pattern_chunks import check_options, solve_pattern

        check_options(options)  # bad input: here, before any cluster
        options["method"] = resolved_method(options)  # one engine for every block
        from rcs_solver.api import check_edges_engine

        check_edges_engine(options.get("edges", "none"), options["method"])
        with engine_for(workers, scheduler, variant=variant) as eng:
            ds = solve_pattern(eng, options, reporter)
    with atomic_path(out) as tmp:
        write_netcdf(ds, tmp)
    reporter.line(f"wrote {out} ({ds.sizes['freq']} freq x {ds.sizes['theta']} theta x "
                  f"{ds.sizes['phi']} phi, {ds.attrs['solve_seconds']:.2f} s)")


def bench(
    as_json: Annotated[bool, typer.Option("--json", help="Print the record as JSON.")] = False,
    quick: Annotated[bool, typer.Option(
        "--quick", help="Tiny cases (a smoke test; the figures mean nothing).")] = False,
    no_pattern: Annotated[bool, typer.Option(
        "--no-pattern", help="Skip the 8281-direction pattern.")] = False,
    variant: VariantOpt = None,
) -> None:
    """Solver benchmark: hits/s beside raw ray casts/s, the 8281-direction pattern, scaling."""
    from rcs_solver.bench import run_benchmark

    record = run_benchmark(quick=quick, variant=variant, with_pattern=not no_pattern)
    if as_json:
        typer.echo(json.dumps(record))
    else:
        for key, value in record.items():
            if key != "scaling":
                typer.echo(f"{key}: {value}")
        for row in record["scaling"]:
            typer.echo(f"scaling: {row}")
    sys.stdout.flush()


def register(app: typer.Typer) -> None:
    app.command("rcs")(rcs)
    app.command("pattern")(pattern)
    app.command("bench")(bench)

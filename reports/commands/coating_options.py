"""Command-line options for layers on the plates (issue 24), shared by every command that solves.

``--coating MATERIAL:THICKNESS[,MATERIAL:THICKNESS…]`` (from the air side down, µm, um or mm;
:func:`geometry.materials.parse_coating`), ``--coating-plates xy,yz`` (some plates only; the
target's plate names), ``--temperature-c T`` (default 20). A coated mesh written by
``cornercal geometry --out FILE --coating …`` carries a sidecar ``FILE.coating.json`` (the
layers, the plates and their planes, the temperature) that ``--mesh FILE`` reads back; a
``--coating`` on the command line takes precedence over it.

Everything here is parsed before any meshing or solving, so bad input fails fast with one
line: an unknown material, a thickness that is negative, zero or over 10 mm, a temperature
outside the material's model (water: −10 to 60 °C).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import typer

from geometry.errors import InputError

CoatingOpt = Annotated[str | None, typer.Option(
    "--coating", help="Layers on the plates, from the air side down: MATERIAL:THICKNESS, "
                      "comma list (water:200um, powder:80um,water:100um; µm, um or mm). "
                      "Materials: water, water-ellison, ice, snow-wet, dust, paint, powder, "
                      "ptfe, pc, abs, pmma, air, custom(EPS,TAND); sheet:377ohm is a "
                      "resistive sheet.")]
CoatingPlatesOpt = Annotated[str | None, typer.Option(
    "--coating-plates", help="Coat only these plates (comma list of the target's plate "
                             "names: xy, yz, zx for a trihedral); default all.")]
PoolOpt = Annotated[float | None, typer.Option(
    "--pool-mm", help="Water standing in the lowest corner, depth in mm above the apex (the "
                      "pose must make the corner a cup): a level water surface on a facet of "
                      "its own, reflecting as a water half-space.")]
TemperatureOpt = Annotated[float, typer.Option(
    "--temperature-c", help="Temperature of the layers in °C (default 20); each material's "
                            "model has its range (water −10 to 60).")]

#: Suffix of the sidecar that carries a mesh's coating (``FILE`` + suffix).
SIDECAR_SUFFIX = ".coating.json"
#: Format tag of the sidecar.
SIDECAR_FORMAT = "cornercal-coating/1"


@dataclass(frozen=True)
class CoatingRequest:
    """The coating the options ask for, parsed and checked (SI): ``layers`` (Layer tuple;
    empty with a pool alone), ``plates`` (names or None = all), ``temperature_c``, ``spec`` (as
    written), ``pool_m`` (water standing in the corner, m; 0 = none)."""

    layers: tuple
    plates: tuple | None
    temperature_c: float
    spec: str
    pool_m: float = 0.0


def check_temperature(temperature_c) -> float:
    """A finite temperature in °C (each material then checks its own range)."""
    value = float(temperature_c)
    if not math.isfinite(value):
        raise InputError("--temperature-c", "must be a finite temperature in °C", temperature_c)
    return value


def coating_request(coating: str | None, coating_plates: str | None = None,
                    temperature_c: float = 20.0, freq_hz=None,
                    pool_mm: float | None = None) -> CoatingRequest | None:
    """The parsed request (None without ``--coating`` and ``--pool-mm``). ``--coating-plates``
    without ``--coating`` is refused. With ``freq_hz`` given, every material is evaluated once
    at those frequencies so that a temperature outside a model's range fails here."""
    temperature = check_temperature(temperature_c)
    pool_m = 0.0
    if pool_mm is not None:
        from geometry.pool import MAX_POOL_M

        pool_m = float(pool_mm) * 1e-3
        if not (math.isfinite(pool_m) and 0.0 < pool_m <= MAX_POOL_M):
            raise InputError("--pool-mm", f"must be a depth within (0, {MAX_POOL_M * 1e3:g}] mm",
                             pool_mm)
    from geometry.materials import Layer, parse_coating, resolve_layers

    if pool_m and freq_hz is not None:
        resolve_layers([Layer("water", pool_m)], freq_hz, temperature, "--temperature-c")
    if coating is None:
        if coating_plates is not None:
            raise InputError("--coating-plates", "needs --coating (the layers to put on them)",
                             coating_plates)
        return CoatingRequest((), None, temperature, "", pool_m) if pool_m else None

    layers = parse_coating(coating, "--coating")
    plates = None
    if coating_plates is not None:
        plates = tuple(p.strip() for p in coating_plates.split(",") if p.strip())
        if not plates:
            raise InputError("--coating-plates", "takes plate names (xy, yz, zx ...)",
                             coating_plates)
    if freq_hz is not None:
        resolve_layers(layers, freq_hz, temperature, "--temperature-c")
    return CoatingRequest(tuple(layers), plates, temperature, coating, pool_m)


def sidecar_path(mesh_path) -> Path:
    """Where the coating of the mesh file ``mesh_path`` is kept."""
    return Path(str(mesh_path) + SIDECAR_SUFFIX)


def sidecar_dict(request: CoatingRequest, plates) -> dict:
    """The sidecar of a coated mesh: the layers, the coated plates, every plate's plane (name,
    a point and the normal, m) so that ``--mesh`` can find their triangles again."""
    from geometry.materials import coating_to_dict
    from rcs_solver.api import package_version

    body = {"written_by": f"cornercal {package_version()}", "format": SIDECAR_FORMAT}
    body.update(coating_to_dict(request.layers, list(request.plates) if request.plates else None,
                                request.temperature_c))
    body["spec"] = request.spec
    body["plate_planes"] = [{"name": p.name, "point": [float(v) for v in p.vertices_m[0]],
                             "normal": [float(v) for v in p.normal]} for p in plates]
    return body


def read_sidecar(mesh_path) -> tuple[CoatingRequest, list] | None:
    """The coating beside a mesh file, as (request, plate planes), or None when there is none.
    A sidecar that is not one of ours, or broken, is refused (``--mesh``)."""
    from geometry.materials import coating_from_dict, format_coating

    path = sidecar_path(mesh_path)
    if not path.is_file():
        return None
    try:
        body = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError("--mesh", f"has a coating sidecar {path.name} that cannot be read",
                         str(exc)) from None
    if not isinstance(body, dict) or body.get("format") != SIDECAR_FORMAT:
        raise InputError("--mesh", f"has a sidecar {path.name} that is not a cornercal "
                         "coating", path.name)
    layers, plates, temperature_c = coating_from_dict(body, f"--mesh sidecar {path.name}")
    spec = body.get("spec") or format_coating(layers)
    request = CoatingRequest(tuple(layers), None if plates is None else tuple(plates),
                             float(temperature_c), spec)
    return request, list(body.get("plate_planes") or [])


def with_pool(request: CoatingRequest | None, target, solver_mesh, coating):
    """(solver mesh, coating) with the pool's level water surface added as one more triangle
    carrying a water half-space (:mod:`geometry.pool`), or both unchanged without a pool."""
    if request is None or not request.pool_m:
        return solver_mesh, coating
    import numpy as np

    from geometry.coating import Coating
    from geometry.materials import Layer
    from geometry.pool import pool_triangle
    from rcs_solver.scene import MeshArrays

    tri = pool_triangle(target, request.pool_m)
    v = np.asarray(solver_mesh.vertices, float)
    f = np.asarray(solver_mesh.faces)
    mesh = MeshArrays(np.vstack([v, tri]), np.vstack([f, len(v) + np.arange(3)[None]]))
    if coating is None:
        coating = Coating((), np.zeros(len(f), dtype=np.int64), request.temperature_c, (), "")
    stacks = tuple(coating.stacks) + ((Layer("water", request.pool_m),),)
    half = tuple(coating.halfspace) + (False,) * (len(coating.stacks) - len(coating.halfspace))
    face_stack = np.append(np.asarray(coating.face_stack), len(stacks))
    spec = ",".join(x for x in (coating.spec, f"pool:{request.pool_m * 1e3:g}mm") if x)
    return mesh, Coating(stacks, face_stack, coating.temperature_c, half + (True,), spec,
                         coating.plates)


def mesh_coating(request: CoatingRequest | None, mesh_path, solver_mesh, target_plates=None,
                 free_form: bool = False):
    """The :class:`geometry.coating.Coating` of ``solver_mesh`` (anything with vertices and
    faces), or None. ``request`` comes from the options; without one, a mesh file's sidecar is
    read. ``target_plates``: the plates of a generated target (:meth:`plates`); for a user's
    mesh, the sidecar's plate planes, else the coating goes on every triangle
    (``--coating-plates`` then needs a sidecar). ``free_form``: the plates are bowed or rough
    (their triangles lie near, not in, the plate planes)."""
    import numpy as np

    from geometry.coating import coat_all, coat_plates

    planes = None
    if request is None and mesh_path is not None:
        found = read_sidecar(mesh_path)
        if found is not None:
            request, planes = found
    if request is None or not request.layers:
        return None
    if target_plates is None and mesh_path is not None and planes is None:
        found = read_sidecar(mesh_path)
        planes = found[1] if found is not None else None
    plates = target_plates if target_plates is not None else planes
    vertices = np.asarray(solver_mesh.vertices, float)
    faces = np.asarray(solver_mesh.faces)
    if not plates:
        if request.plates is not None:
            raise InputError("--coating-plates", "needs plate names: a generated --target, "
                             "or a --mesh written by `cornercal geometry --out` with its "
                             "coating sidecar", ",".join(request.plates))
        return coat_all(faces, request.layers, request.temperature_c, request.spec)
    return coat_plates(vertices, faces, request.layers, plates, request.plates,
                       request.temperature_c, request.spec, loose=free_form)


CoverOpt = Annotated[str | None, typer.Option(
    "--cover", help="A protective cover in front of the aperture: MATERIAL:THICKNESS (pc:3mm, "
                    "pmma:2mm, ptfe:5mm ...), a flat slab; both passes through it and its own "
                    "specular return are added.")]
CoverTiltOpt = Annotated[float, typer.Option(
    "--cover-tilt-deg", help="Tilt of the cover about the horizontal axis ⟂ boresight, "
                             "degrees (default 0: facing the boresight, where its own "
                             "reflection can outshine the reflector; 10 moves it away).")]
CoverDistanceOpt = Annotated[str | None, typer.Option(
    "--cover-distance", help="Distance of the cover's centre from the apex along the "
                             "boresight, bare in m or with a unit (default: just clear of "
                             "the reflector).")]
CoverSizeOpt = Annotated[str | None, typer.Option(
    "--cover-size", help="Side of the square cover, bare in m or with a unit (default: 1.1 × "
                         "the aperture's width).")]

#: Most tilt of a cover (deg): beyond it the slab is edge-on to the boresight.
MAX_COVER_TILT_DEG = 60.0


@dataclass(frozen=True)
class CoverRequest:
    """A cover the options ask for: its one layer (material, thickness), tilt (rad),
    distance and size (m, or None for the defaults), the spec as written."""

    layer: object
    tilt_rad: float
    distance_m: float | None
    size_m: float | None
    spec: str


def cover_request(cover: str | None, tilt_deg: float = 0.0, distance: str | None = None,
                  size: str | None = None, temperature_c: float = 20.0,
                  freq_hz=None) -> CoverRequest | None:
    """The parsed cover (None without ``--cover``; its other options alone are refused)."""
    if cover is None:
        for name, value in (("--cover-distance", distance), ("--cover-size", size)):
            if value is not None:
                raise InputError(name, "needs --cover (the slab to place)", value)
        if float(tilt_deg) != 0.0:
            raise InputError("--cover-tilt-deg", "needs --cover (the slab to tilt)", tilt_deg)
        return None
    from geometry.materials import parse_coating, resolve_layers
    from reports.commands.quantities import LENGTH, quantity

    layers = parse_coating(cover, "--cover")
    if len(layers) != 1 or layers[0].sheet_ohm is not None:
        raise InputError("--cover", "takes one slab MATERIAL:THICKNESS (e.g. pc:3mm)", cover)
    tilt = float(tilt_deg)
    if not math.isfinite(tilt) or abs(tilt) > MAX_COVER_TILT_DEG:
        raise InputError("--cover-tilt-deg", f"must be within [-{MAX_COVER_TILT_DEG:g}, "
                         f"{MAX_COVER_TILT_DEG:g}] degrees", tilt_deg)
    dist_m = None if distance is None else quantity("--cover-distance", distance, LENGTH, "m")[0]
    size_m = None if size is None else quantity("--cover-size", size, LENGTH, "m")[0]
    for name, v in (("--cover-distance", dist_m), ("--cover-size", size_m)):
        if v is not None and not (0.0 < v <= 10.0):
            raise InputError(name, "must be within (0, 10] m", v)
    if freq_hz is not None:
        resolve_layers(layers, freq_hz, check_temperature(temperature_c), "--temperature-c")
    return CoverRequest(layers[0], math.radians(tilt), dist_m, size_m, cover)


def covered(solution, request: CoverRequest | None, vertices_m, boresight,
            temperature_c: float = 20.0):
    """``solution`` (:class:`rcs_solver.api.Solution`) seen through the cover: every order
    bucket through both passes (:func:`rcs_solver.cover.apply_cover`), the cover's own return
    added to the single-bounce bucket, the cover recorded in the attributes."""
    if request is None:
        return solution
    import numpy as np

    from geometry.materials import resolve_layers
    from rcs_solver.api import Solution
    from rcs_solver.cover import Cover, apply_cover, cover_pose
    from rcs_solver.grid import radar_basis

    b = np.asarray(boresight, float) / np.linalg.norm(boresight)
    v = np.asarray(vertices_m, float)
    along = v @ b
    across = np.linalg.norm(v - along[:, None] * b, axis=1).max()
    size = request.size_m if request.size_m is not None else 2.2 * across
    dist = request.distance_m if request.distance_m is not None else \
        along.max() + 0.5 * size * abs(math.sin(request.tilt_rad)) + 0.005
    centre, normal = cover_pose(b, dist, request.tilt_rad)
    (eps, mu, thickness, _), = resolve_layers([request.layer], solution.freq_hz,
                                              temperature_c, "--temperature-c")
    slab = Cover(eps, mu, thickness, centre, normal, size)
    th, ph = np.meshgrid(solution.theta_rad, solution.phi_rad, indexing="ij")
    r_hat, t_hat, p_hat = radar_basis(th.ravel(), ph.ravel())
    s = solution.s_order  # (bucket, F, θ, φ, rx, tx)
    nb, nf, nt, nph = s.shape[:4]
    flat = s.transpose(2, 3, 0, 1, 4, 5).reshape(nt * nph, nb, nf, 2, 2)
    out = np.empty_like(flat)
    own = None
    for bucket in range(nb):
        out[:, bucket], own = apply_cover(flat[:, bucket], slab, solution.freq_hz, r_hat,
                                          t_hat, p_hat)
    out[:, 0] += own
    s_new = out.reshape(nt, nph, nb, nf, 2, 2).transpose(2, 3, 0, 1, 4, 5)
    attrs = {**solution.attrs, "cover": request.spec,
             "cover_tilt_deg": math.degrees(request.tilt_rad), "cover_distance_m": float(dist),
             "cover_size_m": float(size),
             "cover_model": "two-way slab transmission of every order; the slab's own PO "
                            "return added to order 1; cover-reflector interactions left out"}
    return Solution(solution.freq_hz, solution.theta_rad, solution.phi_rad, s_new,
                    solution.orders, solution.n_rays, attrs)

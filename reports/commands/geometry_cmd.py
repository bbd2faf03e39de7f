"""`cornercal geometry`: build a target, export it (STEP/STL/PLY/OBJ) and inspect it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from geometry.errors import InputError
from reports.commands.coating_options import CoatingOpt, CoatingPlatesOpt, TemperatureOpt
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

#: Largest faceted defect mesh written as STEP: only rough plates are faceted (one B-rep face per
#: triangle; OpenCascade needs about 4 ms per face) and go to STL/PLY/OBJ beyond this; bowed,
#: flatness-zone and seam-cut plates are one B-spline face each (geometry.cad.defect_shape).
MAX_STEP_FACETS = 20_000


def geometry(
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
    bow_mm: BowOpt = None,
    flatness_mm: FlatnessOpt = None,
    roughness_um: RoughnessOpt = None,
    corr_mm: CorrOpt = None,
    seam_gap_mm: SeamOpt = None,
    seed: DefectSeedOpt = 0,
    coating: CoatingOpt = None,
    coating_plates: CoatingPlatesOpt = None,
    temperature_c: TemperatureOpt = 20.0,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Write the model: .step/.stp (CAD, mm) or .stl/.ply/.obj (mesh, m); "
                      "an existing file is replaced only if cornercal wrote it.")] = None,
    inspect: Annotated[bool, typer.Option(
        "--inspect", help="Measure legs, dihedral angles, areas, boresight from the mesh.",
    )] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the inspection as JSON.")] = False,
) -> None:
    """Build a reflector or reference target (or read a user's model), export and inspect it.

    With --coating and --out, the layers go beside the model in FILE.coating.json, which
    --mesh FILE reads back (the coated part round-trips)."""
    from geometry.inspect import inspect_mesh, to_report_units
    from geometry.io import output_format, write_mesh, write_step
    from reports.atomic import atomic_path, check_writable
    from reports.commands.coating_options import coating_request, sidecar_path

    fmt = None
    request = coating_request(coating, coating_plates, temperature_c)
    if out is not None:
        fmt = output_format(out)
        check_writable(out)
        if request is not None:
            check_writable(sidecar_path(out), "--out")
    if out is None and not inspect:
        inspect = True  # nothing else to do: show what the options describe
    defects = defects_from_options(bow_mm, flatness_mm, roughness_um, corr_mm, seam_gap_mm,
                                   seed)
    choice = target_from_options(target, leg, legs, skew_deg, thickness, pose_deg, size,
                                 fold_deg, radius, mesh, unit, defects=defects)
    if fmt == "step" and choice.defects is not None and choice.defects.roughness_rq_m > 0:
        from geometry.defects import grid_params, subdivisions_for

        n = subdivisions_for(choice.target, choice.defects)
        facets = 3 * len(grid_params(n, choice.target.square)[1])
        if facets > MAX_STEP_FACETS:
            raise InputError("--out", f"STEP holds at most {MAX_STEP_FACETS} facets of rough "
                             f"plates (this reflector has {facets}); write .stl, .ply or .obj",
                             str(out))
    if fmt == "step" and choice.target is None:
        raise InputError("--out", "STEP export needs a generated --target (a user's mesh can be "
                         "written as .stl, .ply or .obj)", str(out))
    model = choice.mesh()
    report = to_report_units(inspect_mesh(model, choice.kind)) if inspect else None
    sidecar = None
    if request is not None:
        from reports.commands.coating_options import mesh_coating, sidecar_dict

        plates = choice.target.plates() if choice.target is not None and \
            hasattr(choice.target, "plates") else []
        # the coating must land on the model's triangles (unknown plate names refused here)
        mesh_coating(request, None, model, plates or None, choice.defects is not None)
        sidecar = sidecar_dict(request, plates)

    if out is not None:
        with atomic_path(out) as tmp:
            if fmt == "step" and choice.defects is not None:
                from geometry.cad import defect_shape

                write_step(defect_shape(choice.target, choice.defects), tmp)
            elif fmt == "step":
                from geometry.cad import target_shape

                write_step(target_shape(choice.target), tmp)
            else:
                write_mesh(model, tmp)
        _write_sidecar(out, sidecar)
        typer.echo(f"wrote {out}" + (f" and {sidecar_path(out).name}" if sidecar else ""),
                   err=True)
    if report is not None and choice.defects is not None:
        report["defects"] = choice.defects.as_dict()  # what was asked, beside what is measured
    if report is not None and request is not None:
        report["coating"] = {"spec": request.spec, "plates": list(request.plates or []) or
                             "all", "temperature_c": request.temperature_c}
    if report is not None:
        if as_json:
            typer.echo(json.dumps(report))
        else:
            _print_report(report)


def _write_sidecar(out: Path, sidecar: dict | None) -> None:
    """Write the coating sidecar of ``out`` (atomically), or, for an uncoated model, remove a
    sidecar of ours left beside ``out`` by an earlier coated export (it would coat the new
    model when read back); a file of that name not written by cornercal is left alone."""
    from reports.atomic import atomic_path, written_by_cornercal
    from reports.commands.coating_options import sidecar_path

    path = sidecar_path(out)
    if sidecar is None:
        if path.is_file() and written_by_cornercal(path):
            path.unlink()
        return
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(sidecar, indent=1), encoding="utf-8")


def _print_report(report: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"inspection: {report['target']}", show_header=True)
    table.add_column("quantity")
    table.add_column("value")
    for key, value in report.items():
        if key in ("target", "edges", "bounds_m"):
            continue
        if isinstance(value, dict):
            value = ", ".join(f"{k} = {v:.6f}" if isinstance(v, float) else f"{k} = {v}"
                              for k, v in value.items())
        elif isinstance(value, list):
            value = ", ".join(f"{v:.9g}" if isinstance(v, float) else str(v) for v in value)
        elif isinstance(value, float):
            value = f"{value:.9g}"
        table.add_row(key, str(value))
    Console().print(table)


def register(app: typer.Typer) -> None:
    app.command("geometry")(geometry)

"""Command-line options that describe a target, shared by `geometry`, `rcs`, `pattern`, ...

Degrees and comma lists live here, at the edge; everything handed on is SI
(:mod:`geometry.targets`). A command declares the options with the ``*Opt`` aliases below and
calls :func:`target_from_options` with their values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from geometry.errors import InputError
from reports.commands.quantities import ANGLE, LENGTH, quantities, quantity

if TYPE_CHECKING:  # imported where used: `cornercal --help` loads neither numpy nor trimesh
    import trimesh

    from geometry import Target

TARGETS = ("trihedral", "square-trihedral", "dihedral", "plate", "sphere")

TargetOpt = Annotated[str, typer.Option(
    "--target", help="Target kind: trihedral (triangular plates), square-trihedral, "
                     "dihedral, plate or sphere.")]
LegOpt = Annotated[str, typer.Option(
    "--leg", help="Nominal leg length l (all three): bare in m, or with a unit (100mm).")]
LegsOpt = Annotated[str | None, typer.Option(
    "--legs", help="Three leg lengths lx, ly, lz (comma list), bare in m or with units "
                   "(overrides --leg).")]
SkewOpt = Annotated[str | None, typer.Option(
    "--skew-deg", help="Dihedral errors δ_xy_yz, δ_yz_zx, δ_zx_xy (three, comma list), bare "
                       "in degrees or with units (deg, rad, mrad, arcmin); default 0,0,0; + "
                       "opens the angle (obtuse), - closes it.")]
ThicknessOpt = Annotated[str, typer.Option(
    "--thickness", help="Plate thickness, bare in m or with a unit (2mm); 0 = zero-thickness "
                        "surfaces. > 0: each plate becomes a solid slab behind its lit face "
                        "(material added on the back, away from the radar; the reflecting "
                        "faces and legs keep their size).")]
PoseOpt = Annotated[str | None, typer.Option(
    "--pose-deg", help="Installation pose Δθ,Δφ,roll, bare in degrees or with units (default "
                       "0,0,0): the boresight is tilted by Δθ in elevation first (+ increases "
                       "θ, about φ̂), then turned by Δφ in azimuth about +z (+ increases φ), "
                       "then the target is rolled by roll about its new boresight; the "
                       "boresight ends at (θ₀ + Δθ, φ₀ + Δφ).")]
SizeOpt = Annotated[str | None, typer.Option(
    "--size", help="Plate or dihedral size A, B (comma list), bare in m or with units "
                   "(dihedral: plate width, fold length; default: --leg, --leg).")]
FoldOpt = Annotated[str | None, typer.Option(
    "--fold-deg", help="Dihedral fold angle, bare in degrees or with a unit (default 90).")]
RadiusOpt = Annotated[str | None, typer.Option(
    "--radius", help="Sphere radius, bare in m or with a unit (default 0.05 m).")]
MeshOpt = Annotated[Path | None, typer.Option(
    "--mesh", help="A user's model (STL, OBJ, PLY or STEP) instead of a generated "
                   "--target; STL/PLY/OBJ need --unit.")]
UnitOpt = Annotated[str | None, typer.Option(
    "--unit", help="Length unit of --mesh numbers: m, cm, mm, um, in or ft. Required for "
                   "STL, PLY and OBJ (they carry no unit); for a STEP used only if it declares "
                   "no unit (else its own unit; a conflicting --unit is refused).")]
# Plate defects (issue 13, geometry.defects): trihedrals only, zero thickness.
BowOpt = Annotated[str | None, typer.Option(
    "--bow-mm", help="Plate bow: sagitta H at the centroid, bare in mm or with units, one "
                     "value or H1,H2,H3 (plates xy,yz,zx); > 0 bows towards the inside.")]
FlatnessOpt = Annotated[str | None, typer.Option(
    "--flatness-mm", help="Flatness zone T, bare in mm or with a unit (ISO 1101): a random "
                          "smooth deformation "
                          "filling a zone of width T about each plate's best-fit plane.")]
RoughnessOpt = Annotated[str | None, typer.Option(
    "--roughness-um", help="Surface roughness Rq, bare in µm or with a unit (Gaussian random "
                           "surface; needs "
                           "--corr-mm; Ra = Rq·√(2/π)).")]
CorrOpt = Annotated[str | None, typer.Option(
    "--corr-mm", help="Correlation length LC of the roughness, bare in mm or with a unit "
                      "(mesh edge <= LC/4).")]
SeamOpt = Annotated[str | None, typer.Option(
    "--seam-gap-mm", help="Seam gap G, bare in mm or with a unit: each plate stops G short of "
                          "the fold lines.")]
DefectSeedOpt = Annotated[int, typer.Option(
    "--seed", help="Seed of the random flatness and roughness shapes (recorded; whole "
                   "number).")]


def length_m(parameter: str, value, bare: str = "m") -> float:
    """A length in m from ``value`` (bare numbers in ``bare``, or ``"2mm"``, ``"100um"``)."""
    return quantity(parameter, value, LENGTH, bare)[0] * LENGTH.factor(bare)


def lengths_m(parameter: str, text, count: int, bare: str = "m") -> tuple[float, ...]:
    """``count`` comma-separated finite lengths in m (bare numbers in ``bare``)."""
    return tuple(v * LENGTH.factor(bare) for v in quantities(parameter, text, LENGTH, bare, count))


def angles_rad(parameter: str, text, count: int) -> tuple[float, ...]:
    """``count`` comma-separated finite angles in rad (bare numbers in degrees)."""
    return tuple(math.radians(v) for v in quantities(parameter, text, ANGLE, "deg", count))


def _optional_mm(parameter: str, value, bare: str = "mm") -> float:
    """An optional defect size in m (0 when not given), bare numbers in ``bare``."""
    if value is None:
        return 0.0
    x = length_m(parameter, value, bare)
    if not math.isfinite(x):
        raise InputError(parameter, "must be a finite length", value)
    return x


@dataclass
class TargetChoice:
    """What the options describe: a generated target, or a user's mesh (then ``target`` is None)."""

    kind: str
    target: Target | None
    user_mesh: trimesh.Trimesh | None = None
    source: str = ""
    defects: object | None = None  # geometry.defects.Defects of a generated trihedral

    def mesh(self) -> trimesh.Trimesh:
        """The mesh to solve or inspect, in metres."""
        from geometry import build_mesh

        if self.user_mesh is None and self.defects is not None:
            from geometry.defects import defect_mesh

            return defect_mesh(self.target, self.defects)
        return self.user_mesh if self.user_mesh is not None else build_mesh(self.target)


def defects_from_options(bow_mm: str | None = None, flatness_mm: str | float | None = None,
                         roughness_um: str | float | None = None,
                         corr_mm: str | float | None = None,
                         seam_gap_mm: str | float | None = None, seed: int = 0):
    """The plate defects of the command line (bare mm, µm, or with units) in SI, or None when
    none is given."""
    if all(v is None for v in (bow_mm, flatness_mm, roughness_um, corr_mm, seam_gap_mm)):
        return None
    from geometry.defects import Defects

    bow = (0.0, 0.0, 0.0)
    if bow_mm is not None:
        parts = str(bow_mm).split(",")
        vals = lengths_m("--bow-mm", bow_mm, 1 if len(parts) == 1 else 3, "mm")
        bow = vals * 3 if len(vals) == 1 else vals
    if corr_mm is not None and roughness_um is None:
        raise InputError("--corr-mm", "applies with --roughness-um only", corr_mm)
    return Defects(bow_m=bow, flatness_m=_optional_mm("--flatness-mm", flatness_mm),
                   roughness_rq_m=_optional_mm("--roughness-um", roughness_um, "um"),
                   corr_m=_optional_mm("--corr-mm", corr_mm),
                   seam_gap_m=_optional_mm("--seam-gap-mm", seam_gap_mm), seed=seed)


def target_from_options(
    target: str = "trihedral",
    leg: str | float = 0.1,
    legs: str | None = None,
    skew_deg: str | None = None,
    thickness: str | float = 0.0,
    pose_deg: str | None = None,
    size: str | None = None,
    fold_deg: str | float | None = None,
    radius: str | float | None = None,
    mesh: Path | None = None,
    unit: str | None = None,
    defects=None,
) -> TargetChoice:
    """Turn command-line values (bare numbers in the option's unit or with a unit, comma lists)
    into a validated target, SI inside.

    ``defects``: a :class:`geometry.defects.Defects` (from :func:`defects_from_options`), checked
    against the target here (trihedrals of zero thickness), before any mesh is built."""
    from geometry import Dihedral, FlatPlate, Sphere, Trihedral

    if target not in TARGETS:
        raise InputError("--target", f"must be one of {', '.join(TARGETS)}", target)
    if defects is not None and (mesh is not None or target not in ("trihedral",
                                                                   "square-trihedral")):
        raise InputError("--bow-mm/--flatness-mm/--roughness-um/--seam-gap-mm",
                         "apply to a generated --target trihedral or square-trihedral only",
                         str(mesh) if mesh is not None else target)
    if mesh is not None:
        from geometry.io import check_size, read_model

        user = read_model(mesh, unit)
        check_size(user)
        return TargetChoice(target, None, user, str(mesh))
    given = {"--legs": legs, "--skew-deg": skew_deg, "--size": size, "--fold-deg": fold_deg,
             "--radius": radius}
    applies = {"--legs": ("trihedral", "square-trihedral"),
               "--skew-deg": ("trihedral", "square-trihedral"),
               "--size": ("dihedral", "plate"), "--fold-deg": ("dihedral",),
               "--radius": ("sphere",)}
    for option, value in given.items():
        if value is not None and target not in applies[option]:
            raise InputError(option, f"applies to --target {' or '.join(applies[option])} only",
                             target)
    thickness_m = length_m("--thickness", thickness)
    if target == "sphere" and thickness_m:
        raise InputError("--thickness", "does not apply to a sphere (a solid)", thickness)
    leg_m = length_m("--leg", leg)
    if not math.isfinite(leg_m) or leg_m <= 0:
        raise InputError("--leg", "must be a finite length > 0 m", leg)
    pose = angles_rad("--pose-deg", pose_deg, 3) if pose_deg else (0, 0, 0)
    if target in ("trihedral", "square-trihedral"):
        legs_m = lengths_m("--legs", legs, 3) if legs else (leg_m, leg_m, leg_m)
        for v in legs_m:
            if not v > 0:
                raise InputError("--legs", "each leg must be a finite length > 0 m", legs)
        errs = angles_rad("--skew-deg", skew_deg, 3) if skew_deg else (0.0, 0.0, 0.0)
        spec: Target = Trihedral(legs_m, errs, thickness_m, pose,
                                 square=target == "square-trihedral")
    elif target in ("dihedral", "plate"):
        size_m = lengths_m("--size", size, 2) if size else (leg_m, leg_m)
        if target == "plate":
            spec = FlatPlate(size_m, thickness_m, pose)
        else:
            fold_rad = math.pi / 2 if fold_deg is None else angles_rad("--fold-deg", fold_deg, 1)[0]
            spec = Dihedral(size_m, fold_rad, thickness_m, pose)
    else:
        spec = Sphere(0.05 if radius is None else length_m("--radius", radius))
    if defects is not None:
        from geometry.defects import check_defects

        check_defects(spec, defects)
    return TargetChoice(target, spec, None, target, defects)

"""Export targets (STEP for manufacturing; STL, PLY, OBJ for meshes) and import users' models.

STEP files are written in millimetres, the unit they declare; on import OpenCascade converts
whatever unit a STEP file declares to millimetres, which are then turned into metres. A STEP
file that declares no length unit is read as its numbers in ``unit`` when one is given, else in
millimetres with a one-line warning on stderr; a ``unit`` that conflicts with the one the file
declares is refused (:func:`step_length_unit` reads the declaration from the file's text). STL,
PLY and OBJ carry no unit, so the user declares it (``unit``).

Bad files are one :class:`InputError` each: a STEP that holds no surface (a lone point), a
binary STL whose size does not match its triangle count; warnings that numpy or trimesh raise
while reading a bad file are kept off the terminal.

Every file written here carries :data:`OUTPUT_MARK` where its format allows a note (STEP
FILE_DESCRIPTION, the binary STL header, a PLY comment, an OBJ comment): cornercal replaces an
existing output only when it carries the mark (reports/atomic.py).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import trimesh

from geometry.cad import MM_PER_M, tessellate
from geometry.errors import InputError

#: Metres per declared length unit.
UNITS_M = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "in": 0.0254, "ft": 0.3048}
MESH_SUFFIXES = (".stl", ".ply", ".obj")
STEP_SUFFIXES = (".step", ".stp")
#: The note in every file cornercal writes (reports.atomic checks for it before replacing).
OUTPUT_MARK = "written by cornercal"


def unit_scale(unit: str) -> float:
    """Metres per ``unit``; a clear error for anything else."""
    try:
        return UNITS_M[unit]
    except KeyError:
        raise InputError("--unit", f"must be one of {', '.join(UNITS_M)}", unit) from None


def output_format(path: Path) -> str:
    """'step' or 'mesh' from a file name; an error for other suffixes."""
    suffix = Path(path).suffix.lower()
    if suffix in STEP_SUFFIXES:
        return "step"
    if suffix in MESH_SUFFIXES:
        return "mesh"
    raise InputError("--out", "must end in .step, .stp, .stl, .ply or .obj", str(path))


def write_step(shape, path: Path) -> None:
    """Write a CadQuery shape (built in mm) as a STEP file in millimetres."""
    import cadquery as cq

    cq.exporters.export(cq.Workplane().add(shape), str(path), exportType="STEP")
    path = Path(path)  # the mark goes first in the header's (mandatory) description list
    text = re.sub(r"FILE_DESCRIPTION\s*\(\s*\(", f"FILE_DESCRIPTION(('{OUTPUT_MARK}',",
                  path.read_text(encoding="latin-1"), count=1)
    path.write_text(text, encoding="latin-1")


def write_mesh(mesh: trimesh.Trimesh, path: Path) -> None:
    """Write a mesh in metres as STL (binary), PLY or OBJ (the suffix picks the format)."""
    file_type = Path(path).suffix.lower().lstrip(".")
    data = mesh.export(file_type=file_type)
    data = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    Path(path).write_bytes(_marked(data, file_type))


def _marked(data: bytes, file_type: str) -> bytes:
    """``data`` with :data:`OUTPUT_MARK` where the format keeps a note."""
    mark = OUTPUT_MARK.encode()
    if file_type == "stl":  # binary STL: an 80-byte free header (must not start with "solid")
        return mark.ljust(80, b" ") + data[80:]
    if file_type == "ply":  # a comment line right after "ply" and the "format ..." line
        magic, fmt, rest = data.split(b"\n", 2)
        return b"\n".join([magic, fmt, b"comment " + mark, rest])
    return b"# " + mark + b"\n" + data  # obj


def read_model(path: Path, unit: str | None = None,
               warn: Callable[[str], None] | None = None) -> trimesh.Trimesh:
    """Read a user's STL/OBJ/PLY (numbers in ``unit``) or STEP model into a mesh in metres.

    ``warn``: where the one-line warning about a STEP without a length unit goes (default:
    a line on stderr)."""
    path = Path(path)
    if unit is not None:
        unit_scale(unit)  # an unknown unit is an error for every format
    if not path.is_file():
        raise InputError("--mesh", "must be a readable file", str(path))
    suffix = path.suffix.lower()
    if suffix in STEP_SUFFIXES:
        mesh = _read_step(path, unit, warn or _warn_stderr)
    elif suffix in MESH_SUFFIXES:
        if unit is None:
            raise InputError("--unit", f"is required for {suffix} files, which carry no unit; "
                             f"one of {', '.join(UNITS_M)}", None)
        scale = unit_scale(unit)
        if suffix == ".stl":
            _check_stl_layout(path)
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")  # library warnings on bad numbers: not shown
                loaded = trimesh.load(str(path), force="mesh", process=True)
        except Exception as exc:  # trimesh raises many kinds on garbage input
            raise InputError("--mesh", f"must be a valid {suffix[1:].upper()} file",
                             f"{path.name}: {type(exc).__name__}") from None
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise InputError("--mesh", "must contain at least one triangle", str(path))
        mesh = loaded.copy()
        mesh.apply_scale(scale)
    else:
        raise InputError("--mesh", "must end in .stl, .ply, .obj, .step or .stp", str(path))
    if len(mesh.faces) == 0 or not np.isfinite(mesh.vertices).all():
        raise InputError("--mesh", "must contain finite triangles", str(path))
    return mesh


def _warn_stderr(message: str) -> None:
    sys.stderr.write(f"warning: {message}\n")
    sys.stderr.flush()


def _check_stl_layout(path: Path) -> None:
    """Refuse an STL that is neither text nor a whole binary STL (84 + 50·n bytes for the n
    triangles its header announces): trimesh would try it as text in an unknown encoding."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(84)
    if len(head) == 84:
        n = int.from_bytes(head[80:84], "little")
        if size == 84 + 50 * n:
            return  # a whole binary STL
    data = path.read_bytes()
    if data.lstrip()[:5].lower() == b"solid":
        try:
            data.decode("utf-8")
            return  # a text STL: trimesh parses (or refuses) it
        except UnicodeDecodeError:
            pass
    if len(head) < 84:
        raise InputError("--mesh", "must be a valid STL file: a binary STL has an 84-byte header "
                         f"and an ASCII STL starts with 'solid'; this file has {size} bytes",
                         path.name)
    raise InputError("--mesh", f"must be a valid STL file: as binary STL its header announces "
                     f"{n} triangles ({84 + 50 * n} bytes) but the file has {size} bytes "
                     "(truncated or corrupt?), and it is no ASCII STL", path.name)


#: Metres per SI prefix of a STEP ``SI_UNIT(prefix, .METRE.)`` (``$`` = no prefix).
_SI_PREFIX_M = {"$": 1.0, ".KILO.": 1e3, ".DECI.": 1e-1, ".CENTI.": 1e-2, ".MILLI.": 1e-3,
                ".MICRO.": 1e-6, ".NANO.": 1e-9}
_STRING = re.compile(r"'(?:[^']|'')*'")
_INSTANCE = re.compile(r"#(\d+)\s*=\s*(.*)", re.S)


def _step_entities(text: str) -> dict[int, str]:
    """``#id -> body`` of every instance in a STEP file's DATA section (strings blanked, so
    a ';' or '#' inside a name cannot cut or confuse an instance)."""
    start = text.find("DATA;")
    data = _STRING.sub("''", text[start + 5:] if start >= 0 else text)
    out = {}
    for chunk in data.split(";"):
        match = _INSTANCE.match(chunk.strip())
        if match:
            out[int(match.group(1))] = " ".join(match.group(2).split())
    return out


def _unit_m(ent: dict[int, str], ref: int, depth: int = 0) -> float | None:
    """Metres per unit of the length-unit instance ``#ref`` (SI or conversion-based)."""
    body = ent.get(ref, "")
    if depth > 8 or "LENGTH_UNIT" not in body:
        return None
    si = re.search(r"SI_UNIT\s*\(\s*([^,\s]+)\s*,\s*\.METRE\.\s*\)", body)
    if si:
        return _SI_PREFIX_M.get(si.group(1).upper())
    conv = re.search(r"CONVERSION_BASED_UNIT\s*\(\s*'[^']*'\s*,\s*#(\d+)\s*\)", body)
    if conv:  # a LENGTH_MEASURE_WITH_UNIT(LENGTH_MEASURE(x), #unit)
        m = re.search(r"MEASURE\s*\(\s*([-+0-9.Ee]+)\s*\)\s*,\s*#(\d+)",
                      ent.get(int(conv.group(1)), ""))
        if m:
            base = _unit_m(ent, int(m.group(2)), depth + 1)
            return None if base is None else float(m.group(1)) * base
    return None


def step_length_unit(path: Path) -> float | None:
    """Metres per length unit that a STEP file declares for its geometry (the length units of
    its GLOBAL_UNIT_ASSIGNED_CONTEXT), or None when it declares none."""
    ent = _step_entities(Path(path).read_text(encoding="latin-1"))
    found = set()
    for body in ent.values():
        for group in re.findall(r"GLOBAL_UNIT_ASSIGNED_CONTEXT\s*\(\s*\(([^)]*)\)", body):
            for ref in re.findall(r"#(\d+)", group):
                scale = _unit_m(ent, int(ref))
                if scale is not None:
                    found.add(scale)
    if len(found) > 1:
        raise InputError("--mesh", "must declare one length unit (this STEP declares several: "
                         + ", ".join(f"{v:g} m" for v in sorted(found)) + ")", path.name)
    return found.pop() if found else None


def _unit_name(scale_m: float) -> str:
    for name, value in UNITS_M.items():
        if math.isclose(value, scale_m, rel_tol=1e-9):
            return name
    return f"{scale_m:g} m"


def _read_step(path: Path, unit: str | None, warn: Callable[[str], None]) -> trimesh.Trimesh:
    import cadquery as cq

    declared = step_length_unit(path)
    if declared is not None and unit is not None and not math.isclose(
            declared, unit_scale(unit), rel_tol=1e-9):
        raise InputError("--unit", f"conflicts with the length unit the STEP file declares "
                         f"({_unit_name(declared)}); leave --unit out or give "
                         f"--unit {_unit_name(declared)}", unit)
    try:
        with quiet_fds():  # OpenCascade prints its own parse errors on the terminal
            shape = cq.importers.importStep(str(path)).val()
    except Exception as exc:
        raise InputError("--mesh", "must be a valid STEP file",
                         f"{path.name}: {type(exc).__name__}") from None
    if not isinstance(shape, cq.Shape) or not shape.Faces():
        raise InputError("--mesh", "must contain at least one surface (this STEP holds "
                         f"{'no shape' if not isinstance(shape, cq.Shape) else 'no face'})",
                         path.name)
    mesh = tessellate(shape)
    if len(mesh.faces) == 0:
        raise InputError("--mesh", "must contain at least one surface", str(path))
    if declared is None:  # OpenCascade read the bare numbers as millimetres
        if unit is None:
            warn(f"{path.name} declares no length unit; its numbers were read as mm "
                 "(give --unit to choose)")
        else:
            mesh.apply_scale(unit_scale(unit) / 1e-3)
    return mesh


@contextlib.contextmanager
def quiet_fds() -> Iterator[None]:
    """Silence file descriptors 1 and 2 at the OS level (C++ libraries write there directly)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        sink = os.open(os.devnull, os.O_WRONLY)
        os.dup2(sink, 1)
        os.dup2(sink, 2)
        os.close(sink)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


def check_size(mesh: trimesh.Trimesh, min_m: float = 1e-3, max_m: float = 100.0) -> None:
    """Refuse a model whose size says its unit was wrong (microscopic or kilometric)."""
    extent = float(np.ptp(mesh.vertices, axis=0).max())
    if not math.isfinite(extent) or not (min_m <= extent <= max_m):
        raise InputError("--unit", f"makes the model {extent:.3g} m across; allowed "
                         f"{min_m:g} to {max_m:g} m (is the unit right?)", None)


__all__ = ["MM_PER_M", "OUTPUT_MARK", "UNITS_M", "read_model", "write_mesh", "write_step",
           "check_size", "unit_scale", "output_format", "quiet_fds", "step_length_unit"]

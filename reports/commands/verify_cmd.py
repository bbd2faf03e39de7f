"""``cornercal verify``: sign-off of a manufactured part (or its CAD) against an RCS loss budget.

The inverse of the tolerance table, for a manufacturer's CI::

    cornercal verify --mesh part.step --unit mm --leg 0.1 --band 76-77 --loss-budget-db 1 \\
        [--target trihedral|square-trihedral] [--window-deg 5] \\
        [--drawing-tolerance leg=0.5mm,dihedral=10arcmin] [--advice-limits table|laws] \\
        [--json] [--report DIR]

1. The part is measured back from its mesh alone (:func:`geometry.inspect.inspect_mesh`, the
   same as ``geometry --inspect``: exactly planar plates, else best-fit plates of bowed, rough or
   warped ones; thick plates from STEP, STL, PLY or OBJ by their inner faces): legs, dihedral
   errors, flatness, roughness, seam gaps, and the plates' shape (triangular or square).
2. Its kind (``--target``, else read from the plates' shapes; refused with exit 2 when the
   shapes are ambiguous or contradict ``--target``) picks the reference: the perfect
   zero-thickness reflector of that kind and the nominal leg (``"reference"`` in the JSON).
3. Its RCS is solved across the band (``--band-points`` frequencies, edges included) and over
   the incidence window around its measured boresight (the centre and two rings at ½ and 1 ×
   ``--window-deg``, eight azimuths each), in the part's own frame (its measured edges), and
   compared with the reference at the same relative directions and frequencies:
   L = σ_part / σ_perfect; the worst loss is the smallest L.
4. **The verdict is the worst loss against ``--loss-budget-db``, and nothing else**
   (``"decided_by": "worst_loss"``; ``"criteria"`` holds that one criterion). A defect that
   gains RCS (a longer leg) can never fail it.
5. **Advice**: each measured defect beside a limit, never part of the verdict (``"advice"``:
   ``{key, name, value, limit, unit, within, basis}``). With ``--advice-limits table`` (the
   default) the limits of flatness, seam gap and dihedral error are the tolerance table's own
   (the numbers ``cornercal tolerance`` prints for this leg, band, band points and rays/λ at its
   default confidence 0.99 and seed 0): flatness the smooth-shape limit of
   :func:`validation.montecarlo.defect_tolerance.flatness_limits` (with ``limit_any_surface``,
   ``limit_random``, ``deciding_shape``, ``deciding_loss_db`` beside it; labelled "not computed"
   where that function is missing), seam its deterministic seam row, dihedral its σ row. The
   flatness search takes minutes: each limit is computed once and kept on disk
   (:mod:`reports.commands.limit_cache`, keyed by its inputs and the solver's sources). The leg
   (a shortfall, σ ∝ l⁴) and roughness (Ruze: the table's roughness row, random surfaces on a
   fine mesh, costs too much for a sign-off) are closed laws, and say so in their ``basis``.
   ``--advice-limits laws`` uses closed laws only (the aperture-phase flatness law, which the
   solver contradicts, is not used: flatness then has no limit).
6. **Drawing**: ``--drawing-tolerance KEY=VALUE+UNIT`` (repeatable or comma list; keys leg,
   dihedral, flatness, seam, roughness; lengths in mm, um or m, angles in arcmin or deg) is a
   dimensional check of the measured part against its drawing (leg deviations of either sign,
   largest |δ|, flatness, seam, Rq), reported apart as ``"drawing"`` with its own verdict
   ``"drawing_passed"``. It is the manufacturer's drawing, so outside it the command also
   exits 1; ``"rcs_passed"`` still tells the RCS verdict alone.

Exit codes (as every command, :mod:`reports.cli`): 0 PASS (RCS and, when given, drawing);
1 FAIL; 2 bad input (nothing written); 3 internal error. ``--json`` prints ``{"passed",
"rcs_passed", "drawing_passed", "decided_by", "worst_loss_db", "criteria": [{"name", "value",
"limit", "unit", "passed"}], "advice": [...], "drawing": [...], "reference": {...}, ...}``;
``--report DIR`` writes a one-page HTML sign-off with its figures (same folder-safety rule as
``report``: a new or empty folder, or an earlier sign-off that holds only its own files).
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Annotated

import typer

from geometry.errors import InputError
from reports.commands.coating_options import CoatingOpt, CoatingPlatesOpt, TemperatureOpt
from reports.commands.progress import QuietOpt

RINGS = (0.5, 1.0)
AZIMUTHS = 8


def window_offsets(window_deg: float) -> list[tuple[float, float]]:
    """(polar offset, azimuth) in rad of the sampled directions around boresight."""
    out = [(0.0, 0.0)]
    if window_deg > 0:
        for ring in RINGS:
            for k in range(AZIMUTHS):
                out.append((math.radians(window_deg * ring), 2 * math.pi * k / AZIMUTHS))
    return out


def _directions(frame, offsets):
    """(θ, φ) of the directions: ``frame`` rows = the reflector's unit edges (its frame)."""
    import numpy as np

    from geometry.frame import spherical_angles

    u, _, vt = np.linalg.svd(np.asarray(frame, float).T)
    rot = u @ vt  # nearest rotation: reflector frame -> world
    bore = np.ones(3) / math.sqrt(3.0)
    a = np.cross(bore, [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    b = np.cross(bore, a)
    th, ph = [], []
    for polar, azi in offsets:
        d = math.cos(polar) * bore + math.sin(polar) * (math.cos(azi) * a + math.sin(azi) * b)
        t, p = spherical_angles(rot @ d)
        th.append(t)
        ph.append(p)
    return np.array(th), np.array(ph)


def _solve_dirs(mesh, freqs, theta, phi, rpw, method: str = "rays", progress=None,
                coating=None):
    """σ_VV (n_dir, n_freq), m², at the direction pairs ``(theta[i], phi[i])`` over all
    frequencies, by the engine ``method`` ("rays" or "beams", already resolved): beams trace
    every pair in one call, rays one direction at a time (their grid is θ × φ). ``coating``:
    the part's layers (:class:`geometry.coating.Coating` of its triangles)."""
    import numpy as np

    from rcs_solver.api import solve_method
    from rcs_solver.beams_batch import solve_beams_pairs
    from rcs_solver.dataset import total_amplitude

    if method == "beams":
        _, s, _ = solve_beams_pairs(np.asarray(mesh.vertices), np.asarray(mesh.faces), freqs,
                                    theta, phi, coating=coating)
        if progress is not None:
            progress(len(theta))
        return np.abs(s[:, :, 0, 0]) ** 2
    out = np.empty((len(theta), len(freqs)))
    for i, (t, p) in enumerate(zip(theta, phi, strict=True)):
        sol = solve_method(mesh, freqs, [t], [p], method=method, rays_per_wavelength=rpw,
                           coating=coating)
        out[i] = np.abs(total_amplitude(sol.s_order, sol.orders)[:, 0, 0, 0, 0]) ** 2
        if progress is not None:
            progress(1)
    return out


def criterion(name: str, value: float, limit: float, unit: str, passed: bool, **extra) -> dict:
    return {"name": name, "value": float(value), "limit": float(limit), "unit": unit,
            "passed": bool(passed), **extra}


def advice_item(key: str, name: str, value: float, limit: float | None, unit: str,
                basis: str, **extra) -> dict:
    """One measured defect beside a limit: advice, never part of the verdict. ``within`` is
    None where no limit was computed."""
    return {"key": key, "name": name, "value": float(value),
            "limit": None if limit is None else float(limit), "unit": unit,
            "within": None if limit is None else bool(value <= limit), "basis": basis, **extra}


#: --advice-limits: "table" = the tolerance table's own solver-derived limits where verify can
#: afford them (flatness, seam, dihedral); "laws" = closed laws only, each labelled.
ADVICE_MODES = ("table", "laws")
#: The tolerance table's default confidence and seed (``cornercal tolerance``), so that the
#: advice limits are the numbers that command prints for this leg and band.
TABLE_CONFIDENCE = 0.99
TABLE_SEED = 0


#: ``--quiet`` of the running command: no ``_computing`` lines.
_QUIET = {"on": False}


def _computing(what: str) -> None:
    """One line on stderr before a limit is searched (minutes; then cached on disk)."""
    import sys

    if _QUIET["on"]:
        return

    from reports.commands.limit_cache import cache_dir

    sys.stderr.write(f"verify: computing {what} (a search of solves, minutes; done once, then "
                     f"read from {cache_dir()})\n")
    sys.stderr.flush()


@functools.lru_cache(maxsize=8)
def _table_row(defect: str, leg_m: float, band_hz: tuple, band_points: int, budget_db: float,
               rpw: float) -> dict:
    """The ``cornercal tolerance`` row of one defect (its default confidence and seed), kept
    on disk (:mod:`reports.commands.limit_cache`)."""
    from reports.commands.limit_cache import cached
    from validation.montecarlo.defect_tolerance import (
        DefectToleranceConfig,
        defect_tolerance_table,
    )

    def compute() -> dict:
        _computing(f"the tolerance table's {defect} limit")
        cfg = DefectToleranceConfig(legs_m=(leg_m,), band_hz=band_hz, loss_budget_db=budget_db,
                                    confidence=TABLE_CONFIDENCE, seed=TABLE_SEED,
                                    band_points=band_points, defects=(defect,), combined=False,
                                    rays_per_wavelength=rpw)
        return defect_tolerance_table(cfg)["rows"][0]

    key = {"what": "tolerance row", "defect": defect, "leg_m": leg_m, "band_hz": list(band_hz),
           "band_points": band_points, "budget_db": budget_db, "rays_per_wavelength": rpw,
           "confidence": TABLE_CONFIDENCE, "seed": TABLE_SEED}
    return cached(key, compute)[0]


@functools.lru_cache(maxsize=8)
def _flatness_limits(leg_m: float, freqs_hz: tuple, budget_db: float, rpw: float):
    """validation.montecarlo.defect_tolerance.flatness_limits (SI), kept on disk
    (:mod:`reports.commands.limit_cache`), or None where that function does not exist in this
    installation."""
    import numpy as np

    from reports.commands.limit_cache import cached

    try:
        from validation.montecarlo.defect_tolerance import flatness_limits
    except (ImportError, AttributeError):
        return None

    def compute() -> dict:
        _computing("the tolerance table's smooth-shape flatness limit")
        return flatness_limits(leg_m, np.asarray(freqs_hz), budget_db,
                               confidence=TABLE_CONFIDENCE, seed=TABLE_SEED,
                               rays_per_wavelength=rpw)

    key = {"what": "flatness limits", "leg_m": leg_m, "freqs_hz": list(freqs_hz),
           "budget_db": budget_db, "rays_per_wavelength": rpw,
           "confidence": TABLE_CONFIDENCE, "seed": TABLE_SEED}
    return cached(key, compute)[0]


def closed_law_limits(leg_m: float, freq_max_hz: float, budget_db: float) -> dict:
    """Each defect's size that alone spends the whole budget at the top of the band, from
    closed laws (no solver), SI: a leg shortfall (σ ∝ l⁴ of a uniformly shrunk corner), the
    rms dihedral error (the sinc⁴ main lobe of eq. 3.58 of its rms, docs/validation.md),
    roughness (Ruze), seam gap (the GO aperture with the gaps cut out)."""
    from geometry.defects import Defects, defect_plates
    from geometry.frame import BORESIGHT_PHI_RAD as PH
    from geometry.frame import BORESIGHT_THETA_RAD as TH
    from geometry.targets import Trihedral
    from validation.laws import aperture, non_orth, ruze

    thr = 10.0 ** (-budget_db / 10.0)
    t = Trihedral((leg_m,) * 3)
    a0 = aperture.go_aperture_area_m2(t, TH, PH)

    def seam_loss(g):
        cut = aperture.PlateSet(defect_plates(t, Defects(seam_gap_m=g)))
        return (aperture.go_aperture_area_m2(cut, TH, PH) / a0) ** 2

    lo, hi = 0.0, 0.2 * leg_m
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if seam_loss(mid) >= thr else (lo, mid)
    return {"leg_shortfall_m": leg_m * (1.0 - thr ** 0.25),
            "dihedral_rms_rad": float(non_orth.inverse_main_lobe([thr], leg_m,
                                                                 freq_max_hz)[0]),
            "roughness_rq_m": ruze.ruze_rq_for_loss(thr, freq_max_hz), "seam_gap_m": lo}


def advice(measured: dict, leg_m: float, band_hz, freqs, band_points: int, budget_db: float,
           rpw: float, mode: str) -> list[dict]:
    """The measured defects, each beside a limit (see the module docs for which limit)."""
    import numpy as np

    freqs = np.asarray(freqs, float)
    laws = closed_law_limits(leg_m, float(freqs.max()), budget_db)
    legs = np.asarray(measured["legs_m"])
    errs = np.asarray(measured["dihedral_errors_rad"])
    rms = float(np.sqrt(np.mean(errs ** 2)))
    shortfall = max(0.0, float(leg_m - legs.min()))
    table = mode == "table"
    law = "closed law: that defect alone spends the whole budget at the top of the band"
    out = [advice_item(
        "leg", "largest leg shortfall below the nominal leg (a longer leg gains RCS)",
        shortfall * 1e3, laws["leg_shortfall_m"] * 1e3, "mm",
        f"{law} (σ ∝ l⁴ of a uniformly shrunk corner); the table's leg row is a σ of a "
        "common error of either sign, another statistic")]
    if table:
        row = _table_row("dihedral", leg_m, tuple(band_hz), band_points, budget_db, rpw)
        out.append(advice_item("dihedral", "rms dihedral error", math.degrees(rms) * 60,
                               row["limit"], "arcmin",
                               "the tolerance table's dihedral row: σ of each "
                               f"dihedral error at confidence {TABLE_CONFIDENCE:g} (solver)"))
    else:
        out.append(advice_item("dihedral", "rms dihedral error", math.degrees(rms) * 60,
                               math.degrees(laws["dihedral_rms_rad"]) * 60, "arcmin",
                               f"{law} (sinc⁴ main lobe of eq. 3.58 of the rms error)"))
    flat = max(measured["flatness_m"])
    fl = _flatness_limits(leg_m, tuple(float(f) for f in freqs), budget_db, rpw) \
        if table else None
    if fl is None:
        why = ("not computed: validation.montecarlo.defect_tolerance.flatness_limits is not in "
               "this installation") if table else \
            "not computed (--advice-limits laws): no closed law agrees with the solver"
        out.append(advice_item("flatness", "largest plate flatness (zone about the best-fit plane)",
                               flat * 1e3, None, "mm", why))
    else:
        out.append(advice_item(
            "flatness", "largest plate flatness (zone about the best-fit plane)", flat * 1e3,
            fl["limit"] * 1e3, "mm", "the tolerance table's smooth-shape flatness limit "
            f"(solver, every family shape filling the zone; confidence {TABLE_CONFIDENCE:g})",
            limit_any_surface=fl["limit_any_surface"] * 1e3,
            limit_random=fl["limit_random"] * 1e3, deciding_shape=fl["deciding_shape"],
            deciding_loss_db=fl["deciding_loss_db"]))
    out.append(advice_item(
        "roughness", "largest plate roughness Rq", max(measured["roughness_rq_m"]) * 1e6,
        laws["roughness_rq_m"] * 1e6, "um", f"{law} (Ruze); the table's roughness row "
        "(random surfaces on a fine mesh) is too costly for verify: cornercal tolerance "
        "--defects roughness"))
    seam = max(measured["seam_gap_m"])
    if table:
        row = _table_row("seam", leg_m, tuple(band_hz), band_points, budget_db, rpw)
        out.append(advice_item("seam", "largest seam gap", seam * 1e3, row["limit"], "mm",
                               "the tolerance table's seam row (solver, worst case)"))
    else:
        out.append(advice_item("seam", "largest seam gap", seam * 1e3,
                               laws["seam_gap_m"] * 1e3, "mm",
                               f"{law} (GO aperture with the gaps cut out)"))
    return out


#: --drawing-tolerance keys: (measured quantity, unit of the value, allowed units -> SI).
LENGTH_UNITS = {"mm": 1e-3, "um": 1e-6, "m": 1.0}
ANGLE_UNITS = {"arcmin": math.radians(1.0 / 60.0), "deg": math.radians(1.0)}
DRAWING_KEYS = {"leg": LENGTH_UNITS, "dihedral": ANGLE_UNITS, "flatness": LENGTH_UNITS,
                "seam": LENGTH_UNITS, "roughness": LENGTH_UNITS}


def parse_drawing_tolerances(items) -> dict:
    """``["leg=0.5mm", "dihedral=10arcmin,flatness=0.2mm"]`` -> {key: tolerance (SI)}."""
    out = {}
    for item in items or []:
        for part in str(item).split(","):
            key, sep, text = part.strip().partition("=")
            key = key.strip()
            units = DRAWING_KEYS.get(key)
            unit = next((u for u in sorted(units or {}, key=len, reverse=True)
                         if text.strip().endswith(u)), None)
            try:
                value = float(text.strip()[: -len(unit)]) if unit else math.nan
            except ValueError:
                value = math.nan
            if not sep or units is None or unit is None or not (math.isfinite(value)
                                                                 and value >= 0):
                raise InputError("--drawing-tolerance", "takes KEY=VALUE+UNIT items, KEY one "
                                 f"of {', '.join(DRAWING_KEYS)}; lengths in mm, um or m, "
                                 "dihedral in arcmin or deg; VALUE >= 0", part)
            out[key] = value * units[unit]
    return out


def drawing_verdicts(measured: dict, leg_m: float, tolerances: dict) -> list[dict]:
    """The dimensional check against a drawing's tolerances (both signs), apart from the RCS
    verdict: each ``{name, value, tolerance, unit, within}`` in report units."""
    import numpy as np

    legs = np.abs(np.asarray(measured["legs_m"]) - leg_m)
    facts = {"leg": ("largest leg deviation from the nominal (either sign)", legs.max(), 1e3,
                     "mm"),
             "dihedral": ("largest dihedral error |δ|",
                          np.abs(measured["dihedral_errors_rad"]).max(), 60 * 180 / math.pi,
                          "arcmin"),
             "flatness": ("largest plate flatness", max(measured["flatness_m"]), 1e3, "mm"),
             "seam": ("largest seam gap", max(measured["seam_gap_m"]), 1e3, "mm"),
             "roughness": ("largest plate roughness Rq", max(measured["roughness_rq_m"]), 1e6,
                           "um")}
    out = []
    for key, tol in tolerances.items():
        name, value, scale, unit = facts[key]
        out.append({"name": name, "key": key, "value": float(value) * scale,
                    "tolerance": tol * scale, "unit": unit,
                    "within": bool(float(value) <= tol * (1 + 1e-9) + 1e-12)})
    return out


def part_kind(measured: dict, target: str | None) -> str:
    """The reflector kind the loss is referenced to: ``target`` where given (refused when the
    plates' shapes say the other kind), else what the shapes say (refused when ambiguous)."""
    shape = measured["plate_shape"]
    found = shape["kind"]
    ratios = ", ".join(f"{r:.3f}" for r in shape["area_ratios"])
    if target is not None and found is not None and found != target:
        raise InputError("--target", f"contradicts the part: its plates are {found} plates "
                         f"(area / leg parallelogram = {ratios})", target)
    if target is None and found is None:
        raise InputError("--target", "must be given (trihedral or square-trihedral): the "
                         f"plates' shapes are ambiguous (area / leg parallelogram = {ratios})",
                         None)
    return target or found


def verify_part(mesh_path: Path, unit: str | None, leg_m: float, band_hz, budget_db: float,
                window_deg: float, band_points: int = 3, rays_per_wavelength: float = 10.0,
                target: str | None = None, drawing: dict | None = None,
                advice_limits: str = "table", method: str = "auto", reporter=None,
                coating=None) -> dict:
    """Measure, solve, compare: the sign-off record (SI inside, report units in the record).
    ``reporter`` (:class:`reports.commands.progress.Reporter`; None: silent): the estimate
    line, once the part is read and its engine known, and a bar over the directions.
    ``coating`` (:class:`reports.commands.coating_options.CoatingRequest`, or the part's
    coating sidecar when None): the part's finish or weather; the reference stays the bare
    perfect reflector, so the loss includes the layers'."""
    import numpy as np

    from geometry.fast_mesh import trihedral_mesh
    from geometry.inspect import inspect_mesh, to_report_units
    from geometry.io import check_size, read_model

    mesh = read_model(mesh_path, unit)
    check_size(mesh)
    measured = inspect_mesh(mesh, target or "trihedral")
    kind = part_kind(measured, target)
    lo, hi = band_hz
    freqs = np.array([0.5 * (lo + hi)]) if band_points == 1 or lo == hi else \
        np.linspace(lo, hi, band_points)
    offsets = window_offsets(window_deg)
    th_p, ph_p = _directions(measured["edges"], offsets)
    th_0, ph_0 = _directions(np.eye(3), offsets)
    from rcs_solver.api import resolve_method

    # the engine that takes the part (auto: beams for flat plates, rays for a bowed or rough
    # one) solves the perfect reference too, so that the loss has no engine difference in it
    from reports.commands.coating_options import mesh_coating

    coat = mesh_coating(coating, mesh_path, mesh)
    engine, _ = resolve_method(mesh, method, coating=coat)
    from reports.commands.progress import Reporter, beams_seconds, rays_seconds

    rep = reporter if reporter is not None else Reporter(quiet=True)
    n_dir = len(th_p) + len(th_0)
    if engine == "beams":
        seconds = beams_seconds(n_dir, 5) * len(freqs)
    else:  # rays: the ray tubes over the part's bounding disc at the top of the band
        from rcs_solver.api import C0_M_PER_S
        from rcs_solver.scene import bounding_sphere

        radius = bounding_sphere(np.asarray(mesh.vertices, float))[1]
        spacing = C0_M_PER_S / float(freqs.max()) / rays_per_wavelength
        seconds = rays_seconds(n_dir * math.pi * radius ** 2 / spacing ** 2)
    rep.estimate(f"verify: {len(th_p)} directions × {len(freqs)} frequencies, part and perfect "
                 f"reference ({engine})", seconds)
    square = kind == "square-trihedral"
    with rep.bar(n_dir, "verify", "dir") as bar:
        sig_part = _solve_dirs(mesh, freqs, th_p, ph_p, rays_per_wavelength, engine, bar.update,
                               coat)
        sig_ref = _solve_dirs(trihedral_mesh((leg_m,) * 3, square=square), freqs, th_0, ph_0,
                              rays_per_wavelength, engine, bar.update)
    loss = sig_part / sig_ref
    worst = float(loss.min())
    worst_db = 10 * math.log10(max(worst, 1e-30))
    thr = 10.0 ** (-budget_db / 10.0)
    crit = [criterion("worst loss across the band and the incidence window", worst_db,
                      -budget_db, "dB", worst >= thr, decisive=True)]
    tips = advice(measured, leg_m, band_hz, freqs, band_points, budget_db,
                  rays_per_wavelength, advice_limits)
    draw = drawing_verdicts(measured, leg_m, drawing or {})
    rcs_ok = crit[0]["passed"]
    draw_ok = all(d["within"] for d in draw) if draw else None
    return {"passed": bool(rcs_ok and draw_ok is not False), "rcs_passed": bool(rcs_ok),
            "drawing_passed": draw_ok, "decided_by": "worst_loss",
            "worst_loss_db": worst_db, "criteria": crit, "advice": tips, "drawing": draw,
            "advice_limits": advice_limits,
            "reference": {"kind": kind, "detected_kind": measured["plate_shape"]["kind"],
                          "given_target": target, "legs_m": [leg_m] * 3,
                          "model": f"perfect zero-thickness {kind} of the nominal leg, the "
                                   "same directions (relative to its edges) and frequencies"},
            "mesh": str(mesh_path), "leg_m": leg_m,
            "band_ghz": [lo / 1e9, hi / 1e9], "freqs_ghz": (freqs / 1e9).tolist(),
            "loss_budget_db": budget_db, "window_deg": window_deg,
            "rays_per_wavelength": rays_per_wavelength, "method": engine,
            "coating": None if coat is None else coat.attrs(),
            "directions": [{"offset_deg": math.degrees(o), "azimuth_deg": math.degrees(a)}
                           for o, a in offsets],
            "loss_db": (10 * np.log10(np.maximum(loss, 1e-30))).tolist(),
            "measured": {k: v for k, v in to_report_units(measured).items()
                         if k not in ("edges",)},
            "limits_basis": "the verdict is the worst loss against the budget alone; the "
                            "measured defects are advice, each beside the limit named in its "
                            "basis"}


def _figure(record: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    loss = np.asarray(record["loss_db"])
    fig, ax = plt.subplots(figsize=(7, 3.2))
    x = np.arange(len(loss))
    for k, f in enumerate(record["freqs_ghz"]):
        ax.plot(x, loss[:, k], "o-", ms=3, label=f"{f:g} GHz")
    ax.axhline(-record["loss_budget_db"], color="r", ls="--", label="budget")
    ax.set_xlabel("direction (0: boresight; then rings at ½ and 1 × window, 8 azimuths)")
    ax.set_ylabel("loss vs perfect [dB]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(record: dict, out: Path) -> None:
    """The one-page HTML sign-off (figure, criteria, measured values) into folder ``out``."""
    import html
    import shutil
    import tempfile

    from reports.atomic import REPORT_MARKER, check_out_dir, current_umask, replace_dir

    out = check_out_dir(out, "--report")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        _figure(record, tmp / "loss.png")
        rows = "".join(
            f"<tr class='{'pass' if c['passed'] else 'fail'}'><td>{html.escape(c['name'])}</td>"
            f"<td>{c['value']:.4g}</td><td>{c['limit']:.4g}</td><td>{c['unit']}</td>"
            f"<td>{'PASS' if c['passed'] else 'FAIL'}</td></tr>" for c in record["criteria"])
        rows += "".join(
            f"<tr class='{'pass' if d['within'] else 'fail'}'><td>drawing: "
            f"{html.escape(d['name'])}</td><td>{d['value']:.4g}</td><td>{d['tolerance']:.4g}"
            f"</td><td>{d['unit']}</td><td>{'PASS' if d['within'] else 'FAIL'}</td></tr>"
            for d in record["drawing"])
        tips = "".join(
            f"<tr><td>{html.escape(a['name'])}</td><td>{a['value']:.4g}</td><td>"
            f"{'—' if a['limit'] is None else format(a['limit'], '.4g')}</td><td>{a['unit']}"
            f"</td><td>{html.escape(a['basis'])}</td></tr>" for a in record["advice"])
        meas = "".join(f"<tr><td>{html.escape(k)}</td><td>{html.escape(json.dumps(v))}</td></tr>"
                       for k, v in record["measured"].items())
        verdict = "PASSED" if record["passed"] else "FAILED"
        page = f"""<!DOCTYPE html><html><head><meta charset="utf-8">
<title>cornercal sign-off: {html.escape(Path(record['mesh']).name)}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:1em auto}}
td,th{{border:1px solid #ccc;padding:2px 6px}}table{{border-collapse:collapse}}
.pass td:nth-child(5){{color:green}}.fail td:nth-child(5){{color:#c00;font-weight:bold}}</style>
</head><body><h1>Sign-off: {html.escape(Path(record['mesh']).name)} — {verdict}</h1>
<p>Nominal leg {record['leg_m']:g} m, band {record['band_ghz'][0]:g}–{record['band_ghz'][1]:g}
GHz, loss budget {record['loss_budget_db']:g} dB, window ±{record['window_deg']:g}° around the
measured boresight; worst loss {record['worst_loss_db']:.2f} dB. {html.escape(
            record['limits_basis'])}.</p>
<table><tr><th>criterion</th><th>measured</th><th>limit</th><th>unit</th><th></th></tr>
{rows}</table><h2>Advice (not part of the verdict)</h2>
<table><tr><th>defect</th><th>measured</th><th>limit</th><th>unit</th><th>basis</th></tr>
{tips}</table><h2>Loss against the perfect {html.escape(record['reference']['kind'])}</h2>
<img src="loss.png" alt="loss">
<h2>Measured</h2><table>{meas}</table></body></html>"""
        (tmp / "index.html").write_text(page, encoding="utf-8")
        (tmp / "signoff.json").write_text(json.dumps(record, indent=1), encoding="utf-8")
        (tmp / REPORT_MARKER).write_text(json.dumps({"kind": "verify"}), encoding="utf-8")
        mode = 0o777 & ~current_umask()
        tmp.chmod(mode)
        replace_dir(tmp, out, "--report")
        tmp = None
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def verify(
    mesh: Annotated[Path, typer.Option("--mesh", help="The part: STEP, STL, PLY or OBJ.")],
    leg: Annotated[float, typer.Option("--leg", help="Nominal leg length in m (of the "
                                                          "perfect reflector of its kind).")],
    unit: Annotated[str | None, typer.Option(
        "--unit", help="Length unit of the mesh numbers: m, cm, mm, um, in or ft; required "
                       "for STL, PLY and OBJ (a STEP carries its own).")] = None,
    target: Annotated[str | None, typer.Option(
        "--target", help="trihedral | square-trihedral: the part's kind, whose perfect "
                         "reflector the loss is referenced to (default: read from the plates' "
                         "shapes; refused when it contradicts them).")] = None,
    band: Annotated[str, typer.Option("--band", help="Radar band LO-HI in GHz, e.g. "
                                                          "76-77.")] = "76-77",
    loss_budget_db: Annotated[float, typer.Option(
        "--loss-budget-db", help="Largest allowed RCS loss in dB (> 0): the verdict.")] = 1.0,
    window_deg: Annotated[float, typer.Option(
        "--window-deg", help="Incidence window: a cone of this half-angle in degrees about the "
                             "boresight (0 = boresight only; within [0, 20]).")] = 5.0,
    band_points: Annotated[int, typer.Option(
        "--band-points", help="Frequencies across the band, edges included.")] = 3,
    rays_per_wavelength: Annotated[float, typer.Option(
        "--rays-per-wavelength", help="Solver ray density (rays only).")] = 10.0,
    method: Annotated[str, typer.Option(
        "--method", help="Engine: auto (beams, exact polygon beams, for a part of flat plates; "
                         "rays for a bowed, wavy or rough one), beams or rays. The perfect "
                         "reference is solved by the same engine; the JSON's 'method' says "
                         "which.")] = "auto",
    drawing_tolerance: Annotated[list[str] | None, typer.Option(
        "--drawing-tolerance", help="A drawing's dimensional tolerance, KEY=VALUE+UNIT "
                                    "(repeatable or comma list; keys leg, dihedral, flatness, "
                                    "seam, roughness; e.g. leg=0.5mm,dihedral=10arcmin): a "
                                    "verdict of its own beside the RCS one; outside it "
                                    "also exits 1.")] = None,
    advice_limits: Annotated[str, typer.Option(
        "--advice-limits", help="table: the advice limits of flatness, seam and dihedral "
                                "errors are the tolerance table's (solver, about a minute); "
                                "laws: closed laws only, each labelled.")] = "table",
    coating: CoatingOpt = None,
    coating_plates: CoatingPlatesOpt = None,
    temperature_c: TemperatureOpt = 20.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the sign-off as JSON.")] = False,
    report: Annotated[Path | None, typer.Option(
        "--report", help="Write a one-page HTML sign-off into this folder.")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Sign-off of a part: measure it, solve its RCS over band and window; PASS/FAIL by the
    worst loss against the budget (exit 0/1), the measured defects as advice."""
    from reports.commands.tolerance_cmd import parse_band

    if not (math.isfinite(leg) and 0.005 <= leg <= 2.0):
        raise InputError("--leg", "must be a nominal leg within [0.005, 2] m", leg)
    if target is not None and target not in ("trihedral", "square-trihedral"):
        raise InputError("--target", "must be trihedral or square-trihedral", target)
    band_hz = parse_band(band)
    if not (math.isfinite(loss_budget_db) and loss_budget_db > 0):
        raise InputError("--loss-budget-db", "must be a loss budget > 0 dB", loss_budget_db)
    if not (math.isfinite(window_deg) and 0 <= window_deg <= 20):
        raise InputError("--window-deg", "must be within [0, 20] degrees", window_deg)
    if not 1 <= band_points <= 16:
        raise InputError("--band-points", "must be a whole number in [1, 16]", band_points)
    if not (math.isfinite(rays_per_wavelength) and 0 < rays_per_wavelength <= 200):
        raise InputError("--rays-per-wavelength", "must be in (0, 200]", rays_per_wavelength)
    if advice_limits not in ADVICE_MODES:
        raise InputError("--advice-limits", f"must be one of {', '.join(ADVICE_MODES)}",
                         advice_limits)
    drawing = parse_drawing_tolerances(drawing_tolerance)
    from rcs_solver.api import validate_method

    validate_method(method)
    if report is not None:
        from reports.atomic import check_out_dir

        check_out_dir(report, "--report")
    import sys

    from reports.commands.progress import Reporter

    reporter = Reporter(quiet)
    _QUIET["on"] = reporter.quiet
    # the estimate and the bar on a terminal only: in a CI log a bad part's error, or a
    # failure inside, stays the one line on stderr
    shown = reporter if sys.stderr.isatty() else Reporter(quiet=True)
    from reports.commands.coating_options import coating_request

    request = coating_request(coating, coating_plates, temperature_c, band_hz)
    record = verify_part(mesh, unit, leg, band_hz, loss_budget_db, window_deg, band_points,
                         rays_per_wavelength, target, drawing, advice_limits, method,
                         reporter=shown, coating=request)
    if report is not None:
        write_report(record, report)
        reporter.line(f"wrote {report}/index.html")
    if as_json:
        typer.echo(json.dumps(record))
    else:
        c = record["criteria"][0]
        typer.echo(f"{'PASS' if c['passed'] else 'FAIL'}  {c['name']}: {c['value']:.4g} "
                   f"{c['unit']} (limit {c['limit']:.4g} {c['unit']}; reference: perfect "
                   f"{record['reference']['kind']})")
        for a in record["advice"]:
            lim = "no limit" if a["limit"] is None else \
                f"{'within' if a['within'] else 'beyond'} {a['limit']:.4g} {a['unit']}"
            typer.echo(f"advice  {a['name']}: {a['value']:.4g} {a['unit']} ({lim}; "
                       f"{a['basis']})")
        for d in record["drawing"]:
            typer.echo(f"{'PASS' if d['within'] else 'FAIL'}  drawing: {d['name']}: "
                       f"{d['value']:.4g} {d['unit']} (tolerance {d['tolerance']:.4g} "
                       f"{d['unit']})")
        draw = "" if record["drawing_passed"] is None else \
            f"; drawing {'PASSED' if record['drawing_passed'] else 'FAILED'}"
        typer.echo(f"{'PASSED' if record['passed'] else 'FAILED'}: worst loss "
                   f"{record['worst_loss_db']:.2f} dB (budget {loss_budget_db:g} dB){draw}")
    if not record["passed"]:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    app.command("verify")(verify)

"""``cornercal pattern --workers N | --scheduler ADDRESS``: a large θ × φ grid on Dask.

The grid is cut into blocks of whole θ rows of about :data:`DIRECTIONS_PER_TASK` directions
(every frequency of a direction is traced with it). A task carries the command's options (the
target's parameters, or a mesh file path the workers can read) and its θ values; each worker
builds the scene once (the solver's per-process scene cache) and solves its rows with exactly
the in-process code (:func:`reports.commands.rcs_cmd._solve`). The blocks are joined along θ
in order; every direction is solved independently, so the pattern equals the in-process one
(to the solver's float round-off). Counters (``solve_seconds``, ``rays_total``,
``hits_total``, ``beam_pieces_total``) are summed over the blocks. ``--method auto`` is
resolved once before the tasks are sent (:func:`reports.commands.rcs_cmd.resolved_method`), so
every block runs the same engine and the dataset's ``method`` names it.
"""

from __future__ import annotations

import numpy as np

DIRECTIONS_PER_TASK = 512
SUMMED_ATTRS = ("solve_seconds", "rays_total", "hits_total", "beam_pieces_total")


def _theta_text(values_deg) -> str:
    return ",".join(repr(float(v)) for v in values_deg)  # exact round trip of each float


def check_options(options: dict) -> None:
    """Every check the in-process command makes before solving: the options, the target's own,
    and its electrical size (at least 2 wavelengths at the lowest frequency)."""
    from rcs_solver.api import (
        validate_angles,
        validate_edges,
        validate_frequencies,
        validate_method,
        validate_settings,
    )
    from rcs_solver.scene import bounding_sphere
    from reports.commands.rcs_cmd import (
        _solver_mesh,
        check_electrical_size,
        parse_orders,
        parse_values,
    )
    from reports.commands.target_options import target_from_options

    freq_hz = validate_frequencies(parse_values("--freq", options["freq"]))
    validate_angles(np.radians(parse_values("--theta-deg", options["theta_deg"])),
                    np.radians(parse_values("--phi-deg", options["phi_deg"])))
    validate_settings(options["rays_per_wavelength"], options["bounces"],
                      parse_orders(options["orders"]))
    validate_method(options.get("method", "auto"))
    validate_edges(options.get("edges", "none"))
    choice = target_from_options(*(options[k] for k in ("target", "leg", "legs", "skew_deg",
                                                         "thickness", "pose_deg", "size",
                                                         "fold_deg", "radius", "mesh", "unit")),
                                 defects=options.get("defects"))
    # the in-process command's refusal of a target under 2 λ (a unit slip, --freq 77), here
    # before any task is sent rather than from every worker
    vertices = np.asarray(_solver_mesh(choice).vertices, dtype=float)
    check_electrical_size(bounding_sphere(vertices)[1], freq_hz, options["freq"])


def pattern_block(options: dict, theta_deg: str, ctx: dict | None = None):
    """Solve the rows ``theta_deg`` (comma list) of the pattern ``options`` describe."""
    from reports.commands import rcs_cmd
    from validation.compute import prepare_worker as _prepare_worker

    _prepare_worker(ctx)
    return rcs_cmd._solve(**{**options, "theta_deg": theta_deg})


def solve_pattern(engine, options: dict, reporter=None):
    """The pattern of ``options`` (the keyword arguments of ``rcs_cmd._solve``) on ``engine``;
    ``reporter`` (:class:`reports.commands.progress.Reporter`, None: silent) shows a bar over
    the directions as blocks finish."""
    import xarray as xr

    from reports.commands.rcs_cmd import parse_values

    theta = parse_values("--theta-deg", options["theta_deg"])
    n_phi = len(parse_values("--phi-deg", options["phi_deg"]))
    rows = max(1, DIRECTIONS_PER_TASK // max(1, n_phi))
    ctx = engine.worker_context()
    items = [(options, _theta_text(theta[a:a + rows]), ctx) for a in range(0, len(theta), rows)]
    from reports.commands.progress import Reporter

    reporter = reporter if reporter is not None else Reporter(quiet=True)
    parts: list = [None] * len(items)
    with reporter.bar(len(theta) * n_phi, "pattern", "dir") as bar:
        for i, part in engine.map_unordered(pattern_block, items):
            parts[i] = part
            bar.update(part.sizes["theta"] * n_phi)
    if len(parts) == 1:
        return parts[0]
    ds = xr.concat(parts, dim="theta", data_vars="minimal", coords="minimal",
                   compat="override", combine_attrs="override")
    for key in SUMMED_ATTRS:
        if key in parts[0].attrs:
            ds.attrs[key] = type(parts[0].attrs[key])(np.sum([p.attrs[key] for p in parts]))
    ds.attrs.update(engine.describe())
    return ds

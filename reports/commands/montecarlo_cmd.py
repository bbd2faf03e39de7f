"""``cornercal montecarlo``: a resumable Monte Carlo campaign of imperfect trihedrals.

Degrees, millimetres and GHz live here; :mod:`validation.montecarlo.campaign` gets SI. The
campaign is written to ``--out`` after every chunk (``mc.zarr``: a Zarr store, each chunk into
its own region; ``mc.nc``: netCDF, for small campaigns; ``--export mc.nc`` writes a finished
Zarr campaign as netCDF too); run the same command again after an interruption and it continues
where it stopped. Another campaign's file, or any file that is not a cornercal campaign, is
never overwritten. ``--workers N`` / ``--scheduler ADDRESS`` run the chunks on Dask
(:mod:`reports.commands.engine_options`); the numbers are the same as in-process.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import typer

from geometry.errors import InputError
from reports.commands.engine_options import (
    SCHEDULER_HELP,
    WORKERS_HELP,
    check_engine_options,
    engine_for,
)
from reports.commands.progress import QUIET_HELP
from validation.montecarlo import DEFAULT_CHUNK

MIN_CHUNK, MAX_CHUNK = 16, 4096

#: Cost model of a campaign (reports.commands.progress): seconds per realization by engine
#: (beams: every loss factor of a flat-plate realization at its direction; rays: plate
#: defects, about 0.06 M rays each), 2 cores.
MC_SECONDS_PER_REALIZATION = {"beams": 2e-3, "rays": 5e-2}


def _summary_lines(fits: dict) -> list[str]:
    lines = [f"{'factor':<11} {'n':>6} {'mean':>8} {'mean dB':>8} {'beta α':>9} {'beta β':>7}"
             f" {'seed approx α':>13}"]
    for name, r in fits.items():
        approx = f"{r['approx_alpha']:.3f}" if "approx_alpha" in r else "-"
        db = 10 * math.log10(r["mean"]) if r["mean"] > 0 else float("-inf")
        lines.append(f"{name:<11} {r['n']:>6} {r['mean']:>8.5f} {db:>8.3f} "
                     f"{r['beta_alpha']:>9.3f} {r['beta_beta']:>7.3f} {approx:>13}")
        if "normal_mean" in r:
            lines.append(f"{'':<11} normal fit: mean {r['normal_mean']:.5f}, "
                         f"std {r['normal_std']:.5f}")
    return lines


def montecarlo(
    realizations: int = typer.Option(..., "--realizations", help="number of realizations"),
    leg: float = typer.Option(0.1, "--leg", help="nominal leg length in m"),
    sigma_dihedral_deg: float = typer.Option(
        0.0, "--sigma-dihedral-deg", help="σ of the dihedral errors in degrees (normal)"),
    sigma_leg_mm: float = typer.Option(0.0, "--sigma-leg-mm",
                                       help="σ of the leg length in mm (normal)"),
    sigma_theta_deg: float = typer.Option(
        0.0, "--sigma-theta-deg", help="σ of the elevation orientation error in degrees"),
    sigma_phi_deg: float = typer.Option(
        0.0, "--sigma-phi-deg", help="σ of the azimuth orientation error in degrees"),
    vehicle_spread: bool = typer.Option(
        False, "--vehicle-spread",
        help="azimuth incidence uniform over the highway range of appendix A"),
    seed: int = typer.Option(..., "--seed", help="random seed (recorded in the output)"),
    bow_mm: str = typer.Option(None, "--bow-mm", help="plate bow sagitta H in mm, one value or "
                               "H1,H2,H3 (> 0 towards the inside); every realization"),
    flatness_mm: float = typer.Option(None, "--flatness-mm", help="flatness zone T in mm, "
                                      "filled by each realization's own random shape"),
    roughness_um: float = typer.Option(None, "--roughness-um", help="roughness Rq in µm "
                                       "(each realization its own surface; needs --corr-mm)"),
    corr_mm: float = typer.Option(None, "--corr-mm",
                                  help="correlation length LC of the roughness in mm"),
    seam_gap_mm: float = typer.Option(None, "--seam-gap-mm",
                                      help="seam gap G in mm at every fold line"),
    out: str = typer.Option(..., "--out", help="campaign store: mc.zarr (Zarr, for large and "
                            "distributed campaigns) or mc.nc (netCDF); resumable"),
    freq_ghz: float = typer.Option(77.0, "--freq-ghz", help="frequency in GHz"),
    dihedral_mode: str = typer.Option(
        "independent", "--dihedral-mode",
        help="independent: one error per dihedral angle; common: the same error on all three "
             "(the seed's 'threefold' δ of eq. 3.58)"),
    leg_mode: str = typer.Option(
        "common", "--leg-mode",
        help="common: one leg error for all three legs (the seed's 3.55); independent"),
    polarization: str = typer.Option("VV", "--polarization", help="VV or HH"),
    rays_per_wavelength: float = typer.Option(10.0, "--rays-per-wavelength",
                                              help="solver ray density"),
    orders: str = typer.Option(
        "1,2,3,4", "--orders",
        help="bounce orders summed into the RCS (3: the triple bounce alone, closest to the "
             "seed's geometric-optics formulas)"),
    method: str = typer.Option(
        "auto", "--method", help="engine: rays, beams (exact polygon beams, flat plates) or "
        "auto (beams unless plate defects make the plates curved). The store's 'method' and "
        "the JSON say which ran."),
    coating: str = typer.Option(
        None, "--coating", help="layers on the plates, from the air side down "
        "(MATERIAL:THICKNESS, comma list: powder:80um,water:100um; µm, um or mm): every "
        "realization carries them, the ideal stays the bare reflector"),
    coating_plates: str = typer.Option(
        None, "--coating-plates", help="coat only these plates (xy, yz, zx); default all"),
    temperature_c: float = typer.Option(20.0, "--temperature-c",
                                        help="temperature of the layers in °C"),
    json_out: bool = typer.Option(False, "--json", help="print the fits as JSON"),
    no_progress: bool = typer.Option(False, "--quiet", "--no-progress", help=QUIET_HELP),
    workers: int | None = typer.Option(None, "--workers", help=WORKERS_HELP),
    scheduler: str | None = typer.Option(None, "--scheduler", help=SCHEDULER_HELP),
    chunk_size: int = typer.Option(
        DEFAULT_CHUNK, "--chunk-size",
        help=f"realizations per unit of work and per Zarr chunk, in [{MIN_CHUNK}, {MAX_CHUNK}] "
             "(part of the campaign's identity: resume with the same value)"),
    export: str | None = typer.Option(
        None, "--export", help="also write the finished campaign as netCDF (FILE.nc)"),
) -> None:
    """Sample reflectors and their installation, solve each loss factor, fit the results."""
    from reports.atomic import check_writable
    from validation.montecarlo import store
    from validation.montecarlo.campaign import CampaignConfig, run_campaign
    from validation.montecarlo.fits import fit_campaign

    check_engine_options(workers, scheduler)
    if not MIN_CHUNK <= chunk_size <= MAX_CHUNK:
        raise InputError("--chunk-size", f"must be within [{MIN_CHUNK}, {MAX_CHUNK}]",
                         chunk_size)
    if export is not None:
        if Path(export).suffix.lower() != ".nc":
            raise InputError("--export", "must end in .nc (netCDF)", export)
        check_writable(Path(export), "--export")

    deg = math.pi / 180.0
    from reports.commands.target_options import defects_from_options

    plates = defects_from_options(bow_mm, flatness_mm, roughness_um, corr_mm, seam_gap_mm, seed)
    plate_kw = {} if plates is None else {
        "bow_m": plates.bow_m, "flatness_m": plates.flatness_m,
        "roughness_rq_m": plates.roughness_rq_m, "corr_m": plates.corr_m,
        "seam_gap_m": plates.seam_gap_m}
    config = CampaignConfig(
        realizations=realizations, seed=seed, leg_m=leg, freq_hz=freq_ghz * 1e9,
        sigma_leg_m=sigma_leg_mm * 1e-3, sigma_dihedral_rad=sigma_dihedral_deg * deg,
        sigma_theta_rad=sigma_theta_deg * deg, sigma_phi_rad=sigma_phi_deg * deg,
        vehicle_spread=vehicle_spread, leg_mode=leg_mode, dihedral_mode=dihedral_mode,
        **plate_kw,
        polarization=polarization.upper(), rays_per_wavelength=rays_per_wavelength,
        orders=",".join(o.strip() for o in orders.split(",")), chunk_size=chunk_size,
        method=method, coating=coating or "", coating_plates=coating_plates or "",
        temperature_c=temperature_c,
    ).validate()
    store.check(Path(out), config)  # another campaign's store: refused before any cluster

    from reports.commands.progress import Reporter

    reporter = Reporter(quiet=no_progress)
    engine_name = config.engine()
    per_real = MC_SECONDS_PER_REALIZATION.get(engine_name, MC_SECONDS_PER_REALIZATION["rays"])
    reporter.estimate(f"montecarlo: {config.realizations} realizations × 1 direction "
                      f"({engine_name}; realizations already in {out} are skipped)",
                      config.realizations * per_real)
    bar = None
    state = {"done": 0}

    def progress(k: int) -> None:
        nonlocal bar
        state["done"] += k
        if bar is None:  # the first call: the realizations already in the store
            bar = reporter.bar(config.realizations, "montecarlo", "real", initial=k)
        else:
            bar.update(k)

    try:
        with engine_for(workers, scheduler):
            ds = run_campaign(config, Path(out), progress=progress)
    except BaseException as exc:  # close the bar first: the error is then the last line
        if bar is not None:
            bar.close()
        if isinstance(exc, KeyboardInterrupt):
            typer.echo(f"interrupted: {state['done']} of {config.realizations} realizations "
                       f"are saved in {out}; run the same command again to continue", err=True)
            raise typer.Exit(code=130) from None
        raise
    if bar is not None:
        bar.close()
    if export is not None:
        from reports.atomic import atomic_path

        with atomic_path(Path(export), "--export") as tmp:
            store.export_netcdf(ds, tmp)
    fits = fit_campaign(ds)
    if json_out:
        typer.echo(json.dumps({"out": str(out), "seed": seed,
                               "fingerprint": ds.attrs["fingerprint"],
                               "sigma_ideal_m2": ds.attrs.get("sigma_ideal_m2"),
                               "method": ds.attrs.get("method", config.engine()),
                               "elapsed_s": ds.attrs.get("elapsed_s"), "fits": fits}, indent=2))
        return
    typer.echo(f"{out}: {config.realizations} realizations, seed {seed}, "
               f"σ_ideal {ds.attrs.get('sigma_ideal_m2', float('nan')):.4g} m², "
               f"{float(ds.attrs.get('elapsed_s', 0.0)):.1f} s of solving")
    for line in _summary_lines(fits):
        typer.echo(line)


def register(app: typer.Typer) -> None:
    """Add the ``montecarlo`` command to ``app``."""
    app.command("montecarlo")(montecarlo)

"""``cornercal size``: minimum required RCS and leg length of a highway calibration trihedral.

Thin layer: parse the options, call :func:`reports.sizing.size.compute_size`, print.
"""

from __future__ import annotations

import json

import typer

from geometry.errors import InputError

RADAR_HELP = "itu-lrr | itu-srr | ars30x, or a TOML file with the presets' keys"


def _number(option: str, text: str | None) -> float | None:
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise InputError(option, "must be a number", text) from None


def register(app: typer.Typer) -> None:
    """Add the ``size`` command to ``app``."""

    from validation.radar.config import HIGHWAY_KEYS, RADAR_KEYS

    toml_help = (RADAR_HELP + ". A TOML file holds the tables [radar] with the keys "
                 + ", ".join(RADAR_KEYS) + " and [highway] with the keys "
                 + ", ".join(HIGHWAY_KEYS) + " (every key required, each names its unit), "
                 "optionally [meta] (name, source) and [datasheet].")

    @app.command("size", help="Minimum required RCS (eq. 2.13) and leg length (eq. 2.11) of a "
                              "triangular trihedral (three right-isosceles plates, leg l along "
                              "each axis) for one radar on the highway of appendix A.")
    def size(
        radar: str = typer.Option(..., "--radar", help=toml_help),
        snr_db: str | None = typer.Option(
            None, "--snr-db", help="required SNR in dB (default: the preset's snr_req_db)"
        ),
        pulse_us: str | None = typer.Option(
            None, "--pulse-us", help="chirp/pulse duration in µs (default: the preset's pulse_us)"
        ),
        json_out: bool = typer.Option(False, "--json", help="print the result as JSON"),
    ) -> None:
        """Minimum required RCS (eq. 2.13) and leg length (eq. 2.11) for one radar."""
        from reports.sizing.size import compute_size
        from validation.radar.config import load

        try:
            result = compute_size(
                load(radar), _number("--snr-db", snr_db), _number("--pulse-us", pulse_us)
            )
        except InputError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(code=2) from None
        if json_out:
            typer.echo(json.dumps(result, indent=2))
            return
        d = result["derived"]
        inp = result["inputs"]
        typer.echo(
            f"{inp['radar']}: sigma_req = {result['sigma_req_dbsm']:.2f} dBsm "
            f"({d['sigma_req_m2']:.4g} m^2) at R = {result['range_m']:.3f} m, "
            f"SNR {inp['snr_req_db']:.2f} dB, tau {inp['pulse_us']:g} us\n"
            f"leg l_min = {result['leg_min_m']:.4f} m at boresight "
            f"(theta {d['theta_ideal_deg']:.4f} deg, phi {d['phi_ideal_deg']:.0f} deg); "
            f"{d['leg_min_over_window_m']:.4f} m to hold sigma_req over the whole incidence window"
        )

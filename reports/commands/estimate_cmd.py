"""``cornercal estimate``: estimate the radar healthiness ratio Q from normalized RCS measurements.

Input: a CSV with a header row and a column ``sigma_norm`` (σ' of eq. 4.10, dimensionless) and,
optionally, ``target_id``. Without ``target_id`` the rows mean what the seed's equations mean for
each method: ``mom-*`` one row per independent target (section 4.2); ``map``/``mle`` all rows
repeated measurements of one target (eq. 4.30); ``multi-target`` one row per target (eq. 4.21).
With ``target_id``, ``map``/``mle`` need a single id, ``mom-*`` use one mean per target (noise
std then s/sqrt(mean repeats), exact for equal repeat counts), and ``multi-target`` groups the
repeats of each target (eq. 4.29).

Loss distribution: ``--loss beta:ALPHA,BETA`` or ``--loss-samples mc.nc[:VARIABLE]`` (solver
Monte Carlo, variable ``L_total`` by default, dimension ``realization``; used as a
kernel-smoothed empirical distribution). ``--noise-std`` is the std of n' in σ' units; omitted
means the noise-free model. ``--prior Q0,SQ`` is the normal prior of eq. (4.27), required by
``map`` and optional for ``multi-target`` (MAP instead of MLE).

``--json`` prints {"method", "Q_hat", "interval": [lo, hi], "n"} (n = number of measurements).

``--input drive.nc`` (a ``cornercal driveby`` output): the multi-target MLE of eq. (4.29) across
the reflectors passed, with the drive's own loss-distribution draws and per-target noise
variances (:mod:`validation.driveby.health`); ``--model extended`` (default: range, aspect and
road geometry known) or ``thesis`` (σ' = Q·L + n, F = 1). ``--method`` may then be omitted
(or ``multi-target``); ``--loss``/``--loss-samples``/``--noise-std``/``--prior`` do not apply.
Its ``interval`` includes the uncertainty of the loss model's mean (p(L) is estimated from the
drive's ``calibration_patterns`` units; delta method,
:func:`validation.driveby.health.interval_with_loss_model`); extra keys ``interval_noise`` (the
noise-only interval of eq. 4.29, p(L) taken as known) and ``loss_mean_rel_se``.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Annotated

import typer

from geometry.errors import InputError

METHODS = ("mom-skewness", "mom-kurtosis", "mom-mean", "map", "mle", "multi-target")


def _read_csv(path: Path):
    import numpy as np

    if not path.is_file():
        raise InputError("--input", "an existing CSV file", str(path))
    try:  # utf-8-sig: a spreadsheet's byte-order mark is not part of the first column's name
        with path.open(newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.reader(fh))
    except UnicodeDecodeError:
        raise InputError("--input", "a UTF-8 text CSV", f"{path.name}: not UTF-8 text") from None
    except csv.Error as exc:
        raise InputError("--input", "a CSV text file", f"{path.name}: {exc}") from None
    if any("\0" in c for r in rows for c in r):
        raise InputError("--input", "a CSV text file", f"{path.name}: holds NUL bytes (binary)")
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise InputError(
            "--input", "a CSV with a header row and at least one data row", "empty file"
        )
    header = [h.strip() for h in rows[0]]
    if "sigma_norm" not in header:
        raise InputError("--input", "a column 'sigma_norm'", f"columns {header}")
    if len(rows) < 2:
        raise InputError("--input", "at least one data row", "header only")
    i = header.index("sigma_norm")
    j = header.index("target_id") if "target_id" in header else None
    values, ids = [], []
    for line, r in enumerate(rows[1:], start=2):
        try:
            v = float(r[i])
        except (IndexError, ValueError):
            raise InputError("sigma_norm", "a number in every row", f"line {line}: {r}") from None
        if not math.isfinite(v):
            raise InputError("sigma_norm", "finite numbers (no NaN/inf)", f"line {line}: {r[i]}")
        if v < 0:
            raise InputError("sigma_norm", "normalized RCS must be >= 0", f"line {line}: {v}")
        values.append(v)
        if j is not None:
            if j >= len(r) or not r[j].strip():
                raise InputError("target_id", "a value in every row", f"line {line}")
            ids.append(r[j].strip())
    return np.array(values), (np.array(ids) if j is not None else None)


def _parse_loss(loss: str | None, loss_samples: str | None):
    from validation.estimators.loss_distributions import BetaLoss, EmpiricalLoss, load_loss_samples

    if (loss is None) == (loss_samples is None):
        raise InputError(
            "--loss / --loss-samples", "exactly one of them", "both" if loss else "neither"
        )
    if loss is not None:
        kind, _, params = loss.partition(":")
        try:
            a, b = (float(p) for p in params.split(","))
        except ValueError:
            raise InputError("--loss", "beta:ALPHA,BETA", loss) from None
        if kind.strip().lower() != "beta":
            raise InputError("--loss", "beta:ALPHA,BETA", loss)
        if not (math.isfinite(a) and math.isfinite(b) and a > 0 and b > 0):
            raise InputError("--loss", "beta:ALPHA,BETA with ALPHA > 0 and BETA > 0", loss)
        return BetaLoss(a, b)
    return EmpiricalLoss(load_loss_samples(loss_samples))


def _parse_prior(prior: str | None):
    if prior is None:
        return None
    try:
        q0, sq = (float(p) for p in prior.split(","))
    except ValueError:
        raise InputError("--prior", "Q0,SQ (two numbers)", prior) from None
    if not (math.isfinite(q0) and math.isfinite(sq) and sq > 0):
        raise InputError("--prior", "Q0,SQ with finite Q0 and SQ > 0", prior)
    return q0, sq


def run_estimate(method, input_path, loss, loss_samples, noise_std, prior, conf=0.95):
    """The command's work, callable from Python: returns the JSON dict."""
    import numpy as np

    from validation.estimators import moments
    from validation.estimators.bayes import estimate
    from validation.estimators.measurement_model import group_by_target, validate_noise_std

    if method not in METHODS:
        raise InputError("--method", "one of " + "|".join(METHODS), method)
    s = validate_noise_std(noise_std)
    dist = _parse_loss(loss, loss_samples)
    pr = _parse_prior(prior)
    values, ids = _read_csv(Path(input_path))
    if method.startswith("mom-"):
        data = group_by_target(values, ids)
        y = data.ybar
        s_eff = s / np.sqrt(data.n.mean()) if s > 0 else None
        fn = {
            "mom-skewness": moments.mom_skewness,
            "mom-kurtosis": moments.mom_kurtosis,
            "mom-mean": moments.mom_mean,
        }[method]
        r = fn(y, dist, s_eff, conf)
        return {
            "method": method,
            "Q_hat": r.Q_hat,
            "interval": list(r.interval),
            "n": int(values.size),
        }
    if method in ("map", "mle"):
        if ids is not None and np.unique(ids).size > 1:
            raise InputError(
                "--method",
                f"{method} estimates from one target; use multi-target for several",
                f"{np.unique(ids).size} target ids",
            )
        if method == "map" and pr is None:
            raise InputError("--prior", "required by --method map (Q0,SQ)", None)
        data = group_by_target(values, np.zeros(values.size, int))
        e = estimate(data, dist, s, pr if method == "map" else None, conf, method)
    else:
        data = group_by_target(values, ids)
        e = estimate(data, dist, s, pr, conf, "multi-target")
    return e.as_json()


def run_drive_estimate(input_path, method, model, conf=0.95, extra=()):
    """``estimate --input drive.nc``: the record of :func:`run_estimate` from a drive file."""
    import xarray as xr

    from validation.driveby.health import MODELS, estimate_drive
    from validation.driveby.simulate import TITLE

    if method not in (None, "multi-target"):
        raise InputError("--method", "multi-target (or omitted) for a drive file", method)
    if model not in MODELS:
        raise InputError("--model", " | ".join(MODELS), model)
    for option, value in extra:
        if value is not None:
            raise InputError(option, "does not apply to a drive file (its loss draws and "
                                     "noise variances are in the file)", value)
    path = Path(input_path)
    if not path.is_file():
        raise InputError("--input", "an existing file", str(path))
    try:
        ds = xr.open_dataset(path, engine="h5netcdf")
    except Exception as exc:  # noqa: BLE001 - not netCDF at all: bad input
        raise InputError("--input", "a netCDF file written by cornercal driveby",
                         f"{path.name}: {exc.__class__.__name__}") from None
    with ds:
        if ds.attrs.get("title") != TITLE:
            raise InputError("--input", "a netCDF file written by cornercal driveby",
                             f"{path.name}: title {ds.attrs.get('title')!r}")
        if "reflector_first" not in ds:
            raise InputError("--input", "a drive file in the frame x reflector layout "
                                        "(rerun cornercal driveby)", f"{path.name}: old layout")
    from validation.driveby.store import read_drive

    # the frame x reflector file, read back block by block (only the reflectors in view)
    e = estimate_drive(read_drive(path), model, conf)
    rel = e.extra["loss_mean_rel_se"]
    return {**e.as_json(),
            "interval_noise": [v if math.isfinite(v) else None for v in e.extra["interval_noise"]],
            "loss_mean_rel_se": rel if math.isfinite(rel) else None}


def register(app: typer.Typer) -> None:
    """Add the ``estimate`` command to the cornercal Typer app."""

    @app.command("estimate")
    def estimate_command(
        input: Annotated[
            Path, typer.Option("--input", help="CSV with column sigma_norm [, target_id], "
                                               "or a cornercal driveby drive.nc")
        ],
        method: Annotated[
            str | None, typer.Option("--method", help="estimator, one of " + ", ".join(METHODS)
                                              + " (CSV: required)")
        ] = None,
        model: Annotated[
            str, typer.Option("--model", help="drive.nc only: extended | thesis")
        ] = "extended",
        loss: Annotated[str | None, typer.Option("--loss", help="beta:ALPHA,BETA")] = None,
        loss_samples: Annotated[
            str | None, typer.Option("--loss-samples", help="mc.nc[:VARIABLE] (default L_total)")
        ] = None,
        noise_std: Annotated[
            float | None,
            typer.Option("--noise-std", help="std of n' in sigma_norm units; omit: noise-free"),
        ] = None,
        prior: Annotated[
            str | None, typer.Option("--prior", help="Q0,SQ normal prior on Q")
        ] = None,
        conf: Annotated[float, typer.Option("--conf", help="interval level")] = 0.95,
        as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
    ) -> None:
        """Estimate the radar healthiness ratio Q (seed chapter 4) with an interval."""
        if not (0 < conf < 1):
            raise InputError("--conf", "must be in (0, 1)", conf)
        if input.suffix == ".nc":
            out = run_drive_estimate(input, method, model, conf,
                                     (("--loss", loss), ("--loss-samples", loss_samples),
                                      ("--noise-std", noise_std), ("--prior", prior)))
        else:
            if method is None:
                raise InputError("--method", "required for a CSV input: " + "|".join(METHODS))
            out = run_estimate(method, input, loss, loss_samples, noise_std, prior, conf)
        if as_json:
            typer.echo(json.dumps(out))
        else:
            lo, hi = out["interval"]
            typer.echo(
                f"{out['method']}: Q_hat = {out['Q_hat']:.6g}  "
                f"{conf:.0%} interval [{lo:.6g}, {hi:.6g}]  n = {out['n']}"
            )

"""`cornercal rcs --batch requests.jsonl`: many RCS requests answered by one process.

A CI job that asks for hundreds of RCS values pays the start-up (Python, numpy, Mitsuba) and
the kernel compilation once instead of per call. The file holds one JSON object per line whose
keys are the options of ``cornercal rcs`` without the leading dashes, ``-`` written ``_``, and
whose values are what the command line takes::

    {"target": "trihedral", "leg": 0.1, "freq": "77e9", "theta_deg": "50:60:1", "phi_deg": "45",
     "orders": "3"}
    # a comment line; blank lines are allowed too
    {"mesh": "reflector.stl", "unit": "mm", "theta_deg": 54.7356}
    {"target": "sphere", "method": "rays"}

Numbers may be written as JSON numbers or strings, a list stands for a comma list
(``"legs": [0.1, 0.1, 0.1]``), ``null`` for "not given". Every line goes through the same
option parser as the command line (so the same values are accepted and the same errors name the
option); options given on the command line beside ``--batch`` are the defaults of every request.
A relative ``mesh`` path in a request is found in the batch file's folder (stdin: the current
folder); a missing one is refused saying where it was looked for.

Output: one line per request, in order: what ``rcs --json`` prints for it (a list of
records, each with ``"method"``: the engine that ran, rays or beams, as ``--method`` (default
auto) chose it), each record carrying ``"line"``, the request's line number in the input; or
``{"line": N, "error": "line N: ..."}`` naming the bad option, and the batch goes on with the
next line. So output line k answers the input line its ``"line"`` names. Blank lines and lines
starting with ``#`` are no request (no answer). ``rcs --batch FILE --echo`` adds
``"request"`` to every record and error: the request as read (the JSON object, or the line's
text when it is no JSON). Each line is flushed as soon as it is solved, so
an interrupted batch keeps what it printed; stderr gets a running count on a terminal and a
summary line at the end. Exit code: 0 when every request succeeded, 2 when one
was refused as bad input, 3 when one failed inside (an internal error). Scenes are cached per
target (parameters; or mesh file, unit, size and modification time) and Dr.Jit reuses its
compiled kernels, so only the first request of a kind pays for meshing and compilation; the
beam engine's planar parts are cached the same way (:data:`reports.commands.rcs_cmd._PLANS`).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import typer

from geometry.errors import InputError

#: The batch's own option (not allowed inside a request) and the output flag (always on).
NOT_IN_REQUEST = ("batch", "echo", "quiet")
IGNORED_KEYS = ("json",)


def _click_command(command: Callable):
    """The click command Typer builds for ``command`` (the same parser as the command line)."""
    import typer.main

    app = typer.Typer(add_completion=False)
    app.command("rcs")(command)
    return typer.main.get_command(app)


def _option_names(click_cmd) -> dict[str, str]:
    """JSON key -> option string: ``theta_deg`` -> ``--theta-deg`` (``theta-deg`` also works)."""
    names = {}
    for param in click_cmd.params:
        for opt in getattr(param, "opts", ()):
            if opt.startswith("--"):
                names[opt[2:].replace("-", "_")] = opt
    return names


def _flag_options(click_cmd) -> set[str]:
    return {opt for p in click_cmd.params if getattr(p, "is_flag", False) for opt in p.opts}


def _value_text(option: str, value) -> str:
    """A JSON value as the command line would spell it."""
    if isinstance(value, bool):
        raise InputError(option, "takes a value, not true/false", value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int | str):
        return str(value)
    if isinstance(value, list) and value and all(
            isinstance(v, int | float | str) and not isinstance(v, bool) for v in value):
        return ",".join(repr(v) if isinstance(v, float) else str(v) for v in value)
    raise InputError(option, "takes a number, a string or a list of numbers", json.dumps(value))


def request_argv(request, names: dict[str, str], flags: set[str]) -> list[str]:
    """The command-line arguments that a request object stands for."""
    if not isinstance(request, dict):
        raise InputError("--batch", "each line must be a JSON object of rcs options",
                         json.dumps(request)[:80])
    argv: list[str] = []
    for key, value in request.items():
        norm = str(key).replace("-", "_")
        if norm in NOT_IN_REQUEST:
            raise InputError(f"--{norm}", "cannot be given inside a batch request", key)
        if norm in IGNORED_KEYS or value is None:
            continue
        option = names.get(norm)
        if option is None:
            raise InputError(str(key), "is no option of cornercal rcs (keys are the options "
                             "without dashes, '-' written '_': " + ", ".join(
                                 k for k in names if k not in NOT_IN_REQUEST + IGNORED_KEYS)
                             + ")", None)
        if option in flags:
            if not isinstance(value, bool):
                raise InputError(option, "is a flag: true or false", json.dumps(value))
            if value:
                argv.append(option)
            continue
        argv += [option, _value_text(option, value)]
    return argv


def _default_argv(ctx, click_cmd) -> list[str]:
    """The options given on the command line beside ``--batch``, as arguments."""
    if ctx is None:
        return []
    argv: list[str] = []
    for param in click_cmd.params:
        name = param.name
        if name in NOT_IN_REQUEST or name == "as_json" or name not in ctx.params:
            continue
        source = ctx.get_parameter_source(name)
        if source is None or source.name != "COMMANDLINE":
            continue
        value = ctx.params[name]
        if value is None:
            continue
        option = param.opts[0]
        if getattr(param, "is_flag", False):
            if value:
                argv.append(option)
            continue
        argv += [option, repr(value) if isinstance(value, float) else str(value)]
    return argv


def _lines(path: Path) -> Iterator[str]:
    if str(path) == "-":
        yield from sys.stdin
        return
    with open(path, encoding="utf-8") as fh:
        yield from fh


def _resolve_mesh(request, folder: Path):
    """``request`` with a relative ``mesh`` path joined to ``folder`` (the batch file's); a
    missing file is refused naming both the path as written and where it was looked for."""
    if not isinstance(request, dict):
        return request
    key = next((k for k in request if str(k).replace("-", "_") == "mesh"), None)
    if key is None or not isinstance(request[key], str):
        return request
    written = Path(request[key]).expanduser()
    found = written if written.is_absolute() else folder / written
    if not found.is_file():
        where = "" if written.is_absolute() else \
            f" (relative paths are read from the batch file's folder {folder})"
        raise InputError("--mesh", f"must be a readable file; looked for {found}{where}",
                         request[key])
    return {**request, key: str(found)}


def run_batch(path: Path, command: Callable, solve_line: Callable[[dict], list],
              ctx=None, echo: bool = False, quiet: bool = False) -> int:
    """Answer every request of ``path`` (``-`` = stdin); returns the exit code (0, 2 or 3).

    ``command``: the ``rcs`` function (its options define the keys); ``solve_line``: converted
    options -> the records ``rcs --json`` prints; ``ctx``: the Typer context of the ``rcs``
    call, whose command-line options become every request's defaults; ``echo``: repeat each
    request in its answer.
    """
    if str(path) != "-" and not Path(path).is_file():
        raise InputError("--batch", "must be a readable JSON-lines file (or - for stdin)",
                         str(path))
    folder = Path.cwd() if str(path) == "-" else Path(path).resolve().parent
    click_cmd = _click_command(command)
    names = _option_names(click_cmd)
    flags = _flag_options(click_cmd)
    base = _default_argv(ctx, click_cmd)
    worst = 0
    n_req = n_err = 0
    progress = sys.stderr.isatty() and not quiet  # a running count on a terminal
    t0 = time.perf_counter()
    for number, line in enumerate(_lines(path), start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        n_req += 1
        answer: dict = {"line": number}
        records: list | None = None
        request = text
        try:
            try:
                request = json.loads(text)
            except json.JSONDecodeError as exc:
                raise InputError("--batch", "each line must be one JSON object",
                                 f"{exc.msg} at column {exc.colno}") from None
            argv = base + request_argv(_resolve_mesh(request, folder), names, flags)
            params = dict(click_cmd.make_context("rcs", argv).params)
            for key in NOT_IN_REQUEST + ("as_json",):
                params.pop(key, None)
            params.pop("ctx", None)
            records = solve_line(params)
        except (InputError, typer.TyperException) as exc:
            message = exc.format_message() if isinstance(exc, typer.TyperException) else str(exc)
            answer["error"], code = f"line {number}: {message}", 2
        except (KeyboardInterrupt, SystemExit):
            raise
        except MemoryError as exc:
            answer["error"], code = f"line {number}: out of memory ({exc})", 3
        except Exception as exc:  # noqa: BLE001 - a failure inside: reported, batch goes on
            answer["error"] = f"line {number}: internal error: {type(exc).__name__}: {exc}"
            code = 3
        else:
            code = 0
        extra = {"line": number, **({"request": request} if echo else {})}
        if code:
            n_err += 1
            worst = 3 if 3 in (worst, code) else 2
            out = {**extra, "error": answer["error"]}
        else:  # the records of ``rcs --json``, each told which input line it answers
            out = [{**extra, **r} for r in records]
        typer.echo(json.dumps(out))
        sys.stdout.flush()
        if progress:
            sys.stderr.write(f"\rbatch: {n_req} requests, {n_err} errors")
            sys.stderr.flush()
    if progress:
        sys.stderr.write("\r")
    if not quiet:  # the summary, unless --quiet
        typer.echo(f"batch: {n_req} requests, {n_err} errors, "
                   f"{time.perf_counter() - t0:.2f} s", err=True)
    return worst

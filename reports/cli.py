"""The `cornercal` command line: a thin Typer layer over the four stages, no physics here.

Every sub-command lives in its own module under reports/commands/ and registers itself on the
one Typer app below. Exit codes, the same for every command, so that a CI can tell a verdict
from a breakdown:

- exit 0: done (and, for the commands that judge — ``verify``, ``validate``, ``report`` — passed);
- exit 1: a verdict of FAIL (a part out of budget, a failing check), the command itself worked;
- exit 2: bad input (an :class:`geometry.errors.InputError`, or a usage error of the options);
- exit 3: an internal error (an OSError such as a full disk, a MemoryError, any other
  exception);
- exit 130: interrupted (Ctrl-C).

Whatever goes wrong (2, 3), the user sees one line on stderr naming the cause.

``cornercal --debug COMMAND ...`` prints the traceback instead of the one line.
"""

from __future__ import annotations

import os
import sys
import traceback
from typing import Annotated

import typer

from geometry.errors import InputError

app = typer.Typer(
    name="cornercal",
    help="Physical-optics RCS validation of trihedral corner reflectors (77 GHz radar checks).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # click's plain help layout: it wraps every line at the terminal width and never cuts a
    # value list or an option name with "…" (Typer's rich panels do, at 80 columns)
    rich_markup_mode=None,
)


#: Set by the root option ``--debug``: show tracebacks instead of one-line errors.
_DEBUG = {"on": False}
#: The longest error line printed (a cause, not a dump).
MAX_ERROR_CHARS = 400
#: Exit codes of every command (module docs).
EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3


@app.callback()
def _root(debug: Annotated[bool, typer.Option(
        "--debug", help="Show the traceback of an error instead of one line.")] = False) -> None:
    """Physical-optics RCS validation of trihedral corner reflectors (77 GHz radar checks)."""
    _DEBUG["on"] = debug


#: Sub-command modules under reports/commands/ (``*_cmd.py``), each with a ``register(app)``
#: function; listed here in help order, any other ``*_cmd.py`` is registered after them.
COMMAND_MODULES = ("geometry_cmd", "rcs_cmd", "size_cmd", "estimate_cmd", "report_cmd",
                   "validate_cmd", "montecarlo_cmd", "tolerance_cmd")


def command_modules() -> list[str]:
    """The sub-command modules: COMMAND_MODULES first, then every other ``*_cmd`` module."""
    import pkgutil

    import reports.commands

    found = sorted(m.name for m in pkgutil.iter_modules(reports.commands.__path__)
                   if m.name.endswith("_cmd"))
    return [m for m in COMMAND_MODULES if m in found] + \
        [m for m in found if m not in COMMAND_MODULES]


#: The module of each sub-command, so that a command line naming one imports and builds that
#: module's commands only (the others' imports and Typer's building of their options cost
#: about 0.05 s of every start on a 2-vCPU AMD EPYC). `--help`, no command or an unknown one
#: registers them all. tests/test_cli_registry.py checks this table against what the
#: modules register.
COMMAND_MODULE_OF = {"geometry": "geometry_cmd", "rcs": "rcs_cmd", "pattern": "rcs_cmd",
                     "bench": "rcs_cmd", "size": "size_cmd", "estimate": "estimate_cmd",
                     "report": "report_cmd", "validate": "validate_cmd",
                     "montecarlo": "montecarlo_cmd", "tolerance": "tolerance_cmd",
                     "deploy": "deploy_cmd", "driveby": "driveby_cmd", "verify": "verify_cmd",
                     "fleet": "fleet_cmd", "weather": "weather_cmd"}


def invoked_command(argv: list[str]) -> str | None:
    """The sub-command a command line names: its first word that is not an option (the root's
    only option, ``--debug``, takes no value); None when there is none."""
    return next((word for word in argv if not word.startswith("-")), None)


#: What each command's exit codes mean (issue 23 §5), shown at the foot of its ``--help``.
_VERDICT = {"validate": "0 every check passed, 1 a check failed",
            "report": "0 every check passed, 1 a check failed",
            "verify": "0 PASS (loss within budget, drawing tolerances met), 1 FAIL"}
EXIT_CODES_HELP = ("Exit codes: {ok}; 2 bad input (one line on stderr naming the option and "
                   "the allowed range); 3 internal error (a full disk, out of memory, a bug; "
                   "cornercal --debug shows the traceback); 130 interrupted.")
_BATCH_NOTE = " With --batch: 0 every request answered, 2 one was refused, 3 one failed inside."

#: Metavars by option name: types read as words (<path>, <GHz>, <m>, <deg>), never <str>.
METAVARS = {
    "--freq": "<Hz|GHz>", "--theta-deg": "<deg>", "--phi-deg": "<deg>", "--leg": "<m>",
    "--legs": "<m,m,m>", "--skew-deg": "<deg,deg,deg>", "--thickness": "<m>",
    "--pose-deg": "<deg,deg,deg>", "--size": "<m,m>", "--fold-deg": "<deg>",
    "--radius": "<m>", "--unit": "<unit>", "--method": "<engine>", "--variant": "<variant>",
    "--orders": "<orders>", "--bow-mm": "<mm>", "--flatness-mm": "<mm>",
    "--roughness-um": "<µm>", "--corr-mm": "<mm>", "--seam-gap-mm": "<mm>",
    "--band": "<GHz-GHz>", "--target": "<kind>", "--profile": "<profile>",
    "--suite": "<suite>", "--radar": "<preset|path>", "--snr-db": "<dB>",
    "--pulse-us": "<µs>", "--scheduler": "<address>", "--workers": "<int>",
    "--families": "<list>", "--defects": "<list>", "--leg-mode": "<mode>",
    "--drawing-tolerance": "<key=value>", "--advice-limits": "<mode>", "--loss": "<beta:a,b>",
    "--loss-samples": "<path[:var]>", "--prior": "<Q0,SQ>", "--model": "<model>",
    "--polarization": "<pol>", "--classes": "<classes>", "--propagation": "<model>",
    "--realizations": "<int>", "--seed": "<int>", "--spacing-m": "<m>",
    "--q": "<ratio>", "--km": "<km>", "--rays-per-wavelength": "<rays/λ>",
    "--confidence": "<probability>", "--band-points": "<int>", "--bounces": "<int>",
    "--chunk-size": "<int>", "--q-alarm": "<ratio>", "--q-degraded": "<ratio>",
    "--tolerance-class": "<classes>", "--cars": "<int>", "--patterns": "<int>",
    "--calibration-patterns": "<int>", "--lane": "<int>", "--noise-std": "<number>",
    "--conf": "<probability>",
}
_PATH_OPTIONS = ("--mesh", "--out", "--input", "--config", "--batch", "--export", "--report")
_SUFFIX_UNITS = (("-deg", "<deg>"), ("-mm", "<mm>"), ("-um", "<µm>"), ("-db", "<dB>"),
                 ("-ghz", "<GHz>"), ("-km", "<km>"), ("-m", "<m>"), ("-s", "<s>"))


def _metavar(param) -> str | None:
    """The word metavar of an option that has none of its own (None: keep Typer's)."""
    import click

    if getattr(param, "is_flag", False) or getattr(param, "metavar", None):
        return None
    name = max(param.opts, key=len)
    if name in METAVARS:
        return METAVARS[name]
    if name in _PATH_OPTIONS or isinstance(param.type, click.Path):
        return "<path>"
    for suffix, word in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return word
    if isinstance(param.type, click.types.IntParamType):
        return "<int>"
    if isinstance(param.type, click.types.FloatParamType):
        return "<number>"
    return f"<{name.lstrip('-').split('-')[-1]}>"


def _command_class():
    """A Typer command class whose options read as words and whose help ends with the exit
    codes of that command."""
    from typer.core import TyperCommand

    class WordsCommand(TyperCommand):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            for param in self.params:
                word = _metavar(param)
                if word is not None:
                    param.metavar = word
            ok = _VERDICT.get(self.name, "0 done")
            codes = EXIT_CODES_HELP.format(ok=ok) + (_BATCH_NOTE if self.name == "rcs" else "")
            self.epilog = f"{self.epilog}\n\n{codes}" if self.epilog else codes

    return WordsCommand


def _register_commands(command: str | None = None) -> None:
    """Register the sub-commands on :data:`app`: those of ``command``'s module when it is a
    known sub-command, else all of them; each with word metavars and its exit codes in its
    help (:func:`_command_class`)."""
    import importlib

    names = [COMMAND_MODULE_OF[command]] if command in COMMAND_MODULE_OF else command_modules()
    for name in names:
        importlib.import_module(f"reports.commands.{name}").register(app)
    from typer.core import TyperCommand

    words = _command_class()
    for info in app.registered_commands:
        if info.cls is None or info.cls is TyperCommand:
            info.cls = words


def _one_line(text: str) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= MAX_ERROR_CHARS else line[:MAX_ERROR_CHARS - 1] + "…"


def _fail(message: str, code: int) -> None:
    """Exit with ``code`` after one line on stderr (the traceback with --debug)."""
    if _DEBUG["on"]:
        traceback.print_exc()
    else:
        typer.echo(f"error: {_one_line(message)}", err=True)
    sys.exit(code)


def _os_message(exc: OSError) -> str:
    """'No space left on device: out.nc' from an OSError (its text when it has no errno)."""
    cause = exc.strerror or str(exc) or type(exc).__name__
    return f"{cause}: {exc.filename}" if exc.filename else cause


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: one line on stderr and exit code 2 (bad input) or 3
    (internal error) for any error; a command's own verdict exits 0 or 1."""
    _DEBUG["on"] = False
    try:
        _register_commands(invoked_command(sys.argv[1:] if argv is None else list(argv)))
        result = app(args=argv, standalone_mode=False)
    except InputError as exc:
        _fail(str(exc), EXIT_BAD_INPUT)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        typer.echo("interrupted", err=True)
        sys.exit(130)
    except typer.TyperException as exc:  # usage errors: unknown option, bad number, ...
        if type(exc).__name__ == "NoArgsIsHelpError":
            sys.exit(0)
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"error: {_one_line(message)}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    except MemoryError as exc:
        _fail(f"out of memory ({str(exc) or 'an allocation failed'}); ask for fewer angles, "
              "frequencies, rays or realizations", EXIT_INTERNAL)
    except OSError as exc:
        _fail(_os_message(exc), EXIT_INTERNAL)
    except Exception as exc:  # noqa: BLE001 - a failure inside: one line, --debug for more
        _fail(f"internal error: {type(exc).__name__}: {exc} (run cornercal --debug ... for "
              "the traceback)", EXIT_INTERNAL)
    sys.exit(result if isinstance(result, int) else 0)


def _exit_code(exc: SystemExit) -> int:
    if exc.code is None:
        return 0
    return exc.code if isinstance(exc.code, int) else EXIT_INTERNAL


def _skip_mitsuba_ad_integrators() -> None:
    """Let ``mitsuba.set_variant`` skip (re)loading Mitsuba's Python AD integrators.

    ``set_variant`` re-imports ``mitsuba.python.ad.integrators`` (path-replay and projective
    integrators for differentiable rendering, their ``@dr.syntax`` functions parsed from source):
    0.06–0.07 s of every command's start, for renderers cornercal never calls (it only casts
    rays). A meta-path finder gives that one module an empty body in the console-script process
    alone; :func:`main` (tests, library use) and Dask workers load Mitsuba in full.
    ``CORNERCAL_FULL_MITSUBA=1`` turns it off. Mitsuba is pinned (pyproject.toml), and
    ``mitsuba/python/ad/__init__.py`` is the only importer of the module.
    """
    import importlib.abc
    import importlib.util

    if os.environ.get("CORNERCAL_FULL_MITSUBA"):
        return

    class _EmptyModule(importlib.abc.Loader):
        def create_module(self, spec):
            return None

        def exec_module(self, module) -> None:
            module.__doc__ = "skipped by cornercal's console script (reports.cli)"

    class _SkipIntegrators(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "mitsuba.python.ad.integrators":
                return importlib.util.spec_from_loader(name, _EmptyModule())
            return None

    sys.meta_path.insert(0, _SkipIntegrators())


def entry() -> None:
    """The ``cornercal`` console script: :func:`main` without Mitsuba's AD integrators
    (:func:`_skip_mitsuba_ad_integrators`), then a quick exit.

    When the command has used Dr.Jit (every solve), the interpreter's teardown spends 0.05–0.1 s
    in Dr.Jit's and Mitsuba's shutdown (freeing the allocation cache, joining the LLVM worker
    threads) after everything is written: the process then ends with ``os._exit`` once stdout
    and stderr are flushed. Safe because every output is complete before a command returns
    (atomic writes, temporary folders in ``with`` blocks), Dr.Jit writes its kernel cache when it
    compiles, and no Dask cluster can be alive (the quick exit is skipped whenever
    ``distributed`` was imported). ``CORNERCAL_FULL_EXIT=1`` keeps the normal teardown. Tests
    call :func:`main` itself, which never exits this way.
    """
    _skip_mitsuba_ad_integrators()
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = _exit_code(exc)
    quick = ("drjit" in sys.modules and "distributed" not in sys.modules
             and not os.environ.get("CORNERCAL_FULL_EXIT"))
    if quick:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except (OSError, ValueError):  # a closed pipe: the normal path reports it
            sys.exit(code)
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()

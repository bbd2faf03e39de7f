"""Start-up (issue 12): what the command line imports before it does any work.

`import reports.cli` and `cornercal --help` must import none of the heavy packages; `rcs` on a
generated zero-thickness target needs Mitsuba and Dr.Jit but none of the others (its mesh is
built with numpy alone, its JSON without an xarray Dataset). Checked in fresh subprocesses
through ``sys.modules``; not timed (speed goals are benchmarks, docs/benchmarks.md).
"""

from __future__ import annotations

import json
import subprocess
import sys

#: pydantic: typer 0.29 builds a pydantic TypeAdapter for every option of the invoked command
#: (its import and schemas cost 0.1-0.2 s per start); pyproject.toml keeps typer below 0.29.
HEAVY = ("cadquery", "matplotlib", "trimesh", "xarray", "mitsuba", "drjit", "pydantic")
NOT_FOR_RCS = ("cadquery", "matplotlib", "trimesh", "xarray", "scipy", "dask", "pandas",
               "pydantic")


def imported_after(code: str) -> set[str]:
    probe = (code + "\nimport json, sys\nprint('MODULES=' + json.dumps(sorted("
             "{m.split('.')[0] for m in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    line = [x for x in out.splitlines() if x.startswith("MODULES=")][-1]
    return set(json.loads(line[len("MODULES="):]))


def run_main(*args: str) -> str:
    return ("import sys\nfrom reports.cli import main\n"
            f"try:\n    main({list(args)!r})\nexcept SystemExit:\n    pass\n")


def test_import_cli_loads_nothing_heavy():
    loaded = imported_after("import reports.cli\nreports.cli._register_commands()")
    assert not loaded & set(HEAVY), loaded & set(HEAVY)


def test_help_loads_nothing_heavy():
    for args in (("--help",), ("rcs", "--help")):
        loaded = imported_after(run_main(*args))
        assert not loaded & set(HEAVY), (args, loaded & set(HEAVY))


def test_rcs_json_loads_only_the_solver():
    # the ray engine's imports: pinned to --method rays (auto runs the beams here, issue 21)
    loaded = imported_after(run_main("rcs", "--json", "--method", "rays", "--leg", "0.03"))
    assert {"mitsuba", "drjit"} <= loaded
    assert not loaded & set(NOT_FOR_RCS), loaded & set(NOT_FOR_RCS)


def test_console_script_quick_exit_keeps_output_and_exit_codes():
    """The console script ends with os._exit after a solve (reports.cli.entry) and runs without
    Mitsuba's AD integrators: its JSON must be complete on stdout, its physics intact and its
    exit codes those of main (0; 2 with one line for bad input).

    Physics: the triple bounce of a triangular trihedral at boresight is σ = 4π l⁴/(3 λ²)
    (eq. 2.2 at boresight); tolerance 1 % of σ, about three times the solver's ray-grid noise at
    10 rays/λ (±0.3 %, docs/validation.md §1), far below a 1 dB error."""
    import math

    from rcs_solver.bench import cli_command

    ok = subprocess.run([*cli_command(), "rcs", "--json", "--leg", "0.1", "--orders", "3",
                         "--theta-deg", f"{math.degrees(math.acos(1 / math.sqrt(3)))!r},60"],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    records = json.loads(ok.stdout)
    assert len(records) == 2 and all(r["VV_m2"] > 0 for r in records)
    lam = 299_792_458.0 / 77e9
    closed = 4 * math.pi * 0.1**4 / (3 * lam**2)
    assert abs(records[0]["VV_m2"] / closed - 1) < 0.01, records[0]["VV_m2"]
    bad = subprocess.run([*cli_command(), "rcs", "--json", "--leg", "-1"], capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and bad.stdout == ""
    assert len(bad.stderr.strip().splitlines()) == 1 and "--leg" in bad.stderr

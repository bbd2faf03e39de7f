"""The command line's table of sub-commands (reports.cli.COMMAND_MODULE_OF).

A command line that names a sub-command imports and registers that command's module only
(start-up time, issue 12). That is right only while the table says, for every sub-command,
the module that registers it: checked here against what each module really registers on a
fresh Typer app, and end to end in fresh processes (the named command runs without the other
modules imported; `--help` still lists every command).
"""

from __future__ import annotations

import importlib
import subprocess
import sys

import typer

from reports import cli


def _registered_names(module: str) -> set[str]:
    app = typer.Typer()
    importlib.import_module(f"reports.commands.{module}").register(app)
    return {info.name for info in app.registered_commands}


def test_table_names_the_module_that_registers_each_command():
    modules = cli.command_modules()
    assert set(cli.COMMAND_MODULE_OF.values()) == set(modules)
    for module in modules:
        expected = {c for c, m in cli.COMMAND_MODULE_OF.items() if m == module}
        assert _registered_names(module) == expected, module


def test_invoked_command_is_the_first_word_that_is_not_an_option():
    assert cli.invoked_command(["--debug", "rcs", "--leg", "0.1"]) == "rcs"
    assert cli.invoked_command(["tolerance", "--help"]) == "tolerance"
    assert cli.invoked_command(["--help"]) is None
    assert cli.invoked_command([]) is None


def _run(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True).stdout


def test_a_named_command_imports_only_its_module():
    out = _run("import sys\nfrom reports.cli import main\n"
               "try:\n    main(['size', '--help'])\nexcept SystemExit:\n    pass\n"
               "print('LOADED=' + ','.join(sorted(m for m in sys.modules "
               "if m.startswith('reports.commands.') and m.endswith('_cmd'))))")
    loaded = [line for line in out.splitlines() if line.startswith("LOADED=")][-1]
    assert loaded == "LOADED=reports.commands.size_cmd", loaded


def test_help_still_lists_every_command():
    out = _run("from reports.cli import main\n"
               "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n")
    for command in cli.COMMAND_MODULE_OF:
        assert command in out, command

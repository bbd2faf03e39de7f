"""Shared test settings: hypothesis profiles and the repository root."""

from __future__ import annotations

from pathlib import Path

from hypothesis import HealthCheck, settings

ROOT = Path(__file__).resolve().parents[1]

# The default run is derandomized: the same examples every time, so CI cannot turn red on a
# new random draw. `pytest --hypothesis-profile=stress` explores 20x more, randomly.
settings.register_profile("default", deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("stress", deadline=None, max_examples=2000,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("default")


def isolated_cli(monkeypatch, capsys, command_module, *prefix: str):
    """The real ``reports.cli.main`` on an app that holds only ``command_module``'s commands.

    Returns ``run(*args) -> (exit code, stdout, stderr)``; ``prefix`` (e.g. the sub-command's
    name) goes before ``args``. Other commands' modules cannot break such a test.
    """
    import pytest
    import typer

    from reports import cli

    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)

    @app.callback()
    def _root() -> None:
        """test app"""

    monkeypatch.setattr(cli, "app", app)
    monkeypatch.setattr(cli, "_register_commands", lambda *_: command_module.register(app))

    def run(*args):
        with pytest.raises(SystemExit) as exc:
            cli.main([*prefix, *map(str, args)])
        out = capsys.readouterr()
        return exc.value.code, out.out, out.err

    return run

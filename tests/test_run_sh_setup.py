"""`./run.sh`'s set-up is quiet: one line per step, apt's and pip's output in a log (issue 23 §7).

The set-up is run for real, in a scratch copy of the repository's `run.sh`, on a machine made of
stand-ins: an `ldconfig` that knows no library (so every system library is "missing"), an
`apt-get` and a `sudo`, and a `python3.11` whose venv's `python -m pip` each print
`NOISE_LINES` lines, as apt and pip do on a fresh machine. What reaches the terminal is counted
against the steps the set-up has (update the lists, install the libraries, create .venv,
upgrade pip, install cornercal: five), independently of how run.sh words them; the noise must all
be in `.venv/setup.log`. A failing pip must name that log and stop the job with a non-zero exit.
"""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
from pathlib import Path

import pytest

from tests.conftest import ROOT

NOISE_LINES = 300  # a fresh machine's apt + pip print hundreds of lines (issue 23 §7)
SET_UP_STEPS = 5   # apt lists, apt install, venv, pip upgrade, pip install


def _script(path: Path, body: str) -> None:
    path.write_text("#!/usr/bin/env bash\n" + body)
    path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)


def _stand_in_machine(tmp_path: Path, pip_fails: bool) -> tuple[Path, dict]:
    repo = tmp_path / "repo"
    repo.mkdir()
    shutil.copy(ROOT / "run.sh", repo / "run.sh")
    (repo / "pyproject.toml").write_text("[project]\nname = 'stand-in'\n")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    noise = f'for i in $(seq {NOISE_LINES}); do echo "$0 $* line $i"; done\n'
    _script(bin_dir / "ldconfig", "exit 0\n")              # no library found: all missing
    _script(bin_dir / "apt-get", noise)
    _script(bin_dir / "sudo", 'exec "$@"\n')
    _script(bin_dir / "chromium", "exit 0\n")
    venv_python = noise + (
        'if [[ "$1" == "-c" ]]; then exit 1; fi\n'           # cornercal is not importable yet
        + ('if [[ "$*" == *"-e"* ]]; then echo "ERROR: no matching distribution" >&2; exit 1; fi\n'
           if pip_fails else "")
    )
    # `python3.11 -m venv .venv` makes .venv/bin/python, the stand-in pip above
    _script(bin_dir / "python3.11",
            'if [[ "$1 $2" == "-m venv" ]]; then mkdir -p "$3/bin"; '
            f"cat > \"$3/bin/python\" <<'PY'\n#!/usr/bin/env bash\n{venv_python}PY\n"
            'chmod +x "$3/bin/python"; exit 0; fi\nexit 1\n')
    env = {"PATH": f"{bin_dir}:/usr/bin:/bin", "HOME": str(tmp_path), "PYTHON": "python3.11"}
    return repo, env


def _run(repo: Path, env: dict) -> subprocess.CompletedProcess:
    # job "nosuchjob": the set-up runs in full, then the job is refused with exit 2
    return subprocess.run(["bash", str(repo / "run.sh"), "nosuchjob"], cwd=repo, env=env,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(shutil.which("bash") is None or os.name != "posix", reason="needs bash")
def test_set_up_prints_one_line_per_step_and_logs_the_rest(tmp_path):
    repo, env = _stand_in_machine(tmp_path, pip_fails=False)
    run = _run(repo, env)
    shown = [ln for ln in (run.stdout + run.stderr).splitlines() if ln.strip()]
    setup_lines = [ln for ln in shown if "unknown job" not in ln]
    assert run.returncode == 2, run.stdout + run.stderr   # the unknown job, after the set-up
    assert len(setup_lines) == SET_UP_STEPS, shown
    assert not any("line " in ln for ln in shown), shown  # no apt/pip noise on the terminal
    log = (repo / ".venv" / "setup.log").read_text()
    assert log.count(" line ") >= 4 * NOISE_LINES, log[-500:]  # apt x2, pip x2 (at least)


@pytest.mark.skipif(shutil.which("bash") is None or os.name != "posix", reason="needs bash")
def test_a_failing_step_names_the_log_and_stops(tmp_path):
    repo, env = _stand_in_machine(tmp_path, pip_fails=True)
    run = _run(repo, env)
    shown = (run.stdout + run.stderr).splitlines()
    assert run.returncode == 1, run.stdout + run.stderr
    assert "unknown job" not in run.stderr                # stopped at the failing step
    log = repo / ".venv" / "setup.log"
    assert any(str(log) in ln and "failed" in ln for ln in shown), shown
    assert "no matching distribution" in log.read_text()
    assert not (repo / ".venv" / ".cornercal-install-stamp").exists()  # not marked installed

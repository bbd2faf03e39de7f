"""Issue 23 §5: every command's ``--help`` at 80 columns: nothing cut, words for types, units,
the conventions of the options, the exit codes, and the radar TOML keys of ``size``.

The help of every command is rendered once, by the real app in one subprocess (COLUMNS=80).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest

from tests.conftest import ROOT

COMMANDS = ("geometry", "rcs", "pattern", "bench", "size", "estimate", "report", "validate",
            "montecarlo", "tolerance", "verify", "driveby", "deploy")

_SCRIPT = """
import contextlib, io, json, sys
from reports import cli
cli._register_commands()
out = {}
for name in sys.argv[1:]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        try:
            cli.app(args=[name, "--help"], standalone_mode=False, prog_name="cornercal")
        except SystemExit:
            pass
    out[name] = buf.getvalue()
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def helps() -> dict[str, str]:
    env = {**os.environ, "COLUMNS": "80", "TERMINAL_WIDTH": "80"}
    res = subprocess.run([sys.executable, "-c", _SCRIPT, *COMMANDS], capture_output=True,
                         text=True, cwd=ROOT, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    found = json.loads(res.stdout)
    assert set(found) == set(COMMANDS) and all(found.values())
    return found


@pytest.mark.parametrize("command", COMMANDS)
def test_nothing_is_cut_at_80_columns(helps, command):
    text = helps[command]
    assert "…" not in text, text
    assert all(len(line) <= 80 for line in text.splitlines()), text


@pytest.mark.parametrize("command", COMMANDS)
def test_types_read_as_words(helps, command):
    text = helps[command]
    for bad in ("<str>", "<text>", "TEXT", "<float>", "FLOAT", "INTEGER"):
        assert bad not in text, (bad, text)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_lists_its_exit_codes(helps, command):
    text = " ".join(helps[command].split())
    assert "Exit codes:" in text
    for code in ("0 ", "2 bad input", "3 internal error"):
        assert code in text, text
    judges = command in ("validate", "report", "verify")
    assert ("1 a check failed" in text or "1 FAIL" in text) == judges


def test_rcs_and_pattern_state_units_and_defaults(helps):
    for command in ("rcs", "pattern"):
        text = " ".join(helps[command].split())
        for word in ("Hz", "GHz", "<Hz|GHz>", "<m>", "<deg>", "in m", "in degrees",
                     "[default: 77e9]", "[default: 0.1]"):
            assert word in text, (command, word)


def test_conventions_are_stated(helps):
    geo = " ".join(helps["rcs"].split())
    assert "elevation first" in geo and "azimuth about +z" in geo and "roll" in geo
    assert "behind its lit face" in geo  # which side --thickness adds material
    assert "llvm_ad_rgb" in geo and "cuda_ad_rgb" in geo  # the values of --variant
    assert "Required for STL, PLY and OBJ" in geo  # --unit
    verify = " ".join(helps["verify"].split())
    assert "half-angle" in verify and "required for STL, PLY and OBJ" in verify


def test_size_lists_the_radar_toml_keys(helps):
    from validation.radar.config import HIGHWAY_KEYS, RADAR_KEYS

    text = " ".join(helps["size"].split())
    assert "triangular trihedral" in text and "[radar]" in text and "[highway]" in text
    for key in (*RADAR_KEYS, *HIGHWAY_KEYS):
        assert re.search(rf"\b{re.escape(key)}\b", text), key


def test_value_lists_are_whole(helps):
    tol = " ".join(helps["tolerance"].split())
    assert "dihedral, dihedral_common, leg, orientation" in tol
    assert "dihedral, leg, orientation, flatness, roughness, seam" in tol
    est = " ".join(helps["estimate"].split())
    assert "mom-skewness, mom-kurtosis, mom-mean, map, mle, multi-target" in est

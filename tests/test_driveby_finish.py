"""The reflectors' finish in the drive-by (issue 24: --coating on every command that solves)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np

from validation.driveby import reflectors
from validation.laws.coated_corner import coated_over_bare_triple
from validation.laws.coating_optics import stack_reflection_resolved


def test_finish_pattern_loses_what_the_six_go_paths_say():
    # 60 µm of paint on the 0.1 m trihedral at boresight: the pattern's loss against the bare
    # one is the GO triple bounce's (validation.laws.coated_corner, Γ by characteristic
    # matrices), within 0.3 dB: the total σ also holds each plate's own single and double
    # bounce (~36 dB below the triple at boresight), which interfere with it by up to ±0.3 dB
    from geometry.materials import parse_coating, resolve_layers

    th0, ph0 = math.acos(1 / math.sqrt(3)), math.pi / 4
    f = 77e9
    bare = reflectors.Manufactured((0.1, 0.1, 0.1), (0.0, 0.0, 0.0))
    painted = reflectors.Manufactured((0.1, 0.1, 0.1), (0.0, 0.0, 0.0), "paint:60um")
    th, ph = th0 + np.array([-0.01, 0.0, 0.01]), ph0 + np.array([-0.01, 0.0, 0.01])
    s_b = reflectors.solve_pattern(bare, f, th, ph, 10.0, "beams").s[1, 1]
    s_p = reflectors.solve_pattern(painted, f, th, ph, 10.0, "beams").s[1, 1]
    resolved = resolve_layers(parse_coating("paint:60um"), [f], 20.0)

    def gamma(cos):
        te, tm = stack_reflection_resolved(resolved, f, math.acos(min(1.0, cos)))
        return complex(np.squeeze(te)), complex(np.squeeze(tm))

    go = 20 * math.log10(abs(coated_over_bare_triple(th0, ph0, gamma)[0, 0]))
    got = 20 * math.log10(abs(s_p[0, 0] / s_b[0, 0]))
    assert got < -0.01 and abs(got - go) < 0.3


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "reports.cli", *args], capture_output=True,
                          text=True, timeout=600)


def test_bad_finish_is_one_line_and_exit_2(tmp_path):
    res = _cli("driveby", "--config", "appendix-a", "--seed", "1", "--km", "1", "--coating",
               "mud:1mm", "--out", str(tmp_path / "d.nc"))
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and "--coating" in res.stderr
    assert not (tmp_path / "d.nc").exists()

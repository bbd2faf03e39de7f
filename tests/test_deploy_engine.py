"""`cornercal deploy` / `driveby` on the campaign engine (`--workers N`, `--scheduler ADDRESS`):
the same table as in this process, and bad engine options refused before any work."""

from __future__ import annotations

import json
import math

import pytest

from tests.conftest import isolated_cli
from tests.test_driveby import QUICK_TOML

# a tiny design: the fast scenario of test_driveby (1.5 km road, one road pattern and two
# calibration units on a 2° grid at 5 rays/λ), 20 cars
DEPLOY_ARGS = ["--q-alarm", "0.8", "--false-alarms-per-1e6-km", "1", "--leg", "0.1,0.12",
               "--spacing-m", "100,300", "--tolerance-class", "m", "--cars", "20",
               "--max-km", "1.5", "--json", "--no-progress", "--seed", "4"]
#: "Identical" for floats: the solver's float64 sums are atomic adds whose order follows the
#: threads (a pattern differs by ~4e-15 relative between any two runs, in-process too), and the
#: estimators' bounded optimisers stop at 1e-9 relative (validation.estimators.bayes
#: ``_maximize``, ``_root``): two runs may differ by that, twice. Allowed: 1e-8 relative plus
#: 1e-8 absolute (values near 0, such as a bias); integers, strings, booleans, nulls exactly.
RTOL = ATOL = 1e-8


def _same(a, b, where="") -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert isinstance(b, float | int), where
        assert math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL), f"{where}: {a} vs {b}"
    else:
        assert type(a) is type(b) and a == b, f"{where}: {a!r} vs {b!r}"


@pytest.fixture(scope="module")
def tiny_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("deploy") / "tiny.toml"
    p.write_text(QUICK_TOML)
    return p


def test_deploy_on_two_local_workers_equals_in_process(monkeypatch, capsys, tmp_path,
                                                       tiny_file):
    # 6 s on the idle 2-core development machine, 36 s at load 4 (the cluster's start-up)
    from rcs_solver.variant import usable_cpu_count
    from reports.commands import deploy_cmd
    from validation.driveby import simulate

    if usable_cpu_count() < 2:
        pytest.skip("--workers 2 needs two usable CPUs")

    run = isolated_cli(monkeypatch, capsys, deploy_cmd, "deploy")
    simulate._PATTERN_CACHE.clear()
    code, out_a, err = run("--config", tiny_file, *DEPLOY_ARGS)
    assert code == 0, err
    simulate._PATTERN_CACHE.clear()  # the workers solve every pattern themselves
    code, out_b, err = run("--config", tiny_file, *DEPLOY_ARGS, "--workers", "2")
    assert code == 0, err
    a, b = json.loads(out_a), json.loads(out_b)
    assert [(r["leg_m"], r["spacing_m"]) for r in b["designs"]] == \
        [(0.1, 100.0), (0.1, 300.0), (0.12, 100.0), (0.12, 300.0)]
    _same(a, b)


@pytest.mark.parametrize("command,args", [
    ("deploy", ["--workers", "0"]),
    ("deploy", ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]),
    ("driveby", ["--seed", "1", "--out", "drive.nc", "--workers", "0"]),
    ("driveby", ["--seed", "1", "--out", "drive.nc", "--scheduler", "not an address"]),
])
def test_bad_engine_options_exit_2_nothing_written(monkeypatch, capsys, tmp_path, command, args):
    from reports.commands import deploy_cmd, driveby_cmd

    module = deploy_cmd if command == "deploy" else driveby_cmd
    monkeypatch.chdir(tmp_path)
    run = isolated_cli(monkeypatch, capsys, module, command)
    code, _, err = run("--config", "appendix-a", *args)
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1
    assert ("--workers" in err) or ("--scheduler" in err)
    assert not list(tmp_path.iterdir())

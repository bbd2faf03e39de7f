"""`cornercal rcs --batch requests.jsonl` (issue 12): many requests, one process.

Each good line must give what a separate `cornercal rcs --json` call prints for the same
options (its list of records, each record carrying `"line"`, the input line it answers); each
bad line one `{"line": N, "error": "line N: ..."}` naming the bad option, and the batch goes
on. Issue 23: blank and `#` lines are no request,
every answer says which input line it answers, relative mesh paths are read from the batch
file's folder, `--echo` repeats the request.

Tolerance of the comparison: the solver is not bitwise deterministic (Dr.Jit's per-thread
accumulation buffers are filled by whichever thread takes a block of rays, so float64 sums are
added in a varying order). Run-to-run spreads measured on the cases below are below 1e-13 m in
the amplitude |S| (|S| up to 6 m); the test allows 1e-12 m + 1e-9 |S|, far below any change of
the physics (a ray more or less changes |S| by ~1e-4 relative) and far above the rounding.
"""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest

from reports.cli import main


def run_cli(capsys, *args):
    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def single(capsys, *args) -> list[dict]:
    code, out, err = run_cli(capsys, "rcs", "--json", *args)
    assert code in (0, None), err
    return json.loads(out)


def answer_of(line: str) -> dict:
    """One output line as {"line", "records"} or {"line", "error"} (+ "request" with --echo):
    a list of records must name one input line in every record."""
    got = json.loads(line)
    if isinstance(got, dict):
        assert got["error"].startswith(f"line {got['line']}: ")
        got["error"] = got["error"][len(f"line {got['line']}: "):]
        return got
    lines = {r["line"] for r in got}
    assert len(lines) == 1, got
    out = {"line": lines.pop(), "records": got}
    if "request" in got[0]:
        assert all(r["request"] == got[0]["request"] for r in got)
        out["request"] = got[0]["request"]
    return out


def assert_same_records(got: list[dict], want: list[dict]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        for key in ("freq_hz", "theta_deg", "phi_deg"):
            assert g[key] == w[key]
        for ch in ("VV", "HH", "VH", "HV"):
            a, b = math.sqrt(g[ch + "_m2"]), math.sqrt(w[ch + "_m2"])
            assert abs(a - b) <= 1e-12 + 1e-9 * b, (ch, g, w)


@pytest.fixture()
def small_stl(tmp_path):
    """A 3-triangle trihedral, l = 50 mm, written in millimetres."""
    import trimesh

    from geometry.fast_mesh import trihedral_mesh

    mesh = trihedral_mesh((0.05, 0.05, 0.05))
    path = tmp_path / "tri_mm.stl"
    trimesh.Trimesh(mesh.vertices * 1000.0, mesh.faces, process=False).export(str(path))
    return path


def test_batch_matches_separate_calls_and_reports_bad_lines(capsys, tmp_path, small_stl):
    requests = [
        {"target": "trihedral", "leg": 0.1, "freq": "77e9", "theta_deg": "50:52:1",
         "phi_deg": "45", "orders": "3"},
        {"leg": -1},
        {"foo": 1},
        "not json",
        {"target": "plate", "size": "0.05,0.05", "theta_deg": 0, "phi_deg": 0},
        {"bounces": "2.5"},
        {"target": "trihedral", "leg": 0.05, "theta_deg": 54.7356, "skew_deg": [0.2, 0.2, 0.2],
         "json": True},
        {"mesh": str(small_stl), "unit": "mm", "theta_deg": "54.7356", "freq": "76e9,77e9"},
        {"target": "trihedral", "leg": 0.1, "theta_deg": "50:52:1", "phi_deg": "45",
         "orders": "3"},
    ]
    lines = [r if isinstance(r, str) else json.dumps(r) for r in requests]
    batch = tmp_path / "requests.jsonl"
    batch.write_text("\n".join(lines[:4]) + "\n\n# a comment\n" + "\n".join(lines[4:]) + "\n")
    code, out, err = run_cli(capsys, "rcs", "--batch", str(batch))
    assert code == 2, err  # some lines were refused as bad input
    answers = [answer_of(line) for line in out.strip().splitlines()]
    assert len(answers) == len(requests)  # the blank and the comment line are no request
    # input line numbers: 1-4, then (after the blank line 5 and the comment line 6) 7-11
    assert [a["line"] for a in answers] == [1, 2, 3, 4, 7, 8, 9, 10, 11]

    assert answers[1]["error"].startswith("--leg:")
    assert "foo" in answers[2]["error"] and "no option" in answers[2]["error"]
    assert "--batch" in answers[3]["error"] and "JSON" in answers[3]["error"]
    assert "--bounces" in answers[5]["error"] and answers[5]["line"] == 8
    assert "request" not in answers[0]  # only with --echo

    want = {
        0: single(capsys, "--target", "trihedral", "--leg", "0.1", "--freq", "77e9",
                  "--theta-deg", "50:52:1", "--phi-deg", "45", "--orders", "3"),
        4: single(capsys, "--target", "plate", "--size", "0.05,0.05", "--theta-deg", "0",
                  "--phi-deg", "0"),
        6: single(capsys, "--target", "trihedral", "--leg", "0.05", "--theta-deg", "54.7356",
                  "--skew-deg", "0.2,0.2,0.2"),
        7: single(capsys, "--mesh", str(small_stl), "--unit", "mm", "--theta-deg", "54.7356",
                  "--freq", "76e9,77e9"),
    }
    want[8] = want[0]
    for i, records in want.items():
        assert "records" in answers[i], answers[i]
        assert_same_records(answers[i]["records"], records)
    assert len(answers[7]["records"]) == 2  # two frequencies


def test_batch_builds_each_scene_once_and_takes_command_line_defaults(capsys, tmp_path,
                                                                      monkeypatch):
    import rcs_solver.scene
    from reports.commands import rcs_cmd

    built = []
    real = rcs_solver.scene.build_scene

    def counting(mesh, *args, **kwargs):
        built.append(len(mesh.faces))
        return real(mesh, *args, **kwargs)

    monkeypatch.setattr(rcs_solver.scene, "build_scene", counting)
    monkeypatch.setattr(rcs_cmd, "_SCENES", {})
    batch = tmp_path / "r.jsonl"
    batch.write_text('{"theta_deg": 54.7356}\n{"theta_deg": "50,60"}\n'
                     '{"leg": 0.04, "theta_deg": 54.7356}\n')
    # the ray engine's scene cache is what is counted: pinned to --method rays (issue 21)
    code, out, err = run_cli(capsys, "rcs", "--method", "rays", "--leg", "0.05", "--batch",
                             str(batch))
    assert code == 0, err
    answers = [answer_of(line) for line in out.strip().splitlines()]
    assert len(answers) == 3 and len(built) == 2  # l = 0.05 m once, l = 0.04 m once
    assert "3 requests, 0 errors" in err
    assert_same_records(answers[1]["records"],
                        single(capsys, "--method", "rays", "--leg", "0.05", "--theta-deg",
                               "50,60"))
    assert_same_records(answers[2]["records"],
                        single(capsys, "--method", "rays", "--leg", "0.04", "--theta-deg",
                               "54.7356"))


def test_batch_from_stdin_and_missing_file(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr("sys.stdin", io.StringIO('{"leg": 0.05}\n'))
    code, out, err = run_cli(capsys, "rcs", "--batch", "-")
    assert code == 0, err
    (answer,) = [answer_of(line) for line in out.strip().splitlines()]
    records = answer["records"]
    assert answer["line"] == 1
    assert records[0]["VV_m2"] > 0 and np.isfinite(records[0]["HH_dbsm"])
    code, out, err = run_cli(capsys, "rcs", "--batch", str(tmp_path / "missing.jsonl"))
    assert code == 2 and out == "" and "--batch" in err and len(err.strip().splitlines()) == 1
    nested = tmp_path / "nested.jsonl"
    nested.write_text('{"batch": "other.jsonl"}\n')
    code, out, err = run_cli(capsys, "rcs", "--batch", str(nested))
    assert code == 2 and "--batch" in json.loads(out)["error"]


def test_batch_relative_mesh_paths_and_echo(capsys, tmp_path, small_stl, monkeypatch):
    """A relative mesh path is read from the batch file's folder, not the current one; a
    missing one names where it was looked for; --echo repeats each request as written."""
    folder = tmp_path / "jobs"
    folder.mkdir()
    small_stl.rename(folder / "part.stl")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the current folder holds no part.stl
    requests = [{"mesh": "part.stl", "unit": "mm"}, {"mesh": "missing.stl", "unit": "mm"},
                "{broken"]
    batch = folder / "r.jsonl"
    batch.write_text("\n".join(r if isinstance(r, str) else json.dumps(r) for r in requests))
    code, out, err = run_cli(capsys, "rcs", "--batch", str(batch), "--echo")
    assert code == 2, err
    answers = [answer_of(line) for line in out.strip().splitlines()]
    assert [a["line"] for a in answers] == [1, 2, 3]
    assert [a["request"] for a in answers] == [requests[0], requests[1], "{broken"]
    assert_same_records(answers[0]["records"], single(
        capsys, "--mesh", str(folder / "part.stl"), "--unit", "mm"))
    message = answers[1]["error"]
    assert "--mesh" in message and str(folder / "missing.stl") in message, message
    code, _, err = run_cli(capsys, "rcs", "--echo")  # --echo alone means nothing
    assert code == 2 and "--echo" in err and "--batch" in err

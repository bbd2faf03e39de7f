"""The disk cache of the tolerance table's limits that `verify` prints as advice
(reports/commands/limit_cache.py): read back for the same key, recomputed for another key or a
damaged file, never written outside its own `limit-*.json` names, nothing half-written."""

from __future__ import annotations

import json

import numpy as np

from reports.commands import limit_cache


def _counter():
    calls = []

    def compute():
        calls.append(1)
        return {"limit": np.float64(2.96e-4), "shapes": [np.float32(1.5)], "n": np.int64(3)}

    return compute, calls


def test_same_key_is_read_back_and_another_key_recomputes(tmp_path, monkeypatch):
    monkeypatch.setenv("CORNERCAL_CACHE_DIR", str(tmp_path / "c"))
    compute, calls = _counter()
    key = {"what": "flatness limits", "leg_m": 0.1, "freqs_hz": [76e9, 77e9]}
    first, how1 = limit_cache.cached(key, compute)
    again, how2 = limit_cache.cached(dict(key), compute)
    assert (how1, how2) == ("computed", "cache") and len(calls) == 1
    assert first == again == {"limit": 2.96e-4, "shapes": [1.5], "n": 3}  # plain JSON numbers
    _, how3 = limit_cache.cached({**key, "leg_m": 0.2}, compute)
    assert how3 == "computed" and len(calls) == 2
    files = sorted(p.name for p in (tmp_path / "c").iterdir())
    assert len(files) == 2 and all(f.startswith("limit-") and f.endswith(".json") for f in files)


def test_damaged_file_is_recomputed_and_code_change_is_a_new_key(tmp_path, monkeypatch):
    monkeypatch.setenv("CORNERCAL_CACHE_DIR", str(tmp_path))
    compute, calls = _counter()
    key = {"what": "tolerance row", "defect": "seam"}
    limit_cache.cached(key, compute)
    (path,) = tmp_path.glob("limit-*.json")
    path.write_text("{cut sho")  # a file cut short
    assert limit_cache.cached(key, compute)[1] == "computed" and len(calls) == 2
    json.loads(path.read_text())  # rewritten whole
    monkeypatch.setattr(limit_cache, "code_fingerprint", lambda: "another solver")
    assert limit_cache.cached(key, compute)[1] == "computed" and len(calls) == 3


def test_unwritable_folder_still_answers(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("CORNERCAL_CACHE_DIR", str(blocker / "sub"))
    compute, calls = _counter()
    value, how = limit_cache.cached({"k": 1}, compute)
    assert how == "computed, not cached" and value["n"] == 3 and blocker.read_text() == \
        "not a folder"


def test_fingerprint_follows_the_sources():
    a = limit_cache.code_fingerprint()
    assert a == limit_cache.code_fingerprint() and len(a) == 64

"""The check record and suite registry that `validate` and the report share."""

from __future__ import annotations

import math

import pytest

from geometry.errors import InputError
from validation.checks import check_close
from validation.suites.registry import run_suites, suites


def test_check_close_passes_within_and_fails_outside_the_tolerance():
    assert check_close("a", 1.0, 1.05, 0.1).passed
    assert not check_close("a", 1.0, 1.2, 0.1).passed
    # NaN never passes, and JSON gets null instead of NaN (strict JSON has no NaN).
    bad = check_close("a", math.nan, 1.0, 1.0)
    assert not bad.passed and bad.to_json()["value"] is None
    assert set(bad.to_json()) >= {"name", "value", "expected", "tolerance", "passed"}


def test_unknown_profile_is_refused():
    with pytest.raises(InputError, match="--profile"):
        suites("medium")


def test_geometry_suite_passes_and_labels_its_checks():
    result = run_suites("quick")["geometry"]
    assert result.checks and all(c.passed for c in result.checks)
    assert {c.suite for c in result.checks} == {"geometry"}


def test_consistency_records_are_counted_apart_from_the_checks():
    # issue 19 item 4: a second evaluation of the same model is a consistency record; the
    # headline counts (n_checks, n_passed, n_failed) must not include it, pass or fail
    from validation.checks import Check, consistency, finding, tally

    recs = [check_close("a", 1.0, 1.0, 0.0), check_close("b", 2.0, 1.0, 0.5),
            consistency("c", 1.0, 1.0, 1e-12), consistency("d", 1.0, 2.0, 1e-12),
            finding("e", 1.0, 2.0, note="why", source="where")]
    t = tally(recs)
    assert (t["n_checks"], t["n_passed"], t["n_failed"], t["n_findings"]) == (2, 1, 1, 1)
    assert (t["n_consistency"], t["n_consistency_failed"]) == (2, 1)
    c, d = recs[2], recs[3]
    assert c.kind == d.kind == "consistency" and c.passed and not d.passed
    assert not d.failed and d.inconsistent and not c.inconsistent and not c.is_check
    # the JSON keys are unchanged (kind says which record it is)
    assert set(d.to_json()) == set(recs[0].to_json()) and d.to_json()["kind"] == "consistency"
    with pytest.raises(ValueError, match="kind"):
        Check("x", 1.0, 1.0, 0.0, True, kind="sanity")
    # a finding without a source would fail the gate only at the end of a full run: refused
    # when it is made (two drive-by findings had none, found by CI's first full gate)
    with pytest.raises(ValueError, match="source"):
        finding("f", 1.0, 2.0, note="why")

"""Numeric checks with tolerances: the common currency of `cornercal validate` and the report.

A *suite* is a function that runs one family of checks (e.g. "plate closed forms") and returns
its :class:`Check` records plus the labelled datasets behind its figures. Suites register
themselves with :func:`suite` (into :data:`_SUITES`); :func:`run_one` runs one in isolation.
Finding and running the suites of a profile ("quick" or "full") is the suites' own registry,
:mod:`validation.suites.registry` (``suites(profile)``, ``run_suites(profile)``): this module
imports no suite.

JSON form of a check (the contract of `cornercal validate --json` and DIR/checks.json):
``{"name", "value", "expected", "tolerance", "passed"}`` plus the keys ``kind``, ``unit``,
``suite``, ``source`` and ``note``.

Two kinds of record (``"kind"``):

* ``"check"``: cornercal's value against an expectation that is independent of the code under
  test (a closed form, an independent algorithm, a statistical law with its standard error, or a
  number printed in the thesis that careful physics confirms), with a tolerance fixed from
  precision or statistics before the result is seen. ``passed`` is true or false.
* ``"finding"``: a number printed in the thesis (``expected``) shown beside cornercal's checked
  value (``value``) where the two differ for a reason the ``note`` gives. A finding is never a
  pass or a fail: ``passed`` is null and ``tolerance`` is null; it is counted apart.
* ``"consistency"``: cornercal's value against a second evaluation of the *same* formula by
  another route (e.g. a link budget summed in dB against the linear product, or a leg put back
  into the peak RCS), at float64 tolerance. It passes or fails like a check and guards against
  slips of units or exponents, but its expectation is not independent of the model, so
  :func:`tally` counts it apart (``n_consistency``, ``n_consistency_failed``) and never in
  ``n_checks``, ``n_passed`` or ``n_failed``; the page shows it in its own table. The unit tests
  gate on every consistency record passing (tests/test_sizing.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

PROFILES = ("quick", "full")


KINDS = ("check", "finding", "consistency")


@dataclass(frozen=True)
class Check:
    """One numeric check: |value − expected| <= tolerance (same unit), and why it should hold.

    With ``kind="finding"`` (see :func:`finding`) the record is a thesis number beside
    cornercal's value: ``passed`` and ``tolerance`` are None and it counts neither way. With
    ``kind="consistency"`` (see :func:`consistency`) it passes or fails but is counted apart.
    """

    name: str
    value: float
    expected: float
    tolerance: float | None
    passed: bool | None
    unit: str = ""
    suite: str = ""
    source: str = ""  # the closed form or thesis equation the expectation comes from
    note: str = ""    # the reason for the tolerance, or an explanation of a difference
    kind: str = "check"

    @property
    def is_check(self) -> bool:
        return self.kind == "check"

    @property
    def failed(self) -> bool:
        """True for a check that did not pass (a finding or a consistency record never does:
        see :attr:`inconsistent`)."""
        return self.kind == "check" and not self.passed

    @property
    def inconsistent(self) -> bool:
        """True for a consistency record that did not pass."""
        return self.kind == "consistency" and not self.passed

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"record {self.name!r}: kind must be one of {', '.join(KINDS)}, "
                             f"got {self.kind!r}")

    def to_json(self) -> dict:
        out = asdict(self)
        for key in ("value", "expected", "tolerance"):
            v = out[key]
            out[key] = v if v is None or math.isfinite(v) else None
        return out


def check_close(name: str, value: float, expected: float, tolerance: float, **extra) -> Check:
    """A check that passes when ``|value - expected| <= tolerance`` (NaN never passes)."""
    value, expected, tolerance = float(value), float(expected), float(tolerance)
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"check {name!r}: tolerance must be finite and >= 0, got {tolerance}")
    passed = math.isfinite(value) and math.isfinite(expected) \
        and abs(value - expected) <= tolerance
    return Check(name, value, expected, tolerance, bool(passed), **extra)


def check_true(name: str, condition: bool, **extra) -> Check:
    """A yes/no check shown as value 1 (holds) or 0 (does not) against expected 1."""
    return Check(name, float(bool(condition)), 1.0, 0.0, bool(condition), **extra)


def finding(name: str, value: float, thesis_value: float, *, note: str, **extra) -> Check:
    """A thesis number (``thesis_value``) shown beside cornercal's checked ``value``.

    Use it where careful physics disagrees with what the thesis prints; ``note`` says why.
    Never a pass or a fail (``passed`` is None).
    """
    if not note:
        raise ValueError(f"finding {name!r}: the note must say why the thesis differs")
    if not extra.get("source"):  # the gate (tests/conftest.py) refuses a record without one
        raise ValueError(f"finding {name!r}: the source must say where both numbers come from")
    return Check(name, float(value), float(thesis_value), None, None, note=note,
                 kind="finding", **extra)


def consistency(name: str, value: float, expected: float, tolerance: float, **extra) -> Check:
    """A consistency record: like :func:`check_close`, but ``expected`` is the same model
    evaluated by another route, so it is counted apart from the checks (see :func:`tally`)."""
    c = check_close(name, value, expected, tolerance, **extra)
    return Check(**{**asdict(c), "kind": "consistency"})


def tally(checks) -> dict:
    """Counts of records: ``n_checks`` (kind check), ``n_passed``, ``n_failed``, ``n_findings``,
    and apart from them ``n_consistency`` and ``n_consistency_failed`` (kind consistency)."""
    checks = list(checks)
    real = [c for c in checks if c.kind == "check"]
    n_passed = sum(bool(c.passed) for c in real)
    same = [c for c in checks if c.kind == "consistency"]
    return {"n_checks": len(real), "n_passed": n_passed, "n_failed": len(real) - n_passed,
            "n_findings": sum(c.kind == "finding" for c in checks),
            "n_consistency": len(same),
            "n_consistency_failed": sum(not c.passed for c in same)}


@dataclass
class SuiteResult:
    """What a suite returns: its checks and the datasets (name -> xarray.Dataset) behind them."""

    checks: list[Check] = field(default_factory=list)
    datasets: dict = field(default_factory=dict)
    error: str = ""  # the traceback when the suite raised (see run_one)


@dataclass(frozen=True)
class Suite:
    name: str
    title: str
    profiles: tuple[str, ...]
    run: Callable[[str], SuiteResult]  # called with the profile name


_SUITES: dict[str, Suite] = {}


def suite(name: str, title: str, profiles: tuple[str, ...] = PROFILES):
    """Decorator registering ``fn(profile) -> SuiteResult`` as a suite."""

    def register(fn: Callable[[str], SuiteResult]) -> Callable[[str], SuiteResult]:
        _SUITES[name] = Suite(name, title, tuple(profiles), fn)
        return fn

    return register


def crashed(name: str, exc: BaseException) -> Check:
    """The failed check that stands for a suite which raised instead of returning its checks."""
    first = (f"{type(exc).__name__}: {exc}".splitlines() or [type(exc).__name__])[0][:300]
    return Check(f"{name} ran to completion", 0.0, 1.0, 0.0, False, suite=name,
                 source="the suite raised an exception", note=first)


def run_one(s: Suite, profile: str) -> SuiteResult:
    """Run one suite; one that raises becomes a single failed check (the others still run)."""
    try:
        result = s.run(profile)
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # noqa: BLE001 - a broken suite must not hide the others
        import traceback

        res = SuiteResult([crashed(s.name, exc)], {})
        res.error = traceback.format_exc()
        return res
    return SuiteResult(
        [Check(**{**asdict(c), "suite": c.suite or s.name}) for c in result.checks],
        result.datasets)

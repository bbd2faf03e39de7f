"""The suites of a profile, and running them: the registry's lookup side.

Each suite module registers itself with :func:`validation.checks.suite` when it is imported;
importing this module imports the package :mod:`validation.suites` first (Python imports a
package before its modules), and with it every suite module. So ``suites(profile)`` sees them
all, while :mod:`validation.checks` (the record, the decorator, :func:`~validation.checks.run_one`)
imports no suite. The registry itself is :data:`validation.checks._SUITES`, read at call time.
"""

from __future__ import annotations

from collections.abc import Callable

from geometry.errors import InputError
from validation import checks
from validation.checks import PROFILES, Suite, SuiteResult, run_one

__all__ = ["PROFILES", "run_suites", "suites"]


def suites(profile: str) -> list[Suite]:
    """The registered suites that belong to ``profile``, in registration order."""
    if profile not in PROFILES:
        raise InputError("--profile", f"must be one of {', '.join(PROFILES)}", profile)
    return [s for s in checks._SUITES.values() if profile in s.profiles]


def run_suites(profile: str, progress: Callable[[str], None] | None = None
               ) -> dict[str, SuiteResult]:
    """Run every suite of ``profile`` in registration order; ``progress(name)`` before each."""
    out = {}
    for s in suites(profile):
        if progress is not None:
            progress(s.name)
        out[s.name] = run_one(s, profile)
    return out

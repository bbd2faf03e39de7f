"""The check suites; importing this package registers them (validation.checks.suite), and
validation.suites.registry finds those of a profile and runs them.

One module per family of checks. Add a module here and import it below.
"""

from validation.suites import (
    chapter3_suite,  # noqa: F401
    defects_suite,  # noqa: F401
    driveby_suite,  # noqa: F401
    estimators_suite,  # noqa: F401
    fleet_suite,  # noqa: F401
    geometry_suite,  # noqa: F401
    materials_suite,  # noqa: F401
    montecarlo_suite,  # noqa: F401
    non_orth_suite,  # noqa: F401
    reference_targets_suite,  # noqa: F401
    ruck_suite,  # noqa: F401
    taylor_suite,  # noqa: F401
    weather_suite,  # noqa: F401
)

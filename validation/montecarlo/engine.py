"""Moved: the engine is :mod:`validation.compute.engine` (issue 20). This name re-exports it for
scripts written against the old path; new code imports :mod:`validation.compute`."""

from validation.compute.engine import *  # noqa: F403
from validation.compute.engine import __all__  # noqa: F401

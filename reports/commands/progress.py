"""Progress and time of the long commands (issue 23 §3): one estimate line, then a bar.

Every command that can run for more than about 2 s (``rcs`` and ``pattern`` on large direction
sets, ``montecarlo``, ``tolerance``, ``verify``, ``driveby``, ``deploy``, ``report``) prints,
on stderr only (stdout stays byte-clean JSON or tables):

1. one estimate line before the work starts, from a simple cost model (the rate constants
   below; "about", never a promise), e.g. ``rcs: 901 directions × 50 M rays: about 10 s``;
2. a tqdm bar with a total and an ETA, e.g.
   ``rcs: 100%|██████████| 901/901 [00:10<00:00, 88.1 dir/s]``.

Policy: the same on a terminal and in a CI log. On a terminal the bar redraws in place every
0.5 s; when stderr is not a terminal (a CI log, a pipe) it is written at most every
:data:`LOG_INTERVAL_S` seconds and once at the end, so a log gets the estimate, a few lines of
progress and the final count and time. ``--quiet`` (``--no-progress`` where that option
existed: the same flag) prints neither; warnings and errors are still printed.

``rcs`` and ``pattern`` show them only when the estimate reaches :data:`SHOW_FROM_S` (a CI
that asks for a few directions hundreds of times keeps an empty stderr);
``CORNERCAL_PROGRESS_FROM_S`` sets that threshold in seconds (0: always).

Cost model (measured on a 2-vCPU AMD EPYC, LLVM, 2026-12; the per-core rates scale with the
CPUs the process may use): the rays engine traces about :data:`RAYS_PER_S_PER_CORE` ray tubes
per second per core (CUDA: :data:`RAYS_PER_S_CUDA`); the beam engine spends about
:data:`BEAM_S_PER_DIRECTION_BOUNCE` core-seconds per direction and bounce order.
"""

from __future__ import annotations

import os
import sys
from typing import Annotated

import typer

#: Ray tubes traced per second per CPU core on LLVM (5 M/s on 2 cores, leg 0.1 m, 77 GHz).
RAYS_PER_S_PER_CORE = 2.5e6
#: Ray tubes traced per second on a CUDA GPU (order of magnitude).
RAYS_PER_S_CUDA = 1.0e8
#: Core-seconds of the beam engine per direction and bounce order (flat-plate trihedral).
BEAM_S_PER_DIRECTION_BOUNCE = 8e-5
#: Estimated seconds from which ``rcs`` / ``pattern`` print the estimate and the bar.
SHOW_FROM_S = 2.0
#: Environment variable overriding :data:`SHOW_FROM_S` (seconds).
SHOW_FROM_ENV = "CORNERCAL_PROGRESS_FROM_S"
#: Seconds between bar lines when stderr is not a terminal.
LOG_INTERVAL_S = 10.0

QUIET_HELP = ("No estimate line, no progress bar and no summary on stderr (errors and "
              "warnings still print). Without it: one 'about N s' estimate line, then a bar "
              "with total and ETA on stderr (redrawn in place on a terminal; in a log or "
              "pipe every 10 s and at the end); stdout is never touched.")
QuietOpt = Annotated[bool, typer.Option("--quiet", help=QUIET_HELP)]


def usable_cores() -> int:
    """The CPUs this process may use (:func:`rcs_solver.variant.usable_cpu_count`; imported
    here, not at the top, so that ``--help`` does not load the solver package)."""
    from rcs_solver.variant import usable_cpu_count

    return usable_cpu_count()


def show_from_s() -> float:
    """The threshold of :data:`SHOW_FROM_S`, or the environment's."""
    text = os.environ.get(SHOW_FROM_ENV, "").strip()
    try:
        return float(text) if text else SHOW_FROM_S
    except ValueError:
        return SHOW_FROM_S


def about(seconds: float) -> str:
    """``about 0.3 s``, ``about 12 s``, ``about 4 min``, ``about 1.5 h``."""
    s = max(float(seconds), 0.0)
    if s < 0.01:
        return "under 0.01 s"
    if s < 10:
        return f"about {s:.1g} s" if s < 1 else f"about {s:.0f} s"
    if s < 90:
        return f"about {s:.0f} s"
    if s < 5400:
        return f"about {s / 60:.0f} min"
    return f"about {s / 3600:.1f} h"


def count(n: float) -> str:
    """``5.1 M``, ``57 k``, ``910``."""
    n = float(n)
    if n >= 1e9:
        return f"{n / 1e9:.2g} G"
    if n >= 1e6:
        return f"{n / 1e6:.2g} M"
    if n >= 1e4:
        return f"{n / 1e3:.0f} k"
    return f"{n:.0f}"


def rays_seconds(n_rays: float, cuda: bool = False) -> float:
    rate = RAYS_PER_S_CUDA if cuda else RAYS_PER_S_PER_CORE * usable_cores()
    return float(n_rays) / rate


def beams_seconds(n_directions: float, bounces: int) -> float:
    return float(n_directions) * max(int(bounces), 1) * BEAM_S_PER_DIRECTION_BOUNCE \
        / usable_cores()


class _NullBar:
    """What :meth:`Reporter.bar` gives under ``--quiet``: every call does nothing."""

    n = 0
    total = None

    def update(self, k: int = 1) -> None:
        self.n += k

    def set_postfix_str(self, *_a, **_k) -> None:
        pass

    def set_description_str(self, *_a, **_k) -> None:
        pass

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Reporter:
    """Estimate lines and bars of one command on stderr; nothing at all when ``quiet``."""

    def __init__(self, quiet: bool = False):
        self.quiet = bool(quiet)

    def line(self, text: str) -> None:
        if not self.quiet:
            sys.stderr.write(text.rstrip("\n") + "\n")
            sys.stderr.flush()

    def estimate(self, what: str, seconds: float) -> None:
        """``{what}: about N s`` (the cost model's estimate; see the module docs)."""
        self.line(f"{what}: {about(seconds)}")

    def bar(self, total: int | None, desc: str, unit: str = "it", initial: int = 0):
        """A tqdm bar on stderr with ``total`` and ETA (a do-nothing bar when quiet)."""
        if self.quiet:
            return _NullBar()
        from tqdm import tqdm

        tty = bool(getattr(sys.stderr, "isatty", lambda: False)())
        return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=sys.stderr,
                    dynamic_ncols=tty, ncols=None if tty else 100,
                    mininterval=0.5 if tty else LOG_INTERVAL_S,
                    maxinterval=10.0 if tty else max(LOG_INTERVAL_S, 10.0),
                    unit_scale=False, leave=True)


class StageBar:
    """A bar over named stages of known number (the searches of ``tolerance``), fed by the
    ``progress(label, k)`` callbacks of :mod:`validation.montecarlo`: a new label closes a
    stage; the postfix shows the running stage and how many solves it has done. When more
    stages come than planned the total grows (never a bar past 100 %)."""

    def __init__(self, reporter: Reporter, total: int, desc: str, unit: str = "search"):
        self.reporter = reporter
        self.total = max(int(total), 1)
        self.desc = desc
        self.unit = unit
        self._bar = None
        self._label: str | None = None
        self._seen: set[str] = set()
        self._solves = 0

    def update(self, label: str, k: int) -> None:
        if self.reporter.quiet:
            return
        if self._bar is None:
            self._bar = self.reporter.bar(self.total, self.desc, self.unit)
        if label != self._label:
            if self._label is not None:
                self._bar.update(1)
            if label not in self._seen and len(self._seen) >= self.total:
                self.total = len(self._seen) + 1
                self._bar.total = self.total
            self._seen.add(label)
            self._label, self._solves = label, 0
        self._solves += int(k)
        self._bar.set_postfix_str(f"{self._label}: {self._solves} solves", refresh=False)

    def note(self, text: str) -> None:
        """A message of the running work (shown as the bar's postfix)."""
        if self.reporter.quiet:
            return
        if self._bar is None:
            self._bar = self.reporter.bar(self.total, self.desc, self.unit)
        self._bar.set_postfix_str(text, refresh=False)

    def close(self) -> None:
        if self._bar is not None:
            if self._label is not None:
                self._bar.update(1)
                self._label = None
            if self._bar.n < self.total:  # fewer stages than planned (e.g. none solved)
                self._bar.total = self._bar.n
            self._bar.close()
            self._bar = None

"""The ``--fault`` grammar of ``cornercal fleet simulate`` and the truth it schedules.

IDs are integers from 0, days from 0 (``@DAY`` omitted: day 0); dB negative = worse::

    car:ID:DB[@DAY]                 a radar that steps by DB dB from DAY on
    car:ID:DB@DAY~DAYS              a radar that drifts: linear in dB, DB/DAYS on DAY,
                                    the full DB from DAY + DAYS − 1 on
    reflector:ID:DB[@DAY]           a reflector that loses DB dB from DAY on (a step: damage,
                                    a sudden coat of dirt)
    reflector:ID:DB@DAY~DAYS        dirt that builds up: the same ramp as a car's drift
    reflector:ID:lost[@DAY]         a lost (knocked down, stolen) reflector: LOST_DB = −40 dB,
                                    below every pass's detection threshold (its passes are NaN)
    reflector:ID:tilt=DEG[@DAY]     knocked out of alignment: DEG degrees added to the
                                    installation's elevation error; its passes take the pattern
                                    at the new pose (the drive-by patterns of
                                    :mod:`validation.fleet.templates`), so the loss follows from
                                    the physics (and differs per lane)

Several faults on one ID add (in dB). The per-day schedules are exact: ``true_q_db[d, i]`` is
:meth:`Faults.car_db` and ``true_r_db[d, j]`` the reflector's manufacturing/installation level
plus :meth:`Faults.reflector_db` plus a misalignment's mean loss.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass

import numpy as np

from geometry.errors import InputError

#: The loss of a lost reflector (dB).
LOST_DB = -40.0
#: The range of a fault's dB (a loss of 60 dB is as lost as a reflector gets).
DB_RANGE = (-60.0, 20.0)
GRAMMAR = ("car:ID:DB[@DAY[~DAYS]] or reflector:ID:DB[@DAY[~DAYS]] | reflector:ID:lost[@DAY] | "
           "reflector:ID:tilt=DEG[@DAY] (IDs and days integers from 0, dB negative = worse)")
_NUM = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_RE = re.compile(rf"^(car|reflector):(\d+):(lost|tilt=(?P<tilt>{_NUM})(?:deg)?|(?P<db>{_NUM}))"
                 rf"(?:@(?P<day>\d+)(?:~(?P<ramp>\d+))?)?$")


@dataclass(frozen=True)
class Fault:
    """One parsed fault: ``target`` car | reflector, ``id``, ``mode`` step | drift | lost |
    tilt, ``db`` (step, drift, lost), ``tilt_deg``, ``day``, ``ramp_days`` (drift)."""

    target: str
    id: int
    mode: str
    db: float
    day: int
    ramp_days: int = 0
    tilt_deg: float = 0.0
    text: str = ""

    def level_db(self, day: int) -> float:
        """The fault's dB on ``day`` (0 before it starts; tilt: 0, its loss is physical)."""
        if self.mode == "tilt" or day < self.day:
            return 0.0
        if self.mode == "drift":
            return self.db * min(1.0, (day - self.day + 1) / self.ramp_days)
        return self.db

    def active(self, day: int) -> bool:
        return day >= self.day


def parse_fault(text: str, n_cars: int, n_reflectors: int, n_days: int) -> Fault:
    raw = str(text).strip()
    m = _RE.match(raw.replace(" ", ""))
    if m is None:
        raise InputError("--fault", GRAMMAR, raw)
    target, ident = m.group(1), int(m.group(2))
    top = n_cars if target == "car" else n_reflectors
    if not 0 <= ident < top:
        raise InputError("--fault", f"the {target} ID must be within [0, {top - 1}] "
                         f"(--{target}s {top})", raw)
    day = int(m.group("day")) if m.group("day") is not None else 0
    if not 0 <= day < n_days:
        raise InputError("--fault", f"the day must be within [0, {n_days - 1}] (--days "
                         f"{n_days})", raw)
    ramp = m.group("ramp")
    what = m.group(3)
    if what == "lost" or m.group("tilt") is not None:
        if target == "car":
            raise InputError("--fault", "lost and tilt= are reflector faults; a car takes "
                             "car:ID:DB[@DAY[~DAYS]]", raw)
        if ramp is not None:
            raise InputError("--fault", "a drift (~DAYS) takes a dB value, not lost or tilt=",
                             raw)
        if what == "lost":
            return Fault(target, ident, "lost", LOST_DB, day, text=raw)
        deg = float(m.group("tilt"))
        if not (math.isfinite(deg) and deg != 0.0 and abs(deg) <= 10.0):
            raise InputError("--fault", "tilt=DEG needs 0 < |DEG| <= 10 degrees", raw)
        return Fault(target, ident, "tilt", 0.0, day, tilt_deg=deg, text=raw)
    db = float(m.group("db"))
    if not (math.isfinite(db) and DB_RANGE[0] <= db <= DB_RANGE[1]):
        raise InputError("--fault", f"the dB value must be within [{DB_RANGE[0]:g}, "
                         f"{DB_RANGE[1]:g}]", raw)
    if ramp is not None:
        days = int(ramp)
        if days < 1:
            raise InputError("--fault", "a drift's ~DAYS must be at least 1", raw)
        return Fault(target, ident, "drift", db, day, ramp_days=days, text=raw)
    return Fault(target, ident, "step", db, day, text=raw)


@dataclass(frozen=True)
class Faults:
    """Every fault of a simulation and the per-day truth they schedule."""

    items: tuple[Fault, ...]
    n_cars: int
    n_reflectors: int

    @classmethod
    def parse(cls, texts, n_cars: int, n_reflectors: int, n_days: int) -> Faults:
        return cls(tuple(parse_fault(t, n_cars, n_reflectors, n_days) for t in texts or ()),
                   int(n_cars), int(n_reflectors))

    def car_db(self, day: int) -> np.ndarray:
        out = np.zeros(self.n_cars)
        for f in self.items:
            if f.target == "car":
                out[f.id] += f.level_db(day)
        return out

    def reflector_db(self, day: int) -> np.ndarray:
        """The dB of the reflector faults given in dB (step, drift, lost) on ``day``."""
        out = np.zeros(self.n_reflectors)
        for f in self.items:
            if f.target == "reflector":
                out[f.id] += f.level_db(day)
        return out

    def tilts(self, day: int) -> dict[int, float]:
        """{reflector: added elevation error, degrees} of the misalignments active on ``day``."""
        out: dict[int, float] = {}
        for f in self.items:
            if f.mode == "tilt" and f.active(day):
                out[f.id] = out.get(f.id, 0.0) + f.tilt_deg
        return out

    def tilt_set(self) -> dict[int, list[float]]:
        """Every misalignment state a reflector goes through: {reflector: [total degrees]}."""
        out: dict[int, set] = {}
        days = sorted({f.day for f in self.items if f.mode == "tilt"})
        for d in days:
            for j, deg in self.tilts(d).items():
                out.setdefault(j, set()).add(round(deg, 12))
        return {j: sorted(v) for j, v in out.items()}

    def to_json(self) -> str:
        return json.dumps([{k: v for k, v in asdict(f).items()} for f in self.items])

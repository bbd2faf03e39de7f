"""Quantities with a unit at the command line: ``77GHz``, ``76.5GHz:81GHz:0.5GHz``, ``100um``.

One job: turn the text of an option into numbers in the option's own unit (the unit its bare
numbers have always meant: Hz for ``--freq``, m for ``--leg``, degrees for ``--theta-deg``, mm
for ``--bow-mm``), so that ``--freq 77e9`` and ``--freq 77GHz`` are the same request. A unit of
the wrong dimension is refused naming the option and the units it takes (``--freq 2mm``).

A value list is one number, a comma list or an inclusive ``START:STOP:STEP`` range; a unit goes
on every value of a list or on none (``76.5:81GHz:0.5`` would silently mix Hz and GHz).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from geometry.errors import InputError

#: Most values one list or range may give (a typo such as a step of 1e-5 is refused).
MAX_VALUES = 1_000_000


@dataclass(frozen=True)
class Dimension:
    """A physical dimension: its name, the units written after a number, their SI factors."""

    name: str
    units: dict[str, float]
    shown: str  # the units as listed in messages
    ignore_case: bool = False

    def factor(self, unit: str) -> float | None:
        key = unit.lower() if self.ignore_case else unit
        return self.units.get(key)


#: Hz; case ignored (nobody means millihertz by ``77mhz``).
FREQUENCY = Dimension("frequency", {"hz": 1.0, "khz": 1e3, "mhz": 1e6, "ghz": 1e9, "thz": 1e12},
                      "Hz, kHz, MHz, GHz", ignore_case=True)
#: m (the units of geometry.io.UNITS_M, micrometres also as µm).
LENGTH = Dimension("length", {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6,
                              "μm": 1e-6, "in": 0.0254, "ft": 0.3048}, "m, cm, mm, um, in, ft")
#: rad.
ANGLE = Dimension("angle", {"deg": math.pi / 180.0, "°": math.pi / 180.0, "rad": 1.0,
                            "mrad": 1e-3, "arcmin": math.pi / 10800.0}, "deg, rad, mrad, arcmin")
DIMENSIONS = (FREQUENCY, LENGTH, ANGLE)

_NUMBER = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(\S*)\s*$")


def _split(text: str) -> tuple[str, str]:
    """``"77GHz"`` -> (``"77"``, ``"GHz"``); ``"nan"`` -> (``"nan"``, ``""``)."""
    match = _NUMBER.fullmatch(text)
    if match:
        return match.group(1), match.group(2)
    return text.strip(), ""


def _what(dim: Dimension) -> str:
    article = "an" if dim.name[0] in "aeiou" else "a"
    return f"takes {article} {dim.name} ({dim.shown})"


def quantity(parameter: str, value, dim: Dimension, bare: str, whole: str | None = None
             ) -> tuple[float, bool]:
    """One value in the unit ``bare`` of ``dim`` and whether it carried a unit.

    ``value``: a number (already in ``bare``) or text such as ``"2mm"`` or ``"0.002"``;
    ``whole``: the list or range it is part of (shown in a refusal beside the bad part)."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value), False
    text = str(value).strip()
    number, unit = _split(text)
    got = text or "nothing"
    if whole is not None and whole != text:
        got = f"{whole}: {got!r} is no value" if text else f"{whole}: an empty value"
    try:
        x = float(number)
    except ValueError:
        raise InputError(parameter, f"{_what(dim)}: a number with or without a unit, e.g. "
                         f"{_example(dim, bare)}", got) from None
    if not unit:
        return x, False
    factor = dim.factor(unit)
    if factor is None:
        other = next((d for d in DIMENSIONS if d is not dim and d.factor(unit) is not None), None)
        kind = f"{'an' if other.name[0] in 'aeiou' else 'a'} {other.name}" if other else \
            f"in no known unit ({unit!r})"
        rule = f"{_what(dim)}; {text} is {kind}"
        raise InputError(parameter, rule, whole or text)
    return x * factor / dim.factor(bare), True


def _example(dim: Dimension, bare: str) -> str:
    return {"frequency": "77e9 or 77GHz", "length": f"0.1 ({bare}) or 2mm",
            "angle": f"5 ({bare}) or 5deg"}[dim.name]


def _all_or_none(parameter: str, text: str, flags: list[bool]) -> None:
    if any(flags) and not all(flags):
        raise InputError(parameter, "give a unit on every value of a list or range, or on none",
                         text)


def quantities(parameter: str, text, dim: Dimension, bare: str, count: int | None = None
               ) -> tuple[float, ...]:
    """A comma list (``"0.1,0.101,0.099"``, ``"100mm,101mm,99mm"``) in the unit ``bare``;
    exactly ``count`` finite values when ``count`` is given."""
    if isinstance(text, int | float) and not isinstance(text, bool):
        parts = [text]
    else:
        parts = str(text).split(",")
    pairs = [quantity(parameter, p, dim, bare, str(text)) for p in parts]
    _all_or_none(parameter, str(text), [u for _, u in pairs])
    values = tuple(v for v, _ in pairs)
    if count is not None and len(values) != count:
        raise InputError(parameter, f"takes {count} comma-separated values "
                         f"({dim.name}, bare numbers in {bare}), not {len(values)}", str(text))
    if not all(math.isfinite(v) for v in values):
        raise InputError(parameter, "values must be finite", str(text))
    return values


def value_list(parameter: str, text, dim: Dimension, bare: str) -> list[float]:
    """One value, a comma list or an inclusive ``START:STOP:STEP`` range in the unit ``bare``.

    Each refusal names the option, the text and the rule broken (a step <= 0, STOP < START, a
    range of more than :data:`MAX_VALUES` values, non-finite bounds)."""
    text = str(text).strip()
    if not text:
        raise InputError(parameter, "needs a value, a comma list or START:STOP:STEP", "nothing")
    if ":" not in text:
        return list(quantities(parameter, text, dim, bare))
    parts = text.split(":")
    if len(parts) != 3:
        raise InputError(parameter, f"a range is START:STOP:STEP (3 parts, not {len(parts)})",
                         text)
    pairs = [quantity(parameter, p, dim, bare, text) for p in parts]
    _all_or_none(parameter, text, [u for _, u in pairs])
    start, stop, step = (v for v, _ in pairs)
    if not all(math.isfinite(v) for v in (start, stop, step)):
        raise InputError(parameter, "range bounds and step must be finite", text)
    if step <= 0:
        raise InputError(parameter, "range STEP must be > 0", text)
    if stop < start:
        raise InputError(parameter, "range needs STOP >= START (write the smaller bound first)",
                         text)
    span = (stop - start) / step
    if span + 1 > MAX_VALUES:
        raise InputError(parameter, f"range gives {math.floor(span + 1e-9) + 1} values, more "
                         f"than the {MAX_VALUES} allowed (is STEP right?)", text)
    count = int(math.floor(span + 1e-9)) + 1
    return [start + step * i for i in range(count)]

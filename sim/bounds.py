"""The allowed range of every numeric config field, declared beside its default and checked in one place.

A field declared ``dwell_time_s: float = bounded(0.5, above=0, at_most=10)`` accepts finite numbers in
(0, 10]; :func:`check_bounds`, called first in each config's ``__post_init__``, refuses anything else with
the field's name, the value and the range. Tuple fields bound each item; ``None`` passes where a field may
be unset. The ranges are wide enough for every shipped config and leave out only values that make no sense
or that would exhaust the machine (a checkpoint every step, thousands of environments).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

_RANGE = "range"


@dataclass(frozen=True)
class Range:
    low: float
    high: float
    low_open: bool
    """The low end itself is excluded (``above``) rather than allowed (``at_least``)."""

    def __contains__(self, value: float) -> bool:
        return (self.low < value if self.low_open else self.low <= value) and value <= self.high

    def __str__(self) -> str:
        return f"{'(' if self.low_open else '['}{_number(self.low)}, {_number(self.high)}]"


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else repr(value)


def bounded(
    default: Any = dataclasses.MISSING,
    *,
    at_most: float,
    above: float | None = None,
    at_least: float | None = None,
) -> Any:
    """A dataclass field whose numbers must lie in (``above``, ``at_most``] or [``at_least``, ``at_most``]."""
    if above is not None and at_least is None:
        allowed = Range(above, at_most, low_open=True)
    elif at_least is not None and above is None:
        allowed = Range(at_least, at_most, low_open=False)
    else:
        raise TypeError("bounded() takes exactly one of above= and at_least=")
    return dataclasses.field(default=default, metadata={_RANGE: allowed})


def field_range(field: dataclasses.Field) -> Range | None:
    """The range :func:`bounded` declared for ``field``, if any."""
    return field.metadata.get(_RANGE)


def _numbers(value: Any) -> list[Any]:
    """The items of a value, tuples and lists (of tuples) flattened: each must be a number in range."""
    if isinstance(value, tuple | list):
        return [item for part in value for item in _numbers(part)]
    return [value]


def check_bounds(config: Any) -> None:
    """Raise ``ValueError`` naming the first field of the dataclass ``config`` outside its declared range."""
    for field in dataclasses.fields(config):
        allowed = field_range(field)
        value = getattr(config, field.name)
        if allowed is None or value is None:
            continue
        for item in _numbers(value):
            if isinstance(item, bool) or not isinstance(item, int | float):
                raise ValueError(f"{field.name} must be a number, not {item!r}")
            if not math.isfinite(item):
                raise ValueError(f"{field.name} must be a finite number, not {item!r}")
            if item not in allowed:
                raise ValueError(f"{field.name} = {item!r} is outside its allowed range {allowed}")

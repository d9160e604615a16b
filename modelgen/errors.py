"""Input errors: every refusal names the field, the value given and the valid range."""

from __future__ import annotations

import math


class InputError(ValueError):
    """Bad input, refused before any work starts."""

    def __init__(self, field: str, value: object, valid: str):
        self.field, self.value, self.valid = field, value, valid
        super().__init__(f"{field} = {value!r} is invalid: expected {valid}")

    def __reduce__(self):  # rebuilt from its fields where it crosses to another process
        return type(self), (self.field, self.value, self.valid)


def require_number(field: str, value: object, *, low: float | None = None,
                   high: float | None = None, low_open: bool = False,
                   high_open: bool = False) -> float:
    """Return ``value`` as a finite float inside [low, high] (ends open where asked)."""
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    valid = f"a finite number in {'(' if low_open or low is None else '['}{lo}, {hi}" \
            f"{')' if high_open or high is None else ']'}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(field, value, valid)
    number = float(value)
    if not math.isfinite(number):
        raise InputError(field, value, valid)
    if low is not None and (number < low or (low_open and number == low)):
        raise InputError(field, value, valid)
    if high is not None and (number > high or (high_open and number == high)):
        raise InputError(field, value, valid)
    return number


def require_keys(table: str, given: dict, allowed: set[str], required: set[str] = frozenset()):
    """Refuse unknown keys and missing required keys of one input table."""
    for key in given:
        if key not in allowed:
            raise InputError(f"{table}.{key}", given[key],
                             f"one of the known keys {sorted(allowed)}")
    for key in sorted(required):
        if key not in given:
            raise InputError(f"{table}.{key}", None, "a value (the key is required)")

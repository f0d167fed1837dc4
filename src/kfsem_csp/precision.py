"""How learned numbers are stored and how every bound is compared.

Two rules, each in one place, so that learning, the model file, the CP-SAT
compiler, the independent checker and the paper's candidate matrix agree to
the last digit on every machine:

* **Stored precision.** Every float a task model holds is rounded to
  :data:`SIGNIFICANT_DIGITS` significant digits when it is learned, so the
  last-bit differences of a CPU's BLAS kernels never reach the model file
  (12 digits of a metre are a picometre, far below any sensor).
* **Inclusive bounds with one slack.** A value passes a bound ``b`` (a range
  end, a linear tolerance, the next-to distance, the on-top tolerance, a
  footprint edge) when it is within :func:`slack` ``(b)`` of it:
  ``1e-9 + 1e-9 * |b|``. An object exactly on a learned bound is accepted;
  one a few slacks outside it is not.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "SIGNIFICANT_DIGITS",
    "ABSOLUTE_SLACK",
    "RELATIVE_SLACK",
    "rounded",
    "rounded_tree",
    "slack",
    "at_least",
    "at_most",
    "within",
]

SIGNIFICANT_DIGITS = 12
ABSOLUTE_SLACK = 1e-9
RELATIVE_SLACK = 1e-9


def rounded(value: float) -> float:
    """``value`` rounded to :data:`SIGNIFICANT_DIGITS` significant digits (``-0.0`` -> ``0.0``)."""
    if value == 0.0 or not math.isfinite(value):
        return float(value) + 0.0
    return float(f"{value:.{SIGNIFICANT_DIGITS - 1}e}") + 0.0


def rounded_tree(value: Any) -> Any:
    """A copy of a JSON-like tree with every float :func:`rounded` (ints, bools kept)."""
    if isinstance(value, float):
        return rounded(value)
    if isinstance(value, dict):
        return {key: rounded_tree(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        kinds = set(map(type, value))
        if kinds <= {float}:  # a pose, a sample: no recursion
            return [rounded(item) for item in value]
        if kinds <= _NO_FLOATS:  # ids, codes: nothing to round
            return list(value)
        return [rounded_tree(item) for item in value]
    return value


_NO_FLOATS = {str, int, bool, type(None)}


def slack(bound: Any) -> Any:
    """How far past ``bound`` a value may lie and still pass it (scalar or array)."""
    return ABSOLUTE_SLACK + RELATIVE_SLACK * np.abs(bound)


def at_least(values: Any, low: Any) -> Any:
    """``values >= low`` with the slack; NaN passes nothing."""
    with np.errstate(invalid="ignore"):
        return values >= low - slack(low)


def at_most(values: Any, high: Any) -> Any:
    """``values <= high`` with the slack; NaN passes nothing."""
    with np.errstate(invalid="ignore"):
        return values <= high + slack(high)


def within(values: Any, low: Any, high: Any) -> Any:
    """``low <= values <= high`` with the slack at both ends; NaN passes nothing."""
    return at_least(values, low) & at_most(values, high)

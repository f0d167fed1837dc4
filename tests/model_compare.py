"""Compare task-model documents field by field, floats within a documented tolerance.

Learned floats are stored to 12 significant digits (``kfsem_csp.precision``), but a
CPU's BLAS kernels can still move a value across a rounding boundary, so models
learned on two machines are equal when every float agrees within a relative
``1e-9`` (absolute ``1e-12`` near zero) and everything else is identical.
"""

from __future__ import annotations

import math
from typing import Any

REL_TOL = 1e-9
ABS_TOL = 1e-12


def differences(a: Any, b: Any, path: str = "model") -> list[str]:
    """Every place where two JSON-like trees differ, e.g. ``nodes[3].unary.size.high: ...``."""
    if isinstance(a, bool) or isinstance(b, bool) or not (
            isinstance(a, (int, float)) and isinstance(b, (int, float))):
        if type(a) is not type(b):
            return [f"{path}: {a!r} ({type(a).__name__}) vs {b!r} ({type(b).__name__})"]
    if isinstance(a, dict):
        found = [f"{path}.{key}: only in one model" for key in sorted(set(a) ^ set(b))]
        for key in a:
            if key in b:
                found += differences(a[key], b[key], f"{path}.{key}")
        return found
    if isinstance(a, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} items vs {len(b)}"]
        return [d for k, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{path}[{k}]")]
    if isinstance(a, float) or isinstance(b, float):
        if math.isclose(a, b, rel_tol=REL_TOL, abs_tol=ABS_TOL):
            return []
        return [f"{path}: {a!r} vs {b!r} (differ by {abs(a - b):.3g})"]
    return [] if a == b else [f"{path}: {a!r} vs {b!r}"]

"""Values made JSON-safe for the reports: numpy scalars and arrays to Python, NaN and infinities to null."""

from __future__ import annotations

import math

import numpy as np


def json_safe(value, drop=()):
    """``value`` with numpy scalars and arrays as Python numbers and lists, NaN/inf as None, ``drop`` keys left out.

    JSON has no NaN (``json.dumps`` writes a bare ``NaN`` that strict readers refuse); a measure that does not exist
    for a run is written as null and read back as NaN by the scripts that compare reports.
    """
    if isinstance(value, dict):
        return {str(k): json_safe(v, drop) for k, v in value.items() if k not in drop}
    if isinstance(value, list | tuple):
        return [json_safe(v, drop) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist(), drop)
    if isinstance(value, np.bool_ | bool):
        return bool(value)
    if isinstance(value, np.integer | int):
        return int(value)
    if isinstance(value, np.floating | float):
        v = float(value)
        return v if math.isfinite(v) else None
    return value

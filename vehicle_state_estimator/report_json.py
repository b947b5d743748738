"""The reports' JSON (REPORT.json, TUNE.json): strict JSON that every parser reads.

Python's ``json`` writes NaN and Infinity, which are not JSON (JavaScript's
``JSON.parse``, Go and most other parsers refuse them); a value that is not known is
written as null instead.
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite_or_null(value: Any) -> Any:
    """``value`` with every non-finite float inside it (dicts, lists, tuples) as None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_null(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_null(v) for v in value]
    return value


def dumps(document: Any) -> str:
    """``document`` as indented strict JSON with a final newline (NaN, inf: null)."""
    return json.dumps(finite_or_null(document), indent=2, allow_nan=False) + "\n"

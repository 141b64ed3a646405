"""JSON-ready copies of nested values (JSON has no NaN/inf and no numpy types)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def finite_json(obj: Any) -> Any:
    """JSON-ready copy: non-finite floats -> None, numpy arrays/scalars -> Python, tuples -> lists."""
    if isinstance(obj, dict):
        return {str(k): finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return finite_json(obj.tolist())
    if isinstance(obj, np.generic):
        return finite_json(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj

"""Array-or-scalar dispatch, so one formula serves one env (Python floats) and a batch (NumPy).

NumPy ufuncs cost about 0.5 us each on a scalar; the single env's ``step`` calls these
functions with Python floats and gets ``math`` speed instead.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class _ScalarOps:
    """The few NumPy functions the physics uses, for Python floats."""

    sqrt = staticmethod(math.sqrt)
    log1p = staticmethod(math.log1p)
    maximum = staticmethod(max)

    @staticmethod
    def where(condition: bool, a: float, b: float) -> float:
        return a if condition else b


SCALAR = _ScalarOps()


def ops(x: Any) -> Any:
    """``np`` for arrays, the scalar stand-in for Python numbers (NumPy scalars included)."""
    kind = type(x)
    if kind is float or kind is int:  # the single env's hot path: no isinstance walk
        return SCALAR
    return SCALAR if isinstance(x, (float, int)) else np

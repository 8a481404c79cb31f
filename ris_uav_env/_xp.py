"""Array-or-scalar dispatch, so one formula serves one env (Python floats), a batch (NumPy)
and the functional env (JAX arrays, under ``jax.jit`` and ``jax.vmap``).

NumPy ufuncs cost about 0.5 us each on a scalar; the single env's ``step`` calls these
functions with Python floats and gets ``math`` speed instead. JAX is never imported here
unless an input already is a JAX array (or a tracer of one), so the core needs numpy only.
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


def is_jax(x: Any) -> bool:
    """Whether ``x`` is a JAX array or tracer (``jaxlib._jax.ArrayImpl``, ``jax._src...Tracer``),
    told from its type's module so that JAX need not be imported."""
    return type(x).__module__.startswith(("jax", "jaxlib"))


def namespace(*xs: Any) -> Any:
    """``jax.numpy`` if any of ``xs`` is a JAX array or tracer, else ``np``."""
    for x in xs:
        if is_jax(x):
            import jax.numpy as jnp

            return jnp
    return np


def ops(x: Any) -> Any:
    """``np`` for NumPy arrays, ``jax.numpy`` for JAX arrays, the scalar stand-in for Python
    numbers (NumPy scalars included)."""
    kind = type(x)
    if kind is float or kind is int:  # the single env's hot path: no isinstance walk
        return SCALAR
    if isinstance(x, (float, int)):
        return SCALAR
    return namespace(x)


def may_hold(xp: Any, mask: Any) -> bool:
    """Whether ``mask`` may be true somewhere, for code that skips work where it is nowhere:
    its value for a Python bool or a NumPy mask; always True under JAX, whose traced values
    are not known (both sides are computed and ``where`` picks)."""
    if xp is SCALAR:
        return bool(mask)
    if xp is np:
        return bool(mask.any())
    return True


def sqrt(x: Any) -> Any:
    """``np.sqrt``, or ``jax.numpy.sqrt`` for a JAX array (``energy.RotaryWing.array_power``)."""
    return np.sqrt(x) if type(x) is np.ndarray else namespace(x).sqrt(x)


def hypot(x: Any, y: Any) -> Any:
    """sqrt(x^2 + y^2): ``math.hypot`` for one NumPy pair (a loop's slot, as the NumPy paths of
    ``mobility`` always computed it: it rounds differently from ``np.hypot``), the namespace's
    ``hypot`` for arrays and JAX."""
    if np.ndim(x) == 0 and np.ndim(y) == 0 and not (is_jax(x) or is_jax(y)):
        return math.hypot(x, y)
    return namespace(x, y).hypot(x, y)


def unit_order(x: Any) -> Any:
    """The order of values in [0, 1] along the last axis (``argsort``), for JAX: one sort of
    integer keys, the value quantised to the float's resolution in the high bits and the index
    in the low bits (ties within that resolution go by index). XLA's CPU sort of one integer
    array runs several times faster than its ``argsort``, a sort of two arrays."""
    import jax.numpy as jnp

    n = x.shape[-1]
    index_bits = max(1, (n - 1).bit_length())
    key = jnp.int64 if x.dtype == jnp.float64 else jnp.int32
    levels = 2 ** (8 * jnp.dtype(key).itemsize - 1 - index_bits)
    quantised = jnp.minimum(jnp.floor(x * levels), levels - 1).astype(key)
    keys = jnp.sort(quantised * (1 << index_bits) + jnp.arange(n, dtype=key), axis=-1)
    return keys & ((1 << index_bits) - 1)

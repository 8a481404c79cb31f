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


def power(x: Any, p: float) -> Any:
    """``x ** p`` for x > 0, as ``exp(p log x)`` for JAX: XLA's CPU power with a non-integer
    exponent does not vectorise: it costs several times the two vectorised calls. Python floats
    and NumPy arrays keep ``**``, whose result they round exactly as before."""
    kind = type(x)
    if kind is float or kind is np.ndarray:
        return x**p
    if is_jax(x):
        import jax.numpy as jnp

        return jnp.exp(p * jnp.log(x))
    return x**p


def over(a: Any, d: Any) -> Any:
    """``a / d`` for a distance ``d = v ** 0.5`` (``channel.distances``), as ``a rsqrt(d d)`` for
    JAX: XLA folds ``a / v ** 0.5`` into ``a * v ** -0.5``, its slow power (``power``), and
    ``d d`` into v."""
    if type(d) is float or type(d) is np.ndarray or not is_jax(d):
        return a / d
    import jax

    return a * jax.lax.rsqrt(d * d)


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
    in the low bits (ties within that resolution go by index), by ``bitonic_sort``. XLA's CPU
    ``argsort`` (a sort of two arrays) is several times slower than its sort of one integer
    array, and at 90 elements a row that sort is slower than the network."""
    import jax.numpy as jnp

    n = x.shape[-1]
    index_bits = max(1, (n - 1).bit_length())
    key = jnp.int64 if x.dtype == jnp.float64 else jnp.int32
    levels = 2 ** (8 * jnp.dtype(key).itemsize - 1 - index_bits)
    quantised = jnp.minimum(jnp.floor(x * levels), levels - 1).astype(key)
    keys = bitonic_sort(quantised * (1 << index_bits) + jnp.arange(n, dtype=key))
    return keys & ((1 << index_bits) - 1)


def bitonic_sort(keys: Any) -> Any:
    """JAX integer ``keys`` sorted along the last axis by Batcher's bitonic network (Knuth,
    TAOCP vol. 3, 5.3.4): the row padded with the dtype's largest value to n = 2^p entries,
    then p (p + 1) / 2 stages, each a min and a max of entry pairs (i, i + j) laid out by a
    reshape, so every stage is one elementwise loop over the batch that XLA vectorises."""
    import jax.numpy as jnp

    lead, m = keys.shape[:-1], keys.shape[-1]
    n = 1 << max(0, (m - 1).bit_length())
    x = jnp.concatenate([keys, jnp.full((*lead, n - m), jnp.iinfo(keys.dtype).max, keys.dtype)], axis=-1)
    k = 2
    while k <= n:
        j = k // 2
        while j >= 1:
            pairs = x.reshape(*lead, n // (2 * j), 2, j)
            low, high = jnp.minimum(pairs[..., 0, :], pairs[..., 1, :]), jnp.maximum(pairs[..., 0, :], pairs[..., 1, :])
            # Block b of 2j entries sorts descending where its first index b 2j has bit k set.
            descending = jnp.asarray((np.arange(n // (2 * j)) * 2 * j) & k != 0)[:, None]
            first, second = jnp.where(descending, high, low), jnp.where(descending, low, high)
            x = jnp.stack([first, second], axis=-2).reshape(*lead, n)
            j //= 2
        k *= 2
    return x[..., :m]

"""The array-or-scalar helpers of ``ris_uav_env._xp`` that give JAX a faster form of a NumPy
formula: the same values to a stated tolerance, and Python floats and NumPy arrays untouched."""

from __future__ import annotations

import numpy as np
import pytest

from ris_uav_env._xp import bitonic_sort, over, power, unit_order

jax = pytest.importorskip("jax")
jnp = jax.numpy


def test_power_and_over_keep_floats_and_numpy_as_they_were() -> None:
    rng = np.random.default_rng(0)
    d = rng.uniform(50.0, 1500.0, 1000)
    assert np.array_equal(power(d, -1.75), d**-1.75)
    assert np.array_equal(over(0.3, d), 0.3 / d)
    assert type(power(123.0, -1.1)) is float
    assert power(123.0, -1.1) == 123.0**-1.1
    assert over(2.0, 8.0) == 0.25


@pytest.mark.parametrize(("dtype", "rtol"), [("float32", 2e-6), ("float64", 1e-14)])
def test_power_and_over_under_jax_agree_with_numpy(dtype: str, rtol: float) -> None:
    """exp(p log x) rounds differently from ``**`` (its error grows with |p log x|, about 12 here),
    within a few float32 units at the distances of the model."""
    d = np.random.default_rng(1).uniform(50.0, 1500.0, 1000)
    with jax.enable_x64(dtype == "float64"):
        x = jnp.asarray(d, dtype=dtype)
        np.testing.assert_allclose(np.asarray(jax.jit(lambda v: power(v, -1.75))(x)), d**-1.75, rtol=rtol)
        np.testing.assert_allclose(np.asarray(jax.jit(lambda v: over(0.3, v))(x)), 0.3 / d, rtol=rtol)


@pytest.mark.parametrize("m", [1, 2, 3, 7, 64, 90, 129])
def test_bitonic_sort_sorts_rows(m: int) -> None:
    keys = np.random.default_rng(m).integers(-(2**31), 2**31 - 1, (5, m), dtype=np.int64).astype(np.int32)
    keys[0, : m // 2] = 7  # repeated keys
    assert np.array_equal(np.asarray(jax.jit(bitonic_sort)(jnp.asarray(keys))), np.sort(keys, axis=-1))


def test_unit_order_is_argsort() -> None:
    x = np.random.default_rng(2).uniform(0.0, 1.0, (4, 90))
    x[1, 10:20] = x[1, 10]  # a tie goes by index, as a stable argsort orders it
    with jax.enable_x64(True):
        order = np.asarray(jax.jit(unit_order)(jnp.asarray(x)))
    assert np.array_equal(order, np.argsort(x, axis=-1, kind="stable"))

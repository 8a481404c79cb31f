"""Shared test helpers."""

from __future__ import annotations

import numpy as np
import pytest

from ris_uav_env import Scenario

# Relative tolerances for floats (DEVELOPERS.md). The last bits of a float depend on the CPU's kernels (OpenBLAS's
# core type, NumPy's SIMD dispatch), so only the same code run twice in one process is compared bit for bit.
SAME_PATH_RTOL = 1e-12  # one code path, e.g. a return against the sum of its rewards
CROSS_PATH_RTOL = 1e-9  # two code paths (a vector env against single envs, JAX against NumPy), or a committed record
# float64 values that agree to CROSS_PATH_RTOL can round to neighbouring float32 values (an observation).
FLOAT32_RTOL = float(np.finfo(np.float32).eps)

T_SMALL = 60  # s: the flight of the tests' short training and evaluation runs

# Feasibility is checked to this absolute tolerance in metres (float64 rounding of ~1e3 m values).
TOL_M = 1e-9


def assert_feasible(scenario: Scenario, q: np.ndarray) -> None:
    """Constraint (1): q[1] = q0, |q[n+1] - q[n]| <= D, |q[N] - qF| <= D."""
    assert q.shape == (scenario.N, 2)
    np.testing.assert_array_equal(q[0], scenario.q_0)
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    assert np.all(steps <= scenario.D + TOL_M), steps.max()
    assert np.linalg.norm(q[-1] - np.asarray(scenario.q_F)) <= scenario.D + TOL_M


def assert_close(actual, desired, rtol: float = CROSS_PATH_RTOL, err_msg: str = "") -> None:
    """``actual`` equals ``desired`` to the relative tolerance ``rtol`` (elementwise, no absolute slack);
    float32 arrays to one float32 ulp at least. Integers and booleans compare exactly."""
    actual, desired = np.asarray(actual), np.asarray(desired)
    if np.float32 in (actual.dtype, desired.dtype):
        rtol = max(rtol, FLOAT32_RTOL)
    np.testing.assert_allclose(actual, desired, rtol=rtol, atol=0, err_msg=err_msg)


def assert_records_close(actual, desired, rtol: float = CROSS_PATH_RTOL, where: str = "record") -> None:
    """Two records (dicts, lists, numbers, strings) equal, their floats to the relative tolerance ``rtol``."""
    if isinstance(desired, dict):
        assert isinstance(actual, dict) and actual.keys() == desired.keys(), where
        for key in desired:
            assert_records_close(actual[key], desired[key], rtol, f"{where}[{key!r}]")
    elif isinstance(desired, list | tuple):
        assert isinstance(actual, list | tuple) and len(actual) == len(desired), where
        for i, (a, d) in enumerate(zip(actual, desired, strict=True)):
            assert_records_close(a, d, rtol, f"{where}[{i}]")
    elif isinstance(desired, float):
        assert actual == pytest.approx(desired, rel=rtol, abs=0), f"{where}: {actual} != {desired}"
    else:
        assert actual == desired, f"{where}: {actual!r} != {desired!r}"

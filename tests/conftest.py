"""Shared test helpers."""

from __future__ import annotations

import numpy as np

from ris_uav_env import Scenario

# Feasibility is checked to this absolute tolerance in metres (float64 rounding of ~1e3 m values).
TOL_M = 1e-9


def assert_feasible(scenario: Scenario, q: np.ndarray) -> None:
    """Constraint (1): q[1] = q0, |q[n+1] - q[n]| <= D, |q[N] - qF| <= D."""
    assert q.shape == (scenario.N, 2)
    np.testing.assert_array_equal(q[0], scenario.q_0)
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    assert np.all(steps <= scenario.D + TOL_M), steps.max()
    assert np.linalg.norm(q[-1] - np.asarray(scenario.q_F)) <= scenario.D + TOL_M

"""Constraint (1) of the paper: checks that every baseline's trajectory is flyable."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ris_uav_env.channel import check_trajectory
from ris_uav_env.scenario import Scenario

TOLERANCE_M = 1e-9
"""Slack allowed on constraint (1) for floating-point rounding, m (1 nm)."""


def violation(scenario: Scenario, trajectory: ArrayLike) -> float:
    """Largest violation of constraint (1) by ``trajectory`` (N, 2), m; <= 0 when feasible.

    The residuals are ``|q[n+1] - q[n]| - D`` (eq. 1a), ``|q[N] - qF| - D`` and
    ``|q[1] - q0|`` (eq. 1b).
    """
    q = check_trajectory(scenario, trajectory)
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1) - scenario.D
    final = np.linalg.norm(q[-1] - np.asarray(scenario.q_F)) - scenario.D
    start = np.linalg.norm(q[0] - np.asarray(scenario.q_0))
    return float(max(steps.max(initial=-np.inf), final, start))


def is_feasible(scenario: Scenario, trajectory: ArrayLike, tol: float = TOLERANCE_M) -> bool:
    """True when ``trajectory`` meets constraint (1) within ``tol`` m."""
    return violation(scenario, trajectory) <= tol


def check_feasible(scenario: Scenario, trajectory: ArrayLike, what: str = "trajectory") -> NDArray[np.float64]:
    """Return ``trajectory`` as an (N, 2) array; raise ``ValueError`` if it breaks constraint (1)."""
    q = check_trajectory(scenario, trajectory)
    excess = violation(scenario, q)
    if excess > TOLERANCE_M:
        raise ValueError(f"{what} violates constraint (1) by {excess:.3g} m")
    return q

"""The heuristic trajectory HT: shape (straight legs at v_max, hover at the user) and feasibility."""

import numpy as np
import pytest
from conftest import assert_feasible
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines import heuristic
from baselines.feasibility import check_feasible, violation
from ris_uav_env import Scenario


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("T", [60, 100, 300, 740])
def test_shape_straight_legs_hover_and_exact_final_constraint(T: float) -> None:
    sc = Scenario(T=T)
    q = heuristic.trajectory(sc)
    assert_feasible(sc, q)
    w_G, q0, qF = (np.asarray(p) for p in (sc.w_G, sc.q_0, sc.q_F))
    steps = np.diff(q, axis=0)
    lengths = np.linalg.norm(steps, axis=1)
    hover = np.flatnonzero(np.linalg.norm(q - w_G, axis=1) < 1e-9)
    assert hover.size >= 1
    # The hover is one contiguous block: N minus the slots of both legs.
    np.testing.assert_array_equal(hover, np.arange(hover[0], hover[-1] + 1))
    L1 = np.linalg.norm(w_G - q0)
    L2 = np.linalg.norm(qF - w_G)
    assert hover[0] == int(np.ceil(L1 / sc.D))
    out = slice(0, hover[0] - 1)
    back = slice(hover[-1] + 1, sc.N - 1)
    # Outbound: full-speed steps along q0 -> w_G (the last one may be shorter: it lands on w_G).
    np.testing.assert_allclose(lengths[out], sc.D, rtol=1e-12)
    np.testing.assert_allclose(steps[out] / lengths[out, None], np.tile(_unit(w_G - q0), (hover[0] - 1, 1)), atol=1e-12)
    # Return: full-speed steps along w_G -> qF after the first (partial) step off the hover point.
    np.testing.assert_allclose(lengths[back], sc.D, rtol=1e-12)
    direction = np.tile(_unit(qF - w_G), (lengths[back].size, 1))
    np.testing.assert_allclose(steps[back] / lengths[back, None], direction, atol=1e-12)
    # The UAV leaves as late as it can: the final constraint (1b) holds with equality.
    assert np.linalg.norm(q[-1] - qF) == pytest.approx(sc.D, rel=1e-12)
    # The hover covers all the time the two legs leave free.
    assert hover.size == sc.N - int(np.ceil(L1 / sc.D)) - int(np.floor(L2 / sc.D))


def test_too_short_for_the_user_flies_the_compromise() -> None:
    sc = Scenario(T=40)  # N D = 1000 m < |w_G - q0| + |qF - w_G| = 1005 m
    p = heuristic.turning_point(sc, sc.w_G)
    budget = sc.N * sc.D
    length = np.linalg.norm(p - np.asarray(sc.q_0)) + np.linalg.norm(p - np.asarray(sc.q_F))
    assert length <= budget * (1 + 1e-12)
    q = heuristic.trajectory(sc)
    assert_feasible(sc, q)
    sc41 = Scenario(T=41)  # 1025 m: the user is reachable, the compromise is strictly between.
    assert np.array_equal(heuristic.turning_point(sc41, sc41.w_G), np.asarray(sc41.w_G))
    far = Scenario(T=60, w_G=(0.0, 700.0))
    p = heuristic.turning_point(far, far.w_G)
    assert p[0] == pytest.approx(0.0, abs=1e-9) and 20.0 < p[1] < 700.0
    length = np.linalg.norm(p - np.asarray(far.q_0)) + np.linalg.norm(p - np.asarray(far.q_F))
    assert length == pytest.approx(far.N * far.D, rel=1e-9)
    q = heuristic.trajectory(far)
    assert_feasible(far, q)
    np.testing.assert_allclose(np.linalg.norm(np.diff(q, axis=0), axis=1), far.D, rtol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    T=st.integers(40, 400),
    gx=st.floats(-800, 800),
    gy=st.floats(-800, 800),
    tx=st.floats(-2000, 2000),
    ty=st.floats(-2000, 2000),
)
def test_hover_trajectory_feasible_for_any_target(T: int, gx: float, gy: float, tx: float, ty: float) -> None:
    sc = Scenario(T=T, w_G=(gx, gy))
    assert violation(sc, heuristic.trajectory(sc)) <= 1e-9
    assert violation(sc, heuristic.hover_trajectory(sc, (tx, ty))) <= 1e-9


def test_bad_target_and_infeasible_trajectory_raise() -> None:
    sc = Scenario(T=60)
    with pytest.raises(ValueError, match="target"):
        heuristic.hover_trajectory(sc, (np.nan, 0.0))
    q = heuristic.trajectory(sc)
    q[5] += 30.0
    with pytest.raises(ValueError, match="constraint"):
        check_feasible(sc, q)

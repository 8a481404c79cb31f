import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ris_uav_env.motion import move

D = 25.0
coords = st.floats(-2000, 2000)


def _feasible_start(x, y, x_F, y_F, moves):
    """Pull (x, y) inside disk(qF, (moves + 1) D), where a state of the env always is."""
    reach = (moves + 1) * D
    d = np.hypot(x - x_F, y - y_F)
    if d > reach:
        x, y = x_F + (x - x_F) * reach / d, y_F + (y - y_F) * reach / d
    return x, y


@settings(max_examples=300, deadline=None)
# q[n] = qF with one move left: a commanded point on the disk's boundary, rounded outside.
@example(x=87.0, y=0.0, x_F=87.0, y_F=0.0, angle=3.625, norm=1.0, moves=1)
@given(
    x=coords,
    y=coords,
    x_F=coords,
    y_F=coords,
    angle=st.floats(0, 2 * np.pi),
    norm=st.floats(0, 1.5),
    moves=st.integers(1, 30),
)
def test_move_is_feasible_and_the_nearest_feasible_point(x, y, x_F, y_F, angle, norm, moves):
    x, y = _feasible_start(x, y, x_F, y_F, moves)
    a_x, a_y = norm * np.cos(angle), norm * np.sin(angle)
    reach = moves * D
    nx, ny, projected = move(x, y, a_x, a_y, D, x_F, y_F, reach)
    assert np.hypot(nx - x, ny - y) <= D * (1 + 1e-12)
    assert np.hypot(nx - x_F, ny - y_F) <= reach * (1 + 1e-12)
    step = D / max(np.hypot(a_x, a_y), 1.0)
    p_x, p_y = x + step * a_x, y + step * a_y
    if not projected:
        np.testing.assert_allclose((nx, ny), (p_x, p_y), rtol=0, atol=1e-9)
        return
    # Brute force: no point of the feasible lens is closer to the commanded point.
    r = D * np.sqrt(np.linspace(0, 1, 60))[:, None]
    phi = np.linspace(0, 2 * np.pi, 240)[None, :]
    cx, cy = x + r * np.cos(phi), y + r * np.sin(phi)
    ok = np.hypot(cx - x_F, cy - y_F) <= reach
    best = np.hypot(cx - p_x, cy - p_y)[ok].min() if ok.any() else np.inf
    # When q[n] lies on the boundary of its disk the two disks touch and the lens is one
    # point, fixed by a square root of rounding errors: micrometres, not nanometres.
    tangent = abs(np.hypot(x - x_F, y - y_F) - (reach + D)) < 1e-6
    assert np.hypot(nx - p_x, ny - p_y) <= best + (1e-5 if tangent else 1e-9)


@settings(max_examples=100, deadline=None)
@given(x=coords, y=coords, angle=st.floats(0, 2 * np.pi), norm=st.floats(0, 1.5), moves=st.integers(1, 30))
def test_scalar_and_batched_moves_agree(x, y, angle, norm, moves):
    x_F, y_F = 500.0, 20.0
    x, y = _feasible_start(x, y, x_F, y_F, moves)
    a_x, a_y = norm * np.cos(angle), norm * np.sin(angle)
    scalar = move(float(x), float(y), float(a_x), float(a_y), D, x_F, y_F, moves * D)
    batch = move(
        np.array([x, x]),
        np.array([y, y]),
        np.array([a_x, 0.0]),
        np.array([a_y, 0.0]),
        D,
        x_F,
        y_F,
        np.array([moves * D, moves * D]),
    )
    assert batch[0][0] == scalar[0] and batch[1][0] == scalar[1] and bool(batch[2][0]) == scalar[2]


def test_corner_action_is_scaled_to_the_unit_disk():
    nx, ny, projected = move(0.0, 0.0, 1.0, 1.0, D, 1e4, 0.0, 1e5)
    assert not projected
    assert np.hypot(nx, ny) == np.float64(D) or abs(np.hypot(nx, ny) - D) < 1e-12
    assert abs(nx - ny) < 1e-12

"""Top-view frames of a flight, drawn with Matplotlib's Agg canvas (no display needed)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ris_uav_env.scenario import Scenario

FRAME_SIZE_PX = (480, 480)


def top_view(scenario: Scenario, path: NDArray[np.float64], rate_bps_hz: float | None, slot: int) -> NDArray[np.uint8]:
    """An RGB frame (H, W, 3) uint8: user, RIS, q0/qF, the flown ``path`` (K, 2) in m and the rate."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise ImportError('render_mode="rgb_array" needs matplotlib: pip install "ris-uav-env[render]"') from exc

    width, height = FRAME_SIZE_PX
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    points = np.array([scenario.q_0, scenario.q_F, scenario.w_G, scenario.w_R, *path])
    lo = points.min(axis=0) - 60.0
    hi = points.max(axis=0) + 60.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="datalim")
    ax.plot(path[:, 0], path[:, 1], "-", color="tab:blue", lw=1.5, label="UAV path")
    ax.plot(*path[-1], "o", color="tab:blue", ms=7)
    ax.plot(*scenario.q_0, "k^", ms=8, label="q0")
    ax.plot(*scenario.q_F, "kv", ms=8, label="qF")
    ax.plot(*scenario.w_G, "r*", ms=12, label="user")
    ax.plot(*scenario.w_R, "gs", ms=9, label="RIS")
    status = f"slot {slot}/{scenario.N}"
    if rate_bps_hz is not None:
        status += f"   rate {rate_bps_hz:.3f} bps/Hz"
    ax.set_title(status, fontsize=10)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()

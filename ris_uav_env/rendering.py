"""Top-view frames of a flight, drawn with Matplotlib's Agg canvas (no display needed)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ris_uav_env.scenario import Scenario

FRAME_WIDTH_PX = 640
_MARGIN_M = 60.0
_LEFT_PX, _RIGHT_PX, _TOP_PX, _BOTTOM_PX = 76, 16, 28, 84
"""Pixels of the frame around the map: y label; title; x label and legend."""
SERVED_COLOUR = "#ffb000"
"""The ring around the served user (``RisUavMultiUser-v0``), a colour nothing else is drawn in."""


def frame(
    scenario: Scenario, users: NDArray[np.float64] | None = None
) -> tuple[tuple[float, float], tuple[float, float], tuple[int, int]]:
    """The fixed view of a flight: x and y limits in m around q0, qF, the user and the RIS
    (a margin of 60 m or a quarter of the scene, room for a UAV that strays), and the
    frame size (width, height) in px that shows them at equal scale. It depends on the
    scenario only, so every frame of a flight has the same view and size (no jitter).
    ``users`` (U, 2) m replace the user w_G (``RisUavMultiUser-v0``)."""
    ground = [scenario.w_G] if users is None else list(users)
    points = np.array([scenario.q_0, scenario.q_F, *ground, scenario.w_R])
    lo, hi = points.min(axis=0), points.max(axis=0)
    margin = max(_MARGIN_M, 0.25 * float(np.max(hi - lo)))
    lo, hi = lo - margin, hi + margin
    width_m, height_m = hi - lo
    map_px = FRAME_WIDTH_PX - _LEFT_PX - _RIGHT_PX
    height_px = int(np.clip(map_px * height_m / width_m, 160, FRAME_WIDTH_PX)) + _TOP_PX + _BOTTOM_PX
    # Whole macroblocks (16 px) keep video encoders from resizing the frames.
    height_px = 16 * int(np.ceil(height_px / 16))
    return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1])), (FRAME_WIDTH_PX, height_px)


def top_view(
    scenario: Scenario,
    path: NDArray[np.float64],
    rate_bps_hz: float | None,
    slot: int,
    users: NDArray[np.float64] | None = None,
    served: tuple[int, NDArray[np.float64]] | None = None,
) -> NDArray[np.uint8]:
    """An RGB frame (H, W, 3) uint8 of ``frame(scenario, users)``: the user (or ``users``),
    RIS, q0/qF, the flown ``path`` (K, 2) in m (clipped to the view) and the rate.
    ``served`` = (k, q): the last slot served ``users[k]`` from the position q (m), drawn as
    a ring around that user and the link q -> user."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise ImportError('render_mode="rgb_array" needs matplotlib: pip install "ris-uav-env[render]"') from exc

    (x_lo, x_hi), (y_lo, y_hi), (width, height) = frame(scenario, users)
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    # Fixed limits, equal scale: the axes box adapts, never the limits.
    ax.set_aspect("equal", adjustable="box")
    ax.plot(path[:, 0], path[:, 1], "-", color="tab:blue", lw=1.5, label="UAV path")
    # On top: hovering above the RIS or a user, the UAV would hide under their markers.
    ax.plot(*path[-1], "o", color="tab:blue", mec="k", ms=7, zorder=5, label="UAV")
    ax.plot(*scenario.q_0, "k^", ms=8, label="q0")
    ax.plot(*scenario.q_F, "kv", ms=8, label="qF")
    ground = np.atleast_2d(scenario.w_G if users is None else users)
    ax.plot(ground[:, 0], ground[:, 1], "r*", ms=12, ls="none", label="user" if users is None else "users")
    if users is not None:  # numbered as the title names the served one
        for k, w in enumerate(ground):
            ax.annotate(str(k + 1), w, xytext=(7, 5), textcoords="offset points", fontsize=8, color="darkred")
    ax.plot(*scenario.w_R, "gs", ms=9, label="RIS")
    status = f"slot {slot}/{scenario.N}"
    if served is not None and users is not None:
        k, q = served
        # Translucent, so the ring alone has the served colour's exact pixels.
        ax.plot(*zip(q, users[k], strict=True), "--", color=SERVED_COLOUR, alpha=0.7, lw=1.5, label="link to user")
        ax.plot(*users[k], "o", ms=18, mfc="none", mec=SERVED_COLOUR, mew=3, label="served user")
        status += f"   served user {k + 1}"
    if rate_bps_hz is not None:
        status += f"   rate {rate_bps_hz:.3f} bps/Hz"
    ax.set_title(status, fontsize=10)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.subplots_adjust(
        left=_LEFT_PX / width, right=1 - _RIGHT_PX / width, top=1 - _TOP_PX / height, bottom=_BOTTOM_PX / height
    )
    fig.legend(loc="lower center", ncol=4, fontsize=8, frameon=False)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()

"""A plain-loop reference for the projection of ``motion.bounded_move`` (the tests' oracle)."""

from __future__ import annotations

import math

from ris_uav_env.motion import _DISK_SLACK, _TINY


def project_onto_disks(p: tuple[float, float], disks: list[tuple[float, float, float]]) -> tuple[float, float] | None:
    """The Euclidean projection of the point ``p`` onto the intersection of the disks
    ``(c_x, c_y, r)``, or None where the intersection is empty (within ``_DISK_SLACK``).

    The intersection is convex, so its projection is ``p`` itself, or the projection onto one
    disk where that lies in the others, or a point where two boundary circles cross: the
    nearest of the candidates that lie in every disk.
    """

    def inside(z: tuple[float, float]) -> bool:
        return all(math.hypot(z[0] - c_x, z[1] - c_y) <= r + _DISK_SLACK for c_x, c_y, r in disks)

    if inside(p):
        return p
    candidates = []
    for c_x, c_y, r in disks:
        d = math.hypot(p[0] - c_x, p[1] - c_y)
        if d > r:
            candidates.append((c_x + r * (p[0] - c_x) / d, c_y + r * (p[1] - c_y) / d))
    for i, (c1_x, c1_y, r1) in enumerate(disks):
        for c2_x, c2_y, r2 in disks[i + 1 :]:
            g_x, g_y = c2_x - c1_x, c2_y - c1_y
            d = math.hypot(g_x, g_y)
            if d < _TINY or d > r1 + r2 or d < abs(r1 - r2):
                continue
            along = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
            half = math.sqrt(max(r1 * r1 - along * along, 0.0))
            b_x, b_y = c1_x + along * g_x / d, c1_y + along * g_y / d
            candidates.append((b_x - half * g_y / d, b_y + half * g_x / d))
            candidates.append((b_x + half * g_y / d, b_y - half * g_x / d))
    feasible = [z for z in candidates if inside(z)]
    if not feasible:
        return None
    return min(feasible, key=lambda z: (z[0] - p[0]) ** 2 + (z[1] - p[1]) ** 2)

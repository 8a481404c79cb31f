"""``python -m baselines.energy_figures``: one draw's energy-efficient flights, with and without
the acceleration bound: top views coloured by speed, and speed against slot.

Solves ``dinkelbach_sca`` with ``a_max = 5 m/s^2`` and with no bound on the paper's scenario
at ``--T`` (s) and the channel of ``draw_flight(--seed)``, and flies the fly-loiter-fly
heuristic. Writes ``flight_T<T>_seed<seed>.png`` and ``.json`` (the numbers shown, with the
command, date and machine) under ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ris_uav_env.records import (
    check_writable,
    fresh_run_dir,
    provenance,
    save_figure,
    standalone,
    write_json,
)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--T", type=float, default=120.0, help="flight time, s (default 120)")
    parser.add_argument("--seed", type=int, default=0, help="channel draw (default 0)")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh runs/energy-figures-<timestamp>/)"
    )


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from baselines import energy
    from ris_uav_env.energy import slot_speeds
    from ris_uav_env.phases import draw_flight
    from ris_uav_env.scenario import Scenario

    out = check_writable(args.out if args.out is not None else fresh_run_dir("energy-figures"))
    sc = Scenario(T=args.T)
    channel, _ = draw_flight(sc, args.seed)
    flights = {
        f"Dinkelbach-SCA, a_max = {energy.DEFAULT_A_MAX:g} m/s^2": energy.dinkelbach_sca(sc, channel),
        "Dinkelbach-SCA, no bound": energy.dinkelbach_sca(sc, channel, a_max=None),
        f"fly-loiter-fly, a_max = {energy.DEFAULT_A_MAX:g} m/s^2": energy.fly_loiter_fly(sc, channel),
    }
    V_power = energy.minimum_power_speed(energy.TABLE_I, sc.v_max)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    speeds: dict[str, Any] = {}
    bounded, free = list(flights.values())[:2]
    centre = bounded.trajectory[sc.N // 2]
    for ax, zoom in zip(axes[:2], (False, True), strict=True):
        for result, marker, lw in ((bounded, "o", 0.6), (free, "x", 0.8)):
            q = result.trajectory
            V = slot_speeds(q, sc.q_F, sc.delta_t)
            path = np.vstack([q, np.asarray(sc.q_F)[None, :]])
            ax.plot(path[:, 0], path[:, 1], color="0.6" if marker == "o" else "tab:orange", lw=lw, zorder=2)
            points = ax.scatter(
                q[:, 0], q[:, 1], c=V, cmap="viridis", vmin=0, vmax=sc.v_max, s=12, marker=marker, zorder=3
            )
        ax.plot(*sc.w_G, "r^", ms=9, label="user w_G")
        ax.plot(*sc.w_R, "ks", ms=8, label="RIS w_R")
        if zoom:
            ax.set_xlim(centre[0] - 45, centre[0] + 45)
            ax.set_ylim(centre[1] - 30, centre[1] + 80)
            ax.set_title("zoom: o = a_max bounded, x (orange path) = no bound", fontsize=9)
        else:
            ax.set_title(
                f"top view (axes not to scale), T = {sc.T:g} s, seed {args.seed}\n"
                f"o = a_max = {energy.DEFAULT_A_MAX:g} m/s^2, x = no bound",
                fontsize=9,
            )
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal" if zoom else "auto", adjustable="box")
        ax.legend(fontsize=7, loc="upper right")
        fig.colorbar(points, ax=ax, label="speed V[n] (m/s)")
    for label, result in flights.items():
        V = slot_speeds(result.trajectory, sc.q_F, sc.delta_t)
        speeds[label] = V
        axes[2].plot(np.arange(1, sc.N + 1), V, lw=1, label=f"{label} (EE {result.energy_efficiency:.3e})")
    axes[2].axhline(V_power, color="k", ls=":", lw=1, label=f"least power P(V), {V_power:.2f} m/s")
    axes[2].set_xlabel("slot n")
    axes[2].set_ylabel("speed V[n] (m/s)")
    axes[2].set_title(f"speed against slot, T = {sc.T:g} s, seed {args.seed}", fontsize=9)
    axes[2].legend(fontsize=6.5, loc="center")
    fig.tight_layout()
    stem = f"flight_T{sc.T:g}_seed{args.seed}"
    save_figure(fig, out / f"{stem}.png", dpi=120)
    plt.close(fig)
    record = {
        "meta": provenance(args.command_line),
        "T": sc.T,
        "seed": args.seed,
        "minimum_power_speed": V_power,
        "flights": {
            label: {
                "energy_efficiency": r.energy_efficiency,
                "average_rate": r.average_rate,
                "energy_total": r.energy_total,
                "a_max": r.a_max,
                "status": r.status,
                "speeds": speeds[label],
            }
            for label, r in flights.items()
        },
    }
    write_json(out / f"{stem}.json", record)
    print(f"wrote {out / stem}.png")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines.energy_figures``."""
    return standalone("python -m baselines.energy_figures", configure, run, argv, __doc__)


if __name__ == "__main__":
    sys.exit(main())

"""``python -m baselines.energy.timing``: Dinkelbach-SCA (``baselines.energy``) against N, and
the effect of the acceleration bound.

Each timing is one ``dinkelbach_sca`` call (both default starts, heuristics and problem
construction included) on the paper's scenario with ``T = N delta_t`` and the channel of
``draw_flight(seed)`` (optimal phases), ``a_max = 5 m/s^2``; medians over the draws. The
second table solves ``T = 120 s`` with and without the bound on the same draws. Writes
``timing.md`` and ``timing.json`` under ``--out``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from ris_uav_env.phases import draw_flight
from ris_uav_env.records import (
    check_writable,
    fresh_run_dir,
    markdown_table,
    provenance,
    provenance_markdown,
    standalone,
    write_json,
    write_text,
)
from ris_uav_env.scenario import Scenario

TIMING_N: tuple[int, ...] = (120, 240, 740)
BOUND_T = 120.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=3, help="channel draws (seeds 0..K-1) per N (default 3)")
    parser.add_argument("--N", type=int, nargs="+", default=list(TIMING_N), help=f"slot counts (default {TIMING_N})")
    parser.add_argument("--bound-draws", type=int, default=5, help="draws of the T = 120 s bound table (default 5)")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh runs/energy-timing-<timestamp>/)"
    )


def _solve(T: float, seed: int, a_max: float | None) -> dict[str, Any]:
    from baselines import energy

    sc = Scenario(T=T)
    channel, _ = draw_flight(sc, seed)
    began = time.perf_counter()
    result = energy.dinkelbach_sca(sc, channel, a_max=a_max)
    wall = time.perf_counter() - began
    heuristics = {name: h(sc, channel, a_max=a_max).energy_efficiency for name, h in energy.HEURISTICS.items()}
    subproblems = sum(run.iterations for run in result.runs)
    return {
        "N": sc.N,
        "seed": seed,
        "a_max": a_max,
        "wall_time_s": wall,
        "subproblems": subproblems,
        "time_per_subproblem_s": wall / max(subproblems, 1),
        "best_start": result.name,
        "energy_efficiency": result.energy_efficiency,
        "average_rate": result.average_rate,
        "energy_total": result.energy_total,
        "status": [run.status for run in result.runs],
        "heuristics": heuristics,
        "beats_heuristics": all(result.energy_efficiency > ee for ee in heuristics.values()),
    }


def run(args: argparse.Namespace) -> int:
    if args.draws < 1 or args.bound_draws < 0 or any(N < 1 for N in args.N):
        raise ValueError("--draws >= 1, --bound-draws >= 0 and every --N >= 1 are needed")
    out = check_writable(args.out if args.out is not None else fresh_run_dir("energy-timing"))
    timing = []
    for N in args.N:
        for seed in range(args.draws):
            timing.append(_solve(float(N), seed, 5.0))
            print(f"N={N} seed={seed}: {timing[-1]['wall_time_s']:.1f} s", flush=True)
    bound = []
    for seed in range(args.bound_draws):
        bounded, free = _solve(BOUND_T, seed, 5.0), _solve(BOUND_T, seed, None)
        bound.append({"seed": seed, "bounded": bounded, "unbounded": free})
        print(f"T={BOUND_T:g} seed={seed}: done", flush=True)
    doc = {"meta": provenance(args.command_line), "timing": timing, "bound": bound}
    write_json(out / "timing.json", doc)
    write_text(out / "timing.md", _markdown(doc))
    print(f"wrote {out / 'timing.md'}")
    return 0


def _markdown(doc: dict[str, Any]) -> str:
    lines = [
        "# Dinkelbach-SCA (energy efficiency) timing",
        "",
        "Paper scenario, T = N s, channels of `draw_flight(seed)`, optimal phases, a_max = 5 m/s^2, Table I of "
        "Zeng et al. 2019. One `baselines.energy.dinkelbach_sca` call per draw (starts: straight line, "
        "fly-loiter-fly), construction and the starts' heuristics included, single process. EE in bit/Hz/J.",
        "",
        "## Time against N (medians over the draws)",
        "",
    ]
    rows = []
    for N in sorted({row["N"] for row in doc["timing"]}):
        group = [row for row in doc["timing"] if row["N"] == N]

        def med(key: str, group: list[dict[str, Any]] = group) -> float:
            return float(statistics.median(row[key] for row in group))

        rows.append(
            [
                N,
                len(group),
                f"{med('wall_time_s'):.1f}",
                f"{max(row['wall_time_s'] for row in group):.1f}",
                f"{med('subproblems'):.0f}",
                f"{med('time_per_subproblem_s'):.3f}",
                f"{med('energy_efficiency'):.4e}",
                sum(row["beats_heuristics"] for row in group),
            ]
        )
    header = ["N", "draws", "wall (s), median", "max", "subproblems", "s / subproblem", "EE, median", "beats all 3"]
    lines += markdown_table(header, rows)
    lines += ["", "## Per draw", ""]
    header = ["N", "seed", "wall (s)", "best start", "EE", "R-bar (bps/Hz)", "E (J)", "straight", "hover", "loiter"]
    rows = [
        [
            row["N"],
            row["seed"],
            f"{row['wall_time_s']:.1f}",
            row["best_start"],
            f"{row['energy_efficiency']:.4e}",
            f"{row['average_rate']:.4f}",
            f"{row['energy_total']:.0f}",
            *(f"{row['heuristics'][name]:.4e}" for name in ("straight", "hover", "loiter")),
        ]
        for row in doc["timing"]
    ]
    lines += markdown_table(header, rows)
    if doc["bound"]:
        lines += [
            "",
            f"## The acceleration bound, T = {BOUND_T:g} s",
            "",
            "EE with |v[n+1] - v[n]| <= 5 m/s^2 x delta_t and without a bound (the steady-flight model then lets the "
            "UAV reverse every slot for free).",
            "",
        ]
        header = ["seed", "EE, a_max = 5", "EE, unbounded", "unbounded / bounded", "R-bar bounded", "R-bar unbounded"]
        rows = [
            [
                row["seed"],
                f"{row['bounded']['energy_efficiency']:.4e}",
                f"{row['unbounded']['energy_efficiency']:.4e}",
                f"{row['unbounded']['energy_efficiency'] / row['bounded']['energy_efficiency']:.4f}",
                f"{row['bounded']['average_rate']:.4f}",
                f"{row['unbounded']['average_rate']:.4f}",
            ]
            for row in doc["bound"]
        ]
        lines += markdown_table(header, rows)
    lines += ["", *provenance_markdown(doc["meta"]), ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines.energy.timing``."""
    return standalone("python -m baselines.energy.timing", configure, run, argv, __doc__)


if __name__ == "__main__":
    sys.exit(main())

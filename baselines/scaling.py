"""``ris-uav sca-scaling`` (or ``python -m baselines.scaling``): SCA timing against N, and the
measurements behind its defaults (cone vs linearised form, DPP vs rebuilding).

Each timing is one ``baselines.sca.solve`` call, problem construction included, on the
paper's scenario with ``T = N delta_t`` and the channel of ``draw_flight(seed)``; the median
over the draws is reported. Writes ``sca_scaling.md`` and ``sca_scaling.json`` under ``--out``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ris_uav_env.phases import draw_flight
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    fresh_run_dir,
    provenance,
    provenance_markdown,
    standalone,
    write_json,
    write_text,
)
from ris_uav_env.scenario import Scenario

SCALING_N: tuple[int, ...] = (100, 300, 740, 1500)
FORM_N: tuple[int, ...] = (300, 740)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=5, help="channel draws (seeds 0..K-1) per N (default 5)")
    parser.add_argument("--N", type=int, nargs="+", default=list(SCALING_N), help=f"slot counts (default {SCALING_N})")
    parser.add_argument("--form-N", type=int, nargs="+", default=list(FORM_N), help="N for the form/DPP comparison")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh runs/sca-scaling-<timestamp>/)"
    )
    add_overwrite_argument(parser)


def _time(N: int, seed: int, **options: Any) -> dict[str, Any]:
    from baselines import sca

    sc = Scenario(T=float(N))
    channel, _ = draw_flight(sc, seed)
    began = time.perf_counter()
    result = sca.solve(sc, channel, **options)
    wall = time.perf_counter() - began
    iterations = sum(run.iterations for run in result.runs)
    return {
        "N": N,
        "seed": seed,
        "wall_time_s": wall,
        "iterations": iterations,
        "best_start_iterations": result.iterations,
        "time_per_iteration_s": wall / max(iterations, 1),
        "average_rate": result.average_rate,
        "status": result.status,
        "max_iter_starts": result.max_iter_stopped,
    }


def _median(rows: list[dict[str, Any]], key: str) -> float:
    return float(statistics.median(row[key] for row in rows))


def _fit(Ns: list[int], values: list[float]) -> float:
    slope, _ = np.polyfit(np.log(Ns), np.log(values), 1)
    return float(slope)


def run(args: argparse.Namespace) -> int:
    from baselines import sca

    if args.draws < 1:
        raise ValueError(f"--draws {args.draws}: must be >= 1")
    if min(args.N + args.form_N) < 1:
        raise ValueError(f"--N {args.N} and --form-N {args.form_N}: slot counts must be >= 1")
    args.out = args.out if args.out is not None else fresh_run_dir("sca-scaling")
    claim_outputs([args.out / "sca_scaling.json", args.out / "sca_scaling.md"], args.overwrite)
    seeds = range(args.draws)
    _time(100, 0)  # import and first-use costs out of the measurements
    _time(100, 0, form="linear")
    configs = [(form, dpp) for form in sca.FORMS for dpp in (False, True)]
    forms: list[dict[str, Any]] = []
    for N in args.form_N:
        for form, dpp in configs:
            sca.clear_compiled()
            cold = _time(N, seeds[0], form=form, dpp=dpp)
            rows = [_time(N, seed, form=form, dpp=dpp) for seed in seeds]
            forms.append(
                {
                    "N": N,
                    "form": form,
                    "dpp": dpp,
                    "first_call_wall_time_s": cold["wall_time_s"],
                    "later_calls_median_wall_time_s": _median(rows, "wall_time_s"),
                    "median_wall_time_s": _median(rows, "wall_time_s"),
                    "median_iterations": _median(rows, "iterations"),
                    "median_time_per_iteration_s": _median(rows, "time_per_iteration_s"),
                    "mean_rate": statistics.fmean(row["average_rate"] for row in rows),
                    "rows": rows,
                }
            )
    scaling: list[dict[str, Any]] = []
    for N in sorted(args.N):
        both = [_time(N, seed) for seed in seeds]
        single = [_time(N, seed, start_names=("hover",)) for seed in seeds]
        scaling.append(
            {
                "N": N,
                "median_wall_time_s": _median(both, "wall_time_s"),
                "max_wall_time_s": max(row["wall_time_s"] for row in both),
                "median_iterations": _median(both, "iterations"),
                "median_time_per_iteration_s": _median(both, "time_per_iteration_s"),
                "hover_start_median_wall_time_s": _median(single, "wall_time_s"),
                "hover_start_median_iterations": _median(single, "iterations"),
                "max_iter_stops": sum(bool(row["max_iter_starts"]) for row in both),
                "rows": both,
                "hover_rows": single,
            }
        )
    Ns = [row["N"] for row in scaling]
    exponents = (
        {
            "wall_time": _fit(Ns, [row["median_wall_time_s"] for row in scaling]),
            "time_per_iteration": _fit(Ns, [row["median_time_per_iteration_s"] for row in scaling]),
            "hover_start_wall_time": _fit(Ns, [row["hover_start_median_wall_time_s"] for row in scaling]),
        }
        if len(Ns) > 1
        else {}
    )
    command = (
        f"ris-uav sca-scaling --draws {args.draws} --N {' '.join(map(str, args.N))} "
        f"--form-N {' '.join(map(str, args.form_N))}"
    )
    doc = {"meta": provenance(command), "forms": forms, "scaling": scaling, "exponents": exponents}
    write_json(args.out / "sca_scaling.json", doc)
    text = _markdown(doc, args.draws)
    write_text(args.out / "sca_scaling.md", text)
    print(text)
    return 0


def _markdown(doc: dict[str, Any], draws: int) -> str:
    meta = doc["meta"]
    lines = [
        "# SCA (Algorithm 1) timing",
        "",
        f"Paper scenario, T = N s, channels of seeds 0..{draws - 1}; medians over the draws. A solve runs both "
        "starts (heuristic, and fly to the best hover point), problem construction included, single process.",
        "",
        "## Subproblem form and DPP",
        "",
        "| N | form | DPP | first call, seed 0 (s) | later calls, median (s) | iterations (both starts) "
        "| s / iteration | mean R-bar |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in doc["forms"]:
        lines.append(
            f"| {row['N']} | {row['form']} | {'DPP' if row['dpp'] else 'rebuild'} | "
            f"{row['first_call_wall_time_s']:.3f} | {row['later_calls_median_wall_time_s']:.3f} | "
            f"{row['median_iterations']:g} | {row['median_time_per_iteration_s']:.4f} | {row['mean_rate']:.6f} |"
        )
    lines += [
        "",
        "DPP compiles the problem at the first call (per scenario and form, cached in the process) and later "
        "iterations and calls only set parameter values; rebuilding constructs the problem with constants at each "
        "iteration. The first call is what one solve costs from cold; later calls are what a batch of draws of "
        "the same scenario costs per draw. Each configuration first solves seed 0 from cold, then every seed again.",
        "",
        "## Time against N (default: cone form, rebuild)",
        "",
        "| N | wall time (s), median | max | iterations (both starts) | s / iteration | hover start only (s) "
        "| its iterations | runs stopped by max_iter |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in doc["scaling"]:
        lines.append(
            f"| {row['N']} | {row['median_wall_time_s']:.3f} | {row['max_wall_time_s']:.3f} | "
            f"{row['median_iterations']:g} | {row['median_time_per_iteration_s']:.4f} | "
            f"{row['hover_start_median_wall_time_s']:.3f} | {row['hover_start_median_iterations']:g} | "
            f"{row['max_iter_stops']} |"
        )
    e = doc["exponents"]
    if e:
        lines += [
            "",
            f"Fitted exponents (least squares on log-log): wall time ~ N^{e['wall_time']:.2f}, time per iteration "
            f"~ N^{e['time_per_iteration']:.2f}, hover-start wall time ~ N^{e['hover_start_wall_time']:.2f}; the "
            "paper states O(K_ite N^3.5) for a generic interior-point bound.",
        ]
    lines += ["", *provenance_markdown(meta), ""]
    return "\n".join(lines)


def bench_sca(slot_counts: list[int], seed: int = 0) -> dict[str, Any]:
    """Wall time of one ``baselines.sca.solve`` (all starts, construction included) at each N
    of the paper's scenario with T = N delta_t, on the channel of ``draw_flight(seed)``."""
    from baselines import sca

    rows = []
    for N in slot_counts:
        sc = Scenario(T=N * Scenario().delta_t)
        channel, _ = draw_flight(sc, seed)
        start = time.perf_counter()
        result = sca.solve(sc, channel)
        rows.append(
            {
                "N": N,
                "wall_s": time.perf_counter() - start,
                "iterations": sum(run.iterations for run in result.runs),
                "status": result.status,
                "average_rate": result.average_rate,
            }
        )
        print(f"SCA N={N}: {rows[-1]['wall_s']:.2f} s", flush=True)
    return {"rows": rows, "seed": seed}


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines.scaling``: the same as ``ris-uav sca-scaling``."""
    return standalone("python -m baselines.scaling", configure, run, argv, __doc__)


if __name__ == "__main__":
    sys.exit(main())

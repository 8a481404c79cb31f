"""``ris-uav compare --env RisUavMultiUser-v0`` (or ``RisUavMultiUserRandom-v0``): the max-min
baselines of a multi-user setting over draws (the "schedule" compare family).

For each T (``--T``, default 740 s and 200 s) and each of K draws (draw k: seed ``seed + k``, the
layout and channels of ``env.reset(seed=seed + k)``, ``composition.flight_of``: the default users
``ris_uav_env.multiuser.DEFAULT_USERS`` of ``RisUavMultiUser-v0``, or the layout a random id draws):
BCD-SCA, the cyclic hover heuristic and the upper bound of ``baselines.multiuser``. Reported per T:
each method's mean min rate with its 95% CI (Student t over the draws, ``baselines.stats``),
BCD-SCA's wall time per draw (mean, max), feasibility of every trajectory
(``feasibility.is_feasible``), whether BCD-SCA >= the heuristic on every draw, the relaxed vs
rounded gap (LP over fractional schedules on the returned trajectory, against the TDMA min rate) and
the bound's tightness (BCD-SCA / bound). The draws run through ``baselines.executor`` (``--jobs``
processes, 2 by default). Outputs under ``--out`` (default a fresh folder under runs/;
``results/multiuser`` to commit): ``baselines.md`` and ``baselines.json`` (every draw; trajectories
and schedules of the first ``--figure-draws`` draws).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.executor import Executor
from baselines.feasibility import is_feasible
from baselines.settings import setting_of
from baselines.stats import t_half_width
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    fresh_run_dir,
    markdown_table,
    provenance,
    provenance_markdown,
    write_json,
    write_text,
)

T_VALUES: tuple[float, ...] = (740.0, 200.0)
METHODS: tuple[str, ...] = ("BCD-SCA", "heuristic", "upper bound")


def draw_task(T: float, seed: int, keep_paths: bool, env_id: str = "RisUavMultiUser-v0") -> dict[str, Any]:
    """One draw of ``env_id`` at one T: its users' layout (m), the setting's baselines
    (``baselines.settings``: BCD-SCA, the heuristic) and the bound (rates in bps/Hz, times in s)."""
    from baselines import multiuser as mu
    from baselines.composition import flight_of

    flight = flight_of(gym.make(env_id, T=float(T)), seed)
    sc = flight.scenario
    began = time.perf_counter()
    bound = mu.upper_bound(flight)
    bound_time = time.perf_counter() - began
    designs = [method.design(flight) for method in setting_of(env_id).baselines({}, {})]
    record: dict[str, Any] = {"T": T, "seed": seed, "users": flight.users.tolist(), "upper bound": bound}
    record["upper bound wall_time_s"] = bound_time
    for result in designs:
        entry: dict[str, Any] = {
            "min_rate": result.min_rate,
            "user_rates": result.user_rates,
            "relaxed_min_rate": result.relaxed_min_rate,
            "feasible": is_feasible(sc, result.trajectory),
            "start": result.start,
            "iterations": result.iterations,
            "wall_time_s": result.wall_time_s,
            "starts": result.starts,
            "history": result.history,
            "rounded_history": result.rounded_history,
        }
        if keep_paths:
            entry["trajectory"] = result.trajectory
            entry["schedule"] = result.schedule
        record[result.method] = entry
    return record


def _stats(values: list[float]) -> dict[str, float]:
    x = np.asarray(values, dtype=float)
    return {"mean": float(x.mean()), "ci95": t_half_width(x), "min": float(x.min()), "max": float(x.max())}


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Per T: each method's min rate, BCD-SCA's times, the checks and the gaps."""
    summary: dict[str, Any] = {}
    for T in sorted({r["T"] for r in records}, reverse=True):
        rows = [r for r in records if r["T"] == T]
        bcd = [r["BCD-SCA"] for r in rows]
        heur = [r["heuristic"] for r in rows]
        bound = [r["upper bound"] for r in rows]
        summary[f"{T:g}"] = {
            "draws": len(rows),
            "min rate": {
                "BCD-SCA": _stats([b["min_rate"] for b in bcd]),
                "heuristic": _stats([h["min_rate"] for h in heur]),
                "upper bound": _stats(bound),
            },
            "BCD-SCA wall_time_s": _stats([b["wall_time_s"] for b in bcd]),
            "heuristic wall_time_s": _stats([h["wall_time_s"] for h in heur]),
            "upper bound wall_time_s": _stats([r["upper bound wall_time_s"] for r in rows]),
            "BCD-SCA iterations": _stats([b["iterations"] for b in bcd]),
            "all feasible": bool(all(b["feasible"] for b in bcd) and all(h["feasible"] for h in heur)),
            "BCD-SCA >= heuristic on every draw": bool(
                all(b["min_rate"] >= h["min_rate"] for b, h in zip(bcd, heur, strict=True))
            ),
            "bound >= every method on every draw": bool(
                all(
                    u >= max(b["relaxed_min_rate"], b["min_rate"], h["relaxed_min_rate"], h["min_rate"])
                    for u, b, h in zip(bound, bcd, heur, strict=True)
                )
            ),
            "BCD-SCA / heuristic": _stats([b["min_rate"] / h["min_rate"] for b, h in zip(bcd, heur, strict=True)]),
            "BCD-SCA / bound": _stats([b["min_rate"] / u for b, u in zip(bcd, bound, strict=True)]),
            "heuristic / bound": _stats([h["min_rate"] / u for h, u in zip(heur, bound, strict=True)]),
            "BCD-SCA rounding gap (relaxed - rounded) / relaxed": _stats(
                [(b["relaxed_min_rate"] - b["min_rate"]) / b["relaxed_min_rate"] for b in bcd]
            ),
            "kept start": {name: sum(b["start"] == name for b in bcd) for name in sorted({b["start"] for b in bcd})},
        }
    return summary


def _fmt(s: dict[str, float], digits: int = 4) -> str:
    return f"{s['mean']:.{digits}f} ± {s['ci95']:.{digits}f}"


def report_markdown(summary: dict[str, Any], meta: dict[str, Any]) -> str:
    env_id = meta.get("env_id", "RisUavMultiUser-v0")
    layout = "the 4 default users" if env_id == "RisUavMultiUser-v0" else "the layout each draw's reset draws"
    lines = [f"# Max-min baselines of {env_id}", "", *provenance_markdown(meta), ""]
    lines += [
        f"K = {meta['draws']} draws per T (seeds {meta['seed']}..{meta['seed'] + meta['draws'] - 1}, the channels "
        f"of `env.reset(seed=s)`), {layout}, TDMA with the RIS aligned to the served user. Min rate "
        "min_k Rbar_k in bps/Hz, mean ± 95% CI (Student t over the draws). Methods: `baselines.multiuser` "
        "(BCD-SCA, the cyclic hover heuristic, the certified LP upper bound over the reachable sets). "
        f"Wall times per draw with {meta['jobs']} worker processes on a shared machine (other jobs running); "
        f"the whole run took {meta['wall_time_s']:.0f} s.",
        "",
    ]
    rows = []
    for T, s in summary.items():
        rows.append([f"{T} s", s["draws"], *(_fmt(s["min rate"][m]) for m in METHODS)])
    lines += markdown_table(["T", "draws", *(f"{m} min rate" for m in METHODS)], rows)
    lines += [""]
    rows = []
    for T, s in summary.items():
        w = s["BCD-SCA wall_time_s"]
        rows.append(
            [
                f"{T} s",
                f"{w['mean']:.1f} / {w['max']:.1f}",
                f"{s['heuristic wall_time_s']['mean']:.2f}",
                f"{s['upper bound wall_time_s']['mean']:.2f}",
                f"{s['BCD-SCA iterations']['mean']:.1f}",
                ", ".join(f"{k}: {v}" for k, v in s["kept start"].items()),
            ]
        )
    lines += markdown_table(
        [
            "T",
            "BCD-SCA wall time mean / max (s)",
            "heuristic (s)",
            "bound (s)",
            "BCD-SCA iterations (kept start)",
            "kept BCD-SCA start",
        ],
        rows,
    )
    lines += [""]
    rows = []
    for T, s in summary.items():
        rows.append(
            [
                f"{T} s",
                f"{s['BCD-SCA / heuristic']['mean']:.4f} (min {s['BCD-SCA / heuristic']['min']:.4f})",
                f"{s['BCD-SCA / bound']['mean']:.4f} (min {s['BCD-SCA / bound']['min']:.4f})",
                f"{s['heuristic / bound']['mean']:.4f}",
                f"{100 * s['BCD-SCA rounding gap (relaxed - rounded) / relaxed']['mean']:.3f}% "
                f"(max {100 * s['BCD-SCA rounding gap (relaxed - rounded) / relaxed']['max']:.3f}%)",
            ]
        )
    lines += markdown_table(
        [
            "T",
            "BCD-SCA / heuristic (paired)",
            "BCD-SCA / bound (tightness)",
            "heuristic / bound",
            "rounding gap, (relaxed - TDMA) / relaxed",
        ],
        rows,
    )
    lines += ["", "## Checks", "", "```"]
    for T, s in summary.items():
        for key in ("all feasible", "BCD-SCA >= heuristic on every draw", "bound >= every method on every draw"):
            lines.append(f"T = {T} s: {key}: {s[key]}")
    lines += ["```", ""]
    return "\n".join(lines)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=50, help="channel draws K per T (default 50)")
    parser.add_argument("--seed", type=int, default=0, help="draw k uses seed SEED + k (default 0)")
    parser.add_argument("--T", type=float, nargs="+", default=list(T_VALUES), help=f"flight times, s {T_VALUES}")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--figure-draws", type=int, default=3, help="draws whose paths are kept (default 3)")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default runs/multiuser-DATE; results/multiuser to commit)",
    )
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    if args.draws < 2:
        raise ValueError(f"--draws {args.draws}: need at least 2 draws for a confidence interval")
    out = args.out if args.out is not None else fresh_run_dir("multiuser")
    claim_outputs([out / "baselines.json", out / "baselines.md"], args.overwrite)
    executor = Executor(jobs=args.jobs)
    tasks = [(T, args.seed + k, k < args.figure_draws, args.env) for T in args.T for k in range(args.draws)]
    began = time.perf_counter()
    done = [0]

    def progress(n: int) -> None:
        done[0] += n
        print(f"{done[0]}/{len(tasks)} draws, {time.perf_counter() - began:.0f} s", flush=True)

    records = executor.map(draw_task, tasks, progress)
    meta = {
        **provenance(getattr(args, "command_line", None)),
        "env_id": args.env,
        "draws": args.draws,
        "seed": args.seed,
        "T": args.T,
        "jobs": args.jobs,
        "executor": executor.describe(),
        "wall_time_s": time.perf_counter() - began,
    }
    summary = summarise(records)
    write_json(out / "baselines.json", {**meta, "summary": summary, "draws_records": records})
    write_text(out / "baselines.md", report_markdown(summary, meta))
    print(f"wrote {out}/baselines.md, baselines.json")
    return 0

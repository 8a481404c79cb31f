"""``ris-uav compare --env RisUavMultiUav-v0``: BCD-SCA, the cyclic hover heuristic and the certified
upper bound of several UAVs (``baselines.multi_uav_bcd``) per fleet (the "multi-uav" compare family).

For each fleet K x U (``--fleets``, default 2x4 and 3x6), each T (``--T``, default 200 s) and each
of ``--draws`` seeds of ``--seed-range`` (``ris_uav_env.seeds``: validation seeds to choose on, test
seeds to score once, the default): the draw of ``gym.make("RisUavMultiUav-v0", K=K, T=T, users=LAYOUTS[U],
**env_kwargs).reset(seed=s)``, the setting's methods (``baselines.settings``: BCD-SCA and the
heuristic), each flown through the env, the setting's certified bound
``multi_uav_bound.configuration_bound`` ("upper bound") and, for comparison, the looser aligned bound
``multi_uav_bcd.upper_bound`` ("aligned bound"). Reported per fleet: each method's mean min rate (the
env's objective) with its 95% CI (Student t over the draws), BCD-SCA / heuristic, BCD-SCA / bound and
BCD-SCA / aligned bound (mean, min), the wins, each method's wall time per draw, feasibility of
every flown trajectory (``multi_uav_bcd.feasible``), the slots the env's separation flew otherwise
than commanded, whether the bound is above every method on every draw, and whether it is at most the
aligned bound on every draw. Outputs under ``--out``
(default a fresh folder under runs/; ``results/multi_uav`` to commit): ``bcd.md`` and ``bcd.json``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines import multi_uav_bcd as mb
from baselines import multi_uav_bound as mbb
from baselines.executor import Executor
from baselines.settings import setting_of
from baselines.stats import t_half_width
from ris_uav_env.multi_uav import ENV_ID
from ris_uav_env.multiuser import DEFAULT_USERS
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
from ris_uav_env.seeds import add_seed_range_argument, scored_seeds

LAYOUTS: dict[int, tuple[tuple[float, float], ...]] = {
    4: DEFAULT_USERS,
    6: (*DEFAULT_USERS, (-300.0, -40.0), (300.0, -40.0)),
}
"""The users (m) of a fleet with U users: the default four (``multiuser.DEFAULT_USERS``), and for
U = 6 two more, 300 m either side of the RIS, 40 m south of it."""
METHODS: tuple[str, ...] = ("BCD-SCA", "heuristic")
FIXED_BY_THE_REPORT = ("K", "users", "T")


def parse_fleet(text: str) -> tuple[int, int]:
    """``"KxU"`` (e.g. ``"3x6"``) as (K, U); ``ValueError`` naming ``--fleets`` otherwise."""
    try:
        K, U = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--fleets {text!r}: expected KxU, e.g. 2x4 or 3x6") from None
    if U not in LAYOUTS:
        raise ValueError(f"--fleets {text!r}: U = {U} has no layout; LAYOUTS has U in {sorted(LAYOUTS)}")
    return K, U


def draw_task(K: int, U: int, T: float, seed: int, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """One draw: the methods' flown results and the bound (rates in bps/Hz, times in s)."""
    d = mb.draw(seed, K=K, T=float(T), users=[list(p) for p in LAYOUTS[U]], **env_kwargs)
    record: dict[str, Any] = {"K": K, "U": U, "T": T, "seed": seed}
    for method in setting_of(ENV_ID, env_kwargs).baselines(env_kwargs, {}):
        result = method.design(d)
        record[method.name] = {
            "min_rate": result.min_rate,
            "model_min_rate": result.model_min_rate,
            "user_rates": result.user_rates.tolist(),
            "feasible": mb.feasible(d.fleet, result.trajectory),
            "not_commanded": sum(s not in ("commanded", "") for s in result.separations),
            "start": result.start,
            "iterations": result.iterations,
            "history": result.history,
            "wall_time_s": result.wall_time_s,
        }
    began = time.perf_counter()
    record["upper bound"] = mbb.configuration_bound(d)
    record["upper bound wall_time_s"] = time.perf_counter() - began
    record["aligned bound"] = mb.upper_bound(d)
    return record


def _stats(values: list[float]) -> dict[str, float]:
    x = np.asarray(values, dtype=float)
    return {"mean": float(x.mean()), "ci95": t_half_width(x), "min": float(x.min()), "max": float(x.max())}


def summarise(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (K, U, T): the methods' min rates, the ratios, the times and the checks."""
    rows = []
    for key in sorted({(r["K"], r["U"], r["T"]) for r in records}):
        mine = [r for r in records if (r["K"], r["U"], r["T"]) == key]
        bcd = [r["BCD-SCA"]["min_rate"] for r in mine]
        heur = [r["heuristic"]["min_rate"] for r in mine]
        bound = [r["upper bound"] for r in mine]
        aligned = [r["aligned bound"] for r in mine]
        rows.append(
            {
                "K": key[0],
                "U": key[1],
                "T": key[2],
                "draws": len(mine),
                "min rate": {
                    "BCD-SCA": _stats(bcd),
                    "heuristic": _stats(heur),
                    "upper bound": _stats(bound),
                    "aligned bound": _stats(aligned),
                },
                "BCD-SCA / heuristic": _stats([b / h for b, h in zip(bcd, heur, strict=True)]),
                "BCD-SCA / bound": _stats([b / u for b, u in zip(bcd, bound, strict=True)]),
                "BCD-SCA / aligned bound": _stats([b / u for b, u in zip(bcd, aligned, strict=True)]),
                "BCD-SCA wins": int(sum(b > h for b, h in zip(bcd, heur, strict=True))),
                "wall_time_s": {
                    **{m: _stats([r[m]["wall_time_s"] for r in mine]) for m in METHODS},
                    "upper bound": _stats([r["upper bound wall_time_s"] for r in mine]),
                },
                "BCD-SCA iterations": _stats([r["BCD-SCA"]["iterations"] for r in mine]),
                "BCD-SCA plan / flown": _stats(
                    [r["BCD-SCA"]["model_min_rate"] / r["BCD-SCA"]["min_rate"] for r in mine]
                ),
                "slots not as commanded": {m: int(sum(r[m]["not_commanded"] for r in mine)) for m in METHODS},
                "all feasible": bool(all(r[m]["feasible"] for r in mine for m in METHODS)),
                "bound >= every method on every draw": bool(
                    all(r["upper bound"] >= max(r[m]["min_rate"] for m in METHODS) for r in mine)
                ),
                "bound <= aligned bound on every draw": bool(
                    all(r["upper bound"] <= r["aligned bound"] * (1 + 1e-9) for r in mine)
                ),
            }
        )
    return rows


def _fmt(s: dict[str, float], digits: int = 4) -> str:
    return f"{s['mean']:.{digits}f} ± {s['ci95']:.{digits}f}"


def report_markdown(rows: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    seeds = meta["seeds"]
    lines = [f"# {ENV_ID}: BCD-SCA, the cyclic hover heuristic and the upper bound", "", *provenance_markdown(meta), ""]
    lines += [
        f"{len(seeds)} {meta['seed_range']} draws per fleet (seeds {seeds[0]} to {seeds[-1]}, the channels of "
        "`env.reset(seed=s)`), max-min, orthogonal bands, the default lanes and d_min, users "
        "`baselines.multi_uav_report.LAYOUTS`. Min rate min_u Rbar_u in bps/Hz (the env's objective of the "
        "flown flight), mean ± 95% CI (Student t over the draws). Methods: `baselines.multi_uav_bcd` "
        "(BCD-SCA flown through the env, the cyclic hover heuristic flown through the env); upper bound: the "
        "certified configuration bound `baselines.multi_uav_bound.configuration_bound` (one RIS link per slot); "
        "aligned bound: the looser certified `multi_uav_bcd.upper_bound` (the RIS aligned to every link), for "
        f"comparison. Wall times per draw with {meta['jobs']} worker process(es) on this shared machine; "
        f"the whole run took {meta['wall_time_s']:.0f} s.",
        "",
    ]
    lines += markdown_table(
        [
            "K",
            "U",
            "T (s)",
            "draws",
            "BCD-SCA",
            "heuristic",
            "upper bound",
            "aligned bound",
            "BCD-SCA / heuristic",
            "BCD-SCA / bound",
            "BCD-SCA / aligned bound",
        ],
        [
            [
                r["K"],
                r["U"],
                f"{r['T']:g}",
                r["draws"],
                *(_fmt(r["min rate"][m]) for m in (*METHODS, "upper bound", "aligned bound")),
                f"{r['BCD-SCA / heuristic']['mean']:.2f} (min {r['BCD-SCA / heuristic']['min']:.2f})",
                f"{r['BCD-SCA / bound']['mean']:.3f} (min {r['BCD-SCA / bound']['min']:.3f})",
                f"{r['BCD-SCA / aligned bound']['mean']:.3f} (min {r['BCD-SCA / aligned bound']['min']:.3f})",
            ]
            for r in rows
        ],
    )
    lines += [""]
    lines += markdown_table(
        [
            "K",
            "U",
            "T (s)",
            "BCD-SCA s/draw mean / max",
            "heuristic s/draw",
            "bound s/draw",
            "BCD iterations",
            "BCD plan / flown",
            "slots not as commanded (BCD, heuristic)",
        ],
        [
            [
                r["K"],
                r["U"],
                f"{r['T']:g}",
                f"{r['wall_time_s']['BCD-SCA']['mean']:.1f} / {r['wall_time_s']['BCD-SCA']['max']:.1f}",
                f"{r['wall_time_s']['heuristic']['mean']:.2f}",
                f"{r['wall_time_s']['upper bound']['mean']:.2f}",
                f"{r['BCD-SCA iterations']['mean']:.1f}",
                f"{r['BCD-SCA plan / flown']['mean']:.4f} (max {r['BCD-SCA plan / flown']['max']:.4f})",
                f"{r['slots not as commanded']['BCD-SCA']}, {r['slots not as commanded']['heuristic']}",
            ]
            for r in rows
        ],
    )
    lines += ["", "## Checks", "", "```"]
    for r in rows:
        where = f"K = {r['K']}, U = {r['U']}, T = {r['T']:g} s"
        lines.append(f"{where}: all feasible (constraint 1, d_min): {r['all feasible']}")
        lines.append(f"{where}: BCD-SCA > heuristic on {r['BCD-SCA wins']} / {r['draws']} draws")
        lines.append(f"{where}: bound >= every method on every draw: {r['bound >= every method on every draw']}")
        lines.append(f"{where}: bound <= aligned bound on every draw: {r['bound <= aligned bound on every draw']}")
    lines += ["```", ""]
    return "\n".join(lines)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=8, help="draws per fleet (default 8)")
    add_seed_range_argument(parser)
    parser.add_argument("--fleets", nargs="+", default=["2x4", "3x6"], help="fleets KxU (default 2x4 3x6)")
    parser.add_argument("--T", type=float, nargs="+", default=[200.0], help="flight times, s (default 200)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default runs/multi_uav-DATE; results/multi_uav to commit)",
    )
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run the draws and write ``bcd.md`` and ``bcd.json`` under ``--out``."""
    env_kwargs = dict(getattr(args, "env_kwargs", None) or {})
    fixed = [name for name in FIXED_BY_THE_REPORT if name in env_kwargs]
    if fixed:
        raise ValueError(f"--env-kwargs {fixed}: the report sets K, users (--fleets) and T (--T) itself")
    if args.draws < 2:
        raise ValueError(f"--draws {args.draws}: need at least 2 draws for a confidence interval")
    fleets = [parse_fleet(text) for text in args.fleets]
    seeds = scored_seeds(args.seed_range, args.draws)
    out = args.out if args.out is not None else fresh_run_dir("multi_uav")
    out.mkdir(parents=True, exist_ok=True)
    json_path, md_path = claim_outputs([out / "bcd.json", out / "bcd.md"], args.overwrite)
    executor = Executor(jobs=args.jobs)
    tasks = [(K, U, T, seed, env_kwargs) for K, U in fleets for T in args.T for seed in seeds]
    began = time.perf_counter()
    done = [0]

    def progress(n: int) -> None:
        done[0] += n
        print(f"{done[0]}/{len(tasks)} draws, {time.perf_counter() - began:.0f} s", flush=True)

    records = executor.map(draw_task, tasks, progress)
    meta = {
        **provenance(getattr(args, "command_line", None)),
        "env_id": ENV_ID,
        "env_kwargs": env_kwargs,
        "seed_range": args.seed_range,
        "seeds": seeds,
        "fleets": args.fleets,
        "T": args.T,
        "jobs": args.jobs,
        "executor": executor.describe(),
        "wall_time_s": time.perf_counter() - began,
    }
    rows = summarise(records)
    write_json(json_path, {**meta, "summary": rows, "records": records})
    write_text(md_path, report_markdown(rows, meta))
    print(f"wrote {md_path}, {json_path}")
    return 0

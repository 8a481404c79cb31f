"""``python -m baselines.mobility.timing``: the moving-users baselines' compute per flight and
per decision, from sweep records (``ris-uav compare``'s "moving" family), and four-user MPC at
N = 740 for each ``--k``: the smallest k under 5 minutes a flight is MPC's k for several users.
Writes ``--out`` (markdown) and the JSON beside it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from baselines.mobility import METHODS, mpc
from baselines.mobility.sweep import draw, read_sweeps
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    markdown_table,
    provenance,
    provenance_markdown,
    standalone,
    write_json,
    write_text,
)
from ris_uav_env.seeds import validation_seeds


def configure(parser: argparse.ArgumentParser) -> None:
    add_overwrite_argument(parser)
    parser.add_argument("--k", type=int, nargs="+", default=[20, 10, 8], help="MPC re-plan periods to time at N = 740")
    parser.add_argument("--sweep", type=Path, nargs="+", required=True, help="sweep.json files whose times to table")
    parser.add_argument("--out", type=Path, required=True, help="output file (timing.md; timing.json beside it)")


def run(args: argparse.Namespace) -> int:
    md_path = Path(args.out)
    json_path = md_path.with_suffix(".json")
    claim_outputs([md_path, json_path], overwrite=args.overwrite)
    sweep = read_sweeps(args.sweep)
    seed = validation_seeds(1)[0]
    sc, channels, path = draw("RisUavMultiUser-v0", {"T": 740.0}, 3.0, seed)
    long_runs = []
    for k in sorted(args.k, reverse=True):
        result = mpc(sc, channels, path, k=k)
        long_runs.append(
            {"k": k, "wall_time_s": result.wall_time_s, "plans": result.plans, "min_rate": result.average_rate}
        )
        print("N = 740 MPC", long_runs[-1], flush=True)
    record = {
        **provenance(args.command_line),
        "sweep": [str(p) for p in args.sweep],
        "seed": seed,
        "speed": 3.0,
        "N740": long_runs,
    }
    write_json(json_path, record)
    table = []
    for setting in dict.fromkeys(r["setting"] for r in sweep["rows"]):
        for name in METHODS:
            runs = [r for r in sweep["rows"] if (r["setting"], r["method"]) == (setting, name)]
            wall = float(np.mean([r["wall_time_s"] for r in runs]))
            table.append(
                [setting, name, f"{wall:.3g}", f"{wall / sweep['T']:.3g}", f"{np.mean([r['plans'] for r in runs]):.0f}"]
            )
    under = [r["k"] for r in long_runs if r["wall_time_s"] < 300.0]
    lines = [
        "# Moving users: compute of the baselines",
        "",
        *provenance_markdown(record),
        "",
        f"Per flight of the sweeps ({', '.join(map(str, args.sweep))}, T = {sweep['T']:g} s, one slot a second),"
        " mean over their draws and speeds, on this shared 2-core machine (other jobs ran beside it: times are"
        " upper bounds).",
        "",
        *markdown_table(["setting", "method", "s / flight", "s / decision", "plans / flight"], table),
        "",
        f"MPC for four users at N = 740 (T = 740 s, user speed 3 m/s, validation seed {seed}), one flight per k:",
        "",
        *markdown_table(
            ["k (slots)", "s / flight", "re-plans", "min rate (bps/Hz)"],
            [[r["k"], f"{r['wall_time_s']:.0f}", r["plans"], f"{r['min_rate']:.4f}"] for r in long_runs],
        ),
        "",
        f"Smallest measured k under 5 minutes a flight: {min(under) if under else 'none of those measured'}.",
        "",
    ]
    write_text(md_path, "\n".join(lines))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines.mobility.timing``."""
    return standalone("python -m baselines.mobility.timing", configure, run, argv, __doc__)


if __name__ == "__main__":
    sys.exit(main())

"""Rates against T of several UAVs: BCD-SCA, the cyclic hover heuristic and the two certified bounds
(the configuration bound, the setting's, and the looser aligned bound), mean min rate over a few
test draws for each flight time T.

Each draw is ``baselines.multi_uav_report.draw_task`` (the record of ``ris-uav compare --env
RisUavMultiUav-v0``: the methods flown through the env, ``multi_uav_bound.configuration_bound`` as
"upper bound" and ``multi_uav_bcd.upper_bound`` as "aligned bound"), at K x U with the users of
``LAYOUTS``, on the first ``--draws`` test seeds. Writes ``rates_vs_T.png``, ``rates_vs_T.json`` (every
draw's record) and ``README.md`` (command, date, machine, the table) under ``--out``.

    nice python results/multi_uav/rates_vs_T.py --K 2 --U 4 --T 100 200 400 --draws 8 --out results/multi_uav/rates_vs_T
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from baselines.multi_uav_report import LAYOUTS, draw_task
from baselines.stats import t_half_width
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    markdown_table,
    provenance,
    provenance_markdown,
    save_figure,
    standalone,
    write_json,
    write_text,
)
from ris_uav_env.seeds import test_seeds

CURVES: tuple[tuple[str, str, str], ...] = (
    ("aligned bound", "tab:gray", "--"),
    ("upper bound", "k", "-"),
    ("BCD-SCA", "tab:blue", "-"),
    ("heuristic", "tab:orange", "-"),
)
"""(the record's name, colour, line style) of each curve, the names of ``ris-uav compare``'s table."""


def _value(record: dict, name: str) -> float:
    value = record[name]
    return float(value["min_rate"] if isinstance(value, dict) else value)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--K", type=int, default=2, help="UAVs (default 2)")
    parser.add_argument("--U", type=int, choices=sorted(LAYOUTS), default=4, help="users (default 4)")
    parser.add_argument("--T", type=float, nargs="+", default=[100.0, 200.0, 400.0], help="flight times, s")
    parser.add_argument("--draws", type=int, default=8, help="test draws per T (default 8)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (results/multi_uav/rates_vs_T)")
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    if args.draws < 2:
        raise ValueError(f"--draws {args.draws}: need at least 2 draws for a confidence interval")
    args.out.mkdir(parents=True, exist_ok=True)
    png, js, md = claim_outputs(
        [args.out / "rates_vs_T.png", args.out / "rates_vs_T.json", args.out / "README.md"], args.overwrite
    )
    seeds = test_seeds(args.draws)
    began = time.perf_counter()
    records = []
    for T in args.T:
        for seed in seeds:
            records.append(draw_task(args.K, args.U, T, seed, {}))
            print(f"T = {T:g} s, seed {seed}: done, {time.perf_counter() - began:.0f} s", flush=True)
    Ts = np.array(args.T)
    stats = {
        name: [
            (float(np.mean(v)), t_half_width(np.array(v)))
            for v in ([_value(r, name) for r in records if r["T"] == T] for T in args.T)
        ]
        for name, _, _ in CURVES
    }
    fig, ax = plt.subplots(figsize=(7.6, 4.4))
    for name, colour, style in CURVES:
        mean, ci = np.array(stats[name]).T
        ax.plot(Ts, mean, color=colour, ls=style, marker="o", label=name)
        ax.fill_between(Ts, mean - ci, mean + ci, color=colour, alpha=0.1, lw=0)
    ax.set_xscale("log")
    ax.set_xticks(Ts, [f"{T:g}" for T in Ts])
    ax.minorticks_off()
    ax.set_ylim(bottom=0.0)
    ax.set(
        xlabel="flight time T (s)",
        ylabel="min rate min_u Rbar_u (bps/Hz)",
        title=f"K = {args.K} UAVs, U = {args.U} users, {args.draws} test draws (mean; band: 95% CI)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()
    meta = {
        **provenance(args.command_line),
        "K": args.K,
        "U": args.U,
        "T": args.T,
        "seeds": seeds,
        "wall_time_s": time.perf_counter() - began,
    }
    save_figure(fig, png, dpi=120)
    write_json(js, {**meta, "records": records})
    ratio = [np.mean([_value(r, "BCD-SCA") / _value(r, "upper bound") for r in records if r["T"] == T]) for T in args.T]
    rows = [
        [f"{T:g}", *(f"{stats[name][i][0]:.4f} ± {stats[name][i][1]:.4f}" for name, _, _ in CURVES), f"{ratio[i]:.3f}"]
        for i, T in enumerate(args.T)
    ]
    lines = [
        f"# Rates against T, K = {args.K}, U = {args.U}",
        "",
        *provenance_markdown(meta),
        "",
        f"Test seeds {seeds[0]} to {seeds[-1]} (the channels of `env.reset(seed=s)`), max-min, orthogonal bands, the",
        "default lanes and d_min, users `baselines.multi_uav_report.LAYOUTS`. Min rate min_u Rbar_u in bps/Hz, mean",
        "± 95% CI (Student t over the draws). BCD-SCA and the heuristic are flown through the env; upper bound:",
        "`baselines.multi_uav_bound.configuration_bound`; aligned bound: `baselines.multi_uav_bcd.upper_bound` (both",
        f"certified). The whole run took {meta['wall_time_s']:.0f} s on this shared machine.",
        "",
        *markdown_table(["T (s)", *(name for name, _, _ in CURVES), "BCD-SCA / bound"], rows),
        "",
        "![min rate against T](rates_vs_T.png)",
        "",
    ]
    write_text(md, "\n".join(lines))
    print(f"wrote {png}, {js}, {md}")
    return 0


if __name__ == "__main__":
    sys.exit(standalone(f"python {sys.argv[0]}", configure, run, description=__doc__.splitlines()[0]))

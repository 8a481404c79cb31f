"""One BCD-SCA flight of several UAVs, drawn: the UAVs' trajectories with the users and the RIS, their
smallest separation per slot against d_min, and the RIS link schedule.

The draw is a validation seed (``ris_uav_env.seeds.validation_seeds``), at K x U and T given, with the
users of ``baselines.multi_uav_report.LAYOUTS``; BCD-SCA (``baselines.multi_uav_bcd.bcd_sca``) is
flown through ``RisUavMultiUav-v0`` and the flown flight is drawn. Writes ``bcd_figure.png`` and
``bcd_figure.md`` (the command, date, machine and the flight's figures) under ``--out``.

    python results/multi_uav/bcd_figure.py --K 3 --U 6 --T 200 --out results/multi_uav
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from baselines import multi_uav_bcd as mb
from baselines.multi_uav_report import LAYOUTS
from ris_uav_env.multi_uav import pair_distances
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    provenance,
    provenance_markdown,
    save_figure,
    standalone,
    write_text,
)
from ris_uav_env.seeds import validation_seeds


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--K", type=int, default=3, help="UAVs (default 3)")
    parser.add_argument("--U", type=int, choices=sorted(LAYOUTS), default=6, help="users (default 6)")
    parser.add_argument("--T", type=float, default=200.0, help="flight time, s (default 200)")
    parser.add_argument("--draw", type=int, default=0, help="the validation draw (default 0: seed 10000)")
    parser.add_argument("--out", type=Path, required=True, help="folder of the figure (results/multi_uav to commit)")
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    args.out.mkdir(parents=True, exist_ok=True)
    png, md = claim_outputs([args.out / "bcd_figure.png", args.out / "bcd_figure.md"], args.overwrite)
    seed = validation_seeds(1, args.draw)[0]
    d = mb.draw(seed, K=args.K, T=args.T, users=[list(p) for p in LAYOUTS[args.U]])
    result = mb.bcd_sca(d)
    fleet, sc = d.fleet, d.fleet.scenario
    q = result.trajectory
    slots = np.arange(1, sc.N + 1)
    fig, (top, gap, link) = plt.subplots(1, 3, figsize=(15, 4.5), gridspec_kw={"width_ratios": [2, 1, 1]})
    for k in range(fleet.K):
        top.plot(q[k, :, 0], q[k, :, 1], lw=1.2, label=f"UAV {k}")
    top.scatter(*fleet.users.T, marker="^", c="k", label="users")
    for u, w in enumerate(fleet.users):
        top.annotate(str(u), w, textcoords="offset points", xytext=(4, 4))
    top.scatter(*sc.w_R, marker="s", c="tab:red", label="RIS")
    top.set(xlabel="x (m)", ylabel="y (m)", title=f"BCD-SCA flown, K = {fleet.K}, U = {fleet.U}, T = {args.T:g} s")
    top.legend(fontsize=8)
    separation = pair_distances(q.transpose(1, 0, 2)).min(axis=1)
    gap.plot(slots, separation)
    gap.axhline(fleet.d_min, c="tab:red", ls="--", label="d_min")
    gap.set(xlabel="slot n", ylabel="smallest |q_k - q_j| (m)", yscale="log", title="separation")
    gap.legend(fontsize=8)
    link.scatter(slots, result.design.ris_uav, s=4)
    link.set(xlabel="slot n", ylabel="UAV of the RIS link", yticks=range(fleet.K), title="RIS link schedule")
    fig.tight_layout()
    record = provenance(args.command_line)
    save_figure(fig, png, dpi=120)
    shares = np.bincount(result.design.ris_uav, minlength=fleet.K) / sc.N
    lines = [
        "# One BCD-SCA flight of several UAVs",
        "",
        *provenance_markdown(record),
        "",
        f"Validation seed {seed}, K = {fleet.K}, U = {fleet.U}, T = {args.T:g} s, d_min = {fleet.d_min:g} m.",
        f"Flown min rate {result.min_rate:.4f} bps/Hz (users: {', '.join(f'{r:.4f}' for r in result.user_rates)});",
        f"min separation {separation.min():.2f} m; RIS link share per UAV {', '.join(f'{s:.2f}' for s in shares)};",
        f"kept run: {result.start}; {result.wall_time_s:.0f} s on this shared machine.",
        "",
        "![trajectories, separation and RIS link schedule](bcd_figure.png)",
        "",
    ]
    write_text(md, "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(standalone(f"python {sys.argv[0]}", configure, run, description=__doc__.splitlines()[0]))

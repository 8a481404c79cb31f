"""Policies flown on the practical RIS (``phase_mode="practical"``) against the setting's baselines, on
the same draws: the record behind the learners' section of docs/results/practical-ris.md.

Each policy flies ``RisUav-v0`` with the practical phase model (``baselines.compare.PolicyMethod``);
the baselines are ``baselines.practical.methods`` (the SCA designed for the ideal RIS, the matched
SCA, HT); every R-bar comes from ``average_rate`` under the same phase model. Reported: the mean
R-bar of each method (95% t half-width), and for each policy the paired difference to the
mismatched SCA (95% t CI) and its ratio to the matched SCA (mean of the per-draw ratios).

Run from the repository root, e.g.::

    PYTHONPATH=. python results/practical/policies.py --model agents/pretrained/ppo-RisUav-v0.zip \
        --name "PPO (ideal-trained)" --draws 8 --out results/practical/agents-test
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from agents.policy import load_policy
from baselines import practical
from baselines.compare import PolicyMethod, compare
from baselines.stats import t_half_width
from ris_uav_env import Scenario, draw_flight
from ris_uav_env.records import (
    claim_outputs,
    command_line,
    markdown_table,
    provenance,
    provenance_markdown,
    write_json,
    write_text,
)
from ris_uav_env.seeds import SCORED_RANGES, scored_seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--model", action="append", required=True, help="a policy zip (repeatable)")
    parser.add_argument("--name", action="append", required=True, help="its name, one per --model")
    parser.add_argument("--draws", type=int, default=8, help="draws (default 8)")
    parser.add_argument("--seed-range", choices=SCORED_RANGES, default="test", help="test (default) or validation")
    parser.add_argument("--T", type=float, default=740.0, help="flight time, s (default 740, the policies' T)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (agents.json, agents.md)")
    parser.add_argument("--overwrite", action="store_true", help="replace an earlier run's files")
    args = parser.parse_args(argv)
    try:
        if len(args.model) != len(args.name):
            raise ValueError("give one --name per --model")
        if args.draws < 2:
            raise ValueError("--draws must be >= 2 (a confidence interval needs two draws)")
        outputs = claim_outputs([args.out / f"agents.{ext}" for ext in ("json", "md")], args.overwrite)
        scenario = Scenario(T=args.T)
        policies = [
            PolicyMethod(load_policy(path), name, env_kwargs={"T": args.T}, phase_mode="practical")
            for path, name in zip(args.model, args.name, strict=True)
        ]
    except (ValueError, OSError) as exc:
        print(f"policies.py: error: {exc}", file=sys.stderr)
        return 2
    methods = [*practical.methods({"phase_mode": "practical"}, {}), *policies]
    seeds = scored_seeds(args.seed_range, args.draws)
    began, load_start = time.perf_counter(), os.getloadavg()
    draws = []
    for seed in seeds:
        channel, _ = draw_flight(scenario, seed)
        results = compare(scenario, channel, methods)
        draws.append({"seed": seed, **{name: r.average_rate for name, r in results.items()}})
        print(f"seed {seed}: " + ", ".join(f"{n} {draws[-1][n]:.4f}" for n in results), flush=True)
    names = [m.name for m in methods]
    rates = {n: np.array([d[n] for d in draws]) for n in names}
    summary = {n: {"mean": float(rates[n].mean()), "ci95": t_half_width(rates[n])} for n in names}
    for policy in policies:
        diff = rates[policy.name] - rates[practical.MISMATCHED]
        ratio = rates[policy.name] / rates[practical.MATCHED]
        half = t_half_width(diff)
        summary[policy.name]["minus_mismatched"] = {
            "mean": float(diff.mean()),
            "ci95": [float(diff.mean() - half), float(diff.mean() + half)],
        }
        summary[policy.name]["ratio_to_matched"] = float(ratio.mean())
    record = {
        **provenance(command_line(argv, program="python results/practical/policies.py")),
        "seed_range": args.seed_range,
        "seeds": seeds,
        "T": args.T,
        "models": dict(zip(args.name, args.model, strict=True)),
        "wall_s": time.perf_counter() - began,
        "load_average": {"start": list(load_start), "end": list(os.getloadavg())},
        "summary": summary,
        "per_draw": draws,
    }
    rows = []
    for n in names:
        s = summary[n]
        extra = ["", ""]
        if "ratio_to_matched" in s:
            low, high = s["minus_mismatched"]["ci95"]
            extra = [f"{s['minus_mismatched']['mean']:+.4f} [{low:+.4f}, {high:+.4f}]", f"{s['ratio_to_matched']:.4f}"]
        rows.append([n, f"{s['mean']:.4f} +- {s['ci95']:.4f}", *extra])
    text = "\n".join(
        [
            "# Policies on the practical RIS against its baselines",
            "",
            *provenance_markdown(record),
            f"Load average (1, 5, 15 min) at the start {' '.join(f'{v:.2f}' for v in load_start)},"
            f" at the end {' '.join(f'{v:.2f}' for v in record['load_average']['end'])};"
            f" wall time {record['wall_s']:.0f} s",
            "",
            f"{len(seeds)} {args.seed_range} draws (seeds {seeds[0]}..{seeds[-1]}), T = {args.T:g} s, beta_min = 0.2,"
            " phi = 0.43 pi, alpha = 1.6; every method flown with the practical phases. R-bar in bps/Hz.",
            "",
            *markdown_table(
                ["method", "R-bar (mean +- 95% t)", f"minus {practical.MISMATCHED} (95% CI)", f"/ {practical.MATCHED}"],
                rows,
            ),
            "",
        ]
    )
    write_json(outputs[0], record)
    write_text(outputs[1], text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

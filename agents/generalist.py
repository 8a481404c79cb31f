"""``ris-uav generalist``: a ``RisUavRandom-v0`` policy against per-instance SCA (JT&PB).

Parses the arguments, runs ``agents.generalist_eval`` (the three measurements) and writes
``agents.generalist_report``'s outputs under ``--out``: ``evaluation.json`` (every instance,
every draw, the summary, provenance), ``summary.md``, ``ratio_hist.png`` and
``worst_trajectories.png``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from agents.generalist_eval import (
    BLAS_THREADS,
    ENV_ID,
    cost,
    fly_expert,
    fly_pinned_batch,
    run_instances,
    summarise,
)
from agents.generalist_report import markdown, plot_histogram, plot_worst
from baselines.reproduce import FIG3_T
from ris_uav_env.records import add_overwrite_argument, claim_outputs, fresh_run_dir, provenance, write_json, write_text
from ris_uav_env.seeds import test_seeds

OUTPUTS = ("evaluation.json", "summary.md", "ratio_hist.png", "worst_trajectories.png")
"""The files a run writes under ``--out``."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", type=Path, required=True, help="a RisUavRandom-v0 model zip of `ris-uav train`")
    parser.add_argument("--instances", type=int, default=100, help="test random instances (default: %(default)s)")
    parser.add_argument(
        "--first-instance",
        type=int,
        default=0,
        help="index j of the first test instance, seed 1000000 + j (ris_uav_env.seeds.TEST; default: %(default)s)",
    )
    parser.add_argument(
        "--paper-draws", type=int, default=10, help="channel draws K per T on the paper scenario (default: %(default)s)"
    )
    parser.add_argument(
        "--paper-T",
        type=int,
        nargs="+",
        default=list(FIG3_T),
        help=f"paper-scenario flight times, s (default {FIG3_T})",
    )
    parser.add_argument(
        "--sca-max-iter",
        type=int,
        default=None,
        help="subproblems per SCA start at most (default: baselines.sca's; lower only for smoke runs)",
    )
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default: %(default)s)")
    parser.add_argument("--worst", type=int, default=4, help="worst instances plotted (default: %(default)s)")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh runs/generalist-<timestamp>/)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_overwrite_argument(parser)


def _check(args: argparse.Namespace) -> None:
    if args.instances < 1:
        raise ValueError(f"--instances {args.instances}: must be >= 1")
    test_seeds(args.instances, args.first_instance)
    if args.paper_draws < 0:
        raise ValueError(f"--paper-draws {args.paper_draws}: must be >= 0")
    if args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs}: must be >= 1")
    if args.worst < 1:
        raise ValueError(f"--worst {args.worst}: must be >= 1")
    if args.sca_max_iter is not None and args.sca_max_iter < 1:
        raise ValueError(f"--sca-max-iter {args.sca_max_iter}: must be >= 1")
    if not args.model.is_file():
        raise ValueError(f"--model {args.model}: no such file")


def command(args: argparse.Namespace) -> str:
    """The command line that reproduces this run."""
    line = (
        f"ris-uav generalist --model {args.model} --instances {args.instances} "
        + (f"--first-instance {args.first_instance} " if args.first_instance else "")
        + f"--paper-draws {args.paper_draws} "
        f"--paper-T {' '.join(map(str, args.paper_T))} --jobs {args.jobs} --worst {args.worst} --out {args.out}"
    )
    return line if args.sca_max_iter is None else f"{line} --sca-max-iter {args.sca_max_iter}"


def run(args: argparse.Namespace) -> int:
    from threadpoolctl import threadpool_limits
    from tqdm import tqdm

    from agents.policy import load_policy

    _check(args)
    args.out = args.out if args.out is not None else fresh_run_dir("generalist")
    claim_outputs([args.out / name for name in OUTPUTS], args.overwrite)
    threadpool_limits(BLAS_THREADS)
    began = time.perf_counter()
    policy = load_policy(args.model)
    env_id = policy.metadata.get("env_id")
    if env_id != ENV_ID:
        raise ValueError(f"--model {args.model} was trained on {env_id!r}; the generalist must be a {ENV_ID} policy")
    env_kwargs = dict(policy.metadata.get("env_kwargs", {}))
    seeds = test_seeds(args.instances, args.first_instance)
    paper_seeds = test_seeds(args.paper_draws) if args.paper_draws else []
    sca_options = {} if args.sca_max_iter is None else {"max_iter": args.sca_max_iter}
    paper_tasks = [(T, seed) for T in sorted(args.paper_T, reverse=True) for seed in paper_seeds]

    progress = None if args.no_progress else lambda it, total: tqdm(it, total=total, desc="instances")
    instances, trajectories, paper = run_instances(
        str(args.model), seeds, paper_tasks, sca_options, args.jobs, progress
    )
    batch = fly_pinned_batch(policy, seeds, env_kwargs)
    for record, rate in zip(instances, fly_expert(seeds, env_kwargs), strict=True):
        record["expert_rate"] = float(rate)
    summary = summarise(instances, paper, cost(instances, batch))
    meta = {
        **provenance(),
        "command": command(args),
        "model": str(args.model),
        "env_id": ENV_ID,
        "env_kwargs": env_kwargs,
        "policy_metadata": policy.metadata,
        "jobs": args.jobs,
        "sca_options": sca_options,
        "paper_draws": args.paper_draws,
        "paper_seeds": paper_seeds,
        "paper_T": sorted(args.paper_T),
        "wall_time_s": time.perf_counter() - began,
    }
    out: Path = args.out
    worst = sorted(instances, key=lambda r: r["ratio"])[: args.worst]
    shown = [(r, trajectories[r["seed"]]) for r in worst]
    plot_histogram(out / "ratio_hist.png", instances)
    plot_worst(out / "worst_trajectories.png", shown)
    record = {
        "meta": meta,
        "summary": summary,
        "instances": instances,
        "paper": paper,
        "batch_average_rate": batch["average_rate"].tolist(),
        "worst_trajectories": {str(r["seed"]): {k: v.tolist() for k, v in q.items()} for r, q in shown},
    }
    write_json(out / "evaluation.json", record)
    text = markdown(summary, instances, meta)
    write_text(out / "summary.md", text)
    print(text)
    print(f"wrote {out}/evaluation.json, summary.md, ratio_hist.png, worst_trajectories.png")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.generalist``: the same as ``ris-uav generalist``."""
    from agents.cli import run_standalone

    return run_standalone("generalist", argv)


if __name__ == "__main__":
    sys.exit(main())

"""``ris-uav reproduce``: the paper's Figs. 2 and 3, optionally with a learned generalist's curve.

Parses the arguments, runs ``baselines.reproduce.sweep`` and writes its report. It lives in
``agents`` because ``--policy`` loads a trained model; the sweep itself is a ``baselines``
library that takes the learned method as a factory.
"""

from __future__ import annotations

import argparse
import functools
import os
import time
from pathlib import Path

from agents.policy import generalist_method, read_model
from baselines.executor import add_backend_arguments, backend_flags, executor_from_args
from baselines.reproduce import FIG3_T, LEARNED, LEARNED_GAP, OUTPUTS, QUICK_T, ordering_note, sweep, write_report
from ris_uav_env.records import add_overwrite_argument, claim_outputs, fresh_run_dir, provenance


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=None, help="channel draws K per T (default 50; 3 with --quick)")
    parser.add_argument("--T", type=int, nargs="+", default=None, help=f"flight times in s (default {FIG3_T})")
    parser.add_argument("--seed", type=int, default=0, help="draw k uses seed SEED + k (default 0)")
    parser.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh runs/reproduce-<timestamp>/)"
    )
    parser.add_argument("--quick", action="store_true", help=f"a smoke run: T = {QUICK_T}, 3 draws")
    parser.add_argument(
        "--phase-draws", type=int, default=32, help="phase vectors averaged per flight for the NPB check (default 32)"
    )
    parser.add_argument(
        "--policy",
        type=Path,
        default=None,
        help=f"a RisUavRandom-v0 model zip: adds the curve {LEARNED!r} next to JT&PB",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_overwrite_argument(parser)
    add_backend_arguments(parser)


def run(args: argparse.Namespace) -> int:
    K = args.draws if args.draws is not None else (3 if args.quick else 50)
    Ts = sorted(args.T if args.T is not None else (QUICK_T if args.quick else FIG3_T))
    if args.phase_draws < 1:
        raise ValueError(f"--phase-draws {args.phase_draws}: must be >= 1")
    if K < 2:
        raise ValueError(f"--draws {K}: need at least 2 draws for a confidence interval")
    if any(T <= 0 for T in Ts):
        raise ValueError(f"--T {Ts}: flight times must be positive")
    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        raise ValueError(f"--jobs {jobs}: must be >= 1")
    args.jobs = jobs
    if args.policy is not None:
        if not args.policy.is_file():
            raise ValueError(f"--policy {args.policy}: no such file")

        read_model(args.policy)  # a refused zip fails now, not in a worker after the SCA draws
    executor = executor_from_args(args)
    out = args.out if args.out is not None else fresh_run_dir("reproduce")
    claim_outputs([out / name for name in OUTPUTS], args.overwrite)
    command = (
        f"ris-uav reproduce --draws {K} --T {' '.join(map(str, Ts))} --seed {args.seed} --jobs {jobs} "
        f"--phase-draws {args.phase_draws}{backend_flags(executor)}"
    )
    if args.out is not None:
        command += f" --out {args.out}" + (" --overwrite" if args.overwrite else "")
    extra = None
    if args.policy is not None:
        extra = functools.partial(generalist_method, str(args.policy), LEARNED)
        command += f" --policy {args.policy}"

    began = time.perf_counter()
    records = sweep(Ts, K, args.seed, args.phase_draws, jobs, extra, not args.no_progress, executor)
    meta = {
        **provenance(command),
        "draws": K,
        "seed": args.seed,
        "T": Ts,
        "jobs": jobs,
        "backend": executor.describe(),
        "phase_draws": args.phase_draws,
        "wall_time_s": time.perf_counter() - began,
    }
    checks = write_report(out, records, meta)
    print(f"wrote {out}/fig2.png, fig3.png, fig3.csv, fig3.json, reproduce.md in {meta['wall_time_s']:.0f} s")
    print(f"min JT&PB / bound = {checks['min_sca_over_bound']:.5f} (bound holds: {checks['bound_holds']})")
    print(ordering_note(checks, K))
    if extra is not None:
        print(
            f"{LEARNED} within {100 * LEARNED_GAP:.0f}% of JT&PB at every T: {checks['learned_within_2pct_at_every_T']}"
        )
    return 0


if __name__ == "__main__":
    from agents.cli import run_standalone

    raise SystemExit(run_standalone("reproduce"))

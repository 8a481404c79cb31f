"""The cyclic hover heuristic of several UAVs against uniformly random actions, on validation draws.

Both are flown through ``RisUavMultiUav-v0`` (max-min, the default users and lanes) on the same
draws: ``--draws`` validation seeds (``ris_uav_env.seeds.validation_seeds``), for each K and T
given. The random policy draws each action uniformly from the Box with a generator seeded by the
draw's seed. The record gives the mean min rate of each, the paired difference with its 95% t
interval, how many slots the separation's projection changed the commanded moves, and the time
per step.

    python results/multi_uav/heuristic.py --draws 20 --K 2 3 --T 100 200 --out results/multi_uav
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines import multi_uav
from baselines.stats import t_half_width
from ris_uav_env.multi_uav import ENV_ID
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


def random_flight(seed: int, **env_kwargs: Any) -> dict[str, Any]:
    """One flight of uniformly random actions (a generator seeded by ``seed``); its last info."""
    env = gym.make(ENV_ID, **env_kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    done = False
    while not done:
        _, _, done, _, info = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32))
    return info


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--draws", type=int, default=20, help="validation draws (seeds from 10000)")
    parser.add_argument("--K", type=int, nargs="+", default=[2, 3], help="numbers of UAVs")
    parser.add_argument("--T", type=float, nargs="+", default=[100.0, 200.0], help="flight times, s")
    parser.add_argument("--out", type=Path, required=True, help="folder of the record (results/multi_uav to commit)")
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Fly both policies and write ``heuristic.json`` and ``heuristic.md`` under ``--out``."""
    args.out.mkdir(parents=True, exist_ok=True)
    json_path, md_path = claim_outputs([args.out / "heuristic.json", args.out / "heuristic.md"], args.overwrite)
    seeds = validation_seeds(args.draws)
    rows = []
    for K in args.K:
        for T in args.T:
            start = time.perf_counter()
            heuristic = [multi_uav.fly(seed, K=K, T=T) for seed in seeds]
            seconds = time.perf_counter() - start
            random = [random_flight(seed, K=K, T=T)["objective"] for seed in seeds]
            h = np.array([info["objective"] for info in heuristic])
            difference = h - np.array(random)
            statuses = Counter(s for info in heuristic for s in info["separations"])
            rows.append(
                {
                    "K": K,
                    "T": T,
                    "heuristic": h.tolist(),
                    "random": random,
                    "heuristic_mean": float(h.mean()),
                    "random_mean": float(np.mean(random)),
                    "difference_mean": float(difference.mean()),
                    "difference_ci95": t_half_width(difference),
                    "heuristic_wins": int(np.sum(difference > 0)),
                    "separation_statuses": dict(statuses),
                    "ms_per_step": 1e3 * seconds / (len(seeds) * T),
                }
            )
    record = {**provenance(args.command_line), "seeds": seeds, "rows": rows}
    write_json(json_path, record)
    table = markdown_table(
        [
            "K",
            "T (s)",
            "heuristic min rate (bps/Hz)",
            "random (bps/Hz)",
            "difference, 95% CI",
            "heuristic wins",
            "slots not as commanded",
            "ms/step",
        ],
        [
            (
                r["K"],
                f"{r['T']:g}",
                f"{r['heuristic_mean']:.4f}",
                f"{r['random_mean']:.4f}",
                f"{r['difference_mean']:.4f} ± {r['difference_ci95']:.4f}",
                f"{r['heuristic_wins']} / {len(seeds)}",
                sum(v for k, v in r["separation_statuses"].items() if k not in ("commanded", "")),
                f"{r['ms_per_step']:.2f}",
            )
            for r in rows
        ],
    )
    lines = [
        "# RisUavMultiUav-v0: the cyclic hover heuristic against random actions",
        "",
        *provenance_markdown(record),
        "",
        f"{len(seeds)} validation draws (seeds {seeds[0]} to {seeds[-1]}), max-min, the default users and lanes.",
        "The heuristic is `baselines.multi_uav`; the random policy draws each action uniformly from the Box.",
        "'Slots not as commanded' counts the heuristic's slots, over all draws, in which the separation's",
        "projection (`multi_uav.separate`) changed its moves. ms/step is the heuristic's wall time per slot",
        "(making the env and planning included) on this machine, shared with other work.",
        "",
        *table,
        "",
    ]
    write_text(md_path, "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(standalone(f"python {sys.argv[0]}", configure, run, description=__doc__.splitlines()[0]))

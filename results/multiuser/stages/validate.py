"""Multi-user clones against the cyclic hover heuristic on VALIDATION draws (seeds 10000-29999).

``python results/multiuser/stages/validate.py --T 200 --first 10000 --draws 30 --model NAME=PATH ...
--out FILE.json``: every model flies every draw (``agents.evaluate.fly_schedule``); each draw's
heuristic (``baselines.multiuser.hover_heuristic``, best of the U! orders) and, with ``--bcd``,
BCD-SCA are solved; "NAME, schedule repaired" is the model's trajectory with its flown schedule
repaired by ``baselines.multiuser.improve_schedule`` (what its trajectory is worth with a balanced
schedule). The record holds each draw's min rate per method and the paired ratio of
each model to the heuristic (mean, 95% bootstrap CI, worst, draws below). The seeds must lie in
the validation range: the test range (>= 1_000_000) is never read here.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

VALIDATION = (10_000, 30_000)


def baselines_of(T: float, seed: int, bcd: bool) -> dict[str, float]:
    from baselines.multiuser import bcd_sca, hover_heuristic

    flight = _flight(T, seed)
    out = {"heuristic": hover_heuristic(flight).min_rate}
    if bcd:
        out["BCD-SCA"] = bcd_sca(flight).min_rate
    return out


def repaired(T: float, seeds: list[int], info: dict[str, Any]) -> list[float]:
    """The min rate of each flown trajectory with its schedule repaired by ``improve_schedule``."""
    from agents.imitation import hindsight_schedules

    trajectories = np.asarray(info["trajectory"])
    schedules = hindsight_schedules("RisUavMultiUser-v0", {"T": T}, seeds, (trajectories, np.asarray(info["schedule"])))
    out = []
    for seed, q, schedule in zip(seeds, trajectories, schedules, strict=True):
        out.append(float(_flight(T, seed).user_rates(q, schedule).min()))
    return out


def _flight(T: float, seed: int) -> Any:
    import gymnasium as gym

    import ris_uav_env  # noqa: F401  (registers the ids)
    from baselines.multiuser import Flight, draw

    env = gym.make("RisUavMultiUser-v0", T=T).unwrapped
    return Flight(env.scenario, env.users, draw(seed, env.scenario, env.users))


def main(argv: list[str] | None = None) -> int:
    import torch

    from agents.evaluate import fly_schedule
    from agents.policy import load_policy
    from baselines.stats import bootstrap_ci
    from ris_uav_env.records import provenance, write_json

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--T", type=float, required=True)
    parser.add_argument("--first", type=int, required=True, help="first validation seed")
    parser.add_argument("--draws", type=int, required=True)
    parser.add_argument("--model", action="append", default=[], help="NAME=PATH of a packed zip (repeatable)")
    parser.add_argument("--bcd", action="store_true", help="also solve BCD-SCA on every draw")
    parser.add_argument("--repair", action="store_true", help="also score each model's schedule repaired")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    seeds = list(range(args.first, args.first + args.draws))
    if args.draws < 1 or seeds[0] < VALIDATION[0] or seeds[-1] >= VALIDATION[1]:
        parser.error(f"seeds {seeds[0]}..{seeds[-1]} leave the validation range [{VALIDATION[0]}, {VALIDATION[1]})")
    torch.set_num_threads(1)
    env_kwargs = {"T": args.T}
    rates: dict[str, list[float]] = {}
    began = time.perf_counter()
    for entry in args.model:
        name, _, path = entry.partition("=")
        info, _ = fly_schedule(load_policy(path), "RisUavMultiUser-v0", env_kwargs, seeds)
        rates[name] = [float(v) for v in info["objective"]]
        if args.repair:
            rates[f"{name}, schedule repaired"] = repaired(args.T, seeds, info)
    for seed in seeds:
        for name, value in baselines_of(args.T, seed, args.bcd).items():
            rates.setdefault(name, []).append(float(value))
    heuristic = np.array(rates["heuristic"])
    summary: dict[str, Any] = {}
    for name, values in rates.items():
        ratio = np.array(values) / heuristic
        summary[name] = {
            "mean_min_rate": float(np.mean(values)),
            "ratio_to_heuristic_mean": float(ratio.mean()),
            "ratio_to_heuristic_ci95": bootstrap_ci(ratio),
            "ratio_to_heuristic_worst": float(ratio.min()),
            "draws_below_heuristic": int(np.sum(ratio < 1 - 1e-9)),
        }
        if "BCD-SCA" in rates:
            summary[name]["ratio_to_bcd_mean"] = float(np.mean(np.array(values) / np.array(rates["BCD-SCA"])))
    record = {
        **provenance(),
        "T": args.T,
        "seeds": [seeds[0], seeds[-1]],
        "summary": summary,
        "min_rates": rates,
        "wall_time_s": time.perf_counter() - began,
    }
    write_json(args.out, record)
    for name, s in summary.items():
        print(name, {k: v for k, v in s.items()})
    return 0


if __name__ == "__main__":
    sys.exit(main())

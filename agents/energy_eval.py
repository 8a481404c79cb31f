"""``python -m agents.energy_eval``: energy-efficiency policies beside Dinkelbach-SCA and the heuristics.

Reads a record of ``python -m baselines.energy_scores`` (Dinkelbach-SCA and the heuristics on
seeded draws of ``RisUav-v0`` with ``objective="energy_efficiency"``), flies every ``--model``
on the same draws (``reset(seed=s)`` of ``RisUavVectorEnv`` with the model's env kwargs, one
batched deterministic ``predict`` per slot), and writes ``<out>.json`` and ``<out>.md``: per
method its mean EE (bit/Hz/J) and its ratio to Dinkelbach-SCA per draw (mean, 95% bootstrap
CI, worst), R-bar (bps/Hz) and energy (J); per draw every method's numbers; and the flown
trajectory of the first draw (for ``baselines.energy_figures``). Each flight's EE is
recomputed from its trajectory (``baselines.energy.efficiency``); every flight must meet
constraint (1), and whether it meets the acceleration bound is recorded (``within_a_max``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ris_uav_env.records import (
    check_writable,
    markdown_table,
    provenance,
    provenance_markdown,
    standalone,
    write_json,
    write_text,
)

TRAINING_ENVS = ("RisUav-v0", "ris_uav_env:RisUav-v0", "baselines.energy_penalty:RisUavEnergyPenalty-v0")
"""The envs a policy scored here may have been trained on; every one is flown on RisUav-v0 with
the policy's env kwargs (``baselines.energy_penalty`` only changes the training reward)."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scores", type=Path, required=True, help="a record of python -m baselines.energy_scores")
    parser.add_argument("--model", type=Path, action="append", required=True, help="a policy zip (repeatable)")
    parser.add_argument("--name", action="append", default=None, help="table name of each --model")
    parser.add_argument("--out", type=Path, required=True, help="output stem: writes <out>.json and <out>.md")
    parser.add_argument(
        "--partial", action="store_true", help="score the draws an unfinished --scores run has done (said in the table)"
    )


def fly(path: Path, scenario: Any, seeds: list[int]) -> tuple[dict[str, Any], list[Any]]:
    """Fly the policy at ``path`` on ``seeds``: its env kwargs (checked to be the energy
    objective at ``scenario.T``) and the flown trajectories (N, 2) in m."""
    from agents.policy import load_policy
    from ris_uav_env.vector import RisUavVectorEnv

    policy = load_policy(path)
    env_id = policy.metadata.get("env_id")
    kwargs = dict(policy.metadata.get("env_kwargs", {}))
    if env_id not in TRAINING_ENVS or kwargs.get("objective") != "energy_efficiency":
        raise ValueError(f"{path}: trained on {env_id} with {kwargs}; expected RisUav-v0, objective=energy_efficiency")
    T = float(kwargs.pop("T", 740.0))
    if T != scenario.T:
        raise ValueError(f"{path}: trained at T = {T:g} s; the scores are at T = {scenario.T:g} s")
    envs = RisUavVectorEnv(num_envs=len(seeds), scenario=scenario, **kwargs)
    obs, _ = envs.reset(seed=list(seeds))
    for _ in range(scenario.N):
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, _, info = envs.step(action)
    if not np.all(terminated):
        raise RuntimeError("the vector env did not end its flights after N steps")
    return {"env_id": env_id, "env_kwargs": policy.metadata.get("env_kwargs", {})}, list(info["trajectory"])


def run(args: argparse.Namespace) -> int:
    from baselines import energy
    from baselines.energy_scores import DINKELBACH
    from baselines.feasibility import is_feasible
    from baselines.stats import bootstrap_ci
    from ris_uav_env.energy import acceleration_excess
    from ris_uav_env.phases import draw_flight
    from ris_uav_env.scenario import Scenario

    names = args.name if args.name is not None else [p.stem for p in args.model]
    if len(names) != len(args.model):
        raise ValueError(f"{len(names)} --name for {len(args.model)} --model")
    scores = json.loads(args.scores.read_text())
    if not scores.get("complete") and not args.partial:
        raise ValueError(f"{args.scores}: the scores run is not complete (--partial scores the draws it has done)")
    check_writable(args.out.parent)
    sc = Scenario(T=scores["T"])
    draws = scores["draws"]
    planned = len(scores["seeds"])
    seeds = [int(d["seed"]) for d in draws]
    if seeds != [int(s) for s in scores["seeds"][: len(seeds)]]:
        raise ValueError(f"{args.scores}: its draws are not the first of its seeds")
    beats = sum(bool(d["beats_all"]) for d in draws)
    bound = draws[0]["a_max"]
    models: dict[str, Any] = {}
    first: dict[str, Any] = {}
    for name, path in zip(names, args.model, strict=True):
        setting, trajectories = fly(path, sc, seeds)
        models[name] = {"path": str(path), **setting}
        for d, seed, q in zip(draws, seeds, trajectories, strict=True):
            if not is_feasible(sc, q):
                raise RuntimeError(f"{name}, seed {seed}: the flight leaves constraint (1)")
            channel, _ = draw_flight(sc, seed)
            ee, rate, total = energy.efficiency(sc, channel, q)
            d["methods"][name] = {
                "energy_efficiency": ee,
                "average_rate": rate,
                "energy_total": total,
                "acceleration_excess": acceleration_excess(q, sc.q_F, sc.delta_t, bound),
                "within_a_max": energy.is_flyable(sc, q, bound),
            }
        first[name] = trajectories[0]
    methods = list(draws[0]["methods"])
    best = np.array([d["methods"][DINKELBACH]["energy_efficiency"] for d in draws])
    summary: dict[str, Any] = {}
    for name in methods:
        ee = np.array([d["methods"][name]["energy_efficiency"] for d in draws])
        ratio = ee / best
        summary[name] = {
            "mean_energy_efficiency": float(ee.mean()),
            "ratio_mean": float(ratio.mean()),
            "ratio_ci95": bootstrap_ci(ratio),
            "ratio_worst": float(ratio.min()),
            "draws_at_least_0.99": int(np.sum(ratio >= 0.99)),
            "flights_within_a_max": int(sum(d["methods"][name].get("within_a_max", True) for d in draws)),
            "worst_acceleration_excess": max(d["methods"][name].get("acceleration_excess", 0.0) for d in draws),
            "mean_average_rate": float(np.mean([d["methods"][name]["average_rate"] for d in draws])),
            "mean_energy_total": float(np.mean([d["methods"][name]["energy_total"] for d in draws])),
        }
    record = {
        "meta": provenance(args.command_line),
        "scores": {"path": str(args.scores), "meta": scores["meta"]},
        "T": sc.T,
        "seed_range": scores["seed_range"],
        "seeds": seeds,
        "planned_draws": planned,
        "a_max": bound,
        "models": models,
        "summary": summary,
        "draws": draws,
        "first_draw_trajectories": first,
    }
    write_json(args.out.with_suffix(".json"), record)
    rows = [
        [
            name,
            f"{s['mean_energy_efficiency']:.4e}",
            f"{s['ratio_mean']:.4f}",
            f"[{s['ratio_ci95'][0]:.4f}, {s['ratio_ci95'][1]:.4f}]",
            f"{s['ratio_worst']:.4f}",
            f"{s['draws_at_least_0.99']} / {len(draws)}",
            f"{s['mean_average_rate']:.4f}",
            f"{s['mean_energy_total']:.0f}",
            f"{s['flights_within_a_max']} / {len(draws)}",
        ]
        for name, s in summary.items()
    ]
    lines = [
        f"# Energy efficiency at T = {sc.T:g} s: policies, Dinkelbach-SCA and heuristics",
        "",
        f"RisUav-v0, objective energy_efficiency, a_max = {bound:g} m/s^2, {len(draws)} {scores['seed_range']} draws "
        f"(seeds {seeds[0]} .. {seeds[-1]}); EE in bit/Hz/J, recomputed from each flown trajectory. Ratio: EE / EE of "
        "Dinkelbach-SCA on the same draw, its mean with a 95% percentile-bootstrap CI, and the worst draw. "
        "'within a_max': flights that meet the acceleration bound (the env's projection lets the bound yield "
        "where a UAV leaves too late for qF; such a flight is scored but breaks the physical model). "
        f"Dinkelbach-SCA beats every heuristic on {beats} of {len(draws)} draws."
        + ("" if len(draws) == planned else f" PARTIAL: {len(draws)} of the {planned} planned draws were scored."),
        "",
        *markdown_table(
            [
                "method",
                "EE, mean",
                "ratio, mean",
                "95% CI",
                "worst",
                "draws >= 0.99",
                "R-bar (bps/Hz)",
                "E (J)",
                "within a_max",
            ],
            rows,
        ),
        "",
        "Policies: " + ", ".join(f"{n} = `{m['path']}`" for n, m in models.items()) + ".",
        f"Baselines: `{args.scores}` ({scores['meta']['command']}, {scores['meta']['date_utc']}).",
        "",
        *provenance_markdown(record["meta"]),
    ]
    write_text(args.out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines[4 : 6 + len(rows)]))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.energy_eval``."""
    return standalone("python -m agents.energy_eval", configure, run, argv, __doc__)


if __name__ == "__main__":
    sys.exit(main())

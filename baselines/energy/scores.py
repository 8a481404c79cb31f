"""``ris-uav compare --env RisUav-v0 --env-kwargs objective=energy_efficiency``: Dinkelbach-SCA
and the three heuristics on seeded draws (the "energy" compare family of ``baselines.settings``).

For each ``--T`` (s) and each draw ``reset(seed=s)`` of that env (the channel of
``draw_flight(scenario, s)``; the scenario of the env kwargs, ``scenario_of``: a_max = 5 m/s^2
unless ``a_max=...``): EE (bit/Hz/J), R-bar (bps/Hz) and total energy (J) of
``dinkelbach_sca`` and of each heuristic, and whether Dinkelbach-SCA beats every heuristic
on that draw (recorded per draw and in the summary). The draws are ``--draws`` of
``--seed-range`` (``ris_uav_env.seeds``: validation to choose on, test for the final score).
Each T's record, ``scores_T<T>_<range>.json`` under ``--out``, is rewritten after every draw
(atomically), so a long run shows its progress, and ``--resume`` continues a stopped run's
records (their scored draws kept, the rest scored; the earlier runs' provenance kept under
``earlier_runs``); the trained policies' scores are added beside one by ``ris-uav evaluate``'s
"energy" family.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines import energy
from ris_uav_env.phases import draw_flight
from ris_uav_env.records import add_overwrite_argument, check_writable, claim_outputs, provenance, write_json
from ris_uav_env.scenario import Scenario, field_names
from ris_uav_env.seeds import add_seed_range_argument, scored_seeds

DINKELBACH = "Dinkelbach-SCA"
METHOD_NAMES = {"straight": "straight line", "hover": "fly-hover-fly", "loiter": "fly-loiter-fly"}
"""Display names of ``energy.HEURISTICS``, the same in every table and figure."""


def score_draw(scenario: Scenario, seed: int, a_max: float | str | None = energy.FROM_SCENARIO) -> dict[str, Any]:
    """Every method on the draw of ``reset(seed=seed)``: per method its EE (bit/Hz/J), R-bar
    (bps/Hz), energy (J) and wall time (s); and ``beats_all``."""
    channel, _ = draw_flight(scenario, seed)
    results = {DINKELBACH: energy.dinkelbach_sca(scenario, channel, a_max=a_max)}
    for key, method in energy.HEURISTICS.items():
        results[METHOD_NAMES[key]] = method(scenario, channel, a_max=a_max)
    bound = energy.acceleration_bound(scenario, a_max)
    for name, r in results.items():
        if not energy.is_flyable(scenario, r.trajectory, bound):
            raise RuntimeError(f"seed {seed}: {name}'s trajectory leaves constraint (1) or a_max = {bound}")
    best = results[DINKELBACH].energy_efficiency
    return {
        "seed": seed,
        "a_max": bound,
        "methods": {
            name: {
                "energy_efficiency": r.energy_efficiency,
                "average_rate": r.average_rate,
                "energy_total": r.energy_total,
                "wall_time_s": r.wall_time_s,
                "status": r.status,
            }
            for name, r in results.items()
        },
        "beats_all": all(best > r.energy_efficiency for name, r in results.items() if name != DINKELBACH),
    }


def summary(draws: list[dict[str, Any]]) -> dict[str, Any]:
    """Per method: mean EE and the ratio to Dinkelbach-SCA per draw (mean, min); and the count
    of draws where Dinkelbach-SCA beats every heuristic."""
    names = list(draws[0]["methods"])
    ee = {name: np.array([d["methods"][name]["energy_efficiency"] for d in draws]) for name in names}
    return {
        "draws": len(draws),
        "beats_all": sum(bool(d["beats_all"]) for d in draws),
        "methods": {
            name: {
                "mean_energy_efficiency": float(values.mean()),
                "ratio_to_dinkelbach_mean": float((values / ee[DINKELBACH]).mean()),
                "ratio_to_dinkelbach_min": float((values / ee[DINKELBACH]).min()),
            }
            for name, values in ee.items()
        },
    }


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--T", type=float, nargs="+", default=[740.0], help="flight times, s (default 740)")
    parser.add_argument("--draws", type=int, default=100, help="draws per T (default 100)")
    parser.add_argument("--first", type=int, default=0, help="index of the first draw in the range (default 0)")
    add_seed_range_argument(parser)
    parser.add_argument(
        "--out", type=Path, required=True, help="output folder: one record scores_T<T>_<seed range>.json per T"
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the records at --out (same T, draws and a_max): keep their draws, score the rest",
    )
    add_overwrite_argument(parser)


def scenario_of(env_kwargs: dict[str, Any], T: float) -> Scenario:
    """The scenario at ``T`` (s) that the energy setting's env kwargs make: ``objective`` (the
    setting's), ``a_max`` (m/s^2; default the objective's 5) and any other field of ``Scenario``.

    Raises:
        ValueError: one line, for another kwarg or a field the report sweeps (T).
    """
    fields = {k: v for k, v in env_kwargs.items() if k != "objective"}
    unknown = sorted(set(fields) - set(field_names()) | set(fields) & {"T"})
    if unknown:
        raise ValueError(
            f"--env-kwargs {', '.join(unknown)}: the energy report takes objective, a_max and the scenario's fields"
            " but T (--T)"
        )
    return Scenario(**fields, T=T)


def _resumed(path: Path, T: float, seed_range: str, seeds: list[int], a_max: float) -> dict[str, Any]:
    """The record of a stopped run at ``path``, checked to be one of the same draws."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"--resume: cannot read {path}: {exc}") from exc
    draws = record.get("draws", [])
    same = (
        record.get("T") == T
        and record.get("seed_range") == seed_range
        and record.get("seeds") == seeds
        and all(d.get("a_max") == a_max for d in draws)
        and [d.get("seed") for d in draws] == seeds[: len(draws)]
    )
    if not same:
        raise ValueError(f"--resume: {path} is not a record of these draws (T, seed range, seeds or a_max differ)")
    return record


def record_path(out: Path, T: float, seed_range: str) -> Path:
    """The record of the draws at ``T`` (s) of ``seed_range`` under ``out``."""
    return out / f"scores_T{T:g}_{seed_range}.json"


def run(args: argparse.Namespace) -> int:
    scenarios = [scenario_of(args.env_kwargs, T) for T in args.T]
    # ``a_max=None`` flies unbounded, as the env does; otherwise the scenario's or the objective's bound.
    a_max = None if "a_max" in args.env_kwargs and args.env_kwargs["a_max"] is None else energy.FROM_SCENARIO
    seeds = scored_seeds(args.seed_range, args.draws, args.first)
    paths = [record_path(args.out, sc.T, args.seed_range) for sc in scenarios]
    if args.resume:
        check_writable(args.out)
    else:
        claim_outputs(paths, args.overwrite)
    meta = provenance(args.command_line)
    for sc, path in zip(scenarios, paths, strict=True):
        draws: list[dict[str, Any]] = []
        earlier: list[dict[str, Any]] = []
        spent = 0.0
        if args.resume and path.exists():
            old = _resumed(path, sc.T, args.seed_range, seeds, energy.acceleration_bound(sc, a_max))
            draws = old["draws"]
            earlier = [*old.get("earlier_runs", []), old["meta"]]
            spent = old["wall_time_s"]
        began = time.perf_counter()
        for seed in seeds[len(draws) :]:
            draws.append(score_draw(sc, seed, a_max))
            record = {
                "meta": meta,
                **({"earlier_runs": earlier} if earlier else {}),
                "T": sc.T,
                "seed_range": args.seed_range,
                "seeds": seeds,
                "complete": len(draws) == len(seeds),
                "wall_time_s": spent + time.perf_counter() - began,
                "summary": summary(draws),
                "draws": draws,
            }
            write_json(path, record)
            d = draws[-1]["methods"]
            scores = ", ".join(f"{k} {v['energy_efficiency']:.4e}" for k, v in d.items())
            print(f"T {sc.T:g}, seed {seed}: EE {scores}", flush=True)
        print(f"wrote {path}")
    return 0

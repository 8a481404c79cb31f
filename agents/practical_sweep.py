"""``python -m agents.practical_sweep``: the agent's curve of the practical-RIS sweep, beside the
baselines' (``baselines/practical_sweep.py``, whose record it reads), the record behind the sweep's
figure in docs/results/practical-ris.md.

The protocol. At every (beta_min, alpha) point of the sweep the agent is a policy trained on training
draws of that point's env, at the sweep's T: a clone (``ris-uav imitate``, the "practical hover" family
with the expected-rate target) whose metadata names that env, one per point, found among the
``--clones`` folders by its metadata. The choice between it and the ``--also`` policies (the shipped
clone, trained at the paper's fit and T = 740 s only, by default) is made per point on
``--validation-draws`` validation draws (largest mean R-bar); the chosen one is scored once on the
sweep record's test draws, the same draws as the baselines', whose numbers are copied from that record.
Every policy flies the point's env (``RisUav-v0`` with ``phase_mode="practical"``, ``beta_min``,
``beta_alpha``, ``T``), and its R-bar is ``average_rate`` of the flown trajectory under the point's phase
model, as the baselines' are.

The committed record (about 1 CPU-minute)::

    python -m agents.practical_sweep --sweep results/practical/practical.json \\
        --clones results/practical/sweep-clones --validation-draws 16 --out results/practical/agent-sweep

It writes practical.json (the sweep's draws with the agent's numbers added, the validation choice, the
provenance of both commands), practical.md (the tables) and practical.png (the figure) under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.policy import load_policy
from baselines.compare import PolicyMethod
from baselines.practical_sweep import CURVES, figure, markdown, summary
from ris_uav_env import Scenario, draw_flight
from ris_uav_env.phases import average_rate, make_phase_model
from ris_uav_env.practical import PAPER_ALPHA, PAPER_BETA_MIN
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    markdown_table,
    provenance,
    standalone,
    write_json,
    write_text,
)
from ris_uav_env.seeds import TEST, test_seeds, validation_seeds

AGENT = "DAgger, expected-rate point"
"""The agent's method name, that of the practical clone's own records (results/practical/clone-test)."""
AT_THE_POINT = "trained at the point"
SHIPPED = Path("agents/pretrained/ppo-RisUav-v0-practical.zip")
DEFAULT_T = 740.0
"""``Scenario``'s T, s: that of a clone whose metadata names no T."""


def trained_at(policy: Any) -> tuple[float, float, float, float]:
    """(T s, beta_min, alpha, phi rad) of the env a policy was trained on, from its metadata."""
    kwargs = policy.metadata.get("env_kwargs", {})
    if kwargs.get("phase_mode") != "practical":
        raise ValueError(f"trained on phase_mode = {kwargs.get('phase_mode')!r}, not the practical RIS")
    phi = make_phase_model("practical", beta_phi=kwargs.get("beta_phi")).reflection.phi
    return (
        float(kwargs.get("T", DEFAULT_T)),
        float(kwargs.get("beta_min", PAPER_BETA_MIN)),
        float(kwargs.get("beta_alpha", PAPER_ALPHA)),
        float(phi),
    )


def same_env(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return bool(np.allclose(a, b, rtol=1e-12, atol=0.0))


def clones_by_point(folder: Path) -> dict[tuple[float, ...], tuple[Path, Any]]:
    """Every ``folder/*/model.zip``, keyed by ``trained_at``; two clones of one env are refused."""
    found: dict[tuple[float, ...], tuple[Path, Any]] = {}
    paths = sorted(folder.glob("*/model.zip"))
    if not paths:
        raise ValueError(f"--clones {folder}: no */model.zip there")
    for path in paths:
        policy = load_policy(path)
        try:
            key = trained_at(policy)
        except ValueError as exc:
            raise ValueError(f"--clones {path}: {exc}") from None
        for other in found:
            if same_env(key, other):
                raise ValueError(f"--clones {path} and {found[other][0]}: two clones of one env")
        found[key] = (path, policy)
    return found


def clone_at(clones: dict[tuple[float, ...], tuple[Path, Any]], env: tuple[float, ...]) -> tuple[Path, Any]:
    """The clone trained at ``env`` (T, beta_min, alpha, phi); ``ValueError`` naming it where none is."""
    for key, clone in clones.items():
        if same_env(key, env):
            return clone
    T, beta_min, alpha, phi = env
    raise ValueError(
        f"--clones: no clone trained at T = {T:g} s, beta_min = {beta_min:g}, alpha = {alpha:g},"
        f" phi = {phi / np.pi:g} pi (train one with ris-uav imitate --env-kwargs phase_mode=practical"
        f" T={T:g} beta_min={beta_min:g} beta_alpha={alpha:g})"
    )


def agent_rate(policy: Any, scenario: Scenario, seed: int, beta_min: float, alpha: float, phi: float) -> float:
    """R-bar (bps/Hz) of ``policy`` flown on draw ``seed`` of the practical env of (beta_min, alpha, phi)."""
    channel, _ = draw_flight(scenario, seed)
    method = PolicyMethod(
        policy,
        AGENT,
        env_kwargs={"T": scenario.T, "beta_min": beta_min, "beta_alpha": alpha, "beta_phi": phi},
        phase_mode="practical",
    )
    model = make_phase_model("practical", beta_min=beta_min, beta_phi=phi, beta_alpha=alpha)
    return average_rate(scenario, channel, method.trajectory(scenario, channel), model)


def point_of(point: dict) -> tuple[float, float]:
    """(beta_min, alpha) of a sweep record's point."""
    if point["sweep"] == "beta_min":
        return float(point["value"]), PAPER_ALPHA
    return PAPER_BETA_MIN, float(point["value"])


def add_agent(
    sweep: dict,
    candidates_at: Any,
    validation: list[int],
    log: Any = print,
) -> tuple[list[dict], dict[str, Any]]:
    """The sweep record's draws with the agent's R-bar added at every point, and the validation record.

    ``candidates_at(beta_min, alpha)`` lists the (label, path, policy) candidates of a point; each flies
    the ``validation`` draws, the one of largest mean R-bar there is scored on the sweep's draws. A
    point that appears in both sweeps (the paper's fit) is chosen and flown once."""
    scenario = Scenario(T=float(sweep["T"]))
    phi = float(sweep["beta_phi"])
    chosen: dict[tuple[float, float], dict[str, Any]] = {}
    draws = json.loads(json.dumps(sweep["per_draw"]))
    for i, point in enumerate(sweep["per_draw"][0]["points"]):
        beta_min, alpha = point_of(point)
        if (beta_min, alpha) not in chosen:
            scores = []
            for label, path, policy in candidates_at(beta_min, alpha):
                rates = [agent_rate(policy, scenario, s, beta_min, alpha, phi) for s in validation]
                scores.append(
                    {"candidate": label, "model": str(path), "mean": float(np.mean(rates)), "per_draw": rates}
                )
                log(f"beta_min {beta_min:g}, alpha {alpha:g}: {label} {scores[-1]['mean']:.4f} on validation")
            best = max(range(len(scores)), key=lambda k: scores[k]["mean"])
            policy = candidates_at(beta_min, alpha)[best][2]
            test = [agent_rate(policy, scenario, d["seed"], beta_min, alpha, phi) for d in draws]
            chosen[(beta_min, alpha)] = {
                "beta_min": beta_min,
                "alpha": alpha,
                "validation": scores,
                "chosen": scores[best]["candidate"],
                "model": scores[best]["model"],
                "test": test,
            }
            log(f"beta_min {beta_min:g}, alpha {alpha:g}: {scores[best]['candidate']} {np.mean(test):.4f} on test")
        for k, d in enumerate(draws):
            d["points"][i][AGENT] = chosen[(beta_min, alpha)]["test"][k]
    return draws, {f"beta_min={b:g},alpha={a:g}": v for (b, a), v in chosen.items()}


def notes(record: dict) -> list[str]:
    """The protocol and the validation choice, markdown lines of ``practical.md``."""
    sweep = record["sweep_record"]
    rows = []
    for entry in record["validation"].values():
        for score in entry["validation"]:
            rows.append(
                [
                    f"{entry['beta_min']:g}",
                    f"{entry['alpha']:g}",
                    score["candidate"],
                    f"`{score['model']}`",
                    f"{score['mean']:.4f}",
                    "yes" if score["candidate"] == entry["chosen"] else "",
                ]
            )
    return [
        f"The baselines' numbers are copied from `{record['sweep_path']}`, written by `{sweep['command']}`"
        f" ({sweep['date_utc']}, `{sweep['machine']['uname']}`, {sweep['machine']['nproc']} CPUs).",
        "",
        f"{AGENT}: at every point, the clone trained on training draws of that point's env at T = {record['T']:g} s"
        " (`ris-uav imitate`, expected-rate target; its run.json) or another candidate below, whichever has the"
        f" larger mean R-bar on {len(record['validation_seeds'])} validation draws (seeds"
        f" {record['validation_seeds'][0]}..{record['validation_seeds'][-1]}); the chosen one scored once on the"
        " test draws above. Every policy flies the point's practical env.",
        "",
        "### The validation choice",
        "",
        *markdown_table(["beta_min", "alpha", "candidate", "model", "R-bar, validation (bps/Hz)", "chosen"], rows),
        "",
    ]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sweep", type=Path, required=True, help="the baselines' sweep record (practical.json)")
    parser.add_argument("--clones", type=Path, required=True, help="folder of one clone folder per point")
    parser.add_argument(
        "--also",
        type=Path,
        action="append",
        default=None,
        help=f"a policy zip flown at every point as a candidate (repeatable; default {SHIPPED})",
    )
    parser.add_argument("--validation-draws", type=int, default=8, help="validation draws of the choice (default 8)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (practical.json, .md, .png)")
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    sweep = json.loads(args.sweep.read_text())
    if tuple(sweep.get("curves", CURVES)) != CURVES:
        raise ValueError(f"--sweep {args.sweep}: expected the baselines' record, it has curves {sweep['curves']}")
    if sweep["seed_range"] != "test" or sweep["seeds"] != test_seeds(sweep["draws"], sweep["seeds"][0] - TEST.start):
        raise ValueError(f"--sweep {args.sweep}: expected a record of test draws (the agent is scored once, there)")
    if args.validation_draws < 1:
        raise ValueError(f"--validation-draws {args.validation_draws}: expected >= 1")
    clones = clones_by_point(args.clones)
    also = []
    for path in args.also if args.also is not None else [SHIPPED]:
        policy = load_policy(path)
        try:
            T_s, beta_min, alpha, _ = trained_at(policy)
        except ValueError as exc:
            raise ValueError(f"--also {path}: {exc}") from None
        also.append((f"trained at T = {T_s:g} s, beta_min = {beta_min:g}, alpha = {alpha:g}", path, policy))
    T, phi = float(sweep["T"]), float(sweep["beta_phi"])
    outputs = claim_outputs([args.out / f"practical.{ext}" for ext in ("json", "md", "png")], args.overwrite)

    def candidates_at(beta_min: float, alpha: float) -> list[tuple[str, Path, Any]]:
        return [(AT_THE_POINT, *clone_at(clones, (T, beta_min, alpha, phi))), *also]

    for point in sweep["per_draw"][0]["points"]:
        candidates_at(*point_of(point))  # every clone there before anything is flown
    validation = validation_seeds(args.validation_draws)
    began, load_start = time.perf_counter(), os.getloadavg()
    draws, chosen = add_agent(sweep, candidates_at, validation)
    curves = (*CURVES, AGENT)
    record = {
        **provenance(getattr(args, "command_line", None)),
        "sweep_path": str(args.sweep),
        "sweep_record": {k: sweep[k] for k in ("command", "date_utc", "machine")},
        "curves": list(curves),
        **{k: sweep[k] for k in ("draws", "seed_range", "seeds", "T", "M", "beta_phi")},
        "validation_seeds": validation,
        "validation": chosen,
        "wall_s": time.perf_counter() - began,
        "load_average": {"start": list(load_start), "end": list(os.getloadavg())},
        "summary": summary(draws, curves),
        "per_draw": draws,
    }
    record["notes"] = notes(record)
    write_json(outputs[0], record)
    write_text(outputs[1], markdown(record))
    figure(record, outputs[2])
    print(f"wrote {', '.join(str(p) for p in outputs)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return standalone("python -m agents.practical_sweep", configure, run, argv, description=__doc__.splitlines()[0])


if __name__ == "__main__":
    raise SystemExit(main())

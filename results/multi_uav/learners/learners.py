"""Multi-agent learners from RLlib (``agents.marl``: IPPO, parameter-shared PPO and MAPPO, or those
of ``--variants``) against the cyclic hover heuristic and BCD-SCA (``baselines.multi_uav_bcd``) on
the same draws of ``RisUavMultiUav-v0``'s PettingZoo env.

Each variant trains with the same seed and budget (``--iterations`` PPO iterations of
``--episodes-per-batch`` flights on training draws), then flies its policy on ``--draws`` validation
draws (``ris_uav_env.seeds.validation_seeds``) in two modes: acting by its Gaussians' means
(``mean``) and by samples of them drawn from a generator seeded by the draw (``sampled``, the
policy PPO trains). The (variant, mode) with the highest mean min rate there is the choice. With
``--test-draws n`` the chosen one (as trained, no retraining) is then scored once on the first n
test draws beside the heuristic and BCD-SCA. Every score is the env's ``info["objective"]`` at the
end of the flight: min_u Rbar_u, bps/Hz. The paired differences carry a 95% Student t interval over the draws.

    python results/multi_uav/learners/learners.py --iterations 40 --draws 8 --test-draws 8 \\
        --out results/multi_uav/learners
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents import marl
from baselines import multi_uav_bcd as mb
from baselines.multi_uav_report import LAYOUTS
from baselines.stats import t_half_width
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
from ris_uav_env.seeds import test_seeds, validation_seeds

MODES = {"mean": True, "sampled": False}
"""How a trained policy acts when scored: its Gaussians' means, or samples of them (seeded by the draw)."""
BASELINES = ("heuristic", "BCD-SCA")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--K", type=int, default=2, help="UAVs")
    parser.add_argument("--U", type=int, default=4, choices=sorted(LAYOUTS), help="users")
    parser.add_argument("--T", type=float, default=200.0, help="flight time, s")
    parser.add_argument(
        "--variants", nargs="+", choices=marl.VARIANTS, default=list(marl.VARIANTS), help="learners to train"
    )
    parser.add_argument("--iterations", type=int, default=40, help="PPO iterations per variant")
    parser.add_argument("--episodes-per-batch", type=int, default=8, help="flights per PPO iteration")
    parser.add_argument("--num-envs", type=int, default=8, help="envs sampled at once")
    parser.add_argument("--seed", type=int, default=0, help="RLlib seed (networks, sampling, env seeds)")
    parser.add_argument("--draws", type=int, default=8, help="validation draws (seeds from 10000)")
    parser.add_argument("--test-draws", type=int, default=0, help="test draws to score the choice on once")
    parser.add_argument("--num-cpus", type=int, default=2, help="CPUs of the local Ray")
    parser.add_argument("--out", type=Path, required=True, help="folder of the record")
    add_overwrite_argument(parser)


def _paired(a: list[float], b: list[float]) -> dict[str, float]:
    d = np.asarray(a) - np.asarray(b)
    return {"mean": float(d.mean()), "ci95": t_half_width(d), "wins": int(np.sum(d > 0))}


def baselines_on(seeds: list[int], env_kwargs: dict[str, Any]) -> dict[str, list[float]]:
    """The heuristic's and BCD-SCA's flown min rates on ``seeds``."""
    out: dict[str, list[float]] = {"heuristic": [], "BCD-SCA": []}
    for seed in seeds:
        d = mb.draw(seed, **env_kwargs)
        out["heuristic"].append(mb.heuristic(d).min_rate)
        out["BCD-SCA"].append(mb.bcd_sca(d).min_rate)
    return out


def _summary(scores: dict[str, list[float]], learner: str) -> dict[str, Any]:
    return {
        "mean": {name: float(np.mean(v)) for name, v in scores.items()},
        "ci95": {name: t_half_width(v) for name, v in scores.items()},
        f"{learner} / BCD-SCA": float(np.mean(scores[learner]) / np.mean(scores["BCD-SCA"])),
        f"{learner} - heuristic": _paired(scores[learner], scores["heuristic"]),
        f"{learner} - BCD-SCA": _paired(scores[learner], scores["BCD-SCA"]),
    }


def run(args: argparse.Namespace) -> int:
    """Train both variants, score them and write ``learners.json`` and ``learners.md`` under ``--out``."""
    json_path, md_path = claim_outputs([args.out / "learners.json", args.out / "learners.md"], args.overwrite)
    env_kwargs = {"K": args.K, "T": args.T, "users": [list(p) for p in LAYOUTS[args.U]]}
    seeds = validation_seeds(args.draws)
    validation: dict[str, list[float]] = {}
    training: dict[str, Any] = {}
    trained: dict[str, marl.Trained] = {}
    with marl.ray_session(args.num_cpus):
        for variant in dict.fromkeys(args.variants):
            trained[variant] = marl.train(
                variant,
                args.iterations,
                env_kwargs,
                seed=args.seed,
                episodes_per_batch=args.episodes_per_batch,
                num_envs=args.num_envs,
            )
            training[variant] = {"rows": trained[variant].rows, "wall_time_s": trained[variant].wall_time_s}
            for mode, deterministic in MODES.items():
                validation[f"{variant} {mode}"] = [
                    marl.fly_policy(trained[variant], s, deterministic=deterministic)["objective"] for s in seeds
                ]
        choice = max(validation, key=lambda name: float(np.mean(validation[name])))
        variant, mode = choice.split()
        began = time.perf_counter()
        validation.update(baselines_on(seeds, env_kwargs))
        baseline_s = time.perf_counter() - began
        test: dict[str, Any] | None = None
        if args.test_draws:
            tseeds = test_seeds(args.test_draws)
            chosen = trained[variant]
            flights = [marl.fly_policy(chosen, s, deterministic=MODES[mode], allow_test=True) for s in tseeds]
            scores = {choice: [info["objective"] for info in flights]}
            scores.update(baselines_on(tseeds, env_kwargs))
            test = {"seeds": tseeds, "scores": scores, **_summary(scores, choice)}
        for t in trained.values():
            t.stop()
    record = {
        **provenance(args.command_line),
        "env_kwargs": env_kwargs,
        "config": {k: getattr(args, k) for k in ("iterations", "episodes_per_batch", "num_envs", "seed", "num_cpus")},
        "training": training,
        "validation": {
            "seeds": seeds,
            "scores": validation,
            **{name: _summary(validation, name) for name in validation if name not in BASELINES},
        },
        "baselines_wall_time_s": baseline_s,
        "choice": choice,
        "test": test,
    }
    write_json(json_path, record)
    write_text(md_path, markdown(record))
    return 0


def _row(name: str, values: list[float], ref: dict[str, list[float]]) -> tuple[str, ...]:
    def paired(other: str) -> str:
        if other == name:
            return "-"
        d = _paired(values, ref[other])
        return f"{d['mean']:+.4f} ± {d['ci95']:.4f} ({d['wins']} / {len(values)} wins)"

    return (
        name,
        f"{np.mean(values):.4f} ± {t_half_width(values):.4f}",
        f"{np.mean(values) / np.mean(ref['BCD-SCA']):.3f}",
        paired("heuristic"),
        paired("BCD-SCA"),
    )


TITLES = {"ippo": "IPPO", "shared": "parameter-shared PPO", "mappo": "MAPPO"}
ROLES = {
    "ippo": "`ippo` one policy and critic per UAV",
    "shared": "`shared` one policy for both",
    "mappo": "`mappo` the shared policy with a centralised critic on the agent-specific global state",
}
COUNTS = {2: "two", 4: "four", 6: "six"}


def _listed(words: list[str]) -> str:
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} and {words[-1]}"


def markdown(record: dict[str, Any]) -> str:
    env, cfg, val = record["env_kwargs"], record["config"], record["validation"]
    header = ("method", "min rate (bps/Hz), mean ± 95% CI", "/ BCD-SCA", "- heuristic (paired)", "- BCD-SCA (paired)")
    scores = val["scores"]
    rows = [_row(name, values, scores) for name, values in scores.items()]
    runs = ", ".join(
        f"{v}: {t['rows'][-1]['env_steps']} env steps, {t['wall_time_s']:.0f} s" for v, t in record["training"].items()
    )
    lines = [
        f"# RisUavMultiUav-v0 (PettingZoo): RLlib {_listed([TITLES[v] for v in record['training']])} against the "
        "baselines",
        "",
        *provenance_markdown(record),
        "",
        f"K = {env['K']} UAVs, U = {len(env['users'])} users, T = {env['T']:g} s, max-min, orthogonal bands. "
        f"Learners: `agents.marl` (RLlib {record['machine']['versions'].get('ray', '?')} PPO, multi-agent API, "
        f"`ParallelPettingZooEnv`): {', '.join(ROLES[v] for v in record['training'])}. "
        f"Each trained {cfg['iterations']} iterations of {cfg['episodes_per_batch']} flights on training draws "
        f"({runs}), "
        "each scored acting by its Gaussians' means (`mean`) and by samples of them seeded by the draw "
        "(`sampled`, the policy PPO trains). Baselines: `baselines.multi_uav_bcd` (cyclic hover "
        "heuristic, BCD-SCA), flown through the env on the same draws. Paired differences: mean ± 95% t "
        "interval over the draws, and the draws the learner wins.",
        "",
        f"## Validation draws (seeds {val['seeds'][0]} to {val['seeds'][-1]}): the choice",
        "",
        *markdown_table(header, rows),
        "",
        f"Choice: **{record['choice']}**, the highest mean validation min rate of the "
        f"{COUNTS[2 * len(record['training'])]} learners.",
        "",
    ]
    test = record["test"]
    if test is not None:
        c = record["choice"]
        s = test["scores"]
        diff = test[f"{c} - heuristic"]
        met = (
            test[f"{c} / BCD-SCA"] >= 0.95
            and diff["mean"] - diff["ci95"] > 0
            and np.mean(s[c]) > np.mean(s["heuristic"])
        )
        lines += [
            f"## Test draws (seeds {test['seeds'][0]} to {test['seeds'][-1]}), scored once",
            "",
            *markdown_table(header, [_row(name, s[name], s) for name in (c, "heuristic", "BCD-SCA")]),
            "",
            f"Issue 34's target (>= 0.95 of BCD-SCA on average, above the heuristic with the 95% CI of the paired "
            f"difference above 0): {'met' if met else 'missed'}; {c} reaches {test[f'{c} / BCD-SCA']:.3f} of "
            f"BCD-SCA, and {c} - heuristic = {diff['mean']:+.4f} ± {diff['ci95']:.4f} bps/Hz.",
            "",
        ]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(standalone(f"python {sys.argv[0]}", configure, run, description=__doc__.splitlines()[0]))

"""``python -m agents.mobility_eval``: a policy trained among moving users against the baselines
of ``baselines.mobility`` (track, open loop, MPC), at several user speeds.

The policy flies the env it was trained on (its zip's id and keyword arguments) with
``user_speed`` set to each speed; on every draw ``reset(seed)`` gives the scenario, channel and
user path that the baselines get too, so every method faces the same motion. R-bar in bps/Hz;
compute per decision is the policy's forward pass (``Policy.predict``, one observation) and a
baseline's wall time over its N slots. Writes ``agent.json`` and ``agent.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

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
from ris_uav_env.seeds import add_seed_range_argument, scored_seeds

BASELINES = ("track", "open loop", "MPC")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", type=Path, required=True, help="the policy zip (ris-uav train)")
    parser.add_argument("--speeds", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.0, 5.0], help="user speeds, m/s")
    parser.add_argument("--draws", type=int, default=10, help="draws per speed (default %(default)s)")
    parser.add_argument("--mpc-k", type=int, default=1, help="MPC re-plan period, slots (default %(default)s)")
    add_seed_range_argument(parser)
    parser.add_argument("--out", type=Path, required=True, help="output folder (agent.json, agent.md)")
    add_overwrite_argument(parser)


def fly(policy: Any, env: Any, seed: int) -> tuple[float, float, Any]:
    """One flight of ``policy`` from ``reset(seed)``: its objective (R-bar), seconds per decision
    and the env (for the draw the baselines get)."""
    obs, _ = env.reset(seed=seed)
    total = 0.0
    spent = 0.0
    steps = 0
    done = False
    while not done:
        began = time.perf_counter()
        action, _ = policy.predict(obs, deterministic=True)
        spent += time.perf_counter() - began
        obs, reward, done, _, _ = env.step(action)
        total += float(reward)
        steps += 1
    return total / env.unwrapped.return_scale, spent / steps, env


def run(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import ris_uav_env  # noqa: F401  (registers the ids)
    from agents.policy import load_policy
    from baselines import mobility
    from baselines.stats import t_half_width

    json_path, md_path = claim_outputs([args.out / "agent.json", args.out / "agent.md"], args.overwrite)
    policy = load_policy(args.model)
    env_id = policy.metadata.get("env_id")
    env_kwargs = dict(policy.metadata.get("env_kwargs", {}))
    if "user_speed" not in env_kwargs:
        raise ValueError(f"{args.model} was not trained among moving users (no user_speed in its env arguments)")
    seeds = scored_seeds(args.seed_range, args.draws)
    methods = {"track": mobility.track, "open loop": mobility.open_loop}
    rows = []
    for speed in args.speeds:
        env = gym.make(env_id, **{**env_kwargs, "user_speed": speed})
        for seed in seeds:
            value, per_decision, env = fly(policy, env, seed)
            u: Any = env.unwrapped
            channel = u.channel if u.channels is None else u.channels
            row = {"speed": speed, "seed": seed, "agent": value, "agent_s_per_decision": per_decision}
            for name, method in methods.items():
                result = method(u.scenario, channel, u.user_path)
                row[name], row[f"{name}_s_per_decision"] = result.average_rate, result.time_per_decision_s
            result = mobility.mpc(u.scenario, channel, u.user_path, k=args.mpc_k)
            row["MPC"], row["MPC_s_per_decision"] = result.average_rate, result.time_per_decision_s
            rows.append(row)
            print(speed, seed, {k: round(v, 4) for k, v in row.items() if k in ("agent", *BASELINES)}, flush=True)
    record = {
        **provenance(args.command_line),
        "model": str(args.model),
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "seed_range": args.seed_range,
        "seeds": seeds,
        "mpc_k": args.mpc_k,
        "rows": rows,
    }
    write_json(json_path, record)
    table = []
    for speed in args.speeds:
        at = [r for r in rows if r["speed"] == speed]
        agent = np.array([r["agent"] for r in at])
        cells: list[Any] = [f"{speed:g}", f"{agent.mean():.4f} ± {t_half_width(agent):.4f}"]
        for name in BASELINES:
            values = np.array([r[name] for r in at])
            cells.append(f"{values.mean():.4f} ± {t_half_width(values):.4f}")
        mpc = np.array([r["MPC"] for r in at])
        wins = agent > mpc
        cells += [
            f"{agent.mean() / np.mean([r['track'] for r in at]):.3f}",
            f"{agent.mean() / mpc.mean():.3f}",
            f"{int(wins.sum())} of {len(at)}"
            + (f" (by {np.mean(agent[wins] / mpc[wins]) - 1:.1%})" if wins.any() else ""),
        ]
        table.append(cells)
    per_decision = {
        name: float(np.mean([r[f"{key}_s_per_decision"] for r in rows]))
        for name, key in (("agent", "agent"), ("track", "track"), ("open loop", "open loop"), ("MPC", "MPC"))
    }
    lines = [
        f"# A policy among moving users ({env_id}, {json.dumps(env_kwargs)}), {args.seed_range} draws",
        "",
        *provenance_markdown(record),
        "",
        f"Model {args.model}; {len(seeds)} {args.seed_range} draws per speed (seeds {seeds[0]} .. {seeds[-1]}),"
        f" Gauss-Markov users, fading frozen; MPC re-plans every {args.mpc_k} slot(s). R-bar in bps/Hz, mean and"
        " 95% t half-width.",
        "",
        *markdown_table(["speed (m/s)", "agent", *BASELINES, "agent / track", "agent / MPC", "agent above MPC"], table),
        "",
        "Compute per decision (s, this shared 2-core machine): "
        + ", ".join(f"{name} {value:.2e}" for name, value in per_decision.items())
        + f"; MPC / agent = {per_decision['MPC'] / per_decision['agent']:.0f}x.",
        "",
    ]
    write_text(md_path, "\n".join(lines))
    return 0


def main(argv: list[str] | None = None) -> int:
    return standalone("python -m agents.mobility_eval", configure, run, argv, description=__doc__)


if __name__ == "__main__":
    raise SystemExit(main())

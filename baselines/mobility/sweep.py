"""``ris-uav compare --env ID --env-kwargs user_speed=...``: the moving-users baselines against
the user speed (the "moving" compare family of ``baselines.settings``).

For every ``--speeds`` value v and each of ``--draws`` draws of ``--seed-range``, the env
``gym.make(ID, **env_kwargs, user_speed=v)`` is reset with the draw's seed, and open loop,
track, MPC and genie (``baselines.mobility.METHODS``) fly its scenario, channel and user path.
The env kwargs are the setting's (``T`` or ``T_range``, ``user_motion``, ``fading_corr``, a
layout's ranges); ``user_speed`` is each speed in turn. MPC re-plans every ``--mpc-k`` slots
(default: 1 for one user, 10 for several). Writes ``sweep.json`` (every draw's R-bar, or min
rate for several users, in bps/Hz; the trajectories and user path of the first draw) and
``sweep.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import ris_uav_env  # noqa: F401  (registers the ids)
from baselines.mobility import METHODS
from baselines.stats import t_half_width
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    markdown_table,
    provenance,
    provenance_markdown,
    write_json,
    write_text,
)
from ris_uav_env.seeds import add_seed_range_argument, scored_seeds

SPEEDS = (0.0, 1.0, 2.0, 4.0, 6.0, 8.0, 10.0)
"""Default user speeds of the sweep, m/s."""
MPC_K_ONE, MPC_K_SEVERAL = 1, 10
"""MPC's re-plan period (slots) for one user and for several: the smallest k that keeps one
four-user flight's MPC under 5 minutes at N = 740 (``results/mobility/timing.md``)."""


def draw(env_id: str, env_kwargs: dict[str, Any], speed: float, seed: int) -> tuple[Any, ...]:
    """The scenario, channel(s) and user path (N, 2) or (N, U, 2) in m of ``reset(seed)`` of
    ``env_id`` made with ``env_kwargs`` and users at ``speed`` (m/s)."""
    env = gym.make(env_id, **{**env_kwargs, "user_speed": speed})
    env.reset(seed=seed)
    u: Any = env.unwrapped
    return u.scenario, (u.channel if u.U == 1 and u.channels is None else u.channels), u.user_path


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--speeds", type=float, nargs="+", default=list(SPEEDS), help="user speeds, m/s")
    parser.add_argument("--draws", type=int, default=10, help="draws per speed (default 10)")
    add_seed_range_argument(parser)
    parser.add_argument(
        "--mpc-k", type=int, default=None, help="MPC's re-plan period, slots (default 1 for one user, 10 for several)"
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder (sweep.json, sweep.md)")
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    env_id, env_kwargs = args.env, dict(args.env_kwargs)
    if min(args.speeds) < 0:
        raise ValueError(f"--speeds {' '.join(map(str, args.speeds))}: a speed is >= 0 m/s")
    if args.mpc_k is not None and args.mpc_k < 1:
        raise ValueError(f"--mpc-k {args.mpc_k}: MPC re-plans every k >= 1 slots")
    seeds = scored_seeds(args.seed_range, args.draws)
    json_path, md_path = claim_outputs([args.out / "sweep.json", args.out / "sweep.md"], overwrite=args.overwrite)
    rows: list[dict[str, Any]] = []
    T = k = None
    for speed in args.speeds:
        for seed in seeds:
            sc, channel, path = draw(env_id, env_kwargs, speed, seed)
            T = sc.T if T is None else T
            if k is None:
                k = args.mpc_k or (MPC_K_ONE if path.ndim == 2 else MPC_K_SEVERAL)
            for name, method in METHODS.items():
                result = method(sc, channel, path, k=k) if name == "MPC" else method(sc, channel, path)
                rows.append(
                    {
                        "setting": env_id,
                        "env": env_id,
                        "speed": speed,
                        "seed": seed,
                        "method": name,
                        "k": k if name == "MPC" else None,
                        "average_rate": result.average_rate,
                        "wall_time_s": result.wall_time_s,
                        "plans": result.plans,
                        "trajectory": result.trajectory.tolist() if seed == seeds[0] else None,
                        "user_path": path.tolist() if seed == seeds[0] and name == "genie" else None,
                    }
                )
            print(speed, seed, {r["method"]: round(r["average_rate"], 4) for r in rows[-4:]}, flush=True)
    record = {
        **provenance(args.command_line),
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "T": T,
        "seed_range": args.seed_range,
        "seeds": seeds,
        "mpc_k": k,
        "rows": rows,
    }
    write_json(json_path, record)
    table = []
    for speed in args.speeds:
        cells: list[Any] = [f"{speed:g}"]
        for name in METHODS:
            values = [r["average_rate"] for r in rows if (r["speed"], r["method"]) == (speed, name)]
            cells.append(f"{np.mean(values):.4f} ± {t_half_width(values):.4f}")
        table.append(cells)
    lines = [
        f"# Moving users: R-bar (min rate for several users) against user speed, {env_id}, T = {T:g} s",
        "",
        *provenance_markdown(record),
        "",
        f"Env kwargs {env_kwargs} (user_speed: each speed); {len(seeds)} {args.seed_range} draws per speed"
        f" (seeds {seeds[0]} .. {seeds[-1]}); mean and 95% t half-width, bps/Hz. MPC re-plans every {k} slot(s)"
        " from the positions known then (held).",
        "",
        *markdown_table(["speed (m/s)", *METHODS], table),
        "",
    ]
    write_text(md_path, "\n".join(lines))
    return 0


def read_sweeps(paths: list[Path]) -> dict[str, Any]:
    """The rows of several ``sweep.json`` files of one T as one record (T, the draw counts)."""
    records = [json.loads(Path(p).read_text()) for p in paths]
    if len({r["T"] for r in records}) != 1:
        raise ValueError(f"--sweep: the files have different T ({sorted({r['T'] for r in records})})")
    return {
        "T": records[0]["T"],
        "seed_range": "/".join(sorted({r["seed_range"] for r in records})),
        "draws": {s: len(r["seeds"]) for r in records for s in dict.fromkeys(row["setting"] for row in r["rows"])},
        "rows": [row for r in records for row in r["rows"]],
    }

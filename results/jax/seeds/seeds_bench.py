"""Wall time of training several seeds of PPO in JAX: one ``ris-uav train --backend jax`` call per
seed, against the seeds in one vmapped program (``--seeds``) on one JAX device and split over
``--cpu-devices`` devices (one per core). Each arm is a fresh process (its compilation included),
run one after the other; the record lists every run's validation R-bar, so the arms' policies can
be compared too.

    PYTHONPATH=. python results/jax/seeds/seeds_bench.py --seeds 0 1 2 3 --timesteps 400000 --out results/jax/seeds
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ris_uav_env.records import claim_outputs, provenance, provenance_markdown, write_json, write_text

CONFIG = ["n_envs=32", "n_steps=256", "n_epochs=10", "n_minibatches=16", "anneal_lr=True", "learning_rate=0.0006"]
"""The JAX configuration of ``results/jax/ppo`` (chosen there on validation draws)."""


def _train(extra: list[str], out: Path, timesteps: int) -> float:
    command = [sys.executable, "-m", "agents.cli", "train", "--algo", "ppo", "--backend", "jax"]
    command += ["--timesteps", str(timesteps), "--eval-episodes", "5", "--out", str(out), *extra, "--params", *CONFIG]
    began = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, env={**os.environ, "XLA_FLAGS": ""})
    return time.perf_counter() - began


def _rates(folder: Path) -> list[float]:
    return json.loads((folder / "evaluations.json").read_text())["average_rate"][0]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--devices", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    claim_outputs([args.out / "seeds.json", args.out / "seeds.md"], args.overwrite)
    record = {**provenance(" ".join(["python", *sys.argv])), "seeds": args.seeds, "timesteps": args.timesteps}
    arms: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        times = [_train(["--seed", str(s)], root / f"alone{s}", args.timesteps) for s in args.seeds]
        arms["one call per seed"] = {
            "wall_s": sum(times),
            "per_call_s": times,
            "rates": {s: _rates(root / f"alone{s}") for s in args.seeds},
        }
        seeds = ["--seeds", *map(str, args.seeds)]
        for name, devices in (("one program, 1 device", 1), (f"one program, {args.devices} devices", args.devices)):
            folder = root / name.replace(" ", "").replace(",", "")
            wall = _train([*seeds, "--cpu-devices", str(devices)], folder, args.timesteps)
            arms[name] = {"wall_s": wall, "rates": {s: _rates(folder / f"seed{s}") for s in args.seeds}}
            print(f"{name}: {wall:.1f} s", flush=True)
    record["arms"] = arms
    record["load_after"] = [round(v, 2) for v in os.getloadavg()]
    write_json(args.out / "seeds.json", record, indent=2)
    base = arms["one call per seed"]["wall_s"]
    lines = [
        "# PPO in JAX: several seeds, one call each or one program",
        "",
        *provenance_markdown(record),
        "",
        f"{len(args.seeds)} seeds ({', '.join(map(str, args.seeds))}) of `RisUav-v0`, {args.timesteps} env steps each,"
        f" the configuration of `results/jax/ppo` (`{' '.join(CONFIG)}`). Wall time of each arm's processes,"
        " compilation and the final evaluation on 5 validation draws included; the arms ran one after the other."
        f" Load average after: {record['load_after']}.",
        "",
        "| arm | wall time (s) | speed-up | mean validation R-bar per seed (bps/Hz) |",
        "|---|---|---|---|",
    ]
    for name, arm in arms.items():
        means = ", ".join(f"{sum(r) / len(r):.4f}" for r in arm["rates"].values())
        lines.append(f"| {name} | {arm['wall_s']:.1f} | {base / arm['wall_s']:.2f}x | {means} |")
    lines += [
        "",
        "The one-program runs draw from threefry keys and the single calls from `unsafe_rbg`'s"
        " (docs/jax-ppo.md): their policies differ, seed for seed.",
    ]
    write_text(args.out / "seeds.md", "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``python results/jax/ppo/sb3_steps.py``: how many steps SB3 PPO needs to reach a ratio to SCA, on validation draws.

SB3 PPO (``ris-uav train --algo ppo``, agents/hyperparams/ppo.yml's RisUav-v0 entry, seed 0, one thread)
trains ``MAX_STEPS`` steps with a checkpoint every ``EVERY`` steps; each checkpoint's policy flies the
validation draws of ``selection.json`` (``tune.py``'s, scored against the SCA rates recorded there) and
its mean ratio to SCA is recorded. ``run.py`` trains SB3 for the fewest checkpointed steps whose ratio
reaches ``TARGET`` (the issue's 0.99), so that SB3 is timed reaching the ratio that JAX PPO is asked to
reach. No test draw is read. Writes ``sb3_steps.json`` and ``sb3_steps.md`` beside this file; the
training folder goes to a temporary folder.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from ris_uav_env.records import markdown_table, provenance, provenance_markdown, write_json, write_text  # noqa: E402

MAX_STEPS = 1_200_000
EVERY = 100_000
TARGET = 0.99
SEED = 0


def first_reaching(record: dict[str, Any], target: float = TARGET) -> int | None:
    """The fewest checkpointed steps whose validation ratio reaches ``target`` (None: none did)."""
    reached = [int(s) for s, c in record["checkpoints"].items() if c["ratio_mean"] >= target]
    return min(reached) if reached else None


def main() -> int:
    from agents.cli import main as cli
    from agents.evaluate import fly_batched
    from agents.policy import load_policy
    from ris_uav_env.scenario import Scenario
    from ris_uav_env.seeds import check_not_test

    selection = json.loads((HERE / "selection.json").read_text())
    seeds, sca = selection["seeds"], np.asarray(selection["sca"])
    check_not_test(seeds, "SB3 PPO's steps to the target ratio")
    work = Path(tempfile.mkdtemp(prefix="sb3-steps-")) / "run"
    argv = ["train", "--algo", "ppo", "--timesteps", str(MAX_STEPS), "--seed", str(SEED), "--threads", "1"]
    argv += ["--eval-freq", str(MAX_STEPS), "--eval-episodes", "1", "--checkpoint-freq", str(EVERY)]
    argv += ["--checkpoint-minutes", "1000", "--no-progress", "--out", str(work)]
    if cli(argv) != 0:
        raise RuntimeError("ris-uav train failed")
    scenario = Scenario()
    checkpoints: dict[str, Any] = {}
    for path in sorted(work.glob("checkpoints/rl_model_*_steps.zip"), key=lambda p: int(p.stem.split("_")[-2])):
        rates, _ = fly_batched(load_policy(path), scenario, seeds)
        ratio = np.asarray(rates) / sca
        checkpoints[path.stem.split("_")[-2]] = {"ratio_mean": float(ratio.mean()), "ratio_worst": float(ratio.min())}
        print(f"{path.name}: ratio {ratio.mean():.4f} (worst {ratio.min():.4f})", flush=True)
    record = {
        **provenance("python results/jax/ppo/sb3_steps.py"),
        "train_command": "ris-uav " + " ".join(argv),
        "seeds": seeds,
        "target": TARGET,
        "checkpoints": checkpoints,
    }
    record["first_reaching_target"] = first_reaching(record)
    run = json.loads((work / "run.json").read_text())
    record.update(steps_trained=run["timesteps"], training_wall_time_s=run["wall_time_s"])
    rows = [(s, f"{c['ratio_mean']:.4f}", f"{c['ratio_worst']:.4f}") for s, c in checkpoints.items()]
    reached = record["first_reaching_target"]
    lines = [
        "# SB3 PPO on RisUav-v0: steps to a ratio to SCA, on validation draws",
        "",
        f"Validation draws: seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} draws, `selection.json`'s, against its SCA "
        f"rates). One run, seed {SEED}: `{record['train_command']}` (the run folder is not kept).",
        "",
        *markdown_table(["steps", "ratio to SCA", "worst"], rows),
        "",
        f"Fewest steps reaching {TARGET}: {reached if reached is not None else f'none within {MAX_STEPS}'}. "
        f"The run trained {record['steps_trained']} steps in {record['training_wall_time_s']:.1f} s "
        f"(`run.json`'s training wall time, checkpoints included: "
        f"{record['steps_trained'] / record['training_wall_time_s'] / 1e3:.2f} k steps/s).",
        "",
        *provenance_markdown(record),
        "",
    ]
    write_json(HERE / "sb3_steps.json", record)
    write_text(HERE / "sb3_steps.md", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

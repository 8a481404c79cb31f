"""The functional backend in float32 against float64: whole flights flown on their own.

For each setting, on the first test-range draws at T = 100 s: the NumPy env's channel installed in
both precisions (``reset(options={"channel": ...})``), the same random actions (some out of the
Box), and the largest relative difference of a slot's reward, of R-bar and of the position.

    python results/jax/float32.py --draws 5 --out results/jax
    python results/jax/float32.py --draws 5 --settings paper practical "2-bit practical" --out results/practical/float32

writes ``float32.json`` and ``float32.md`` (with the command, the date and the machine).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

import ris_uav_env  # noqa: F401
from ris_uav_env.functional import make
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    provenance,
    provenance_markdown,
    write_json,
    write_text,
)
from ris_uav_env.seeds import test_seeds

SETTINGS: dict[str, dict[str, Any]] = {
    "paper": {"T": 100.0},
    "1-bit": {"T": 100.0, "phase_bits": 1},
    "2-bit": {"T": 100.0, "phase_bits": 2},
    "practical": {"T": 100.0, "phase_mode": "practical"},
    "2-bit practical": {"T": 100.0, "phase_mode": "practical", "phase_bits": 2},
}
DEFAULT_SETTINGS = ("paper", "1-bit", "2-bit")


def fly(kwargs: dict[str, Any], channel: dict[str, Any], actions: np.ndarray, x64: bool) -> tuple[np.ndarray, ...]:
    """Rewards (N,) and positions (N, 2) of one functional flight."""
    with jax.enable_x64(x64):
        fenv, params = make("RisUav-v0", **kwargs)
        reset, step = jax.jit(fenv.reset), jax.jit(fenv.step)
        _, state = reset(jax.random.PRNGKey(0), params, {"channel": channel})
        rewards, positions = [], []
        for action in actions:
            positions.append((float(state.x), float(state.y)))
            _, state, reward, _, _ = step(None, state, jnp.asarray(action), params)
            rewards.append(float(reward))
    return np.array(rewards), np.array(positions)


def measure(name: str, kwargs: dict[str, Any], draws: int) -> dict[str, Any]:
    worst_slot = worst_rbar = worst_m = 0.0
    for seed in test_seeds(draws):
        env = gym.make("RisUav-v0", **kwargs)
        env.reset(seed=seed)
        c = env.unwrapped.channel
        channel = {"h_tilde": np.asarray(c.h_tilde), "h_rg": np.asarray(c.h_rg)}
        N = env.unwrapped.scenario.N
        actions = np.random.default_rng(seed).uniform(-1.1, 1.1, (N, 2)).astype(np.float32)
        r32, q32 = fly(kwargs, channel, actions, x64=False)
        r64, q64 = fly(kwargs, channel, actions, x64=True)
        worst_slot = max(worst_slot, float(np.max(np.abs(r32 - r64)) / np.abs(r64).max()))
        worst_rbar = max(worst_rbar, abs(r32.mean() - r64.mean()) / abs(r64.mean()))
        worst_m = max(worst_m, float(np.abs(q32 - q64).max()))
    return {
        "setting": name,
        "kwargs": kwargs,
        "draws": draws,
        "slot_rel": worst_slot,
        "rbar_rel": worst_rbar,
        "m": worst_m,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=5, help="test-range draws per setting")
    parser.add_argument("--out", type=Path, required=True, help="folder for float32.json and float32.md")
    parser.add_argument(
        "--settings", nargs="+", choices=list(SETTINGS), default=list(DEFAULT_SETTINGS), help="settings to fly"
    )
    add_overwrite_argument(parser)
    args = parser.parse_args(argv)
    if args.draws < 1:
        parser.error(f"--draws {args.draws}: expected >= 1")
    claim_outputs([args.out / "float32.json", args.out / "float32.md"], args.overwrite)
    rows = [measure(name, SETTINGS[name], args.draws) for name in args.settings]
    record = {**provenance(), "rows": rows}
    write_json(args.out / "float32.json", record)
    lines = [
        "# The functional backend: float32 against float64, whole flights",
        "",
        *provenance_markdown(record),
        "",
        f"JAX {jax.__version__} on the CPU. RisUav-v0 at T = 100 s, the first {args.draws} test-range draws, the same",
        "random actions in both precisions (some out of the Box), each flown on its own.",
        "",
        "| setting | largest slot reward difference (rel.) | R-bar (rel.) | position (m) |",
        "|---|---|---|---|",
        *(f"| {r['setting']} | {r['slot_rel']:.1e} | {r['rbar_rel']:.1e} | {r['m']:.1e} |" for r in rows),
        "",
    ]
    write_text(args.out / "float32.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

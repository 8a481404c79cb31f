"""``ris-uav animate``: an animated GIF of one flight of a trained policy, from the env's own frames.

Flies ``--model`` (a zip of ``ris-uav train`` or ``imitate``; default the shipped PPO agent of
``RisUav-v0``) deterministically on the draw of ``reset(seed=--seed)`` of the env it was
trained on, with ``render_mode="rgb_array"``, and keeps ``--frames`` of the N slots' frames,
evenly spaced, the first and the last included. Writes the GIF (Pillow, Matplotlib's own
image dependency) and beside it ``OUT.json``: the command, date and machine, the model, the
env and its arguments, the seed, the flight's R-bar (the min user rate on
``RisUavMultiUser-v0``) and the frames kept. An existing OUT is
kept unless ``--overwrite``.
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import ris_uav_env  # noqa: F401  (registers the ids)
from agents.cli import run_standalone
from agents.policy import load_policy
from ris_uav_env.options import add_env_kwargs_argument
from ris_uav_env.records import check_writable, fresh_run_dir, provenance, write_bytes, write_json

DEFAULT_MODEL = Path("agents/pretrained/ppo-RisUav-v0.zip")
HOLD_LAST_MS = 2000
"""How long the GIF shows the end of the flight before it loops, ms."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model", type=Path, default=DEFAULT_MODEL, help="policy zip (default: %(default)s, the shipped PPO agent)"
    )
    parser.add_argument("--seed", type=int, default=0, help="the flight is the draw of reset(seed=SEED) (default 0)")
    add_env_kwargs_argument(parser, "env arguments over the model's own, e.g. T=100 (default: the model's)")
    parser.add_argument("--frames", type=int, default=100, help="frames kept, evenly spaced (default %(default)s)")
    parser.add_argument("--fps", type=float, default=10.0, help="frames per second of the GIF (default %(default)s)")
    parser.add_argument("--out", type=Path, default=None, help="the GIF (default: runs/animate-<timestamp>/flight.gif)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out and its OUT.json")


def _env_kwargs(words: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` words as env arguments: numbers as floats (``T=100``), the rest as text."""
    kwargs: dict[str, Any] = {}
    for word in words:
        key, sep, value = word.partition("=")
        if not sep or not key:
            raise ValueError(f"--env-kwargs {word!r}: expected KEY=VALUE")
        try:
            kwargs[key] = float(value)
        except ValueError:
            kwargs[key] = value
    return kwargs


def kept_slots(N: int, frames: int) -> list[int]:
    """The slots 0..N (0: after reset, n: after step n) whose frames are kept: ``frames`` of
    them evenly spaced, 0 and N included (all N + 1 when ``frames`` > N)."""
    return sorted({round(n) for n in np.linspace(0, N, min(frames, N + 1))})


def fly(policy: Any, env: Any, seed: int, keep: set[int]) -> tuple[list[np.ndarray], float]:
    """The frames after the slots in ``keep`` of one deterministic flight, and its return."""
    obs, _ = env.reset(seed=seed)
    frames = [env.render()] if 0 in keep else []
    total, n, done = 0.0, 0, False
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action)
        total += float(reward)
        n += 1
        done = terminated or truncated
        if n in keep or done:
            frames.append(env.render())
    return frames, total


def gif_bytes(frames: list[np.ndarray], fps: float) -> bytes:
    """``frames`` (H, W, 3) uint8 as a looping GIF, each on its own 64-colour palette, the
    last held ``HOLD_LAST_MS``."""
    from PIL import Image

    images = [Image.fromarray(f).quantize(colors=64, method=Image.Quantize.MEDIANCUT) for f in frames]
    step_ms = round(1000 / fps)
    durations = [step_ms] * (len(images) - 1) + [max(step_ms, HOLD_LAST_MS)]
    buffer = io.BytesIO()
    images[0].save(
        buffer, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0, optimize=True
    )
    return buffer.getvalue()


def run(args: argparse.Namespace) -> int:
    if args.frames < 2:
        raise ValueError(f"--frames {args.frames}: need at least 2")
    if not args.fps > 0:
        raise ValueError(f"--fps {args.fps}: must be positive")
    if args.seed < 0:
        raise ValueError(f"--seed {args.seed}: expected a non-negative integer (the draw of reset(seed=SEED))")
    overrides = _env_kwargs(args.env_kwargs)
    out = args.out if args.out is not None else fresh_run_dir("animate") / "flight.gif"
    record_path = out.with_name(out.name + ".json")
    for path in (out, record_path):
        if path.exists() and not args.overwrite:
            raise FileExistsError(f"{path} exists: pass --overwrite to replace it, or choose another --out")
    check_writable(out.parent)

    import torch

    torch.set_num_threads(1)
    policy = load_policy(args.model)
    env_id = policy.metadata.get("env_id", "RisUav-v0")
    env_kwargs = {**policy.metadata.get("env_kwargs", {}), **overrides}
    env = gym.make(env_id, render_mode="rgb_array", **env_kwargs)
    N, scale = env.unwrapped.scenario.N, env.unwrapped.return_scale
    keep = set(kept_slots(N, args.frames))
    frames, total = fly(policy, env, args.seed, keep)
    env.close()
    data = gif_bytes(frames, args.fps)
    record = {
        **provenance(getattr(args, "command_line", None)),
        "model": str(args.model),
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "seed": args.seed,
        "N": N,
        # return / return_scale: R-bar of eq. (8) on the RisUav envs, the min user rate on RisUavMultiUser-v0.
        "score": {"name": "min user rate" if scale == 1 else "R-bar (eq. 8)", "bps_hz": total / scale},
        "frames": len(frames),
        "slots_kept": sorted(keep),
        "fps": args.fps,
        "frame_size_px": list(frames[0].shape[1::-1]),
        "gif_bytes": len(data),
    }
    write_bytes(out, data)
    write_json(record_path, record)
    print(f"wrote {out} ({len(frames)} frames, {len(data) / 1e6:.2f} MB; {total / scale:.4f} bps/Hz) and {record_path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.animate``: the same as ``ris-uav animate``."""
    return run_standalone("animate", argv)


if __name__ == "__main__":
    sys.exit(main())

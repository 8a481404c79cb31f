"""The shipped policies fly the same flights before and after the flight core (issue 22).

Every policy in ``agents/pretrained/`` is flown (deterministic) on ``--seeds`` draws of the env
it was trained on (``metadata["env_id"]`` and ``["env_kwargs"]``), as single envs and as one
native vector env, in the package at ``--before`` (extracted as ``before_ris_uav_env``, as in
``bench_before_after.py``) and in the working tree, in one process. Observations, actions,
rewards and the last step's info of the two versions must be equal bit for bit.

    python results/refactor/rollouts_before_after.py --before 727cce7 --out results/refactor
"""

from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_before_after import extract

ROOT = Path(__file__).resolve().parents[2]
VARIANTS = {"RisUav-v0": "paper", "RisUavRandom-v0": "random", "RisUavMultiUser-v0": "multiuser"}


def make(version: str, env_id: str, kwargs: dict[str, Any], num_envs: int | None) -> Any:
    """The single (``num_envs`` None) or vector env of ``env_id`` in ``version``."""
    package = "ris_uav_env" if version == "after" else "before_ris_uav_env"
    variant = VARIANTS[env_id]
    if version == "before" and variant == "multiuser":
        shells = importlib.import_module(f"{package}.multiuser_env")
        if num_envs is None:
            return shells.RisUavMultiUserEnv(**kwargs)
        return shells.RisUavMultiUserVectorEnv(num_envs=num_envs, **kwargs)
    if num_envs is None:
        return importlib.import_module(f"{package}.env").RisUavEnv(variant=variant, **kwargs)
    return importlib.import_module(f"{package}.vector").RisUavVectorEnv(num_envs=num_envs, variant=variant, **kwargs)


def fly(policy: Any, env: Any, seed: Any) -> tuple[list[Any], dict[str, Any]]:
    """Everything one flight (or one batch) returns, step by step, as arrays; and the last info."""
    obs, _ = env.reset(seed=seed)
    steps = [np.asarray(obs)]
    done = False
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, _, info = env.step(action)
        steps += [np.asarray(action), np.asarray(obs), np.asarray(reward)]
        # The flights of a vector env may end at different slots (RisUavRandom-v0): fly until
        # each has ended once; the last info is then that of the flight that ended last.
        done = done | np.asarray(terminated)
        if np.all(done):
            return steps, info


def same(before: tuple[list[Any], dict[str, Any]], after: tuple[list[Any], dict[str, Any]]) -> bool:
    """Equal steps, and the last info of ``after`` holds every key of ``before`` with equal values
    (the flight core adds ``snr``, ``d_UG`` and ``d_UR`` to the multi-user info)."""
    (a, info_a), (b, info_b) = before, after
    if set(info_a) - set(info_b):
        return False
    a = a + [np.asarray(info_a[k]) for k in sorted(info_a)]
    b = b + [np.asarray(info_b[k]) for k in sorted(info_a)]
    return len(a) == len(b) and all(equal(x, y) for x, y in zip(a, b, strict=True))


def equal(x: Any, y: Any) -> bool:
    """Bit-for-bit equality of two arrays, entry by entry for object arrays (trajectories of
    flights of different lengths, ``final_obs``)."""
    if x is None or y is None:
        return x is y
    x, y = np.asarray(x), np.asarray(y)
    if x.shape != y.shape or x.dtype != y.dtype:
        return False
    if x.dtype == object:
        return all(equal(u, v) for u, v in zip(x.ravel(), y.ravel(), strict=True))
    return bool(np.array_equal(x, y))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default="727cce7", help="git revision of the 'before' package")
    parser.add_argument("--seeds", type=int, nargs="+", default=[90000, 90001, 90002])
    parser.add_argument("--out", type=Path, default=None, help="folder for rollouts.md/json (default: print)")
    args = parser.parse_args()

    import torch

    torch.set_num_threads(1)
    from agents.policy import load_policy
    from ris_uav_env.records import markdown_table, provenance, provenance_markdown, write_json, write_text

    rows, record = [], {**provenance(), "before": args.before, "seeds": args.seeds, "policies": {}}
    with tempfile.TemporaryDirectory() as tmp:
        extract(args.before, Path(tmp))
        sys.path.insert(0, tmp)
        for path in sorted((ROOT / "agents" / "pretrained").glob("*.zip")):
            policy = load_policy(path)
            env_id = policy.metadata.get("env_id", "RisUav-v0")
            kwargs = policy.metadata.get("env_kwargs", {})
            single = all(
                same(*(fly(policy, make(v, env_id, kwargs, None), s) for v in ("before", "after"))) for s in args.seeds
            )
            K = len(args.seeds)
            vector = same(*(fly(policy, make(v, env_id, kwargs, K), args.seeds) for v in ("before", "after")))
            name = path.relative_to(ROOT).as_posix()
            record["policies"][name] = {"env_id": env_id, "env_kwargs": kwargs, "single": single, "vector": vector}
            rows.append(
                [name, env_id, str(kwargs), "equal" if single else "DIFFERENT", "equal" if vector else "DIFFERENT"]
            )
    lines = [
        "# Shipped policies before and after the flight core (issue 22)",
        "",
        *provenance_markdown(record),
        "",
        f"`before` = `ris_uav_env` at {args.before}, `after` = the working tree. Each policy flies seeds"
        f" {args.seeds} (deterministic) as single envs and as one vector env of {len(args.seeds)}; observations,"
        " actions, rewards and the last step's info are compared bit for bit.",
        "",
        *markdown_table(["policy", "env", "env_kwargs", "single env", "vector env"], rows),
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        write_json(args.out / "rollouts.json", record)
        write_text(args.out / "rollouts.md", text)
    return 0 if all(p["single"] and p["vector"] for p in record["policies"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())

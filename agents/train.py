"""``ris-uav train``: train PPO or SAC on a RisUav env with the hyperparameters of ``agents/hyperparams``.

A run directory belongs to one run. It holds ``config.json`` (algorithm, env, env kwargs,
seed, n_envs, the hyperparameters: the yml entry with ``--params`` on top, normalisation
included: what ``--resume`` checks before continuing), ``model.zip`` (final) and
``best_model.zip`` (best on the evaluation seeds), both with the observation normalisation
packed inside (``agents.load_policy``), ``vecnormalize.pkl`` (the final ``VecNormalize``, for
SB3/rl-zoo3 tools; never read back), ``checkpoints/`` for ``--resume`` (safe files only:
``agents.checkpoints``; nothing of a run folder is unpickled), ``tb/`` (TensorBoard),
``evaluations.json`` (R-bar per evaluation seed against environment steps and wall time)
and ``run.json`` (command, seeds, wall time, machine).

Nothing is lost: every file is written atomically (temporary file, fsync, rename);
checkpoints come every ``--checkpoint-freq`` steps and every ``--checkpoint-minutes`` of wall
time; SIGINT (Ctrl-C) and SIGTERM save a checkpoint and ``model.zip`` and exit with one line.
Training into a used folder without ``--resume`` is refused, and so is a ``--resume`` whose
configuration differs from the folder's. Every input (``--params`` against the algorithm's
constructor included) is checked before the folder is claimed, and a run that fails before its
first checkpoint removes what it wrote. A ``--resume`` continues from the newest whole
checkpoint (the final model has one too); it never replaces a ``model.zip`` by an older
model, and a run whose ``model.zip`` has reached ``--timesteps`` is finished. SB3 trains in
whole rollouts, so a ``--timesteps`` between two is rounded up, with a line that says so (the
JAX backend rounds down, said in the same words: ``agents.hyperparams.whole_rounds``).
The default folder is ``runs/train-<UTC timestamp>/``, new for every run.

``--backend jax`` trains PPO in JAX on ``ris_uav_env.functional`` instead, the whole run under one
``jax.jit`` (``agents.jax_ppo``; ``--params`` sets its ``PPOConfig``); its folder holds ``model.zip``
(the format of this backend's, so ``ris-uav evaluate`` scores it), ``config.json``, ``evaluations.json``
and ``run.json``, and the options of the SB3 backend only
(``--resume``, ``--init-from``, checkpoints, periodic evaluation) are refused.

``--init-from MODEL.zip`` warm-starts a fresh run (fine-tuning on a variant, say): the policy
(actor, critic, log std) and the observation statistics packed in that model, a new optimiser
and new reward statistics; ``config.json`` and ``run.json`` record the model (path, SHA-256,
packed metadata) and any ``--init-log-std``. A ``--resume`` continues from the run's own
checkpoint as ever.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import shutil
import signal
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents import checkpoints, jax_ppo
from agents.checkpoints import CHECKPOINT_PREFIX
from agents.cli import run_standalone
from agents.hyperparams import (
    ALGOS,
    HYPERPARAMS_DIR,
    check_params,
    load_hyperparams,
    normalisation,
    parse_strings,
    split,
    whole_rounds,
)
from agents.policy import read_model, read_record, save_packed
from agents.safe_io import read_json
from ris_uav_env import plugins
from ris_uav_env.options import add_env_kwargs_argument, parse_env_kwargs
from ris_uav_env.records import check_writable, fresh_run_dir, provenance, write_json
from ris_uav_env.seeds import check_not_test, check_training_seeds, validation_seeds

CONFIG = "config.json"
"""What makes two runs the same run: a ``--resume`` must match it (``hyperparams``: the yml entry
with ``--params`` on top, its normalisation resolved, compared entry by entry)."""
CONFIG_KEYS = ("algo", "env", "env_kwargs", "seed", "n_envs", "hyperparams")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algo", choices=ALGOS, required=True, help="the SB3 algorithm")
    parser.add_argument(
        "--backend",
        choices=("sb3", "jax"),
        default="sb3",
        help="sb3: Stable-Baselines3 on the NumPy env; jax: PPO in JAX on ris_uav_env.functional, one jit "
        "(agents.jax_ppo; --params sets its PPOConfig) (default: %(default)s)",
    )
    parser.add_argument("--env", default="RisUav-v0", help="Gymnasium id (default: %(default)s)")
    parser.add_argument("--timesteps", type=int, help="environment steps in total (default: n_timesteps of the yml)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the run; env i is seeded seed + i (default: 0)")
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        metavar="S",
        help="--backend jax: train these seeds in one vmapped program, one run folder each (--out/seed<S>/);"
        " its runs draw from threefry keys (each a function of its seed alone), not --seed's stream",
    )
    parser.add_argument(
        "--cpu-devices",
        type=int,
        default=1,
        metavar="N",
        help="--backend jax: JAX host devices (one per CPU core) to split --seeds over (default: %(default)s)",
    )
    parser.add_argument("--n-envs", type=int, help="parallel envs (default: n_envs of the yml)")
    add_env_kwargs_argument(parser, "env arguments, e.g. T=100")
    parser.add_argument("--out", type=Path, help="run directory (default: a new runs/train-<UTC timestamp>/)")
    parser.add_argument(
        "--params",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="override entries of the yml, e.g. learning_starts=100 (as rl-zoo3's -params)",
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its newest whole checkpoint"
    )
    parser.add_argument(
        "--init-from",
        type=Path,
        metavar="MODEL.zip",
        help="warm start: a fresh run starts from this model's policy weights and observation statistics",
    )
    parser.add_argument(
        "--init-log-std",
        type=float,
        metavar="X",
        help="with --init-from (PPO): set the policy's log std to X after the warm start (narrower exploration)",
    )
    parser.add_argument("--hyperparams", type=Path, help="yml file (default: agents/hyperparams/ALGO.yml)")
    parser.add_argument(
        "--eval-freq", type=int, default=25_000, help="env steps between evaluations (default: %(default)s)"
    )
    parser.add_argument("--eval-episodes", type=int, default=20, help="evaluation seeds (default: %(default)s)")
    parser.add_argument(
        "--checkpoint-freq", type=int, default=100_000, help="env steps between checkpoints (default: %(default)s)"
    )
    parser.add_argument(
        "--checkpoint-minutes",
        type=float,
        default=10.0,
        help="wall-clock minutes between checkpoints, besides --checkpoint-freq (default: %(default)s)",
    )
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default: %(default)s)")
    parser.add_argument(
        "--no-progress", action="store_true", help="no progress bar (a log line every --log-seconds instead)"
    )
    parser.add_argument(
        "--log-seconds",
        type=float,
        default=30.0,
        help="seconds between progress lines without a progress bar (default: %(default)s)",
    )
    parser.add_argument("--verbose", type=int, default=0, help="SB3 verbosity (default: %(default)s)")


def checkpoint_files(out: Path) -> list[tuple[int, Path]]:
    """(steps, model path) of every checkpoint zip in ``out/checkpoints``, newest first."""
    found = []
    for path in (out / "checkpoints").glob(f"{CHECKPOINT_PREFIX}_*_steps.zip"):
        match = re.fullmatch(rf"{CHECKPOINT_PREFIX}_(\d+)_steps\.zip", path.name)
        if match:
            found.append((int(match.group(1)), path))
    return sorted(found, reverse=True)


def latest_checkpoint(out: Path) -> tuple[int, Path] | None:
    """(steps, model path) of the newest checkpoint in ``out/checkpoints``, or None."""
    found = checkpoint_files(out)
    return found[0] if found else None


def wall_time_at(out: Path, steps: int) -> float:
    """Training wall time (s) of the last evaluation at or before ``steps``: where the clock of a
    run resumed from the checkpoint at ``steps`` starts."""
    path = out / "evaluations.json"
    if not path.is_file():
        return 0.0
    log = json.loads(path.read_text())
    times = [w for t, w in zip(log["timesteps"], log["wall_time_s"], strict=True) if t <= steps]
    return float(times[-1]) if times else 0.0


def check_arguments(args: argparse.Namespace) -> None:
    """Every count and frequency >= 1 (0 would checkpoint or evaluate every step)."""
    for name in ("eval_freq", "eval_episodes", "checkpoint_freq", "threads"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} {getattr(args, name)}: must be >= 1")
    for name in ("checkpoint_minutes", "log_seconds"):
        value = getattr(args, name)
        if not value > 0:
            raise ValueError(f"--{name.replace('_', '-')} {value}: must be > 0")


def init_record(path: Path, algo: str) -> dict[str, Any]:
    """What a run records of its ``--init-from`` model: path, SHA-256, and the packed metadata.

    Raises:
        ValueError: one line, when ``path`` is no model zip of ``ris-uav train`` or of another algo.
    """
    if not path.is_file():
        raise ValueError(f"--init-from {path}: no such file")
    # The whole zip read (safely) before the run claims its folder: a refused one leaves nothing.
    record = read_model(path).record
    found = record.get("metadata", {}).get("algo")
    if found != algo:
        raise ValueError(f"--init-from {path}: a {found!r} model; this run is --algo {algo}")
    return {
        "path": str(path),
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "metadata": record.get("metadata", {}),
    }


def warm_start(model: Any, path: Path, log_std: float | None = None) -> None:
    """Copy the policy weights (actor, critic, log std) of the model at ``path`` into ``model``
    and its observation statistics into the run's ``VecNormalize``; the optimiser and the reward
    statistics start afresh (the packed zip carries neither's state for the new reward scale).

    Raises:
        ValueError: one line, when the two policies differ in shape (another net_arch, say).
    """
    # Read without unpickling anything from the zip: its weights only (agents.policy.read_model).
    init = read_model(path)
    try:
        model.policy.load_state_dict(init.state_dict)
    except RuntimeError as exc:
        detail = str(exc).splitlines()[1].strip() if len(str(exc).splitlines()) > 1 else str(exc)
        raise ValueError(f"--init-from {path}: another policy shape than this run's ({detail})") from exc
    if log_std is not None:
        import torch

        with torch.no_grad():
            model.policy.log_std.fill_(log_std)
    record = init.record
    venv = model.get_vec_normalize_env()
    if record["norm_obs"] and venv is not None and venv.norm_obs:
        venv.obs_rms.mean = np.asarray(record["mean"], dtype=np.float64)
        venv.obs_rms.var = np.asarray(record["var"], dtype=np.float64)
        # The init model's count: the statistics keep updating, as slowly as they would have.
        venv.obs_rms.count = float(record["count"])
    elif record["norm_obs"] != (venv is not None and venv.norm_obs):
        raise ValueError(f"--init-from {path}: its observation normalisation differs from this run's (normalize)")


def check_env_id(env: str) -> str:
    """The id ``gym.make`` resolves for ``--env`` (``ris_uav_env:`` prefixed where no module is named,
    so that it resolves where the package has not been imported yet).

    Raises:
        ValueError: one line, for an id no Gymnasium registry entry has (``plugins.check_env_id``).
    """
    plugins.check_env_id(env)
    module = env.rpartition(":")[0]
    return env if module else f"ris_uav_env:{env}"


@dataclass
class Setup:
    """The inputs of one ``train`` run, every one checked before the run touches a file."""

    algo_cls: type
    env_id: str
    env_kwargs: dict[str, Any]
    params: dict[str, Any]
    """The yml entry with ``--params`` on top."""
    settings: dict[str, Any]
    algo_kwargs: dict[str, Any]
    n_envs: int
    total: int
    normalize: dict[str, Any] | None
    out: Path
    config: dict[str, Any]
    init: dict[str, Any] | None


def prepare(args: argparse.Namespace) -> Setup:
    """Check every input of a ``train`` run (options, env id and kwargs, the hyperparameter file,
    ``--params`` against the algorithm's constructor, seeds, ``--init-from``) without writing
    anything, and say what the run is: its configuration, the one ``--resume`` must match."""
    from stable_baselines3 import PPO, SAC

    check_arguments(args)
    env_id = check_env_id(args.env)
    overrides = parse_env_kwargs(args.params, "--params")
    overrides = parse_strings(overrides, "--params")
    path = args.hyperparams if args.hyperparams is not None else HYPERPARAMS_DIR / f"{args.algo}.yml"
    entry = load_hyperparams(args.algo, args.env, path)
    params = {**entry, **overrides}
    algo_cls = {"ppo": PPO, "sac": SAC}[args.algo]
    check_params(algo_cls, params, {k: "--params" if k in overrides else f"{path} ({args.env}):" for k in params})
    settings, algo_kwargs = split(params)
    n_envs = args.n_envs if args.n_envs is not None else int(settings.get("n_envs", 1))
    if args.timesteps is None and "n_timesteps" not in settings:
        raise ValueError(f"{path} ({args.env}) has no n_timesteps; pass --timesteps")
    total = args.timesteps if args.timesteps is not None else int(settings["n_timesteps"])
    for option, key, value, given in (
        ("--n-envs", "n_envs", n_envs, args.n_envs),
        ("--timesteps", "n_timesteps", total, args.timesteps),
    ):
        if value < 1:
            # Named where it came from: the option, or the yml entry.
            source = option if given is not None else f"{path} ({args.env}): {key}"
            raise ValueError(f"{source} {value}: must be >= 1")
    check_training_seeds(args.seed, n_envs)
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    # The env's own validation (unknown Scenario fields, bad values) before any file or step.
    gym.make(env_id, **env_kwargs).close()
    init = init_record(args.init_from, args.algo) if args.init_from is not None else None
    if args.init_log_std is not None:
        if init is None or args.algo != "ppo":
            raise ValueError(f"--init-log-std {args.init_log_std}: only with --init-from, for --algo ppo")
        if not -20.0 <= args.init_log_std <= 2.0:
            raise ValueError(f"--init-log-std {args.init_log_std}: expected a log std in [-20, 2]")
        init["log_std"] = args.init_log_std
    if args.resume and args.out is None:
        raise ValueError("--resume needs --out, the folder of the run to continue")
    out = args.out if args.out is not None else fresh_run_dir("train")
    normalize = normalisation(settings.get("normalize"))
    # n_timesteps is the default length, not part of the run: a --resume may train it longer.
    effective = {k: v for k, v in params.items() if k not in ("n_timesteps", "n_envs")}
    config = {
        "algo": args.algo,
        "env": args.env,
        "env_kwargs": env_kwargs,
        "seed": args.seed,
        "n_envs": n_envs,
        "hyperparams": {**effective, "normalize": normalize},
        "hyperparams_file": {"path": str(path), "entry": entry},
        "params": overrides,
    }
    if init is not None:
        # Recorded, not one of CONFIG_KEYS: --resume goes on from the run's checkpoint either way.
        config["init_from"] = init
    # As config.json will read it back (tuples as lists, say), so that a resume compares like with like.
    config = json.loads(json.dumps(config, default=str))
    return Setup(
        algo_cls, env_id, env_kwargs, params, settings, algo_kwargs, n_envs, total, normalize, out, config, init
    )


def build(setup: Setup, seed: int, verbose: int) -> tuple[Any, Any]:
    """(the training envs, unnormalised; a fresh model on them): the constructor's own checks
    (PPO's ``batch_size > 1``, a bad ``policy_kwargs``) run here, before any file is written.

    Raises:
        ValueError: one line, when the algorithm refuses the hyperparameters.
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = make_vec_env(
        setup.env_id, n_envs=setup.n_envs, seed=seed, env_kwargs=setup.env_kwargs, vec_env_cls=DummyVecEnv
    )
    # The constructor's warnings (a batch size that does not divide the rollout) are shown once
    # it has accepted the hyperparameters, so a refusal stays one line.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            normalized = VecNormalize(venv, **setup.normalize) if setup.normalize is not None else venv
            model = setup.algo_cls(
                setup.settings.get("policy", "MlpPolicy"),
                normalized,
                seed=seed,
                tensorboard_log=str(setup.out / "tb"),
                verbose=verbose,
                device="cpu",
                **setup.algo_kwargs,
            )
        except (TypeError, ValueError, AssertionError, KeyError) as exc:
            detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"{setup.algo_cls.__name__} refuses these hyperparameters: {detail}") from None
    for warning in caught:
        warnings.showwarning(warning.message, warning.category, warning.filename, warning.lineno)
    return venv, model


def claim_run_dir(out: Path, config: dict[str, Any], resume: bool) -> bool:
    """Make ``out`` this run's folder, or refuse: a used folder needs ``--resume``, and a
    ``--resume`` must be the run that wrote the folder (same ``CONFIG_KEYS``). True when an
    earlier run of this configuration is there to continue."""
    path = out / CONFIG
    used = out.is_dir() and any(out.iterdir())
    if used and not resume:
        raise FileExistsError(f"{out} already holds a run; pass --resume to continue it, or choose another --out")
    # A folder with no run in it yet (a sweep's log, say) is resumed by starting afresh.
    has_run = path.is_file() or (out / "model.zip").is_file() or latest_checkpoint(out) is not None
    if used and resume and has_run:
        if not path.is_file():
            raise FileExistsError(f"{out} has no {CONFIG}: ris-uav train did not write it, so it cannot be resumed")

        try:
            previous = read_json(path)  # its size and depth bounded
        except ValueError as exc:
            raise ValueError(f"--resume: {exc}; it cannot be resumed") from None
        if not isinstance(previous, dict):
            raise ValueError(f"--resume: {path} is no JSON object; it cannot be resumed")
        unrecorded = [k for k in CONFIG_KEYS if k not in previous]
        if unrecorded:
            raise ValueError(
                f"--resume: {path} records no {', '.join(unrecorded)} (an older ris-uav train wrote it), so this"
                " run cannot be checked against it; use another --out"
            )
        differ = [
            f"{k}: {previous[k]!r} there, {config[k]!r} here"
            for k in CONFIG_KEYS
            if k != "hyperparams" and previous[k] != config[k]
        ]
        there, here = previous["hyperparams"], config["hyperparams"]
        differ += [
            f"{k}: {there.get(k)!r} there, {here.get(k)!r} here"
            for k in sorted({*there, *here})
            if there.get(k) != here.get(k)
        ]
        if differ:
            raise ValueError(f"--resume: {out} is another run ({'; '.join(differ)}); use its settings or another --out")
        return True
    write_json(path, config)
    return False


def trained_steps(out: Path) -> int | None:
    """The steps of the run's ``model.zip`` (its packed metadata), or None without one.

    Raises:
        ValueError: when ``model.zip`` is there but says no step count (so it could be lost).
    """
    path = out / "model.zip"
    if not path.is_file():
        return None
    steps = read_record(path).get("metadata", {}).get("num_timesteps")
    if not isinstance(steps, int):
        raise ValueError(f"--resume: {path} records no num_timesteps, so resuming could replace it; use another --out")
    return steps


def resume_from(setup: Setup, venv: Any, verbose: int = 0) -> tuple[Any, int, Path] | None:
    """(model, steps, path) of the newest whole checkpoint of ``setup.out``, loaded on ``venv``
    (wrapped in its ``VecNormalize`` statistics), or None where the run has no checkpoint.

    Nothing is unpickled (``agents.checkpoints``): the model is built afresh from the run's own
    hyperparameters and the checkpoint's weights, optimiser states, statistics (JSON) and replay
    buffer (``.npz``) are loaded into it after they are checked. A checkpoint is whole when all
    its files are there and load; a newer one that is not (a truncated zip, a lost file) is
    passed over with a line, so a run never resumes unnormalised or half-loaded.

    Raises:
        ValueError: one line, when there are checkpoints but none is whole, or the newest keeps its
            statistics or buffer only as a pickle (an older version's), with how to convert it.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    folder = setup.out / "checkpoints"
    skipped: list[str] = []
    sac = setup.algo_cls.__name__ == "SAC"
    for steps, path in checkpoint_files(setup.out):
        stats, buffer = checkpoints.stats_path(folder, steps), checkpoints.buffer_path(folder, steps)
        missing = [
            p for p, needed in ((stats, setup.normalize is not None), (buffer, sac)) if needed and not p.is_file()
        ]
        pickled = checkpoints.pickled_paths(folder, steps)
        if missing and pickled:
            raise ValueError(
                f"--resume: {path.name} keeps its {pickled[0].name} as a pickle (an older ris-uav train), which is "
                f"never unpickled; if you trust {setup.out}, convert it with: {checkpoints.CONVERT} {setup.out}"
            )
        if missing:
            what = "VecNormalize statistics" if missing[0] == stats else "replay buffer"
            skipped.append(f"{path.name} has no {what} ({missing[0].name})")
            continue
        try:
            env = venv
            if setup.normalize is not None:
                env = VecNormalize(venv, **setup.normalize)
                checkpoints.load_stats(stats, env)
            model = setup.algo_cls(
                setup.settings.get("policy", "MlpPolicy"),
                env,
                seed=setup.config["seed"],
                tensorboard_log=str(setup.out / "tb"),
                verbose=verbose,
                device="cpu",
                **setup.algo_kwargs,
            )
            checkpoints.restore(model, path, steps)
            if sac:
                checkpoints.load_buffer(buffer, model.replay_buffer)
        except ValueError as exc:
            # The reason with the file it names by its name: the folder is said once.
            skipped.append(f"{path.name} does not load: {str(exc).replace(f'{folder}{os.sep}', '')}")
            continue
        for reason in skipped:
            print(f"--resume: passed over a newer checkpoint: {reason}")
        return model, steps, path
    if skipped:
        raise ValueError(f"--resume: no whole checkpoint in {folder} ({skipped[0]}); nothing resumed")
    return None


def collection_steps(model: Any, n_envs: int) -> tuple[int, str, str] | None:
    """(env steps, what they are, of what) between two checks of SB3's ``learn`` against its total: a
    rollout of ``n_steps`` per env (PPO), ``train_freq`` steps per env (SAC). None where that is
    counted in episodes."""
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

    if isinstance(model, OnPolicyAlgorithm):
        return model.n_steps * n_envs, "rollout", f"n_steps x n_envs = {model.n_steps} x {n_envs}"
    frequency, unit = model.train_freq
    if getattr(unit, "value", unit) != "step":
        return None
    return frequency * n_envs, "collection", f"train_freq x n_envs = {frequency} x {n_envs}"


TEMP_FILE = re.compile(
    rf"\.(?:model|best_model|{CHECKPOINT_PREFIX}_\d+_steps)\..+\.zip"
    rf"|\.(?:{CHECKPOINT_PREFIX}_(?:vecnormalize|replay_buffer)_\d+_steps\.pkl|vecnormalize\.pkl)\.tmp"
    rf"|\.(?:config|run|evaluations|{CHECKPOINT_PREFIX}_vecnormalize_\d+_steps)\.json\..+\.tmp"
    rf"|\.{CHECKPOINT_PREFIX}_replay_buffer_\d+_steps\.npz\..+\.tmp"
)
"""The temporary files of the run's atomic saves (``save_packed``, ``write_json``, ``_save_atomically``)."""


def remove_temp_files(out: Path) -> None:
    """Remove the temporary files that a save cut off by a kill left in ``out`` and its checkpoints."""
    for folder in (out, out / "checkpoints"):
        if folder.is_dir():
            for path in folder.iterdir():
                if TEMP_FILE.fullmatch(path.name) and path.is_file():
                    path.unlink(missing_ok=True)


def _remove_new(out: Path, before: set[Path], created: bool) -> None:
    """Remove what a run that failed before its first checkpoint added to ``out`` (and ``out``
    itself where the run created it): it leaves no claim on the folder behind."""
    for path in set(out.iterdir()) - before:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)
    if created and not any(out.iterdir()):
        out.rmdir()


def run(args: argparse.Namespace) -> int:
    if args.backend == "jax":
        parser = argparse.ArgumentParser()
        configure(parser)
        return jax_ppo.run(args, vars(parser.parse_args(["--algo", "ppo"])))
    if args.seeds is not None or args.cpu_devices != 1:
        raise ValueError("--seeds and --cpu-devices: with --backend jax only (an SB3 run has one seed, --seed)")
    import torch

    setup = prepare(args)
    torch.set_num_threads(args.threads)
    venv, model = build(setup, args.seed, args.verbose)
    out = setup.out
    created = not out.exists()
    check_writable(out)
    before = set(out.iterdir())
    # Refused: nothing of the folder is touched (it may be another run's, training right now).
    continuing = claim_run_dir(out, setup.config, args.resume)
    try:
        return _train(args, setup, venv, model, continuing)
    except BaseException:
        if not continuing and latest_checkpoint(out) is None:
            _remove_new(out, before, created)
        raise
    finally:
        remove_temp_files(out)


def _train(args: argparse.Namespace, setup: Setup, venv: Any, model: Any, continuing: bool) -> int:
    """Train the run of ``setup`` in its claimed folder: from its newest whole checkpoint when
    ``continuing``, else from ``model`` (fresh, or warm-started from ``--init-from``)."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    out, n_envs, total, env_id, env_kwargs = setup.out, setup.n_envs, setup.total, setup.env_id, setup.env_kwargs
    metadata = {"algo": args.algo, "env_id": args.env, "env_kwargs": env_kwargs, "seed": args.seed}
    # What the run started from, also when it is resumed without repeating --init-from.
    init = json.loads((out / CONFIG).read_text()).get("init_from") if continuing else setup.init
    loaded = None
    if continuing:
        trained = trained_steps(out)
        if trained is not None and trained >= total:
            print(f"{out} is finished: its model.zip has {trained} steps (--timesteps {total}); nothing to train")
            return 0
        loaded = resume_from(setup, venv, args.verbose)
        if trained is not None and (loaded is None or loaded[1] < trained):
            newest = f"the newest whole checkpoint has {loaded[1]}" if loaded else "there is no checkpoint"
            raise FileExistsError(
                f"--resume: {out / 'model.zip'} has {trained} steps but {newest}; resuming would replace it by an"
                " older model (use another --out)"
            )
        if loaded is None:
            print(f"--resume: no checkpoint in {out / 'checkpoints'}; starting afresh")
    if loaded is not None:
        model, _, path = loaded
        print(f"resuming from {path} at {model.num_timesteps} steps")
    elif init is not None:
        # A --resume without a checkpoint starts afresh: from the init model its config names.
        warm_start(model, Path(init["path"]), init.get("log_std"))
        print(f"starting from the policy of {init['path']}")
    previous_wall = wall_time_at(out, model.num_timesteps) if loaded is not None else 0.0
    # SB3 stops at the first whole rollout (collection) at or past the total: say so where that is more.
    start_steps = model.num_timesteps
    target, collection = total, collection_steps(model, n_envs)
    if collection is not None:
        target, rounded = whole_rounds(total, *collection, start=start_steps)
        if rounded is not None:
            print(rounded)

    # Early stopping and the best model are choices: they read validation draws only.
    seeds = validation_seeds(args.eval_episodes)
    eval_env = make_vec_env(env_id, n_envs=len(seeds), env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv)
    if model.get_vec_normalize_env() is not None:
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
    start = time.perf_counter()
    evaluation = HeldOutEval(
        eval_env,
        seeds=seeds,
        out=out,
        metadata=metadata,
        clock=lambda: previous_wall + time.perf_counter() - start,
        eval_freq=max(args.eval_freq // n_envs, 1),
        n_eval_episodes=len(seeds),
        log_path=str(out),
        deterministic=True,
        verbose=args.verbose,
    )
    checkpoints = Checkpoints(
        out / "checkpoints",
        metadata,
        every_steps=args.checkpoint_freq,
        every_seconds=60.0 * args.checkpoint_minutes,
        replay_buffer=args.algo == "sac",
    )
    checkpoints.saved_steps = loaded[1] if loaded is not None else None
    callbacks = [evaluation, checkpoints]
    bar = not args.no_progress and sys.stdout.isatty()
    if not bar:
        callbacks.append(ProgressLog(target, args.log_seconds))
    remaining = total - model.num_timesteps
    # The saves after training are inside too: a signal during them waits until they are done.
    with StopOnSignal() as stop:
        checkpoints.stop = stop
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=callbacks,
                progress_bar=bar,
                reset_num_timesteps=loaded is None,
                tb_log_name=args.algo,
            )
        # A checkpoint of the final model too, so a later --resume goes on from where model.zip is.
        if checkpoints.saved_steps != model.num_timesteps:
            checkpoints.save()
        wall = previous_wall + time.perf_counter() - start
        metadata["num_timesteps"] = int(model.num_timesteps)
        final = save_packed(model, out / "model.zip", model.get_vec_normalize_env(), metadata)
        if model.get_vec_normalize_env() is not None:
            _save_atomically(out / "vecnormalize.pkl", model.get_vec_normalize_env().save)
        record = {
            **provenance(),
            "algo": args.algo,
            "env": args.env,
            "env_kwargs": env_kwargs,
            "seed": args.seed,
            "n_envs": n_envs,
            "timesteps": int(model.num_timesteps),
            "hyperparams": setup.params,
            "wall_time_s": wall,
            "torch_threads": args.threads,
            "eval_seeds": [seeds[0], seeds[-1]],
            "init_from": init,
        }
        write_json(out / "run.json", record)
    if stop.signal is not None:
        print(
            f"ris-uav train: stopped by {stop.signal} at {model.num_timesteps} steps; saved {final} and a checkpoint"
            f" (continue with --resume --out {out})"
        )
        return 128 + stop.number
    print(f"trained {model.num_timesteps} steps in {wall:.0f} s; model: {final}")
    return 0


def _callback_base() -> type:
    from stable_baselines3.common.callbacks import BaseCallback

    return BaseCallback


class StopOnSignal:
    """While active, SIGINT and SIGTERM only set ``signal``: the training loop stops at the
    next step, saves a checkpoint and the model, and the run ends with one line."""

    def __init__(self) -> None:
        self.signal: str | None = None
        self.number = 0
        self._previous: dict[int, Any] = {}

    def _handle(self, number: int, frame: Any) -> None:
        self.signal = signal.Signals(number).name
        self.number = number

    def __enter__(self) -> StopOnSignal:
        # Only the main thread may handle signals; a run in a worker thread (a Ray Tune
        # trial) is stopped by its scheduler instead, and resumes from its checkpoints.
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, *exc: Any) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)


class Checkpoints(_callback_base()):  # type: ignore[misc]
    """Checkpoints every ``every_steps`` env steps and every ``every_seconds`` of wall time,
    and one when ``stop`` (a ``StopOnSignal``) has caught a signal, which also ends training.

    A checkpoint is ``rl_model_{steps}_steps.zip`` (``save_packed``: atomic, normalisation
    inside) with the ``VecNormalize`` statistics (JSON) and, for SAC, the replay buffer (``.npz``)
    beside it (``agents.checkpoints``: files ``--resume`` reads without unpickling);
    those are written first and the zip last, so ``latest_checkpoint`` (which looks for the
    zip) only ever finds complete checkpoints."""

    def __init__(
        self, folder: Path, metadata: dict[str, Any], every_steps: int, every_seconds: float, replay_buffer: bool
    ) -> None:
        super().__init__()
        self.folder = folder
        self.metadata = metadata
        self.every_steps = every_steps
        self.every_seconds = every_seconds
        self.replay_buffer = replay_buffer
        self.stop: StopOnSignal | None = None
        self.saved_steps: int | None = None
        """The steps of the newest checkpoint of this run: one saved here, or the one it resumed from."""
        self._last_steps = 0
        self._last_time = time.monotonic()

    def _on_training_start(self) -> None:
        self._last_steps = self.num_timesteps
        self._last_time = time.monotonic()

    def save(self) -> Path:
        steps = self.num_timesteps
        self.folder.mkdir(parents=True, exist_ok=True)
        vec_normalize = self.model.get_vec_normalize_env()
        if vec_normalize is not None:
            checkpoints.save_stats(checkpoints.stats_path(self.folder, steps), vec_normalize)
        if self.replay_buffer:
            checkpoints.save_buffer(checkpoints.buffer_path(self.folder, steps), self.model.replay_buffer)
        meta = {**self.metadata, "num_timesteps": int(steps)}
        path = save_packed(self.model, self.folder / f"{CHECKPOINT_PREFIX}_{steps}_steps.zip", vec_normalize, meta)
        self.saved_steps = steps
        self._last_steps = steps
        self._last_time = time.monotonic()
        return path

    def _on_step(self) -> bool:
        stopping = self.stop is not None and self.stop.signal is not None
        due = (
            self.num_timesteps - self._last_steps >= self.every_steps
            or time.monotonic() - self._last_time >= self.every_seconds
        )
        if stopping or due:
            self.save()
        return not stopping


def _save_atomically(path: Path, save: Any) -> None:
    """``save(tmp)`` into a temporary file beside ``path``, fsynced, then renamed over ``path``;
    the temporary file goes on every path out (a kill mid-save leaves it to ``remove_temp_files``)."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        save(str(tmp))
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class ProgressLog(_callback_base()):  # type: ignore[misc]
    """A progress line every ``seconds`` (steps, share done, steps/s): what a log file of a
    run whose stdout is not a terminal shows, where a progress bar would stay blank."""

    def __init__(self, total: int, seconds: float) -> None:
        super().__init__()
        self.total = total
        self.seconds = seconds
        self._began = time.monotonic()
        self._last = self._began
        self._first = 0

    def _on_training_start(self) -> None:
        self._began = self._last = time.monotonic()
        self._first = self.num_timesteps

    def _on_step(self) -> bool:
        now = time.monotonic()
        if now - self._last >= self.seconds:
            self._last = now
            rate = (self.num_timesteps - self._first) / max(now - self._began, 1e-9)
            share = min(100.0, 100 * self.num_timesteps / self.total)
            print(
                f"step {self.num_timesteps} of {self.total} ({share:.0f}%), {rate:.0f} steps/s",
                flush=True,
            )
        return True


def _eval_callback_base() -> type:
    from stable_baselines3.common.callbacks import EvalCallback

    return EvalCallback


class HeldOutEval(_eval_callback_base()):  # type: ignore[misc]
    """SB3's ``EvalCallback`` on fixed held-out seeds: env j of ``eval_env`` is reset with
    ``seeds[0] + j`` at every evaluation, so every point of the learning curve scores the same
    channel draws. Each evaluation appends R-bar per seed to ``out/evaluations.json`` and a
    new best model is saved with its normalisation packed (atomically; SB3's own unpacked
    ``best_model.zip`` is not written: no ``best_model_save_path`` is passed to it)."""

    def __init__(self, eval_env: Any, *, seeds: list[int], out: Path, metadata: dict[str, Any], clock: Any, **kw: Any):
        check_not_test(seeds, "the training-time evaluation (best model, early stopping)")
        super().__init__(eval_env, **kw)
        self.seeds = seeds
        self.out = out
        self.metadata = metadata
        self.clock = clock
        path = out / "evaluations.json"
        self.log: dict[str, Any] = (
            json.loads(path.read_text())
            if path.is_file()
            else {"seeds": seeds, "timesteps": [], "wall_time_s": [], "average_rate": []}
        )
        if self.log["seeds"] != seeds:
            raise ValueError(f"{path} was written for other evaluation seeds; use a new --out")

    def _init_callback(self) -> None:
        super()._init_callback()
        # A run resumed from an earlier checkpoint re-evaluates the steps after it.
        keep = [i for i, t in enumerate(self.log["timesteps"]) if t <= self.model.num_timesteps]
        for key in ("timesteps", "wall_time_s", "average_rate"):
            self.log[key] = [self.log[key][i] for i in keep]
        if self.log["average_rate"]:
            self.best_mean_reward = max(sum(r) / len(r) for r in self.log["average_rate"]) * self._return_scale()

    def _return_scale(self) -> float:
        """Return / this = the env's score: N for R-bar of eq. (8) (``RisUav*``), 1 where the
        return is the objective itself (``RisUavMultiUser-v0``: the min or sum of the R-bar_k)."""
        return float(self.eval_env.get_attr("return_scale")[0])

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.seeds[0])
        best = self.best_mean_reward
        evaluations = len(self.evaluations_timesteps)
        keep_going = super()._on_step()
        if len(self.evaluations_timesteps) > evaluations:
            returns = self.evaluations_results[-1]
            n_slots = self._return_scale()
            self.log["timesteps"].append(int(self.num_timesteps))
            self.log["wall_time_s"].append(round(self.clock(), 2))
            self.log["average_rate"].append([float(r) / n_slots for r in returns])
            write_json(self.out / "evaluations.json", self.log)
            self.logger.record("eval/average_rate", sum(returns) / len(returns) / n_slots)
            if self.best_mean_reward > best:
                meta = {**self.metadata, "num_timesteps": int(self.num_timesteps)}
                save_packed(self.model, self.out / "best_model.zip", self.model.get_vec_normalize_env(), meta)
        return keep_going


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.train``: the same as ``ris-uav train``."""
    return run_standalone("train", argv)


if __name__ == "__main__":
    sys.exit(main())

"""``ris-uav train``: train PPO or SAC on a RisUav env with the hyperparameters of ``agents/hyperparams``.

A run directory belongs to one run. It holds ``config.json`` (algorithm, env, env kwargs,
seed: what ``--resume`` checks before continuing), ``model.zip`` (final) and
``best_model.zip`` (best on the evaluation seeds), both with the observation normalisation
packed inside (``agents.load_policy``), ``vecnormalize.pkl`` (the final ``VecNormalize``, for
SB3/rl-zoo3 tools), ``checkpoints/`` for ``--resume``, ``tb/`` (TensorBoard),
``evaluations.json`` (R-bar per evaluation seed against environment steps and wall time)
and ``run.json`` (command, seeds, wall time, machine).

Nothing is lost: every file is written atomically (temporary file, fsync, rename);
checkpoints come every ``--checkpoint-freq`` steps and every ``--checkpoint-minutes`` of wall
time; SIGINT (Ctrl-C) and SIGTERM save a checkpoint and ``model.zip`` and exit with one line.
Training into a used folder without ``--resume`` is refused, and so is a ``--resume`` whose
configuration differs from the folder's.

``--init-from MODEL.zip`` warm-starts a fresh run (fine-tuning on a variant, say): the policy
(actor, critic, log std) and the observation statistics packed in that model, a new optimiser
and new reward statistics; ``config.json`` and ``run.json`` record the model (path, SHA-256,
packed metadata) and any ``--init-log-std``. A ``--resume`` continues from the run's own
checkpoint as ever.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import re
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from agents.hyperparams import ALGOS, load_hyperparams, split
from agents.seeds import check_train_seed, eval_seeds
from ris_uav_env.records import check_writable, provenance, write_json

CHECKPOINT_PREFIX = "rl_model"
CONFIG = "config.json"
"""What makes two runs the same run: a ``--resume`` must match it."""
CONFIG_KEYS = ("algo", "env", "env_kwargs", "seed")


def parse_env_kwargs(items: list[str]) -> dict[str, Any]:
    """``["T=100", "phase_mode='optimal'"]`` -> ``{"T": 100, "phase_mode": "optimal"}``; a value that
    is not a Python literal is kept as a string. Also parses ``--params``."""
    kwargs: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"{item!r}: expected KEY=VALUE")
        try:
            kwargs[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            kwargs[key] = value
    return kwargs


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algo", choices=ALGOS, required=True, help="the SB3 algorithm")
    parser.add_argument("--env", default="RisUav-v0", help="Gymnasium id (default: %(default)s)")
    parser.add_argument("--timesteps", type=int, help="environment steps in total (default: n_timesteps of the yml)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the run; env i is seeded seed + i (default: 0)")
    parser.add_argument("--n-envs", type=int, help="parallel envs (default: n_envs of the yml)")
    parser.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE", help="env arguments, e.g. T=100")
    parser.add_argument("--out", type=Path, help="run directory (default: runs/ALGO-ENV-seedS)")
    parser.add_argument(
        "--params",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="override entries of the yml, e.g. learning_starts=100 (as rl-zoo3's -params)",
    )
    parser.add_argument("--resume", action="store_true", help="continue from the latest checkpoint in --out")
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


def latest_checkpoint(out: Path) -> tuple[int, Path] | None:
    """(steps, model path) of the newest checkpoint in ``out/checkpoints``, or None."""
    found = []
    for path in (out / "checkpoints").glob(f"{CHECKPOINT_PREFIX}_*_steps.zip"):
        match = re.fullmatch(rf"{CHECKPOINT_PREFIX}_(\d+)_steps\.zip", path.name)
        if match:
            found.append((int(match.group(1)), path))
    return max(found) if found else None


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
    import hashlib

    from agents.policy import read_model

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
    import numpy as np

    from agents.policy import read_model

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


def claim_run_dir(out: Path, config: dict[str, Any], resume: bool) -> None:
    """Make ``out`` this run's folder, or refuse: a used folder needs ``--resume``, and a
    ``--resume`` must be the run that wrote the folder (same ``CONFIG_KEYS``)."""
    path = out / CONFIG
    used = out.is_dir() and any(out.iterdir())
    if used and not resume:
        raise FileExistsError(f"{out} already holds a run; pass --resume to continue it, or choose another --out")
    # A folder with no run in it yet (a sweep's log, say) is resumed by starting afresh.
    has_run = path.is_file() or (out / "model.zip").is_file() or latest_checkpoint(out) is not None
    if used and resume and has_run:
        if not path.is_file():
            raise FileExistsError(f"{out} has no {CONFIG}: ris-uav train did not write it, so it cannot be resumed")
        previous = json.loads(path.read_text())
        differ = [k for k in CONFIG_KEYS if previous.get(k) != config[k]]
        if differ:
            detail = ", ".join(f"{k}: {previous.get(k)!r} there, {config[k]!r} here" for k in differ)
            raise ValueError(f"--resume: {out} is another run ({detail}); use its settings or another --out")
        return
    write_json(path, config)


def run(args: argparse.Namespace) -> int:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.policy import save_packed

    check_arguments(args)
    torch.set_num_threads(args.threads)
    params = {**load_hyperparams(args.algo, args.env, args.hyperparams), **parse_env_kwargs(args.params)}
    settings, algo_kwargs = split(params)
    n_envs = args.n_envs if args.n_envs is not None else int(settings.get("n_envs", 1))
    total = args.timesteps if args.timesteps is not None else int(settings["n_timesteps"])
    if n_envs < 1 or total < 1:
        raise ValueError(f"--n-envs {n_envs} and --timesteps {total} must be >= 1")
    check_train_seed(args.seed, n_envs)
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    normalize = settings.get("normalize")
    out = args.out if args.out is not None else Path("runs") / f"{args.algo}-{args.env}-seed{args.seed}"
    algo_cls = {"ppo": PPO, "sac": SAC}[args.algo]
    # "ris_uav_env:" makes the id resolvable where the package has not been imported yet.
    env_id = args.env if ":" in args.env else f"ris_uav_env:{args.env}"
    # The env's own validation (unknown Scenario fields, bad values) before any file or step.
    gym.make(env_id, **env_kwargs).close()
    metadata = {"algo": args.algo, "env_id": args.env, "env_kwargs": env_kwargs, "seed": args.seed}
    init = init_record(args.init_from, args.algo) if args.init_from is not None else None
    if args.init_log_std is not None:
        if init is None or args.algo != "ppo":
            raise ValueError(f"--init-log-std {args.init_log_std}: only with --init-from, for --algo ppo")
        if not -20.0 <= args.init_log_std <= 2.0:
            raise ValueError(f"--init-log-std {args.init_log_std}: expected a log std in [-20, 2]")
        init["log_std"] = args.init_log_std
    check_writable(out)
    config = {"algo": args.algo, "env": args.env, "env_kwargs": env_kwargs, "seed": args.seed}
    if init is not None:
        # Recorded, not one of CONFIG_KEYS: --resume goes on from the run's checkpoint either way.
        config["init_from"] = init
    claim_run_dir(out, config, args.resume)
    # What the run started from, also when it is resumed without repeating --init-from.
    init = json.loads((out / CONFIG).read_text()).get("init_from") if (out / CONFIG).is_file() else init

    venv = make_vec_env(env_id, n_envs=n_envs, seed=args.seed, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv)
    checkpoint = latest_checkpoint(out) if args.resume else None
    previous_wall = 0.0
    if args.resume and checkpoint is None:
        print(f"--resume: no checkpoint in {out / 'checkpoints'}; starting afresh")
    if checkpoint is not None:
        steps, path = checkpoint
        stats = path.with_name(f"{CHECKPOINT_PREFIX}_vecnormalize_{steps}_steps.pkl")
        if stats.is_file():
            venv = VecNormalize.load(str(stats), venv)
        model = algo_cls.load(path, env=venv, tensorboard_log=str(out / "tb"), device="cpu")
        buffer = path.with_name(f"{CHECKPOINT_PREFIX}_replay_buffer_{steps}_steps.pkl")
        if args.algo == "sac" and buffer.is_file():
            model.load_replay_buffer(buffer)
        previous_wall = wall_time_at(out, model.num_timesteps)
        print(f"resuming from {path} at {model.num_timesteps} steps")
    else:
        if normalize is not None:
            venv = VecNormalize(venv, **normalize)
        model = algo_cls(
            settings.get("policy", "MlpPolicy"),
            venv,
            seed=args.seed,
            tensorboard_log=str(out / "tb"),
            verbose=args.verbose,
            device="cpu",
            **algo_kwargs,
        )
        if init is not None:
            # A --resume without a checkpoint starts afresh: from the init model its config names.
            warm_start(model, Path(init["path"]), init.get("log_std"))
            print(f"starting from the policy of {init['path']}")

    seeds = eval_seeds(args.eval_episodes)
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
        best_model_save_path=str(out),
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
    callbacks = [evaluation, checkpoints]
    bar = not args.no_progress and sys.stdout.isatty()
    if not bar:
        callbacks.append(ProgressLog(total, args.log_seconds))
    remaining = total - model.num_timesteps
    with StopOnSignal() as stop:
        checkpoints.stop = stop
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=callbacks,
                progress_bar=bar,
                reset_num_timesteps=checkpoint is None,
                tb_log_name=args.algo,
            )
    wall = previous_wall + time.perf_counter() - start
    metadata["num_timesteps"] = int(model.num_timesteps)
    final = save_packed(model, out / "model.zip", model.get_vec_normalize_env(), metadata)
    if model.get_vec_normalize_env() is not None:
        model.get_vec_normalize_env().save(str(out / "vecnormalize.pkl"))
    record = {
        **provenance(),
        "algo": args.algo,
        "env": args.env,
        "env_kwargs": env_kwargs,
        "seed": args.seed,
        "n_envs": n_envs,
        "timesteps": int(model.num_timesteps),
        "hyperparams": params,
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
    inside) with the ``VecNormalize`` statistics and, for SAC, the replay buffer beside it;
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
        self._last_steps = 0
        self._last_time = time.monotonic()

    def _on_training_start(self) -> None:
        self._last_steps = self.num_timesteps
        self._last_time = time.monotonic()

    def save(self) -> Path:
        from agents.policy import save_packed

        steps = self.num_timesteps
        self.folder.mkdir(parents=True, exist_ok=True)
        vec_normalize = self.model.get_vec_normalize_env()
        if vec_normalize is not None:
            _save_atomically(self.folder / f"{CHECKPOINT_PREFIX}_vecnormalize_{steps}_steps.pkl", vec_normalize.save)
        if self.replay_buffer:
            _save_atomically(
                self.folder / f"{CHECKPOINT_PREFIX}_replay_buffer_{steps}_steps.pkl", self.model.save_replay_buffer
            )
        meta = {**self.metadata, "num_timesteps": int(steps)}
        path = save_packed(self.model, self.folder / f"{CHECKPOINT_PREFIX}_{steps}_steps.zip", vec_normalize, meta)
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
    """``save(tmp)`` into a temporary file beside ``path``, then rename it over ``path``."""
    tmp = path.with_name(f".{path.name}.tmp")
    save(str(tmp))
    os.replace(tmp, path)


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
    new best model is saved with its normalisation packed."""

    def __init__(self, eval_env: Any, *, seeds: list[int], out: Path, metadata: dict[str, Any], clock: Any, **kw: Any):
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
                from agents.policy import save_packed

                meta = {**self.metadata, "num_timesteps": int(self.num_timesteps)}
                save_packed(self.model, self.out / "best_model.zip", self.model.get_vec_normalize_env(), meta)
        return keep_going


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.train``: the same as ``ris-uav train``."""
    from agents.cli import run_standalone

    return run_standalone("train", argv)


if __name__ == "__main__":
    sys.exit(main())

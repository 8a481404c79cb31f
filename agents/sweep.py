"""``ris-uav sweep``: one ``ris-uav train`` run per (configuration, seed), then one table.

``ris-uav sweep --algo ppo --seeds 0-4 --params learning_rate=3e-4,1e-4 --timesteps 200000``

``--params KEY=V1,V2`` sweeps KEY over the values (the value is read as a Python literal, so a
comma makes a tuple of candidates; ``KEY=V`` fixes KEY). The grid is every combination of the
swept values, each trained with every seed of ``--seeds`` (``0-4`` or ``0,3,7``). Run ``i`` of
the grid goes to ``RUNS/TAG-seedS`` (``--runs``, default ``OUT/runs``; TAG names the configuration) and is trained by
``agents.train`` with ``--resume``, so a run that stops, or whose Ray worker dies, continues
from its latest checkpoint (``--checkpoint-freq``) when it is run again. Runs already finished
are skipped, so rerunning the command with ``--resume`` after an interruption completes the
sweep; without it, a ``--out`` (or ``--runs``) that holds a sweep is refused before any work.

With ``--backend ray`` each run is a Ray Tune trial (``--cpus-per-trial`` CPUs each, restarted
up to ``--max-failures`` times if its worker dies; on a multi-node cluster ``--out`` must be on
a filesystem every node sees); otherwise the runs go one after the other in this process.

Afterwards the learning curves are scored against SCA on the training-time evaluation seeds
(``agents.curves``, solved once per seed and cached) and the command writes
``OUT/sweep.md`` and ``OUT/sweep.json`` (the final model's learned/SCA ratio per configuration, mean and
95% CI across seeds) and ``OUT/learning_curves.png``.
"""

from __future__ import annotations

import argparse
import ast
import itertools
import json
import os
import re
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from agents import train
from agents.cli import run_standalone
from agents.curves import curve, sca_rates
from agents.hyperparams import ALGOS
from agents.policy import load_policy
from agents.safe_io import read_json
from baselines.executor import RAY_INSTALL_HINT, connect_ray, probe_ray_address
from ris_uav_env.options import add_env_kwargs_argument, parse_env_kwargs
from ris_uav_env.records import provenance, write_text
from ris_uav_env.rollout import fly_vector
from ris_uav_env.scenario import make_scenario
from ris_uav_env.vector import RisUavVectorEnv

SWEEP_FILES = ("sweep.md", "sweep.json", "learning_curves.png")


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> [0, 1, 2, 3, 4]; ``"0,3,7"`` -> [0, 3, 7]; ranges and lists mix (``"0-2,9"``)."""
    seeds: list[int] = []
    for part in text.split(","):
        first, sep, last = part.strip().partition("-")
        try:
            span = range(int(first), int(last) + 1) if sep else range(int(first), int(first) + 1)
        except ValueError:
            raise ValueError(f"--seeds {text!r}: expected e.g. 0-4 or 0,3,7") from None
        if not span:
            raise ValueError(f"--seeds {text!r}: empty range {part!r}")
        seeds.extend(span)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r}: a seed appears twice")
    return seeds


def parse_grid(items: list[str]) -> tuple[dict[str, Any], dict[str, list[Any]]]:
    """(fixed entries, swept entries) of ``--params``: ``KEY=V1,V2`` (a tuple literal) is swept
    over its values, ``KEY=V`` is fixed; a value that is not a Python literal stays a string."""
    fixed: dict[str, Any] = {}
    swept: dict[str, list[Any]] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"--params {item!r}: expected KEY=VALUE or KEY=V1,V2")
        if key in fixed or key in swept:
            raise ValueError(f"--params: {key} given twice")
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            value = text
        if isinstance(value, tuple):
            if len(value) < 1:
                raise ValueError(f"--params {item!r}: no values")
            swept[key] = list(value)
        else:
            fixed[key] = value
    return fixed, swept


def grid(fixed: dict[str, Any], swept: dict[str, list[Any]], seeds: list[int]) -> list[dict[str, Any]]:
    """One trial per (combination of swept values, seed): ``tag``, ``params``, ``seed``."""
    keys = list(swept)
    trials = []
    for values in itertools.product(*(swept[k] for k in keys)):
        chosen = dict(zip(keys, values, strict=True))
        tag = ",".join(f"{k}={v!r}" for k, v in chosen.items()) or "default"
        for seed in seeds:
            trials.append({"tag": tag, "swept": chosen, "params": {**fixed, **chosen}, "seed": seed})
    return trials


def _run_dir(runs: Path, trial: dict[str, Any]) -> Path:
    safe = "".join(c if c.isalnum() or c in "=.-_," else "_" for c in trial["tag"])
    return (runs / f"{safe}-seed{trial['seed']}").resolve()


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algo", choices=ALGOS, required=True, help="the SB3 algorithm")
    parser.add_argument("--env", default="RisUav-v0", help="Gymnasium id (default: %(default)s)")
    parser.add_argument("--seeds", default="0-2", help="training seeds, e.g. 0-4 or 0,3,7 (default: %(default)s)")
    parser.add_argument(
        "--params",
        nargs="*",
        default=[],
        metavar="KEY=V1,V2",
        help="yml entries to sweep (KEY=V1,V2: every value) or fix (KEY=V), e.g. learning_rate=3e-4,1e-4",
    )
    parser.add_argument("--timesteps", type=int, help="environment steps per run (default: n_timesteps of the yml)")
    parser.add_argument("--n-envs", type=int, help="parallel envs per run (default: n_envs of the yml)")
    add_env_kwargs_argument(parser, "env arguments, e.g. T=100")
    parser.add_argument("--hyperparams", type=Path, help="yml file (default: agents/hyperparams/ALGO.yml)")
    parser.add_argument(
        "--eval-freq", type=int, default=25_000, help="env steps between evaluations (default: %(default)s)"
    )
    parser.add_argument("--eval-episodes", type=int, default=20, help="evaluation seeds (default: %(default)s)")
    parser.add_argument(
        "--checkpoint-freq", type=int, default=25_000, help="env steps between checkpoints (default: %(default)s)"
    )
    parser.add_argument("--out", type=Path, default=Path("runs/sweep"), help="sweep folder (default: %(default)s)")
    parser.add_argument("--runs", type=Path, default=None, help="where the run folders go (default: OUT/runs)")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the sweep in --out: its finished runs are skipped, the others resumed, its table replaced",
    )
    parser.add_argument(
        "--backend", choices=("local", "ray"), default="local", help="runs one after the other (local) or Ray Tune"
    )
    parser.add_argument("--address", default=None, help="a running Ray cluster, with --backend ray")
    parser.add_argument("--cpus-per-trial", type=int, default=1, help="CPUs of each Tune trial (default: %(default)s)")
    parser.add_argument(
        "--max-failures", type=int, default=3, help="restarts of a Tune trial whose worker died (default: %(default)s)"
    )
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads per run (default: %(default)s)")


def train_argv(args: argparse.Namespace, trial: dict[str, Any], run_dir: Path) -> list[str]:
    """The ``ris-uav train`` arguments of one trial (always ``--resume``)."""
    argv = ["--algo", args.algo, "--env", args.env, "--seed", str(trial["seed"]), "--out", str(run_dir)]
    argv += ["--eval-freq", str(args.eval_freq), "--eval-episodes", str(args.eval_episodes)]
    argv += ["--checkpoint-freq", str(args.checkpoint_freq), "--threads", str(args.threads)]
    argv += ["--resume", "--no-progress"]
    if args.timesteps is not None:
        argv += ["--timesteps", str(args.timesteps)]
    if args.n_envs is not None:
        argv += ["--n-envs", str(args.n_envs)]
    if args.hyperparams is not None:
        argv += ["--hyperparams", str(Path(args.hyperparams).resolve())]
    if args.env_kwargs:
        argv += ["--env-kwargs", *args.env_kwargs]
    if trial["params"]:
        argv += ["--params", *(f"{k}={v!r}" for k, v in trial["params"].items())]
    return argv


def _finished(run_dir: Path, timesteps: int | None) -> bool:
    """Whether ``run_dir`` holds a finished run (its run.json reached ``timesteps``)."""
    path = run_dir / "run.json"
    if not path.is_file() or not (run_dir / "model.zip").is_file():
        return False
    return timesteps is None or int(json.loads(path.read_text())["timesteps"]) >= timesteps


CHECKPOINT_FILE = re.compile(r"rl_model(?:_(vecnormalize|replay_buffer))?_(\d+)_steps\.(?:zip|json|npz)")
"""A checkpoint's files (``agents.checkpoints``); an older version's pickles are left to ``--resume`` to refuse."""


def _readable(path: Path) -> bool:
    """Whether a checkpoint file reads whole: a zip (an ``.npz`` too) by its CRCs, JSON parsed; nothing unpickled."""

    try:
        if path.suffix == ".json":
            read_json(path)
            return True
        with zipfile.ZipFile(path) as archive:
            return archive.testzip() is None
    except Exception:
        return False


def drop_incomplete_checkpoints(run_dir: Path, kinds: set[str]) -> list[int]:
    """Move the newest checkpoints that are incomplete or unreadable to ``checkpoints/incomplete/``
    and return their steps, so that ``--resume`` takes the newest whole one.

    SB3 writes a checkpoint's files one after the other (model zip, replay buffer, VecNormalize
    statistics), none atomically: a worker killed in the middle leaves a truncated zip, or a
    model without its statistics, which ``--resume`` would load (or load unnormalised).
    ``kinds`` are the files a checkpoint must have: ``"model"`` and, as the run is configured,
    ``"vecnormalize"`` and ``"replay_buffer"``.
    """
    folder = run_dir / "checkpoints"
    steps: dict[int, dict[str, Path]] = {}
    for path in folder.glob("rl_model_*_steps.*"):
        match = CHECKPOINT_FILE.fullmatch(path.name)
        if match:
            steps.setdefault(int(match.group(2)), {})[match.group(1) or "model"] = path
    dropped = []
    for step in sorted(steps, reverse=True):
        files = steps[step]
        if set(files) >= kinds and all(_readable(p) for p in files.values()):
            break
        (folder / "incomplete").mkdir(exist_ok=True)
        for path in files.values():
            os.replace(path, folder / "incomplete" / path.name)
        dropped.append(step)
    return dropped


def train_args(argv: list[str]) -> argparse.Namespace:
    """The ``ris-uav train`` options of ``argv`` (as ``train_argv`` wrote them)."""
    parser = argparse.ArgumentParser()
    train.configure(parser)
    return parser.parse_args(argv)


def check_trials(specs: list[dict[str, Any]]) -> None:
    """Every run's inputs, as ``ris-uav train`` checks them (``--params`` against the algorithm's
    constructor, the yml, the env), before any run trains or any folder is made: a bad value
    fails the sweep at once with one line, not after the runs before it."""
    built: set[tuple[str, ...]] = set()
    for spec in specs:
        args = train_args(spec["argv"])
        setup = train.prepare(args)
        # The constructor's own checks once per configuration: the seeds of one share them.
        key = tuple(spec["argv"][spec["argv"].index("--params") :]) if "--params" in spec["argv"] else ()
        if key not in built:
            train.build(setup, args.seed, verbose=0)
            built.add(key)


def checkpoint_kinds(argv: list[str]) -> set[str]:
    """The files every checkpoint of the ``ris-uav train`` run of ``argv`` has."""
    args = train_args(argv)
    setup = train.prepare(args)
    kinds = {"model"}
    if setup.normalize is not None:
        kinds.add("vecnormalize")
    if args.algo == "sac":
        kinds.add("replay_buffer")
    return kinds


def run_trial(argv: list[str], run_dir: Path, timesteps: int | None) -> dict[str, Any]:
    """Train one run (``agents.train`` with ``argv``), resuming from its latest checkpoint, and
    record in ``run_dir/attempts.json`` the step each attempt started from."""
    if _finished(run_dir, timesteps):
        return {"run_dir": str(run_dir), "skipped": True}
    run_dir.mkdir(parents=True, exist_ok=True)
    dropped = drop_incomplete_checkpoints(run_dir, checkpoint_kinds(argv))
    checkpoint = train.latest_checkpoint(run_dir)
    log_path = run_dir / "attempts.json"
    attempts = json.loads(log_path.read_text()) if log_path.is_file() else []
    attempts.append(
        {
            "pid": os.getpid(),
            "started_from_steps": checkpoint[0] if checkpoint else 0,
            "dropped_incomplete_checkpoints": dropped,
        }
    )
    write_text(log_path, json.dumps(attempts, indent=1))
    train.run(train_args(argv))
    return {"run_dir": str(run_dir), "skipped": False, "attempts": len(attempts)}


def _tune_trial(config: dict[str, Any]) -> None:
    """One Tune trial: the run of ``config``; a restarted trial resumes from the run's checkpoint."""
    from ray import tune

    spec = config["spec"]
    result = run_trial(spec["argv"], Path(spec["run_dir"]), spec["timesteps"])
    tune.report({"finished": 1, "attempts": int(result.get("attempts", 0))})


def _run_with_tune(args: argparse.Namespace, specs: list[dict[str, Any]], storage: Path) -> None:
    try:
        import ray
        from ray import tune
    except ImportError as exc:
        raise ImportError(f"--backend ray needs Ray, which is not installed: {RAY_INSTALL_HINT}") from exc
    # --address, else RAY_ADDRESS, else a private Ray of all cores (never a cluster that happens to run here).
    started = connect_ray(args.address, None)
    try:
        trainable = tune.with_resources(_tune_trial, {"cpu": args.cpus_per_trial})
        tuner = tune.Tuner(
            trainable,
            param_space={"spec": tune.grid_search(specs)},
            tune_config=tune.TuneConfig(num_samples=1),
            run_config=tune.RunConfig(
                name="tune",
                storage_path=str(storage.resolve()),
                failure_config=tune.FailureConfig(max_failures=args.max_failures),
                verbose=0,
            ),
        )
        results = tuner.fit()
        errors = [r.error for r in results if r.error is not None]
        if errors:
            raise RuntimeError(f"{len(errors)} Tune trial(s) failed after {args.max_failures} restarts: {errors[0]}")
    finally:
        if started:
            ray.shutdown()


def _ci95(values: list[float]) -> float:
    from scipy import stats

    x = np.asarray(values, dtype=float)
    if x.size < 2:
        return float("nan")
    return float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))


def final_scores(run_dir: Path, cache: Path) -> dict[str, Any]:
    """The final model of ``run_dir`` (``model.zip``) flown on the training-time evaluation seeds in
    one ``RisUavVectorEnv``: its R-bar / SCA's on each seed (SCA cached in ``cache``), with the
    run's steps and wall time. The final model, not the last evaluation during training, because
    a run resumed from a checkpoint evaluates on a schedule shifted from the end."""
    seeds = json.loads((run_dir / "evaluations.json").read_text())["seeds"]
    policy = load_policy(run_dir / "model.zip")
    env_kwargs = dict(policy.metadata.get("env_kwargs", {}))
    scenario = make_scenario(None, env_kwargs)
    envs = RisUavVectorEnv(num_envs=len(seeds), scenario=scenario)
    info = fly_vector(policy, envs, seed=list(seeds), max_steps=scenario.N).info
    sca = sca_rates(seeds, env_kwargs, cache)
    ratios = np.asarray(info["average_rate"], dtype=float) / np.array([sca[s] for s in seeds])
    record = json.loads((run_dir / "run.json").read_text())
    return {
        "ratio_to_sca_mean": float(ratios.mean()),
        "ratio_to_sca_worst": float(ratios.min()),
        "timesteps": int(record["timesteps"]),
        "wall_time_s": float(record["wall_time_s"]),
    }


def summarise(trials: list[dict[str, Any]], finals: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per configuration: the final model's learned/SCA ratio across its seeds (mean, 95%
    CI half-width of the t distribution, min, max) and the mean training wall time."""
    rows = []
    for tag in dict.fromkeys(t["tag"] for t in trials):
        mine = [f for t, f in zip(trials, finals, strict=True) if t["tag"] == tag]
        final = [f["ratio_to_sca_mean"] for f in mine]
        rows.append(
            {
                "tag": tag,
                "seeds": [t["seed"] for t in trials if t["tag"] == tag],
                "final_ratio_mean": float(np.mean(final)),
                "final_ratio_ci95": _ci95(final),
                "final_ratio_min": float(np.min(final)),
                "final_ratio_max": float(np.max(final)),
                "final_ratios": final,
                "final_timesteps": [f["timesteps"] for f in mine],
                "wall_time_s_mean": float(np.mean([f["wall_time_s"] for f in mine])),
            }
        )
    return rows


def markdown(rows: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    lines = [
        "# Training sweep",
        "",
        f"{meta['algo'].upper()} on {meta['env']} {meta['env_kwargs'] or ''}, seeds {meta['seeds']}; final "
        f"learned/SCA ratio = the final model's R-bar / SCA's, averaged over the {meta['eval_episodes']} "
        "training-time evaluation seeds; 95% CI across seeds (t distribution).",
        "",
        "| configuration | seeds | final ratio to SCA (95% CI) | min | max | steps | wall time / run (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lo, hi = r["final_ratio_mean"] - r["final_ratio_ci95"], r["final_ratio_mean"] + r["final_ratio_ci95"]
        lines.append(
            f"| {r['tag']} | {len(r['seeds'])} | {r['final_ratio_mean']:.4f} ({lo:.4f}-{hi:.4f}) | "
            f"{r['final_ratio_min']:.4f} | {r['final_ratio_max']:.4f} | {max(r['final_timesteps'])} | "
            f"{r['wall_time_s_mean']:.1f} |"
        )
    lines += [
        "",
        "![learning curves](learning_curves.png)",
        "",
        f"- Command: `{meta['command']}`",
        f"- Backend: {meta['backend']}; sweep wall time {meta['wall_time_s']:.0f} s.",
        f"- Date (UTC): {meta['date_utc']}; machine: `{meta['machine']['uname']}`, nproc = {meta['machine']['nproc']}.",
        "",
    ]
    return "\n".join(lines)


def plot(path: Path, trials: list[dict[str, Any]], curves: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tags = list(dict.fromkeys(t["tag"] for t in trials))
    colors = {tag: f"C{i % 10}" for i, tag in enumerate(tags)}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    shown: set[str] = set()
    for t, c in zip(trials, curves, strict=True):
        label = t["tag"] if t["tag"] not in shown else None
        shown.add(t["tag"])
        axes[0].plot(c["timesteps"], c["ratio_to_sca_mean"], "-o", ms=3, color=colors[t["tag"]], label=label)
        axes[1].plot(c["wall_time_s"], c["ratio_to_sca_mean"], "-o", ms=3, color=colors[t["tag"]], label=label)
    for ax, xlabel in zip(axes, ("environment steps", "training wall time (s)"), strict=True):
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mean R-bar / SCA R-bar (ratio, eval seeds)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.suptitle("Training sweep: one line per seed, one colour per configuration")
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=130)
    plt.close(fig)
    os.replace(tmp, path)


def run(args: argparse.Namespace) -> int:
    seeds = parse_seeds(args.seeds)
    fixed, swept = parse_grid(args.params)
    parse_env_kwargs(args.env_kwargs)  # a malformed KEY=VALUE fails before any training
    if args.timesteps is not None and args.timesteps < 1:
        raise ValueError(f"--timesteps {args.timesteps}: must be >= 1")
    if args.timesteps is not None and args.eval_freq > args.timesteps:
        raise ValueError(f"--eval-freq {args.eval_freq} > --timesteps {args.timesteps}: a run would have no evaluation")
    if args.cpus_per_trial < 1 or args.max_failures < 0:
        raise ValueError("--cpus-per-trial must be >= 1 and --max-failures >= 0")
    if args.address is not None and args.backend != "ray":
        raise ValueError(f"--address {args.address}: only with --backend ray")
    if args.address is not None:
        probe_ray_address(args.address)  # in seconds, before any folder is made
    out = args.out.resolve()
    trials = grid(fixed, swept, seeds)
    runs = args.runs if args.runs is not None else out / "runs"
    used = [p for p in (out / "sweep.json", out / "sweep.md", out / "learning_curves.png") if p.exists()]
    used += [runs] if runs.is_dir() and any(runs.iterdir()) else []
    if used and not args.resume:
        raise FileExistsError(f"{used[0]} holds a sweep's results: pass --resume to continue it, or use another --out")
    specs = []
    for trial in trials:
        run_dir = _run_dir(runs, trial)
        specs.append({"argv": train_argv(args, trial, run_dir), "run_dir": str(run_dir), "timesteps": args.timesteps})
    check_trials(specs)
    out.mkdir(parents=True, exist_ok=True)
    began = time.perf_counter()
    if args.backend == "ray":
        _run_with_tune(args, specs, runs / "_tune")
    else:
        for i, spec in enumerate(specs, 1):
            print(f"sweep: run {i}/{len(specs)}: {Path(spec['run_dir']).name}")
            run_trial(spec["argv"], Path(spec["run_dir"]), spec["timesteps"])
    wall = time.perf_counter() - began
    cache = out / "sca_eval_seeds.json"
    curves = [curve(Path(spec["run_dir"]), cache) for spec in specs]
    finals = [final_scores(Path(spec["run_dir"]), cache) for spec in specs]
    rows = summarise(trials, finals)
    meta = {
        **provenance(),
        "algo": args.algo,
        "env": args.env,
        "env_kwargs": args.env_kwargs,
        "seeds": args.seeds,
        "eval_episodes": args.eval_episodes,
        "backend": "Ray Tune" + (f" at {args.address}" if args.address else "") if args.backend == "ray" else "local",
        "wall_time_s": wall,
    }
    doc = {"meta": meta, "configurations": rows, "trials": trials, "finals": finals, "curves": curves}
    write_text(out / "sweep.json", json.dumps(doc, indent=1, default=str) + "\n")
    write_text(out / "sweep.md", markdown(rows, meta))
    plot(out / "learning_curves.png", trials, curves)
    print((out / "sweep.md").read_text())
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.sweep``: the same as ``ris-uav sweep``."""
    return run_standalone("sweep", argv)


if __name__ == "__main__":
    sys.exit(main())

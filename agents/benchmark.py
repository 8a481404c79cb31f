"""``ris-uav benchmark``: a policy, or a training recipe, scored on the benchmark's tasks
(``baselines.benchmark``), each task the same way.

An *entry* is what is scored, under ``--name``: policy files (``--policy [TASK=]MODEL.zip``,
repeatable; several files of one task are its runs, e.g. one per training seed; a file without
``TASK=`` goes to the selected task whose env id and env kwargs its metadata names), or a recipe
(``--recipe sb3-ppo|sb3-sac|jax-ppo --budget STEPS --seeds S ...``: ``ris-uav train`` on every
task with every seed, its final ``model.zip`` (PPO in JAX writes one too), scored; the jax-ppo
recipe trains a task's seeds in one vmapped program, ``ris-uav train --backend jax --seeds``, split
over ``--cpu-devices`` host devices). Every task's
draws are its fixed seeds of ``--seed-range`` (test: the final score; validation: to choose
on), ``--draws`` of them (default: the task's own count).

The run folder (``--out``, default ``runs/benchmark-<UTC timestamp>/``) holds
``benchmark.json`` (the record: each task's optimiser and heuristic values on every draw, each
entry's objective on every draw of every run, the scores), ``benchmark.md`` (the tables),
``profile.png`` (the performance profiles) and ``aggregates.png`` (IQM and mean with their CIs),
and, for a recipe, its training runs under ``train/<entry>/<task>/seed<S>-<budget>/``. A used
folder is refused unless ``--overwrite`` (the record made again, the baselines recomputed; a
training run there that reached the budget is kept, one that stopped short is continued, as
``ris-uav train --resume`` does) or ``--resume`` (continue it: the baselines, runs and draws
the record holds are kept, the rest scored; a new ``--name`` adds an entry beside the others,
and the probability of improvement is reported between every two entries). The record is
rewritten atomically after every draw, so a stopped run loses at most that draw.

``--quick``: the two tasks of ``baselines.benchmark.QUICK_TASKS``, 3 draws each, and for a
recipe a budget of 512 steps with 2 envs of 128-step rollouts (a smoke run, not a score).
A recipe is refused before any work on a task it cannot train on (``_check_recipe``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents import jax_ppo, train
from agents.cli import run_standalone
from agents.hyperparams import load_hyperparams
from agents.policy import load_policy, read_model
from baselines.benchmark import (
    AGGREGATE_NAMES,
    QUICK_TASKS,
    TASKS,
    aggregate,
    baseline_values,
    fly_policy,
    get_tasks,
    improvement,
    make_env,
    per_draw,
    performance_profiles,
    score_matrix,
    task_summary,
)
from ris_uav_env.records import (
    add_overwrite_argument,
    claim_outputs,
    fresh_run_dir,
    markdown_table,
    provenance,
    provenance_markdown,
    save_figure,
    write_json,
    write_text,
)
from ris_uav_env.seeds import add_seed_range_argument

RECORD = "benchmark.json"
TABLE = "benchmark.md"
PROFILE = "profile.png"
AGGREGATES = "aggregates.png"
DEFAULT_SEEDS = {"sb3-ppo": (0, 1, 2), "sb3-sac": (0, 1, 2), "jax-ppo": (0, 1, 2, 3, 4)}
"""A recipe's training seeds where ``--seeds`` is not given: the issue's counts (at least 3 for SB3, 5 for
PPO in JAX, whose seeds train together in one program)."""
RECIPES = {"sb3-ppo": ("sb3", "ppo"), "sb3-sac": ("sb3", "sac"), "jax-ppo": ("jax", "ppo")}
"""``--recipe`` -> the ``ris-uav train --backend --algo`` it trains: Stable-Baselines3 with the
hyperparameters of ``agents/hyperparams``, or PPO in JAX (``agents.jax_ppo``, its ``PPOConfig``)."""
QUICK_DRAWS = 3
QUICK_BUDGET = 512
QUICK_TRAIN = {
    "sb3-ppo": ["--n-envs", "2", "--params", "n_steps=128", "batch_size=64"],
    "sb3-sac": ["--n-envs", "2", "--params", "learning_starts=64", "batch_size=64"],
    "jax-ppo": ["--n-envs", "2", "--params", "n_steps=128", "n_minibatches=2"],
}
"""``--quick``'s training options: 2 envs, small rollouts and batches."""
TAUS = 41
"""Thresholds of the performance profile, from the smallest score (0 at most) to the largest (1 at least)."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--policy",
        action="append",
        metavar="[TASK=]MODEL.zip",
        help="a policy file of `ris-uav train`/`imitate` (repeatable; several of one task are its runs)",
    )
    parser.add_argument("--recipe", choices=sorted(RECIPES), help="train on every task, then score the final models")
    parser.add_argument("--budget", type=int, help="a recipe's env steps per task and seed (--quick: 512)")
    parser.add_argument(
        "--seeds", type=int, nargs="+", help="a recipe's training seeds (default: 0 1 2; jax-ppo: 0 1 2 3 4)"
    )
    parser.add_argument(
        "--cpu-devices",
        type=int,
        metavar="N",
        help="jax-ppo: JAX host devices (one per CPU core) that a task's seeds, trained in one program, are split"
        f" over (default: the CPUs, {os.cpu_count()} here)",
    )
    parser.add_argument("--name", help="the entry's name in the tables (default: the recipe, or 'policy')")
    parser.add_argument("--tasks", nargs="+", metavar="TASK", help=f"the tasks (default: all: {', '.join(TASKS)})")
    parser.add_argument("--draws", type=int, help="draws per task (default: each task's own; --quick: 3)")
    add_seed_range_argument(parser)
    parser.add_argument("--quick", action="store_true", help="two tasks, 3 draws, a tiny recipe budget (a smoke run)")
    parser.add_argument("--out", type=Path, help="the run folder (default: runs/benchmark-<UTC timestamp>/)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out (or add an entry to it)")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap resamples of the aggregates (default 2000)")
    parser.add_argument("--list", action="store_true", help="print the tasks and exit")
    add_overwrite_argument(parser)


def _list_tasks() -> int:
    for t in TASKS.values():
        print(
            f"{t.name}: {t.env_id} {json.dumps(dict(t.env_kwargs))}; optimiser {' / '.join(t.reference)}; "
            f"heuristic {' / '.join(t.heuristics)}; {t.draws} draws; {t.objective}; {t.description}"
        )
    return 0


def policy_tasks(items: list[str], tasks: list[Any]) -> dict[str, list[str]]:
    """``--policy`` items -> task name -> policy paths; a path without ``TASK=`` goes to the one
    selected task whose env id and env kwargs its metadata names. Every file is read (safely:
    no code of it runs) before any work."""
    names = {t.name: t for t in tasks}
    out: dict[str, list[str]] = {}
    for item in items:
        task, sep, path = item.partition("=")
        if not sep or task not in names:
            if sep and not Path(item).exists():
                raise ValueError(f"--policy {item}: no selected task {task!r} (the tasks: {', '.join(names)})")
            task, path = "", item
        if not Path(path).is_file():
            raise FileNotFoundError(f"--policy {item}: no such file {path}")
        metadata = _metadata(path)
        if not task:
            trained = (metadata.get("env_id"), _canonical(metadata.get("env_kwargs", {})))
            matches = [t.name for t in tasks if (t.env_id, _canonical(t.env_kwargs)) == trained]
            if len(matches) != 1:
                raise ValueError(
                    f"--policy {item}: trained on {trained[0]} {trained[1]}, which is no selected task;"
                    " name its task: --policy TASK=MODEL.zip"
                )
            task = matches[0]
        out.setdefault(task, []).append(path)
    return out


def _metadata(path: str | Path) -> dict[str, Any]:
    """The packed metadata of a policy file (``load_model``'s kinds), read without running it."""
    if Path(path).suffix == ".npz":
        return dict(load_model(path).metadata)

    return dict(read_model(path).record.get("metadata", {}))


def _canonical(kwargs: Any) -> str:
    """Env kwargs as comparable text (numbers as floats, tuples as lists)."""

    def plain(value: Any) -> Any:
        if isinstance(value, bool) or not isinstance(value, (int, float, list, tuple, dict)):
            return value
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        return float(value)

    return json.dumps(plain(dict(kwargs)), sort_keys=True)


def _check(args: argparse.Namespace) -> None:
    if (args.policy is None) == (args.recipe is None):
        raise ValueError("name what to score: --policy MODEL.zip (repeatable) or --recipe, not both")
    if args.recipe is None and (args.budget is not None or args.seeds is not None):
        raise ValueError("--budget and --seeds are a recipe's (--recipe)")
    if args.recipe is not None and args.budget is None and not args.quick:
        raise ValueError("--recipe needs --budget (env steps per task and seed)")
    if args.budget is not None and args.budget < 1:
        raise ValueError(f"--budget {args.budget}: must be >= 1")
    if args.draws is not None and args.draws < 2:
        raise ValueError(f"--draws {args.draws}: need at least 2 for a confidence interval")
    if args.reps < 100:
        raise ValueError(f"--reps {args.reps}: need at least 100 bootstrap resamples")
    if args.resume and args.overwrite:
        raise ValueError("--resume continues the run in --out; --overwrite starts it again: not both")
    if args.resume and args.out is None:
        raise ValueError("--resume needs --out, the run folder to continue")
    if args.seeds is not None and len(set(args.seeds)) != len(args.seeds):
        raise ValueError(f"--seeds {' '.join(map(str, args.seeds))}: a seed named twice")
    if args.cpu_devices is not None and (args.recipe is None or RECIPES[args.recipe][0] != "jax"):
        raise ValueError("--cpu-devices: the jax-ppo recipe's")
    if args.cpu_devices is not None and args.cpu_devices < 1:
        raise ValueError(f"--cpu-devices {args.cpu_devices}: must be >= 1")


def run(args: argparse.Namespace) -> int:
    if args.list:
        return _list_tasks()
    _check(args)
    tasks = get_tasks(args.tasks if args.tasks is not None else (list(QUICK_TASKS) if args.quick else None))
    draws = {t.name: args.draws or (QUICK_DRAWS if args.quick else t.draws) for t in tasks}
    seeds = {t.name: t.seeds(args.seed_range, draws[t.name]) for t in tasks}
    name = args.name or (args.recipe or "policy")
    sources = policy_tasks(args.policy, tasks) if args.policy is not None else None
    if args.recipe is not None:
        if RECIPES[args.recipe][0] == "jax":
            # Before JAX starts (``_check_recipe`` makes the functional envs).
            args.cpu_devices = args.cpu_devices if args.cpu_devices is not None else (os.cpu_count() or 1)
            jax_ppo.request_cpu_devices(args.cpu_devices)
        _check_recipe(args.recipe, tasks)
    out = args.out if args.out is not None else fresh_run_dir("benchmark")
    paths = [out / f for f in (RECORD, TABLE, PROFILE, AGGREGATES)]
    meta = provenance(getattr(args, "command_line", None))
    if args.resume:
        record = _resumed(out / RECORD, args.seed_range, seeds, meta)
    else:
        claim_outputs(paths, args.overwrite)
        record = {"meta": meta, "seed_range": args.seed_range, "tasks": {}, "entries": {}}
    out.mkdir(parents=True, exist_ok=True)
    for task in tasks:
        entry = record["tasks"].setdefault(
            task.name,
            {
                "env_id": task.env_id,
                "env_kwargs": dict(task.env_kwargs),
                "kind": task.kind,
                "reference": list(task.reference),
                "heuristics": list(task.heuristics),
                "objective": task.objective,
                "description": task.description,
                "seeds": seeds[task.name],
                "baselines": {},
            },
        )
        entry["seeds"] = seeds[task.name]
    recipe = (
        None
        if args.recipe is None
        else {
            "recipe": args.recipe,
            "budget": args.budget if args.budget is not None else QUICK_BUDGET,
            "seeds": args.seeds if args.seeds is not None else list(DEFAULT_SEEDS[args.recipe]),
            "quick": bool(args.quick),
        }
    )
    scored = record["entries"].setdefault(name, {"recipe": recipe, "runs": {}})
    if scored.get("recipe") != recipe:
        raise ValueError(f"--name {name}: the record's entry of that name is {scored.get('recipe')}, not {recipe}")
    began = time.perf_counter()
    for task in tasks:
        _score_baselines(task, record, out)
        if sources is not None and task.name not in sources:
            continue
        models = sources[task.name] if sources is not None else _train_recipe(task, recipe, name, out, args)
        _score_runs(task, record, scored, models, out)
    record["wall_time_s"] = record.get("wall_time_s", 0.0) + time.perf_counter() - began
    _finish(record, out, args.reps)
    print(f"wrote {out / RECORD}, {out / TABLE} and the figures")
    return 0


def _resumed(path: Path, seed_range: str, seeds: dict[str, list[int]], meta: dict[str, Any]) -> dict[str, Any]:
    """The record at ``path``, checked to be of these draws (the same seed range, each task's
    seeds the ones it holds)."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"--resume: cannot read {path}: {exc}") from exc
    if record.get("seed_range") != seed_range:
        raise ValueError(f"--resume: {path} scores {record.get('seed_range')} draws, not {seed_range}")

    for task, own in seeds.items():
        if task not in record["tasks"]:
            continue
        t, kept = TASKS[task], record["tasks"][task]
        if (kept["env_id"], kept["env_kwargs"], kept["reference"], kept["heuristics"]) != (
            t.env_id,
            json.loads(json.dumps(dict(t.env_kwargs))),
            list(t.reference),
            list(t.heuristics),
        ):
            raise ValueError(f"--resume: {path} holds another definition of {task} (env, kwargs or methods)")
        held = kept["seeds"]
        if held != own:
            raise ValueError(f"--resume: {path} scores {len(held)} draws of {task}, not {len(own)}: pass --draws")
    record["earlier_runs"] = [*record.get("earlier_runs", []), record["meta"]]
    record["meta"] = meta
    return record


def _save(record: dict[str, Any], out: Path) -> None:
    write_json(out / RECORD, record)


def _score_baselines(task: Any, record: dict[str, Any], out: Path) -> None:
    """The task's optimiser and heuristics on every draw the record lacks, saved after each."""

    held = record["tasks"][task.name]["baselines"]
    for seed in record["tasks"][task.name]["seeds"]:
        if str(seed) in held:
            continue
        held[str(seed)] = baseline_values(task, seed)
        print(f"{task.name} seed {seed}: " + ", ".join(f"{k} {v:.4g}" for k, v in held[str(seed)].items()), flush=True)
        _save(record, out)


def _score_runs(task: Any, record: dict[str, Any], entry: dict[str, Any], models: list[str], out: Path) -> None:
    """Each model's objective on every draw of ``task`` its run in the record lacks."""

    runs = entry["runs"].setdefault(task.name, [])
    for model in models:
        run = next((r for r in runs if r["model"] == str(model)), None)
        if run is None:
            run = {"model": str(model), "values": {}}
            runs.append(run)
        todo = [s for s in record["tasks"][task.name]["seeds"] if str(s) not in run["values"]]
        if not todo:
            continue
        policy = load_model(model)
        env = make_env(task)
        for seed in todo:
            run["values"][str(seed)] = fly_policy(task, policy, seed, env)
            _save(record, out)


def _check_recipe(recipe: str, tasks: list[Any]) -> None:
    """Refuse, before any work, a task the recipe cannot train on: no entry for its env id in
    the yml (SB3); no functional env of its setting (JAX, which selects its run on the setting's
    objective: ``rollout.Flight.score``)."""
    backend, algo = RECIPES[recipe]
    for task in tasks:
        if backend == "sb3":
            load_hyperparams(algo, task.env_id)
            continue
        from ris_uav_env import functional

        try:
            functional.make(task.env_id, **dict(task.env_kwargs))
        except (ValueError, TypeError) as exc:
            raise ValueError(f"--recipe {recipe}: task {task.name} has no functional env ({exc})") from None


def load_model(path: str | Path) -> Any:
    """A policy file: an older ``policy.npz`` of ``ris-uav train --backend jax`` (``agents.jax_ppo``), or
    a model zip (``agents.load_policy``)."""
    if Path(path).suffix == ".npz":
        return jax_ppo.load_policy(path)

    return load_policy(path)


def _train_recipe(task: Any, recipe: dict[str, Any], name: str, out: Path, args: argparse.Namespace) -> list[str]:
    """``ris-uav train`` of ``recipe`` on ``task`` for each of its seeds (a run finished before is
    kept; one stopped is resumed); the final models' paths."""

    backend, algo = RECIPES[recipe["recipe"]]
    # The budget in the name: a finished run is reused only by the same recipe, budget, task and seed
    # (and ``ris-uav train --resume`` refuses one of other hyperparameters).
    folders = {seed: out / "train" / name / task.name / f"seed{seed}-{recipe['budget']}" for seed in recipe["seeds"]}
    common = [
        *("--algo", algo, "--backend", backend, "--env", task.env_id, "--env-kwargs"),
        *(f"{k}={v!r}" for k, v in task.env_kwargs.items()),
        *("--timesteps", str(recipe["budget"])),
        *(QUICK_TRAIN[recipe["recipe"]] if recipe["quick"] else []),
    ]
    if backend == "jax":
        # The seeds whose run is absent (one compiled call: a run is whole or absent), trained together in
        # one vmapped program over the CPU devices (``Trainer.fit_seeds``), then each moved to its folder.
        missing = [seed for seed in recipe["seeds"] if not (folders[seed] / "model.zip").is_file()]
        if missing:
            program = out / "train" / name / task.name / f"program-{recipe['budget']}"
            shutil.rmtree(program, ignore_errors=True)  # a program stopped before it wrote its runs
            seeds = [str(seed) for seed in missing]
            argv = [*common, "--seeds", *seeds, "--cpu-devices", str(args.cpu_devices), "--out", str(program)]
            print(f"{task.name}: training {recipe['recipe']} seeds {' '.join(seeds)} for {recipe['budget']} steps")
            _train(argv, args)
            for seed in missing:
                shutil.rmtree(folders[seed], ignore_errors=True)
                (program / f"seed{seed}").rename(folders[seed])
            program.rmdir()
        return [str(folders[seed] / "model.zip") for seed in recipe["seeds"]]
    for seed, folder in folders.items():
        steps = train.trained_steps(folder)
        if steps is not None and steps >= recipe["budget"]:
            continue
        argv = [*common, "--seed", str(seed), "--out", str(folder), "--no-progress"]
        print(f"{task.name}: training {recipe['recipe']} seed {seed} for {recipe['budget']} steps", flush=True)
        _train([*argv, *(["--resume"] if folder.exists() else [])], args)
    return [str(folder / "model.zip") for folder in folders.values()]


def _train(argv: list[str], args: argparse.Namespace) -> None:
    """``ris-uav train`` with ``argv``, its record naming the benchmark's command line."""
    parser = argparse.ArgumentParser()
    train.configure(parser)
    train_args = parser.parse_args(argv)
    train_args.command_line = f"{getattr(args, 'command_line', 'ris-uav benchmark')} (ris-uav train {' '.join(argv)})"
    train.run(train_args)


# The scores, the tables and the figures ----------------------------------------------------------


def summarise(record: dict[str, Any], reps: int) -> dict[str, Any]:
    """Per entry and task, ``baselines.benchmark.task_summary`` of its finished runs; per entry,
    the IQM and mean of its normalised scores over the tasks where every run is finished and
    the score is defined; the probability of improvement between every two entries on their
    common tasks."""

    per_task: dict[str, dict[str, Any]] = {}
    for name, entry in record["entries"].items():
        per_task[name] = {}
        for task_name, runs in entry["runs"].items():
            seeds = record["tasks"][task_name]["seeds"]
            baselines = record["tasks"][task_name]["baselines"]
            done = [r for r in runs if all(str(s) in r["values"] for s in seeds)]
            if not done or not all(str(s) in baselines for s in seeds):
                continue
            values = [[r["values"][str(s)] for s in seeds] for r in done]
            per_task[name][task_name] = task_summary(TASKS[task_name], baselines, seeds, values)
    matrices: dict[str, Any] = {}
    aggregated_tasks: dict[str, list[str]] = {}
    notes: list[str] = []
    for name, summaries in per_task.items():
        defined = [t for t, s in summaries.items() if s["normalised_mean"] is not None]
        if not defined:
            continue
        try:
            matrices[name] = score_matrix(summaries, defined)
        except ValueError as exc:
            notes.append(f"{name}: not aggregated: {exc}")
            continue
        aggregated_tasks[name] = defined
        if len(matrices[name]) == 1:
            notes.append(
                f"{name}: one run a task, so the stratified bootstrap (over runs within each task) has nothing to"
                " resample: its aggregate CIs are the point estimates."
            )
    aggregates = aggregate(matrices, reps) if matrices else {}
    pairs: dict[str, Any] = {}
    names = list(matrices)
    for i, x in enumerate(names):
        for y in names[i + 1 :]:
            common = [t for t in aggregated_tasks[x] if t in aggregated_tasks[y]]
            if not common:
                continue
            mx = score_matrix(per_task[x], common)
            my = score_matrix(per_task[y], common)
            pairs[f"P({x} > {y})"] = {"tasks": common, **improvement(mx, my, reps)}
    return {
        "tasks": per_task,
        "aggregated_tasks": aggregated_tasks,
        "aggregates": aggregates,
        "probability_of_improvement": pairs,
        "notes": notes,
        "matrices": {n: np.asarray(m).tolist() for n, m in matrices.items()},
    }


def _finish(record: dict[str, Any], out: Path, reps: int) -> None:
    record["summary"] = summarise(record, reps)
    _save(record, out)
    write_text(out / TABLE, markdown(record))
    _figures(record, out, reps)


def _ci(ci: list[float] | None, digits: int = 4) -> str:
    return "-" if ci is None else f"[{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"


def markdown(record: dict[str, Any]) -> str:
    summary = record["summary"]
    lines = [
        "# ris-uav benchmark",
        "",
        *provenance_markdown(record["meta"]),
        "",
        *(f"Continued from: `{m['command']}` ({m['date_utc']})  " for m in record.get("earlier_runs", [])),
        "",
        f"Draws: the first seeds of each task's {record['seed_range']} range (`ris_uav_env.seeds`). Ratio: R / R_opt on"
        " each draw, its mean over runs and draws with a 95% percentile-bootstrap CI over draws. Normalised score:"
        " (mean R - mean R_heur) / (mean R_opt - mean R_heur), 1 = the optimiser, 0 = the heuristic (each the best"
        " of its methods on every draw), with a 95% paired bootstrap CI over draws.",
        "",
        "## Tasks",
        "",
        *markdown_table(
            ["task", "env", "optimiser", "heuristic", "draws", "objective", "heuristic / optimiser"],
            [
                [
                    name,
                    f"`{t['env_id']}` `{json.dumps(t['env_kwargs'])}`",
                    " / ".join(t["reference"]),
                    " / ".join(t["heuristics"]),
                    len(t["seeds"]),
                    t["objective"],
                    _heuristic_ratio(name, t),
                ]
                for name, t in record["tasks"].items()
            ],
        ),
    ]
    for name, tasks in summary["tasks"].items():
        entry = record["entries"][name]
        recipe = entry.get("recipe")
        lines += ["", f"## {name}", ""]
        if recipe is not None:
            lines.append(
                f"Recipe {recipe['recipe']}: {recipe['budget']} env steps per task and seed, seeds "
                f"{', '.join(map(str, recipe['seeds']))}, the final model of each run scored"
                + (" (--quick: a smoke run, not a score)." if recipe["quick"] else ".")
            )
        else:
            lines.append(
                "Policies: "
                + "; ".join(f"{t}: " + ", ".join(f"`{r['model']}`" for r in runs) for t, runs in entry["runs"].items())
                + "."
            )
        lines += [
            "",
            *markdown_table(
                [
                    "task",
                    "runs",
                    "mean R",
                    "mean R_opt",
                    "mean R_heur",
                    "R / R_opt (95% CI)",
                    "worst",
                    "normalised (95% CI)",
                ],
                [
                    [
                        t,
                        s["runs"],
                        f"{s['mean_R']:.4g}",
                        f"{s['mean_R_opt']:.4g}",
                        f"{s['mean_R_heur']:.4g}",
                        f"{s['ratio_mean']:.4f} {_ci(s['ratio_ci95'])}",
                        f"{s['ratio_worst']:.4f}",
                        "undefined: " + s["undefined"]
                        if s["normalised_mean"] is None
                        else f"{s['normalised_mean']:.3f} {_ci(s['normalised_ci95'], 3)}",
                    ]
                    for t, s in tasks.items()
                ],
            ),
        ]
    if summary["aggregates"]:
        lines += [
            "",
            "## Across tasks and runs",
            "",
            "Normalised scores of every (run, task), computed by rliable: IQM and mean with stratified-bootstrap"
            " 95% CIs; the probability of improvement P(X > Y) over the tasks both entries have.",
            "",
            *markdown_table(
                ["entry", "tasks", "runs x tasks", "IQM (95% CI)", "mean (95% CI)"],
                [
                    [
                        name,
                        ", ".join(summary["aggregated_tasks"][name]),
                        "x".join(map(str, (len(summary["matrices"][name]), len(summary["aggregated_tasks"][name])))),
                        f"{a['IQM']['value']:.3f} {_ci(a['IQM']['ci95'], 3)}",
                        f"{a['mean']['value']:.3f} {_ci(a['mean']['ci95'], 3)}",
                    ]
                    for name, a in summary["aggregates"].items()
                ],
            ),
        ]
        for pair, p in summary["probability_of_improvement"].items():
            lines.append(f"\n{pair} = {p['value']:.3f} {_ci(p['ci95'], 3)} on {', '.join(p['tasks'])}.")
        lines += ["", f"Figures: [{PROFILE}]({PROFILE}) (performance profiles), [{AGGREGATES}]({AGGREGATES})."]
    lines += [f"\n{note}" for note in summary["notes"]]
    return "\n".join(lines) + "\n"


def _heuristic_ratio(name: str, task: dict[str, Any]) -> str:
    """The mean over the scored draws of R_heur / R_opt."""

    seeds = [s for s in task["seeds"] if str(s) in task["baselines"]]
    if not seeds:
        return "-"
    R_opt, R_heur = per_draw(TASKS[name], task["baselines"], seeds)
    return f"{(R_heur / R_opt).mean():.4f}"


def _figures(record: dict[str, Any], out: Path, reps: int) -> None:
    """The performance profiles and the aggregates with their CIs (rliable's plots)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import plot_utils

    summary = record["summary"]
    matrices = {n: np.asarray(m) for n, m in summary["matrices"].items()}
    if not matrices:
        return
    every = np.concatenate([m.ravel() for m in matrices.values()])
    taus = np.linspace(min(0.0, every.min()), max(1.0, every.max()), TAUS)
    profiles, cis = performance_profiles(matrices, taus, reps)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    plot_utils.plot_performance_profiles(
        profiles,
        taus,
        performance_profile_cis=cis,
        ax=ax,
        xlabel=r"normalised score $\tau$ (0 heuristic, 1 optimiser)",
        ylabel=r"fraction of runs with score $> \tau$",
    )
    # The lines, one per entry in ``profiles``' order (the CI bands are artists too: a legend of labels
    # alone would pair the second label with the first band).
    ax.legend(ax.get_lines()[: len(profiles)], [*profiles], loc="lower left")
    fig.tight_layout()
    save_figure(fig, out / PROFILE, dpi=130)
    plt.close(fig)
    points = {n: np.array([a[s]["value"] for s in AGGREGATE_NAMES]) for n, a in summary["aggregates"].items()}
    intervals = {
        n: np.array([[a[s]["ci95"][0] for s in AGGREGATE_NAMES], [a[s]["ci95"][1] for s in AGGREGATE_NAMES]])
        for n, a in summary["aggregates"].items()
    }
    # rliable sizes the figure by its rows and places the label in figure fractions: the figure is made
    # at least 1.5 in tall and the label kept 0.55 in below the axes, clear of the tick labels.
    height = max(1.5, 0.6 * len(points))
    fig, _ = plot_utils.plot_interval_estimates(
        points,
        intervals,
        metric_names=list(AGGREGATE_NAMES),
        algorithms=list(points),
        xlabel="normalised score (0 heuristic, 1 optimiser)",
        max_ticks=3,
        subfigure_width=4.5,
        row_height=height / len(points),
        xlabel_y_coordinate=-0.55 / height,
    )
    for axis in fig.axes:
        # An entry with one run a task has a zero-width CI at an end of the range: a margin keeps its
        # point off the frame.
        low, high = axis.get_xlim()
        pad = 0.05 * (high - low)
        axis.set_xlim(low - pad, high + pad)
    save_figure(fig, out / AGGREGATES, dpi=130, bbox_inches="tight")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.benchmark``: the same as ``ris-uav benchmark``."""

    return run_standalone("benchmark", argv)


if __name__ == "__main__":
    sys.exit(main())

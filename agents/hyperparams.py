"""Hyperparameters in the rl-zoo3 format: ``agents/hyperparams/{algo}.yml``, keyed by env id."""

from __future__ import annotations

import ast
import difflib
import inspect
import math
import types
import typing
from pathlib import Path
from typing import Any

HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
ALGOS = ("ppo", "sac")
# Entries that configure the run rather than the algorithm's constructor (rl-zoo3's names).
RUN_KEYS = ("n_envs", "n_timesteps", "policy", "normalize")


def _python_value(text: str) -> Any:
    """rl-zoo3 writes ``policy_kwargs`` as ``"dict(...)"``; accept literals and ``dict(...)`` calls only."""
    tree = ast.parse(text, mode="eval")

    def convert(node: ast.AST) -> Any:
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
            return {kw.arg: convert(kw.value) for kw in node.keywords}
        if isinstance(node, ast.List):
            return [convert(e) for e in node.elts]
        if isinstance(node, ast.Dict):
            return {convert(k): convert(v) for k, v in zip(node.keys, node.values, strict=True)}
        return ast.literal_eval(node)

    return convert(tree.body)


def load_hyperparams(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The entry for ``env_id`` in the yml of ``algo``, with rl-zoo3's strings parsed.

    Raises:
        ValueError: one line naming the file, when it is a folder, not YAML, not a table of
            entries keyed by env id, or has no entry for ``env_id``.
        FileNotFoundError: when there is no file at ``path``.
    """
    import yaml

    if algo not in ALGOS:
        raise ValueError(f"algo = {algo!r}: expected one of {', '.join(ALGOS)}")
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    if path.is_dir():
        raise ValueError(f"{path}: a folder, not a hyperparameter file")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such hyperparameter file")
    try:
        table = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        problem = getattr(exc, "problem", None) or type(exc).__name__
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ValueError(f"{path}: not a valid YAML file ({problem}{where})") from None
    if not isinstance(table, dict):
        raise ValueError(f"{path}: expected entries keyed by env id, found {type(table).__name__}")
    if env_id not in table:
        raise ValueError(f"{path} has no entry for env {env_id!r}; it has {', '.join(map(str, table))}")
    if not isinstance(table[env_id], dict):
        raise ValueError(f"{path}: the entry for {env_id!r} is no table of KEY: VALUE")
    params = parse_strings(dict(table[env_id]), f"{path} ({env_id}):")
    if params.get("normalize") is True:
        params["normalize"] = {}
    return params


def parse_strings(params: dict[str, Any], source: str) -> dict[str, Any]:
    """``params`` with rl-zoo3's strings of ``policy_kwargs`` and ``normalize`` (``"dict(...)"``)
    read as values; ``source`` names where they came from in the error.

    Raises:
        ValueError: one line, for such a string that is neither a literal nor a ``dict(...)``.
    """
    for key in ("policy_kwargs", "normalize"):
        if isinstance(params.get(key), str):
            try:
                params[key] = _python_value(params[key])
            except (ValueError, SyntaxError, TypeError):
                raise ValueError(f"{source} {key}={params[key]!r}: not a literal or dict(...)") from None
    return params


def normalisation(value: Any) -> dict[str, Any] | None:
    """The ``VecNormalize`` keyword arguments of a ``normalize`` entry: True -> {} (the defaults),
    False or None -> None (no normalisation), a dict as it is."""
    if value is True:
        return {}
    if value is False or value is None:
        return None
    if isinstance(value, dict):
        return value
    raise ValueError(f"normalize = {value!r}: expected True, False or a dict of VecNormalize arguments")


# The SB3 constructor's arguments that ``ris-uav train`` sets itself, and the option that does.
SET_BY_TRAIN = {
    "env": "--env",
    "seed": "--seed",
    "tensorboard_log": "--out",
    "verbose": "--verbose",
    "device": "nothing (runs train on the CPU)",
    "_init_setup_model": "nothing",
}
# Counts the constructors type as any int but that make no run below these (n_steps = 0 collects
# nothing and divides by zero; learning_starts = 0 starts learning at once).
MINIMUM = {
    "n_envs": 1,
    "n_timesteps": 1,
    "n_steps": 1,
    "batch_size": 1,
    "n_epochs": 1,
    "buffer_size": 1,
    "learning_starts": 0,
    "target_update_interval": 1,
}
# What the entries of RUN_KEYS must be (they are read by ris-uav train, not by the constructor).
RUN_KEY_TYPES: dict[str, Any] = {"n_envs": int, "n_timesteps": float, "policy": str, "normalize": bool | dict | None}


def _fits(value: Any, annotation: Any) -> bool:
    """Whether ``value``, a Python literal from a yml or ``--params``, has the type ``annotation``
    of a constructor argument. Callables and classes (a schedule, an action noise) cannot be
    written as literals, so nothing fits them."""
    if annotation is inspect.Parameter.empty or annotation is Any:
        return True
    origin = typing.get_origin(annotation)
    if origin is typing.Union or origin is types.UnionType:
        return any(_fits(value, a) for a in typing.get_args(annotation))
    if annotation is None or annotation is type(None):
        return value is None
    if annotation is bool:
        return isinstance(value, bool)
    if annotation is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if annotation is float:
        return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if annotation is str:
        return isinstance(value, str)
    if annotation is dict or origin is dict:
        return isinstance(value, dict)
    if origin is tuple:
        kinds = typing.get_args(annotation)
        return (
            isinstance(value, tuple | list)
            and len(value) == len(kinds)
            and all(_fits(v, k) for v, k in zip(value, kinds, strict=True))
        )
    return False


def _describe(annotation: Any) -> str:
    """``float | Callable`` -> "a finite number": the literals that fit ``annotation``."""
    origin = typing.get_origin(annotation)
    if origin is typing.Union or origin is types.UnionType:
        words = [_describe(a) for a in typing.get_args(annotation)]
        return " or ".join(dict.fromkeys(w for w in words if w))
    names = {bool: "True or False", int: "an integer", float: "a finite number", str: "a string", dict: "a dict"}
    if annotation is None or annotation is type(None):
        return "None"
    if origin is tuple:
        return f"a tuple ({', '.join(getattr(a, '__name__', str(a)) for a in typing.get_args(annotation))})"
    return names.get(origin or annotation, "")


def check_params(algo_cls: type, params: dict[str, Any], where: dict[str, str]) -> None:
    """Check every entry of ``params`` (a yml entry with ``--params`` on top) against the
    constructor of ``algo_cls`` before anything is built: a known name, a literal of its type,
    a count of at least ``MINIMUM``. ``where[key]`` says where an entry came from (``--params``
    or the yml), for the message.

    Raises:
        ValueError: one line naming the first bad entry and where it came from.
    """
    signature = inspect.signature(algo_cls.__init__).parameters
    accepted = [k for k in signature if k != "self" and k not in SET_BY_TRAIN] + list(RUN_KEYS)
    for key, value in params.items():
        source = where.get(key, "the hyperparameters")
        if key in SET_BY_TRAIN:
            raise ValueError(f"{source} {key}: set by ris-uav train through {SET_BY_TRAIN[key]}, not as a parameter")
        if key not in accepted:
            close = difflib.get_close_matches(key, accepted, n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ValueError(f"{source} {key}: not a parameter of {algo_cls.__name__} or of the run{hint}")
        annotation = RUN_KEY_TYPES[key] if key in RUN_KEYS else signature[key].annotation
        if not _fits(value, annotation):
            expected = _describe(annotation) or "something a literal cannot express"
            raise ValueError(f"{source} {key}={value!r}: expected {expected}")
        if key in MINIMUM and not value >= MINIMUM[key]:
            raise ValueError(f"{source} {key}={value!r}: must be >= {MINIMUM[key]}")


def split(params: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(run settings, keyword arguments of the SB3 algorithm)."""
    run = {k: params[k] for k in RUN_KEYS if k in params}
    algo_kwargs = {k: v for k, v in params.items() if k not in RUN_KEYS}
    return run, algo_kwargs


def whole_rounds(
    total: int, per: int, noun: str, detail: str, start: int = 0, up: bool = True
) -> tuple[int, str | None]:
    """The steps a run of ``--timesteps total`` takes in whole ``noun``s of ``per`` steps (from
    ``start``, the steps resumed), rounded up (SB3's ``learn`` stops at the first whole one at or
    past the total) or down (``up=False``: JAX PPO's one compiled run), and the line that says so
    where that differs from ``total``: the one wording of both backends
    (``--timesteps 300 rounded up to 384 = 3 rollouts of n_steps x n_envs = 64 x 2``)."""
    if total <= start:
        return total, None
    rounds = -(-(total - start) // per) if up else (total - start) // per
    target = start + rounds * per
    if target == total:
        return total, None
    after = f" after the {start} steps resumed" if start else ""
    plural = "s" * (rounds != 1)
    way = "up" if up else "down"
    return target, f"--timesteps {total} rounded {way} to {target} = {rounds} {noun}{plural} of {detail}{after}"

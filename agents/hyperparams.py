"""Hyperparameters in the rl-zoo3 format: ``agents/hyperparams/{algo}.yml``, keyed by env id."""

from __future__ import annotations

import ast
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
    """The entry for ``env_id`` in the yml of ``algo``, with rl-zoo3's strings parsed."""
    import yaml

    if algo not in ALGOS:
        raise ValueError(f"algo = {algo!r}: expected one of {', '.join(ALGOS)}")
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    with open(path) as f:
        table = yaml.safe_load(f)
    if env_id not in table:
        raise ValueError(f"{path} has no entry for env {env_id!r}; it has {', '.join(table)}")
    params = dict(table[env_id])
    for key in ("policy_kwargs", "normalize"):
        if isinstance(params.get(key), str):
            params[key] = _python_value(params[key])
    if params.get("normalize") is True:
        params["normalize"] = {}
    return params


def split(params: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(run settings, keyword arguments of the SB3 algorithm)."""
    run = {k: params[k] for k in RUN_KEYS if k in params}
    algo_kwargs = {k: v for k, v in params.items() if k not in RUN_KEYS}
    return run, algo_kwargs

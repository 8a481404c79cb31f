"""``python results/jax/ppo/compile_split.py``: where JAX PPO's training time goes, compilation against the run.

For each candidate of ``tune.py`` named in ``NAMES`` (``RisUav-v0``, seed 0, XLA on one thread), the
``jax.jit`` of ``agents.jax_ppo.make_train(...).train`` is timed in its three parts: tracing and
lowering, XLA's compilation, and the compiled run. The compiled program is the one ``ris-uav train
--backend jax`` runs; compilation does not depend on ``total_timesteps`` (a ``lax.scan`` over the
updates), so it is what any JAX run pays before its first step. Writes ``compile_split.json`` and
``compile_split.md`` beside this file.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))

from ris_uav_env.records import markdown_table, provenance, provenance_markdown, write_json, write_text  # noqa: E402

NAMES = ("32x256-anneal-lr6e-4", "32x256-anneal-lr6e-4-600k", "32x256-anneal-lr6e-4-1200k")


def split(overrides: dict[str, Any]) -> dict[str, float]:
    """Seconds of tracing and lowering, compiling, and running the whole training of ``overrides``."""
    import jax

    from agents.jax_ppo import config_from, make_train
    from ris_uav_env import functional

    env, params = functional.make("RisUav-v0")
    trainer = make_train(env, params, config_from(overrides))
    key, theta0 = jax.random.PRNGKey(0), trainer.initial(0)
    start = time.perf_counter()
    lowered = jax.jit(trainer.train).lower(key, theta0)
    traced = time.perf_counter()
    compiled = lowered.compile()
    built = time.perf_counter()
    jax.block_until_ready(compiled(key, theta0))
    ran = time.perf_counter()
    return {"trace_lower_s": traced - start, "compile_s": built - traced, "run_s": ran - built}


def main() -> int:
    import jax.numpy as jnp
    from tune import CANDIDATES

    jnp.zeros(1).block_until_ready()  # the backend's start-up, outside every timed part
    record: dict[str, Any] = {**provenance("python results/jax/ppo/compile_split.py"), "rows": {}}
    for name in NAMES:
        row = {"config": CANDIDATES[name], **split(CANDIDATES[name])}
        row["run_us_per_step"] = 1e6 * row["run_s"] / CANDIDATES[name]["total_timesteps"]
        record["rows"][name] = row
        print(name, {k: round(v, 2) for k, v in row.items() if k.endswith("_s")}, flush=True)
    rows = [
        (f"`{n}`", r["config"]["total_timesteps"], f"{r['trace_lower_s']:.2f}", f"{r['compile_s']:.2f}",
         f"{r['run_s']:.2f}", f"{r['run_us_per_step']:.1f}")
        for n, r in record["rows"].items()
    ]  # fmt: skip
    lines = [
        "# JAX PPO on RisUav-v0: compilation against the run",
        "",
        "One process, XLA on one thread, seed 0; each candidate's `jax.jit(train)` timed in its parts "
        "(`compile_split.py`'s docstring).",
        "",
        *markdown_table(["candidate", "total_timesteps", "trace + lower s", "compile s", "run s", "run us/step"], rows),
        "",
        *provenance_markdown(record),
        "",
    ]
    write_json(HERE / "compile_split.json", record)
    write_text(HERE / "compile_split.md", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

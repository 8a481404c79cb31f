"""A toy setting in one file: a polar move (heading and speed) and a rate capped at a target.

The paper's scenario (``RisUav-v0``'s sampler and observation) with two new parts, each
added to its registry, and the setting registered with Gymnasium:

* the action model ``"polar"``: ``Box(-1, 1, (2,))``, a heading ``pi a_0`` (rad, from the x
  axis) and a speed ``(a_1 + 1) / 2`` in units of v_max, so the move of the slot is
  ``D (a_1 + 1) / 2 (cos pi a_0, sin pi a_0)``, then projected onto constraint (1) by the shell;
* the objective ``"capped_rate"``: f(S) = min(S, R_target), the rate received up to a target
  R_target (a QoS requirement): the reward is the change of f, so the return is
  ``min(R-bar, R_target)`` (eq. 8) and slots after the target earn nothing.

``gym.make("ToyPolar-v0")`` and ``gym.make_vec("ToyPolar-v0", num_envs=K)`` then work with no
edit to the package, as do the env checkers, ``ris_uav_env.rollout.fly_batched`` and
``baselines.compare`` (``tests/test_toy_setting.py``). ``HoverPolicy`` is a heuristic for it:
fly to the user at full speed, hover there; the shell's projection turns the UAV back to
qF in time.

``TOY_SETTING`` is its row of the commands' table (``baselines.settings``): HT/PB as its
baseline, scored by ``ris-uav evaluate``'s ``"rate"`` family and ``ris-uav compare``'s
``"instances"`` family, and reported by a ``ris-uav figures`` family of its own,
``"capped summary"`` (``CAPPED_SUMMARY``: each method's mean R-bar and mean capped rate, from
records of ``ris-uav evaluate``). Named as an entry point of the ``ris_uav_env.settings`` group by an
installed package, this module reaches every command: ``ris-uav bench | train | evaluate |
compare --env ToyPolar-v0`` (``tests/test_plugins.py``).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from baselines.compare import HeuristicMethod
from baselines.settings import Family, Setting, register_family, register_setting
from ris_uav_env import array_namespace as namespace
from ris_uav_env.actions import ActionModel, Decoder, register_action_model
from ris_uav_env.flight import clip_action
from ris_uav_env.objectives import Objective, register_objective
from ris_uav_env.observation import centre, length_scale
from ris_uav_env.records import add_overwrite_argument, claim_outputs, markdown_table, provenance, write_text
from ris_uav_env.scenario import Scenario
from ris_uav_env.variants import Variant, register_variant

R_TARGET = 1.0
"""The target rate of ``"capped_rate"``, bps/Hz."""


def polar_move(a_0: Any, a_1: Any) -> tuple[Any, Any]:
    """The move (units of D) of heading ``pi a_0`` and speed ``(a_1 + 1) / 2``: floats, NumPy or
    JAX arrays (``namespace`` picks ``jax.numpy`` for the latter, so the functional backend can
    trace it)."""
    xp = namespace(a_0)
    speed = 0.5 * (a_1 + 1.0)
    heading = np.pi * a_0
    return speed * xp.cos(heading), speed * xp.sin(heading)


def decode_polar(action: Any) -> tuple[float, float, int, bool]:
    """One action: the move as floats, the one user (0) served, whether it was clipped."""
    a, clipped = clip_action(action)
    a_x, a_y = polar_move(float(a[0]), float(a[1]))
    return float(a_x), float(a_y), 0, clipped


class PolarMove(ActionModel):
    """Heading and speed instead of the Cartesian move of ``"move"``; one user."""
    name = "polar"
    backends = ("numpy", "jax")  # ``select`` computes over its input's array namespace
    def size(self, U: int) -> int:
        if U != 1:
            raise ValueError(f'action model "polar" serves one user, got U = {U}')
        return 2
    def decoder(self, U: int) -> Decoder:
        self.size(U)
        return decode_polar
    def select(self, a: Any) -> tuple[Any, Any, Any]:
        """Clipped actions (..., 2) -> their moves, and the one user (None: user 0)."""
        a_x, a_y = polar_move(a[..., 0], a[..., 1])
        return a_x, a_y, None


def capped_rate(S: Any) -> Any:
    """min(sum_k S_k, R_TARGET), bps/Hz: one flight's list of received rates, or (K, U) NumPy or
    JAX arrays."""
    if isinstance(S, (list, tuple)):
        return min(math.fsum(S), R_TARGET)
    return namespace(S).minimum(S.sum(axis=-1), R_TARGET)


register_action_model(PolarMove())
register_objective(Objective("capped_rate", capped_rate, backends=("numpy", "jax")))
TOY = register_variant(
    Variant("toy-polar", sampler="paper", observation="paper", action="polar", objective="capped_rate"),
    env_id="ToyPolar-v0",
)


class HoverPolicy:
    """Fly to the user at full speed and hover above it, in polar actions; SB3's ``predict``.

    It reads the UAV position from observation entries 0-1 (``PaperObservation``); the
    shell's projection keeps qF reachable, so the flight ends at qF."""
    def __init__(self, scenario: Scenario) -> None:
        self.L = length_scale(scenario)
        self.c = np.array(centre(scenario))
        self.w_G = np.array(scenario.w_G)
        self.D = scenario.D
    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        q = np.asarray(obs, dtype=np.float64)[..., :2] * self.L + self.c
        to_user = self.w_G - q
        distance = np.hypot(to_user[..., 0], to_user[..., 1])
        heading = np.arctan2(to_user[..., 1], to_user[..., 0]) / np.pi
        speed = 2.0 * np.minimum(distance / self.D, 1.0) - 1.0
        return np.stack([heading, speed], axis=-1).astype(np.float32), state


def toy_baselines(env_kwargs: dict[str, Any], options: dict[str, Any]) -> list[Any]:
    """HT/PB: the heuristic trajectory with eq. (12)'s phases, scored by R-bar (eq. 8)."""
    return [HeuristicMethod()]


def summary_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--evaluation", type=Path, action="append", default=[], help="a record of ris-uav evaluate")
    parser.add_argument("--out", type=Path, required=True, help="folder for capped.md")
    add_overwrite_argument(parser)


def capped_summary(args: argparse.Namespace, setting: Setting) -> int:
    """``capped.md``: every method's mean R-bar and mean min(R-bar, R_target) over its draws."""
    if not args.evaluation:
        raise ValueError("--evaluation: name at least one record of ris-uav evaluate")
    (path,) = claim_outputs([args.out / "capped.md"], args.overwrite)
    rows = []
    for record_path in args.evaluation:
        for name, rates in json.loads(record_path.read_text())["average_rate"].items():
            rows.append((name, f"{np.mean(rates):.4f}", f"{np.mean(np.minimum(rates, R_TARGET)):.4f}", len(rates)))
    header = ("method", "mean R-bar (bps/Hz)", f"mean min(R-bar, {R_TARGET:g})", "draws")
    record = provenance(getattr(args, "command_line", None))
    write_text(path, "\n".join([f"Command: `{record['command']}`", "", *markdown_table(header, rows), ""]))
    return 0


CAPPED_SUMMARY = register_family(Family("figures", "capped summary", summary_options, capped_summary))
TOY_SETTING = register_setting(
    Setting(
        "toy polar",
        "ToyPolar-v0",
        toy_baselines,
        reference=("HT/PB",),
        evaluation="rate",
        compare="instances",
        figures="capped summary",
    )
)

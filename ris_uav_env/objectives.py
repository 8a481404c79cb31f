"""Objectives: what a flight's reward and return measure, one registry for every setting.

A flight serves one user per slot (the paper's one user in every slot). With S_k[n] =
(1/N) sum_{m<=n} a_k[m] R_k[m] the rate user k has received up to slot n (bps/Hz), an
objective is a function f of S = (S_1, ..., S_U) (``Objective.value``):

* ``"rate"`` (``RisUav-v0``, ``RisUavRandom-v0``): the sum of the S_k; the reward of slot n
  is that slot's rate R[n] itself (``per_slot``), so the return divided by N is R-bar of
  eq. (8) and the return scale is N.
* ``"maxmin"`` (``RisUavMultiUser-v0``): min_k S_k, max-min fairness (Wu, Zeng and Zhang,
  "Joint trajectory and communication design for multi-UAV enabled wireless networks",
  IEEE TWC 2018);
* ``"sum"``: sum_k S_k.

For the last two the reward of slot n is f(S[n]) - f(S[n-1]), so the return telescopes to
f(S[N]), the problem's objective, exactly (return scale 1). ``receive`` is that one update,
for one flight (lists of U floats) or a batch ((K, U) arrays).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ris_uav_env.registry import lookup


@dataclass(frozen=True)
class Objective:
    """A function of the users' received rates S (..., U), bps/Hz.

    Attributes:
        name: the key in ``OBJECTIVES``.
        value: f(S), reducing the last axis (a list of floats for one flight).
        per_slot: whether the reward of a slot is its rate itself (return = N f(S[N])) rather
            than the change of f (return = f(S[N])).
    """

    name: str
    value: Callable[[Any], Any]
    per_slot: bool = False

    def return_scale(self, N: Any) -> Any:
        """What a flight's return is divided by to give f(S[N]) in bps/Hz: N or 1."""
        return N if self.per_slot else 1


def _min_rate(S: Any) -> Any:
    return S.min(axis=-1) if isinstance(S, np.ndarray) else min(S)


def _sum_rate(S: Any) -> Any:
    return S.sum(axis=-1) if isinstance(S, np.ndarray) else math.fsum(S)


OBJECTIVES: dict[str, Objective] = {}
"""The registry: objective name -> ``Objective``."""


def register_objective(objective: Objective) -> Objective:
    """Add ``objective`` under its name; a name taken by another objective raises."""
    existing = OBJECTIVES.get(objective.name)
    if existing is not None and existing != objective:
        raise ValueError(f"objective {objective.name!r} is already registered")
    OBJECTIVES[objective.name] = objective
    return objective


def get_objective(objective: str | Objective) -> Objective:
    """The registered objective of that name (an ``Objective`` is returned as it is)."""
    return lookup(OBJECTIVES, objective, "objective", Objective)


def receive(objective: Objective, S: Any, r: Any, served: Any, N: Any) -> Any:
    """Credit the served user(s) with this slot's rate ``r`` (bps/Hz) and return the reward.

    ``S`` is updated in place: a list of U floats with ``served`` an int (one flight), or a
    (K, U) array with ``served`` (K,) ints and ``r`` (K,). The reward is f(S[n]) - f(S[n-1])
    (``objective.value``), or ``r`` itself for a ``per_slot`` objective."""
    before = objective.value(S)
    if type(served) is int:
        S[served] += r / N
    else:
        S += (np.arange(S.shape[-1]) == served[..., None]) * (r / N)[..., None]
    return r if objective.per_slot else objective.value(S) - before


for _objective in (
    Objective("rate", _sum_rate, per_slot=True),
    Objective("maxmin", _min_rate),
    Objective("sum", _sum_rate),
):
    register_objective(_objective)

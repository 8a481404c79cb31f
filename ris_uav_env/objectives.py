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

* ``"energy_efficiency"`` (one user): EE[n] = sum_{m<=n} R[m] delta_t / sum_{m<=n} E[m] in
  bit/Hz/J, E[m] the propulsion energy of slot m (``energy``: eq. (12) of Zeng, Xu, Zhang,
  IEEE TWC 2019); EE[n] = S[n] T / E-sum[n] since S[n] = sum_{m<=n} R[m] / N and T = N delta_t
  (``per_joule``). Its flights bound the acceleration, a_max = 5 m/s^2 unless the env is
  given ``a_max`` (the model ignores the energy of manoeuvres, which an optimiser exploits:
  ``energy``).

For the last three the reward of slot n is the change of the objective (f(S[n]) - f(S[n-1]),
or EE[n] - EE[n-1] with EE[0] = 0), so the return telescopes to the problem's objective
exactly (return scale 1). ``receive`` is that one update for one flight (lists of U floats, in
place), ``received`` / ``credited`` for a batch ((K, U) arrays, NumPy or JAX, pure).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ris_uav_env._xp import namespace
from ris_uav_env.registry import BACKENDS, lookup


@dataclass(frozen=True)
class Objective:
    """A function of the users' received rates S (..., U), bps/Hz.

    Attributes:
        name: the key in ``OBJECTIVES``.
        value: f(S), reducing the last axis (a list of floats for one flight).
        per_slot: whether the reward of a slot is its rate itself (return = N f(S[N])) rather
            than the change of f (return = f(S[N])).
        per_joule: whether the objective is f(S) T / E, per joule of propulsion energy E (J)
            over the flight time T (s): bit/Hz/J (``score``).
        a_max: the acceleration bound (m/s^2) the flights take unless the env is given
            ``a_max``; None: the scenario's.
        list_value: f of one flight's list of floats where a faster function than ``value``
            computes it (a builtin: ``min``, ``math.fsum``); None: ``value``.
        backends: the array backends ``value`` runs on (``registry.backends_of``): ("numpy",
            "jax") where it reduces NumPy and JAX arrays alike.
    """

    name: str
    value: Callable[[Any], Any]
    per_slot: bool = False
    per_joule: bool = False
    a_max: float | None = None
    list_value: Callable[[list[float]], float] | None = None
    backends: tuple[str, ...] = ("numpy",)

    def score(self, S: Any, E: Any, T: Any) -> Any:
        """The objective after received rates S (bps/Hz) and propulsion energy E (J) over T (s):
        f(S) in bps/Hz, or f(S) T / E in bit/Hz/J for ``per_joule`` (0 before any energy)."""
        f = self.value(S)
        if not self.per_joule:
            return f
        if isinstance(E, np.ndarray):
            return np.divide(f * T, E, out=np.zeros_like(E), where=E > 0)
        xp = namespace(E)
        if xp is not np:
            return xp.where(E > 0, f * T / xp.where(E > 0, E, 1.0), 0.0)
        return f * T / E if E > 0 else 0.0

    def return_scale(self, N: Any) -> Any:
        """What a flight's return is divided by to give f(S[N]) in bps/Hz: N or 1."""
        return N if self.per_slot else 1


def _min_rate(S: Any) -> Any:
    return min(S) if isinstance(S, (list, tuple)) else S.min(axis=-1)


def _sum_rate(S: Any) -> Any:
    return math.fsum(S) if isinstance(S, (list, tuple)) else S.sum(axis=-1)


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


def receive(objective: Objective, S: list[float] | None, r: float, served: int, N: int, energy: Any) -> float:
    """One flight's slot (the single env's step, on Python floats): credit user ``served`` with the
    slot's rate ``r`` (bps/Hz) in ``S``, the list of what the U users have received (updated in
    place), and return the reward: f(S[n]) - f(S[n-1]) (``list_value``, or ``value``), or ``r``
    itself for a ``per_slot`` objective, or where ``S`` is None (nothing reads it). A ``per_joule``
    objective reads ``energy = (E[n-1], E[n], T)`` (J, J, s): its reward is EE[n] - EE[n-1]
    (``score``). K flights' arrays go through ``credited``, which is pure."""
    if S is None:
        return r
    if not objective.per_joule:
        f = objective.list_value or objective.value
        before = f(S)
        S[served] += r / N
        return r if objective.per_slot else f(S) - before
    before = objective.score(S, energy[0], energy[2])
    S[served] += r / N
    return r if objective.per_slot else objective.score(S, energy[1], energy[2]) - before


def credited(objective: Objective, S: Any, r: Any, served: Any, N: Any, energy: Any) -> tuple[Any, Any]:
    """``received`` with the slot's energy ``(E[n-1], E[n], T)`` (J, J, s), which only a ``per_joule``
    objective reads; ``(None, r)`` where ``S`` is None (nothing reads what the users received)."""
    if S is None:
        return None, r
    return received(objective, S, r, served, N, energy if objective.per_joule else None)


def received(objective: Objective, S: Any, r: Any, served: Any, N: Any, energy: Any = None) -> tuple[Any, Any]:
    """``receive``'s update without changing ``S``, for arrays (NumPy, or JAX in ``ris_uav_env.functional``):
    S (..., U), ``served`` (...) ints, ``r`` and ``N`` (...). Returns the new S and the reward."""
    xp = namespace(S, r, served)
    before = objective.value(S) if energy is None else objective.score(S, energy[0], energy[2])
    S_next = S + (xp.arange(S.shape[-1]) == served[..., None]) * (r / N)[..., None]
    if objective.per_slot:
        return S_next, r
    after = objective.value(S_next) if energy is None else objective.score(S_next, energy[1], energy[2])
    return S_next, after - before


for _objective in (
    Objective("rate", _sum_rate, per_slot=True, list_value=math.fsum, backends=BACKENDS),
    Objective("maxmin", _min_rate, list_value=min, backends=BACKENDS),
    Objective("sum", _sum_rate, list_value=math.fsum, backends=BACKENDS),
    Objective("energy_efficiency", _sum_rate, per_joule=True, a_max=5.0, list_value=math.fsum, backends=BACKENDS),
):
    register_objective(_objective)

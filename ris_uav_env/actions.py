"""Action models: how the agent's action becomes the UAV's move and the user it serves.

One registry for every setting (``ACTION_MODELS``):

* ``"move"`` (``RisUav-v0``, ``RisUavRandom-v0``): ``Box(-1, 1, (2,))``, the move of the next
  slot in units of ``D = v_max delta_t``; the flight's one user (index 0) is served.
* ``"move+schedule"`` (``RisUavMultiUser-v0``): ``Box(-1, 1, (2 + U,))``, the move, then one
  score per user; the served user (TDMA) is the argmax, the lowest index on a tie. One Box
  serves PPO's Gaussian and SAC's squashed Gaussian alike.

Both clip an out-of-bound finite action to the Box first (Gymnasium's convention) and say
so; NaN/inf, a complex or non-numeric value or a wrong shape raise ``ValueError``. The move is
then scaled back to the unit disk and projected by ``motion.move`` (constraint 1).
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ris_uav_env._xp import namespace
from ris_uav_env.flight import clip_action
from ris_uav_env.registry import BACKENDS, lookup

Decoder = Callable[[Any], tuple[float, float, int, bool]]
"""``decode(action) -> (a_x, a_y, served, clipped)`` for one flight."""


class ActionModel(ABC):
    """How one action (or a batch of K) is read."""

    name: str

    @abstractmethod
    def size(self, U: int) -> int:
        """Entries of one action with U users."""

    def space(self, U: int) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(self.size(U),), dtype=np.float32)

    @abstractmethod
    def decoder(self, U: int) -> Decoder:
        """The single env's reader of one action: Python floats, an int user."""

    @abstractmethod
    def select(self, a: Any) -> tuple[Any, Any, Any]:
        """``(a_x, a_y, served)`` of actions ``a`` (..., size) already clipped to the Box: the
        moves (units of D) and the served users (None: user 0 everywhere). NumPy arrays, and
        JAX arrays where the model runs on JAX (``backends``): the functional backend decodes
        through it, the vector env too (``decode_batch``)."""

    def decode_batch(self, actions: Any, K: int, U: int) -> tuple[NDArray, NDArray, Any, Any]:
        """``(a_x, a_y, served, clipped)`` of K actions: (K,) moves, (K,) served users (None:
        user 0 everywhere), and ``flight.clip_action``'s mask (None where none was clipped)."""
        a, clipped = clip_action(actions, batch_shape=(K,), size=self.size(U))
        # Column-major, so that each entry's (K,) column is contiguous: the step's ufuncs run at
        # about half speed on strided columns.
        a_x, a_y, served = self.select(np.asfortranarray(a))
        return a_x, a_y, served, clipped


_F32 = np.dtype(np.float32)
_F64 = np.dtype(np.float64)


def move_action(action: Any) -> tuple[float, float, int, bool]:
    """One move as floats (clipped to [-1, 1]), the served user 0 and whether it was clipped:
    the fast path of ``flight.clip_action`` for the single env."""
    if type(action) is np.ndarray and action.shape == (2,) and ((kind := action.dtype) is _F32 or kind is _F64):
        # ``tolist`` gives the same Python floats as ``float(action[i])`` in half the time.
        a_x, a_y = action.tolist()
        # A NaN fails both comparisons, so this also screens non-finite values.
        if -1.0 <= a_x <= 1.0 and -1.0 <= a_y <= 1.0:
            return a_x, a_y, 0, False
    a, clipped = clip_action(action)
    return float(a[0]), float(a[1]), 0, clipped


class MoveAction(ActionModel):
    """The move only; the one user is served in every slot."""

    backends = BACKENDS

    name = "move"

    def size(self, U: int) -> int:
        if U != 1:
            raise ValueError(f'action model "move" serves one user, got U = {U}: use "move+schedule"')
        return 2

    def decoder(self, U: int) -> Decoder:
        self.size(U)
        return move_action

    def select(self, a: Any) -> tuple[Any, Any, Any]:
        return a[..., 0], a[..., 1], None


def schedule_action(size: int, action: Any) -> tuple[float, float, int, bool]:
    """One move and schedule of ``size`` = 2 + U entries: the move as floats (clipped to
    [-1, 1]), the served user (the argmax of the scores, the lowest index on a tie, as
    ``np.argmax``) and whether it was clipped."""
    if type(action) is np.ndarray and action.shape == (size,) and ((kind := action.dtype) is _F32 or kind is _F64):
        a = action.tolist()
        # Three C calls instead of a generator over the entries: min and max bound the finite
        # ones and meet an infinity; a NaN, which min and max may skip, makes the sum NaN,
        # which fails ``==`` with itself.
        clipped = not (-1.0 <= min(a) and max(a) <= 1.0 and (total := sum(a)) == total)
    else:
        clipped = True
    if clipped:
        values, clipped = clip_action(action, size=size)
        a = values.tolist()
    scores = a[2:]
    return a[0], a[1], scores.index(max(scores)), clipped


class MoveScheduleAction(ActionModel):
    """The move, then one score per user; the argmax is served."""

    backends = BACKENDS

    name = "move+schedule"

    def size(self, U: int) -> int:
        return 2 + U

    def decoder(self, U: int) -> Decoder:
        return functools.partial(schedule_action, 2 + U)

    def select(self, a: Any) -> tuple[Any, Any, Any]:
        # The lowest index on a tie, in NumPy and JAX alike.
        return a[..., 0], a[..., 1], namespace(a).argmax(a[..., 2:], axis=-1)


ACTION_MODELS: dict[str, ActionModel] = {}
"""The registry: action model name -> ``ActionModel``."""


def register_action_model(model: ActionModel) -> ActionModel:
    """Add ``model`` under its name; a name taken by another model raises."""
    existing = ACTION_MODELS.get(model.name)
    if existing is not None and type(existing) is not type(model):
        raise ValueError(f"action model {model.name!r} is already registered")
    ACTION_MODELS[model.name] = model
    return model


def get_action_model(model: str | ActionModel) -> ActionModel:
    """The registered action model of that name (an ``ActionModel`` is returned as it is)."""
    return lookup(ACTION_MODELS, model, "action model", ActionModel)


for _model in (MoveAction(), MoveScheduleAction()):
    register_action_model(_model)

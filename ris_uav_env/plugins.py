"""Settings from outside the package, found through Python entry points, and the one check of an
env id that every command makes.

A package of the user's own declares its setting module in its ``pyproject.toml``::

    [project.entry-points."ris_uav_env.settings"]
    toy = "toy_setting"

and every command (``ris-uav bench | train | evaluate | imitate | compare | figures --env ID``)
loads that entry point before it looks an id up (``load_plugins``): importing the module
registers its parts, variants and Gymnasium ids (``register_variant``), and its pipeline
settings and command families (``baselines.settings.register_setting`` / ``register_family``).
An entry point may also name a ``Setting`` or a ``Family`` object itself, which
``baselines.settings`` registers. Standard library and Gymnasium only: the core may use it.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Any

from gymnasium.envs.registration import registry

from ris_uav_env.registry import did_you_mean

GROUP = "ris_uav_env.settings"
"""The entry-point group of settings from outside the package."""

_LOADED: dict[str, Any] = {}


def load_plugins() -> dict[str, Any]:
    """Every entry point of ``GROUP``, loaded once a process: ``"name = value"`` -> the loaded object.

    Raises:
        ValueError: one line naming the entry point whose module fails to import.
    """
    for point in entry_points(group=GROUP):
        key = f"{point.name} = {point.value}"
        if key in _LOADED:
            continue
        try:
            _LOADED[key] = point.load()
        except Exception as exc:
            raise ValueError(f"entry point {key} (group {GROUP}): {type(exc).__name__}: {exc}") from exc
    return dict(_LOADED)


def env_ids() -> list[str]:
    """The ids of this package's shells, the package's own and those of settings from outside
    (``load_plugins``), in registration order."""
    load_plugins()
    return [i for i, spec in registry.items() if str(spec.entry_point).startswith("ris_uav_env.")]


def check_env_id(env_id: str, option: str = "--env") -> str:
    """``env_id`` when Gymnasium has it, after the settings from outside are loaded; a
    ``module:Id`` imports the module first (Gymnasium's form).

    Raises:
        ValueError: ``"{option} {env_id}: unknown env id (did you mean ...?); registered: ..."``,
            the one wording of every command.
    """
    module, _, name = str(env_id).rpartition(":")
    if module:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ValueError(f"{option} {env_id}: no module {module!r} ({exc})") from None
    ours = env_ids()
    if name not in registry:
        close = did_you_mean(name, registry)
        raise ValueError(f"{option} {env_id}: unknown env id{close}; registered: {', '.join(ours)}")
    return env_id

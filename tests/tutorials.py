"""The tutorials' settings (``docs/tutorials/``) loaded once per process, as a user would: the
toy setting's file as a module and the "Adding a variant" block run as pasted."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

TUTORIALS = Path(__file__).resolve().parents[1] / "docs" / "tutorials"


_TUTORIAL: dict[str, Any] = {}


def tutorial_toy() -> Any:
    """``docs/tutorials/toy_setting.py`` loaded as a user's module (``ToyPolar-v0``), once per
    process: its parts are classes of their own, which the registries refuse to replace."""
    if "toy" not in _TUTORIAL:
        spec = importlib.util.spec_from_file_location("toy_setting", TUTORIALS / "toy_setting.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        _TUTORIAL["toy"] = module
    return _TUTORIAL["toy"]


def tutorial_ring() -> dict[str, Any]:
    """The namespace of the "Adding a variant" block of ``variant.md`` (``Ring-v0``), run once per
    process as a user would paste it."""
    if "ring" not in _TUTORIAL:
        text = (TUTORIALS / "variant.md").read_text()
        section = text[text.index("# Adding a variant") :]
        start = section.index("```python") + len("```python")
        namespace: dict[str, Any] = {}
        exec(compile(section[start : section.index("```", start)], "docs/tutorials/variant.md", "exec"), namespace)
        _TUTORIAL["ring"] = namespace
    return _TUTORIAL["ring"]


def load_tutorial_settings() -> None:
    """Register the tutorials' settings, ``ToyPolar-v0`` and ``Ring-v0``."""
    tutorial_toy()
    tutorial_ring()

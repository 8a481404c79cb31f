"""The rules an input must pass where it enters, one set for the NumPy envs and the JAX backend.

An array a user hands in (an action, a reset option) is checked for what it is before any
physics sees it: real (a complex value would lose its imaginary part in a float conversion,
silently), numeric, of an accepted shape, finite, and for positions within
``COORDINATE_MAX_M`` (beyond it the squares of the distances of eqs. (2)-(4) overflow float64).
A refusal is a ``ValueError`` naming the input. ``values=False`` checks what is known without
the values, dtype and shape: what a traced JAX array (under ``jit`` / ``vmap``) shows; the
values are then the step's NaN guard's (``functional.FunctionalRisUav.step``).

NumPy only: the core package may use it, the JAX backend passes its arrays through it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

COORDINATE_MAX_M = 1e7
"""m: the largest |x| or |y| of a position handed in (a user's path, say): 10,000 km, far beyond
any flight, and far below where eqs. (2)-(4) square a distance past float64's 1.8e308."""


def dtype_of(value: Any) -> np.dtype:
    """The dtype ``value`` has (an array's, a traced one's too) or would have as an array."""
    dtype = getattr(value, "dtype", None)
    return np.dtype(dtype) if dtype is not None else np.asarray(value).dtype


def shape_of(value: Any) -> tuple[int, ...]:
    return tuple(np.shape(value))


def check_array(
    value: Any,
    what: str,
    shapes: Sequence[tuple[int, ...]],
    *,
    complex_ok: bool = False,
    values: bool = True,
    bound: float | None = None,
) -> None:
    """Raise ``ValueError`` naming ``what`` unless ``value`` is a numeric array of one of ``shapes``,
    real unless ``complex_ok``, and (with ``values``) finite and within ``bound`` in magnitude.

    Raises:
        ValueError: one line naming ``what`` and the rule it breaks.
    """
    try:
        dtype = dtype_of(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a numeric array, got {type(value).__name__}") from exc
    if dtype.kind == "c" and not complex_ok:
        raise ValueError(f"{what} must be real, got complex values (a float conversion drops the imaginary part)")
    if dtype.kind not in "biufc" or dtype.kind == "b":
        raise ValueError(f"{what} must be numeric, got {dtype} values")
    shape = shape_of(value)
    if shape not in [tuple(s) for s in shapes]:
        raise ValueError(f"{what} must have shape {' or '.join(map(str, shapes))}, got {shape}")
    if not values:
        return
    array = np.asarray(value)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be finite, got NaN or infinite values")
    if bound is not None and not np.all(np.abs(array) <= bound):
        raise ValueError(f"{what} must stay within {bound:g} in magnitude, got {float(np.max(np.abs(array))):.3g}")


def real_array(value: Any, what: str, shapes: Sequence[tuple[int, ...]], bound: float | None = None) -> NDArray:
    """``value`` as float64 once ``check_array`` accepts it (real, numeric, of a shape of ``shapes``, finite)."""
    check_array(value, what, shapes, bound=bound)
    return np.asarray(value, dtype=np.float64)


def positions(value: Any, what: str, shapes: Sequence[tuple[int, ...]]) -> NDArray[np.float64]:
    """Positions in m as float64: ``real_array`` within ``COORDINATE_MAX_M``."""
    return real_array(value, what, shapes, bound=COORDINATE_MAX_M)


def check_mapping(value: Any, what: str, known: Sequence[str]) -> dict[str, Any]:
    """``value`` as a dict of string keys among ``known``, or ``ValueError`` naming the first other key."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"{what} must be a dict, got {type(value).__name__}")
    for key in value:
        if key not in known:
            raise ValueError(f"{what}: unknown key {key!r}; known: {', '.join(known)}")
    return value


def check_env_id(env_id: Any) -> str:
    """``env_id`` as a string, or ``ValueError`` naming it."""
    if not isinstance(env_id, str):
        raise ValueError(f"env_id = {env_id!r}: expected a registered id string, e.g. 'RisUav-v0'")
    return env_id


RESET_OPTION_KEYS = ("scenario", "channel", "theta", "csi_errors", "user_path", "fading")
"""The reset options of the functional backend (``functional.FunctionalRisUav.reset``)."""


def check_reset_options(
    options: Any, *, M: int, U: int, N: int, multi: bool, drawn: bool, layouts: bool, values: bool = True
) -> dict[str, Any]:
    """The functional backend's reset ``options`` once each is of its shape, dtype and (with
    ``values``) finite: ``"channel"`` {"h_tilde": (), "h_rg": (M,)} ((U,) and (U, M) with several
    users), ``"theta"`` (M,) rad, ``"csi_errors"`` (..., M + 1), ``"scenario"`` (``T`` s, ``z_R`` m,
    ``w_G``, ``w_R`` (2,) m, ``users`` (U, 2) m), ``"user_path"`` (N, U, 2) or (N, 2) m and
    ``"fading"`` {"h_tilde": (N - 1, U), "h_nlos": (N - 1, U, M)}. ``N`` is the longest flight's
    slots; ``scenario`` pins fields of a ``drawn`` instance, its ``users`` those of drawn ``layouts``.

    Raises:
        ValueError: one line naming the option (and its entry) that breaks a rule.
    """
    options = check_mapping(options, "options", RESET_OPTION_KEYS)
    links = (U,) if multi else ()
    what = 'options["{}"]'
    if "channel" in options:
        channel = check_mapping(options["channel"], what.format("channel"), ("h_tilde", "h_rg"))
        for key, shape in (("h_tilde", links), ("h_rg", (*links, M))):
            if key not in channel:
                raise ValueError(f'{what.format("channel")} needs "h_tilde" and "h_rg"')
            check_array(channel[key], f'{what.format("channel")}["{key}"]', [shape], complex_ok=True, values=values)
    if "theta" in options:
        check_array(options["theta"], what.format("theta"), [(M,)], values=values)
    if "csi_errors" in options:
        shapes = [(*links, M + 1), (*links, N, M + 1)]
        check_array(options["csi_errors"], what.format("csi_errors"), shapes, complex_ok=True, values=values)
    if "scenario" in options:
        pinned = check_mapping(options["scenario"], what.format("scenario"), ("T", "w_G", "w_R", "z_R", "users"))
        shapes = {"T": (), "z_R": (), "w_G": (2,), "w_R": (2,), "users": (U, 2)}
        for key, value in pinned.items():
            name = f'{what.format("scenario")}["{key}"]'
            if not (layouts if key == "users" else drawn):
                raise ValueError(f"{name}: this setting draws no {'layout' if key == 'users' else 'instance'} to pin")
            check_array(value, name, [shapes[key]], values=values, bound=COORDINATE_MAX_M)
    if "user_path" in options:
        shapes = [(N, U, 2)] + ([(N, 2)] if U == 1 else [])
        check_array(options["user_path"], what.format("user_path"), shapes, values=values, bound=COORDINATE_MAX_M)
    if "fading" in options:
        fading = check_mapping(options["fading"], what.format("fading"), ("h_tilde", "h_nlos"))
        for key, shape in (("h_tilde", (N - 1, U)), ("h_nlos", (N - 1, U, M))):
            if key not in fading:
                raise ValueError(f'{what.format("fading")} needs "h_tilde" and "h_nlos"')
            check_array(fading[key], f'{what.format("fading")}["{key}"]', [shape], complex_ok=True, values=values)
    return options


def check_action(action: Any, shape: tuple[int, ...], values: bool = True) -> None:
    """``action`` is real, numeric, of ``shape`` and (with ``values``) finite, as the NumPy env's
    ``flight.clip_action`` requires before it clips to the Box.

    Raises:
        ValueError: one line naming the action and the rule it breaks.
    """
    check_array(action, "action", [shape], values=values)

"""The settings of the pipeline, in one table: for every registered env id (and the env kwargs
that make a variant of it: ``phase_bits``, ``csi_error``, ``objective``), its optimiser
baselines as ``baselines.compare`` methods, the expert that ``ris-uav imitate`` clones, and
the families that ``ris-uav evaluate``, ``compare`` and ``figures`` run for it.

The generic commands (``ris-uav train | evaluate | imitate | compare | figures | sweep | bench``)
take ``--env ID --env-kwargs ...`` (or read both from a model zip) and look the setting up
here with ``setting_of``; none of them names a setting. A *family* is a way of scoring or
reporting shared by settings (``"rate"``: R-bar of eq. 8 per channel draw against the
setting's reference baselines; ``"variant"``: the same under a realistic-RIS phase model;
``"schedule"``: the max-min rate of a move+schedule flight; ``"instances"``: random instances
and the paper scenario). Adding a setting is one ``Setting`` in ``SETTINGS`` (or a
``register_setting`` call in the setting's own file, imported through ``SETTING_MODULES``);
the commands never change::

    register_setting(Setting("toy", "Toy-v0", baselines=lambda kwargs, options: [HeuristicMethod()],
                             reference=("HT/PB",), evaluation="rate"))

``--env-kwargs`` is a JSON object or ``KEY=VALUE`` items (``parse_env_kwargs``). The families
of a command each declare their options (``configure``); ``add_family_options`` puts them all
on the command's parser once, and ``family_arguments`` refuses, in one line, an option that the
setting's family does not take, and fills in that family's defaults.
"""

from __future__ import annotations

import argparse
import ast
import copy
import importlib
import importlib.util
import json
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ris_uav_env.phases import PHASE_ARGUMENTS

Baselines = Callable[[Mapping[str, Any], Mapping[str, Any]], list[Any]]
"""``baselines(env_kwargs, options) -> methods``: ``options`` are solver options (``max_iter``)."""


def any_kwargs(kwargs: Mapping[str, Any]) -> bool:
    """The ``applies`` of a setting that is its id's fallback: any kwargs the others do not claim."""
    return True


@dataclass(frozen=True)
class Setting:
    """One setting of the pipeline.

    Attributes:
        name: the key in ``SETTINGS``.
        env_id: the Gymnasium id its envs are made with.
        applies: ``applies(env_kwargs)``: whether these kwargs of ``env_id`` make this setting
            (the first registered setting of ``env_id`` that applies is the one; ``any_kwargs``,
            the default, makes it the id's fallback, tried after the others).
        baselines: the optimiser baselines (``Baselines``), in table order.
        reference: the baselines a ratio is taken to: the best of them on each draw.
        expert: the ``ris-uav imitate`` family that clones for it (None: none registered).
        evaluation: the ``ris-uav evaluate`` family (None: none registered).
        compare: the ``ris-uav compare`` family (None: none registered).
        figures: the ``ris-uav figures`` family (None: none registered).
        plots: what its reports plot, one line each (``ris-uav evaluate`` and ``figures``).
    """

    name: str
    env_id: str
    baselines: Baselines
    reference: tuple[str, ...]
    applies: Callable[[Mapping[str, Any]], bool] = any_kwargs
    expert: str | None = None
    evaluation: str | None = None
    compare: str | None = None
    figures: str | None = None
    plots: tuple[str, ...] = ()


def parse_env_kwargs(items: str | Iterable[str] | None) -> dict[str, Any]:
    """``--env-kwargs``: a JSON object (``'{"phase_bits": 1}'``) or ``KEY=VALUE`` items
    (``["T=200", "phase_bits=1"]``; a value that is not a Python literal stays a string).

    Raises:
        ValueError: one line naming the item that is neither.
    """
    words = [items] if isinstance(items, str) else list(items or [])
    if len(words) == 1 and words[0].lstrip().startswith("{"):
        try:
            value = json.loads(words[0])
        except json.JSONDecodeError as exc:
            raise ValueError(f"--env-kwargs {words[0]!r}: not a JSON object ({exc.msg})") from None
        if not isinstance(value, dict):
            raise ValueError(f"--env-kwargs {words[0]!r}: not a JSON object")
        return value
    kwargs: dict[str, Any] = {}
    for item in words:
        key, sep, value = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"--env-kwargs {item!r}: expected KEY=VALUE or one JSON object")
        try:
            kwargs[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            kwargs[key] = value
    return kwargs


def _paper_baselines(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    from baselines.compare import HeuristicMethod, ScaMethod

    return [ScaMethod(options=dict(options)), HeuristicMethod("HT/PB", "optimal")]


def _bits_baselines(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    """The continuous SCA trajectory flown with b-bit phases, the quantisation-aware SCA
    (``baselines.discrete``) and the heuristic, all scored with the b-bit phases."""
    from baselines.compare import HeuristicMethod, ScaMethod
    from baselines.variants import HEURISTIC, QUANT_AWARE, QUANTISE_AFTER

    bits = int(env_kwargs["phase_bits"])
    mode = _phase_model(env_kwargs).name
    return [
        ScaMethod(QUANTISE_AFTER, mode, options={"dpp": True, **options}),
        ScaMethod(QUANT_AWARE, mode, solver="discrete", options={"bits": bits, "dpp": True, **options}),
        HeuristicMethod(HEURISTIC, mode),
    ]


def _csi_baselines(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    """SCA designed on the flight's estimate, the perfect-CSI JT&PB (a genie, a reference
    only) and HT/PB with the estimated phases; ``compare`` hands each the estimate or the
    true channel by its phase model."""
    from baselines.compare import HeuristicMethod, ScaMethod
    from baselines.variants import CSI_HEURISTIC, GENIE, ON_ESTIMATE

    mode = _phase_model(env_kwargs).name
    return [
        ScaMethod(ON_ESTIMATE, mode, options={"dpp": True, **options}),
        ScaMethod(GENIE, options={"dpp": True, **options}),
        HeuristicMethod(CSI_HEURISTIC, mode),
    ]


def _energy_baselines(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    """Dinkelbach-SCA (``baselines.energy.dinkelbach_sca``) and the fly-hover-fly heuristic."""
    from baselines.compare import EnergyMethod

    return [EnergyMethod(options=dict(options)), EnergyMethod("fly-hover-fly", solver="hover")]


def _moving_baselines(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    """None as ``compare`` methods: ``baselines.mobility``'s designs (track, open loop, MPC) read
    each draw's user path, which the "moving" family of ``ris-uav evaluate`` hands them."""
    return []


def _composed_baselines(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    """None as ``compare`` methods: ``baselines.composition`` flies BCD-SCA's and the hover
    heuristic's designs (quantised after; made on the estimate) through the env, whose phase
    model scores them; its report is the setting's ``compare``."""
    return []


def _multiuser_baselines(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    """BCD-SCA and the cyclic hover heuristic of ``baselines.multiuser``."""
    from baselines.compare import FlightMethod

    return [FlightMethod("BCD-SCA", "bcd_sca"), FlightMethod("heuristic", "hover_heuristic")]


def _phase_model(env_kwargs: Mapping[str, Any]) -> Any:
    from ris_uav_env.phases import make_phase_model

    return make_phase_model(**{k: v for k, v in env_kwargs.items() if k in PHASE_ARGUMENTS})


def _ideal_ris(kwargs: Mapping[str, Any]) -> bool:
    """Whether the kwargs keep the ideal RIS (unit amplitude): not ``phase_mode="practical"``,
    no ``beta_*`` (the practical RIS's own setting, ``baselines.practical``)."""
    return kwargs.get("phase_mode") != "practical" and not any(k.startswith("beta_") for k in kwargs)


def _has(name: str) -> Callable[[Mapping[str, Any]], bool]:
    return lambda kwargs: kwargs.get(name) is not None and _ideal_ris(kwargs)


def _fixed_users_optimal_phases(kwargs: Mapping[str, Any]) -> bool:
    """Users that stay put, served with eq. (12)'s phases on the true channel: what BCD-SCA designs for."""
    return not set(kwargs) & {*PHASE_ARGUMENTS, "user_speed"} and _ideal_ris(kwargs)


def _energy(kwargs: Mapping[str, Any]) -> bool:
    return kwargs.get("objective") == "energy_efficiency"


SETTINGS: dict[str, Setting] = {}
"""Every setting, by name, in lookup order."""

SETTING_MODULES: tuple[str, ...] = ("baselines.practical",)
"""Files of this package that register their own settings (``register_setting``) when imported:
a setting whose entry lives in its own file adds itself there and is named here."""


def register_setting(setting: Setting) -> Setting:
    """Add ``setting`` to ``SETTINGS`` (a name registered twice is an error)."""
    if setting.name in SETTINGS and SETTINGS[setting.name] != setting:
        raise ValueError(f"setting {setting.name!r} is registered already")
    SETTINGS[setting.name] = setting
    return setting


for _setting in (
    Setting(
        "b-bit RIS",
        "RisUav-v0",
        _bits_baselines,
        reference=("SCA, quantise after", "SCA, quantisation-aware"),
        applies=_has("phase_bits"),
        expert="hover",
        evaluation="variant",
        compare="variants",
        figures="variants",
        plots=("R-bar against b: SCA quantised after, quantisation-aware SCA, HT, the policies",),
    ),
    Setting(
        "imperfect CSI",
        "RisUav-v0",
        _csi_baselines,
        reference=("SCA on the estimate",),
        applies=lambda kwargs: bool(kwargs.get("csi_error")) and _ideal_ris(kwargs),
        expert="hover",
        evaluation="variant",
        compare="variants",
        figures="variants",
        plots=("R-bar against eps: SCA on the estimate, the genie, HT/PB, the policies",),
    ),
    Setting(
        "energy efficiency",
        "RisUav-v0",
        _energy_baselines,
        reference=("Dinkelbach-SCA",),
        applies=_energy,
        evaluation="energy",
        compare="energy",
        figures="energy",
        plots=("EE against T, flights by speed, the Pareto curve (baselines.energy.figures)",),
    ),
    Setting(
        "multi-user random instances",
        "RisUavMultiUserRandom-v0",
        _multiuser_baselines,
        reference=("BCD-SCA",),
        applies=_fixed_users_optimal_phases,
        # "schedule" solves the layout each draw's reset installs.
        evaluation="schedule",
        compare="schedule",
        figures="schedule",
        plots=("one draw's top views, slots coloured by served user", "min rate against T"),
    ),
    *(
        Setting(
            f"moving users ({env_id})",
            env_id,
            _moving_baselines,
            reference=(),
            applies=_has("user_speed"),
            # ``baselines.mobility.track`` as a feedback law (agents.imitation.TrackExpert).
            expert="track",
            evaluation="moving",
            compare="moving",
            figures="moving",
            plots=("R-bar against the user speed, the policies on the sweep's draws; a flight over the user's path",),
        )
        for env_id in ("RisUav-v0", "RisUavRandom-v0", "RisUavMultiUser-v0")
    ),
    *(
        Setting(
            f"multi-user {name} ({env_id})",
            env_id,
            _composed_baselines,
            reference=(),
            applies=applies,
            compare="composition",
            plots=("min rate against b and against eps: BCD-SCA and the hover heuristic (baselines.composition)",),
        )
        for env_id in ("RisUavMultiUser-v0", "RisUavMultiUserRandom-v0")
        for name, applies in (
            ("b-bit RIS", _has("phase_bits")),
            ("imperfect CSI", lambda kwargs: bool(kwargs.get("csi_error")) and _ideal_ris(kwargs)),
        )
    ),
    Setting(
        "paper",
        "RisUav-v0",
        _paper_baselines,
        reference=("JT&PB",),
        expert="hover",
        evaluation="rate",
        compare="variants",
        figures="variants",
        plots=("learned trajectories over JT&PB and HT/PB, one panel per draw",),
    ),
    Setting(
        "random instances",
        "RisUavRandom-v0",
        _paper_baselines,
        reference=("JT&PB",),
        expert="hover",
        evaluation="instances",
        compare="instances",
        plots=("histogram of the ratio to JT&PB", "the worst instances' trajectories"),
    ),
    Setting(
        "multi-user",
        "RisUavMultiUser-v0",
        _multiuser_baselines,
        reference=("BCD-SCA",),
        # A b-bit or CSI multi-user setting has its own baselines (BCD-SCA quantised after, on
        # the estimate), moving users theirs (above).
        applies=_fixed_users_optimal_phases,
        expert="designs",
        evaluation="schedule",
        compare="schedule",
        figures="schedule",
        plots=("one draw's top views, slots coloured by served user", "min rate against T"),
    ),
):
    register_setting(_setting)


def _import_setting_modules() -> None:
    """Import the ``SETTING_MODULES`` that this package holds (a file beside this one)."""
    here = Path(__file__).resolve().parent
    for module in SETTING_MODULES:
        spec = importlib.util.find_spec(module)
        if spec is not None and spec.origin is not None and Path(spec.origin).resolve().parent == here:
            importlib.import_module(module)


def setting_of(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> Setting:
    """The setting of ``env_id`` made with ``env_kwargs``: the first registered one that applies,
    the fallback (``applies=any_kwargs``) last.

    Raises:
        ValueError: one line, naming the registered ids, when none does.
    """
    _import_setting_modules()
    kwargs = dict(env_kwargs or {})
    ordered = sorted(SETTINGS.values(), key=lambda s: s.applies is any_kwargs)
    for setting in ordered:
        if setting.env_id == env_id and setting.applies(kwargs):
            return setting
    ids = sorted({s.env_id for s in SETTINGS.values()})
    if env_id in ids:
        raise ValueError(f"--env {env_id} --env-kwargs {kwargs}: no setting of these env kwargs in baselines.settings")
    raise ValueError(f"--env {env_id}: no setting registered for it (baselines.settings has {', '.join(ids)})")


def family_of(setting: Setting, command: str) -> str:
    """``setting``'s family for ``command`` (``"evaluation"``, ``"expert"``, ``"compare"``,
    ``"figures"``); ``ValueError``, one line, where none is registered."""
    family = getattr(setting, command)
    if family is None:
        raise ValueError(
            f"{setting.env_id} ({setting.name}): no {command} registered for this setting in baselines.settings"
        )
    return family


Configure = Callable[[argparse.ArgumentParser], None]


def _actions(configure: Configure) -> list[argparse.Action]:
    scratch = argparse.ArgumentParser(add_help=False)
    configure(scratch)
    return [a for a in scratch._actions if a.option_strings]


def _signature(action: argparse.Action) -> tuple[Any, ...]:
    return (type(action), action.type, action.nargs, action.choices, action.const)


def _without_default(text: str) -> str:
    """``text`` without its parenthesised "(default ...)" (the families' defaults replace it)."""
    start = text.find("(default")
    if start < 0:
        return text
    depth = 0
    for stop, char in enumerate(text[start:], start):
        depth += {"(": 1, ")": -1}.get(char, 0)
        if depth == 0:
            return (text[:start].rstrip() + text[stop + 1 :]).strip()
    return text


def add_family_options(parser: argparse.ArgumentParser, families: Mapping[str, Configure]) -> None:
    """Every option of every family once on ``parser``, with no default (absent unless given:
    ``family_arguments`` fills in the defaults of the family that runs); its help names the
    families that take it, with each one's default. An option that two families spell alike
    must parse alike."""
    taken = {s for a in parser._actions for s in a.option_strings}
    first: dict[str, argparse.Action] = {}
    takers: dict[str, list[str]] = {}
    for name, configure in families.items():
        for action in _actions(configure):
            if set(action.option_strings) & taken:
                raise TypeError(f"{action.option_strings}: family {name!r} takes an option of the command")
            key = action.option_strings[0]
            if key in first and _signature(first[key]) != _signature(action):
                raise TypeError(f"{action.option_strings}: two families parse it apart ({name!r} and another)")
            first.setdefault(key, action)
            default = "" if action.default is None or action.default is False else f" {action.default}"
            takers.setdefault(key, []).append(f"{name}{default}".replace("%", "%%"))
    group = parser.add_argument_group("options of the settings' families (--env picks one; [family default])")
    for key, action in first.items():
        copied = copy.copy(action)
        copied.help = f"{_without_default(action.help or '')} [{'; '.join(takers[key])}]"
        copied.default, copied.required = argparse.SUPPRESS, False
        group._add_action(copied)


def family_arguments(
    args: argparse.Namespace, families: Mapping[str, Configure], family: str, what: str
) -> argparse.Namespace:
    """``args`` with ``family``'s defaults for the family options not given.

    Raises:
        ValueError: one line, for an option of another family given here, or a required
            option of this family not given; ``what`` names the setting.
    """
    own = {a.dest: a for a in _actions(families[family])}
    others = {a.dest: a for name, c in families.items() if name != family for a in _actions(c)}
    given = vars(args)
    for dest, action in others.items():
        if dest in given and dest not in own:
            raise ValueError(f"{action.option_strings[0]} does not apply to {what}")
    out = argparse.Namespace(**given)
    for dest, action in own.items():
        if dest in given:
            continue
        if action.required:
            raise ValueError(f"{what} needs {action.option_strings[0]}")
        setattr(out, dest, copy.copy(action.default))
    return out

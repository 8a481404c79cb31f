"""The settings of the pipeline, in one table: for every registered env id (and the env kwargs
that make a variant of it: ``phase_bits``, ``csi_error``, ``objective``, ``user_speed``), its
optimiser baselines as ``baselines.compare`` methods, the expert that ``ris-uav imitate``
clones, and the families that ``ris-uav evaluate``, ``compare`` and ``figures`` run for it.

The generic commands (``ris-uav train | evaluate | imitate | compare | figures | sweep | bench``)
take ``--env ID --env-kwargs ...`` (or read both from a model zip) and look the setting up
here with ``setting_of``; none of them names a setting. The env kwargs make one value of each
registered *part* (``PARTS``: the phase model, the objective, the users' motion, the
acceleration bound), and the setting is the one of that id that serves them all
(``Setting.parts``), or none, said in one line: parts compose only where a setting serves
them together.

A *family* is a way of scoring or reporting shared by settings (``"rate"``: R-bar of eq. 8
per channel draw against the setting's reference baselines; ``"variant"``: the same under a
realistic-RIS phase model; ``"schedule"``: the max-min rate of a move+schedule flight;
``"instances"``: random instances and the paper scenario). Each command's families are a
registry (``register_family``, ``FAMILIES``); adding a setting or a family is one
``register_setting`` / ``register_family`` call, in a module of this package or of another
one that names it as an entry point of the ``ris_uav_env.settings`` group
(``ris_uav_env.plugins``); the commands never change::

    register_setting(Setting("toy", "Toy-v0", baselines=lambda kwargs, options: [HeuristicMethod()],
                             reference=("HT/PB",), evaluation="rate"))

``--env-kwargs`` is a JSON object or ``KEY=VALUE`` items (``ris_uav_env.options.parse_env_kwargs``).
The families of a command each declare their options (``configure``); ``add_family_options``
puts them all on the command's parser once, and ``family_arguments`` refuses, in one line, an
option that the setting's family does not take, and fills in that family's defaults.
"""

from __future__ import annotations

import argparse
import copy
import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from gymnasium.envs.registration import registry

from baselines.compare import EnergyMethod, FlightMethod, HeuristicMethod, ScaMethod
from baselines.variants import CSI_HEURISTIC, GENIE, HEURISTIC, ON_ESTIMATE, QUANT_AWARE, QUANTISE_AFTER
from ris_uav_env import plugins
from ris_uav_env.objectives import OBJECTIVES
from ris_uav_env.phases import BETA_ARGUMENTS, PHASE_ARGUMENTS, PHASE_MODELS, PRACTICAL, make_phase_model
from ris_uav_env.registry import did_you_mean
from ris_uav_env.variants import get_variant

Baselines = Callable[[Mapping[str, Any], Mapping[str, Any]], list[Any]]
"""``baselines(env_kwargs, options) -> methods``: ``options`` are solver options (``max_iter``)."""


@dataclass(frozen=True)
class Setting:
    """One setting of the pipeline.

    Attributes:
        name: the key in ``SETTINGS``.
        env_id: the Gymnasium id its envs are made with.
        parts: the values of each registered part (``PARTS``: the phase model, the objective,
            the users' motion, the acceleration bound) that this setting serves, by part name; a
            part not named takes the one value that ``env_id``'s env has without kwargs. The env
            kwargs resolve to the one setting of ``env_id`` that serves every part they make
            (``setting_of``), whatever the order of registration.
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
    parts: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    expert: str | None = None
    evaluation: str | None = None
    compare: str | None = None
    figures: str | None = None
    plots: tuple[str, ...] = ()


def _paper_baselines(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    return [ScaMethod(options=dict(options)), HeuristicMethod("HT/PB", "optimal")]


def _bits_baselines(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    """The continuous SCA trajectory flown with b-bit phases, the quantisation-aware SCA
    (``baselines.discrete``) and the heuristic, all scored with the b-bit phases."""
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
    mode = _phase_model(env_kwargs).name
    return [
        ScaMethod(ON_ESTIMATE, mode, options={"dpp": True, **options}),
        ScaMethod(GENIE, options={"dpp": True, **options}),
        HeuristicMethod(CSI_HEURISTIC, mode),
    ]


def _energy_baselines(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    """Dinkelbach-SCA (``baselines.energy.dinkelbach_sca``) and the fly-hover-fly heuristic."""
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
    return [FlightMethod("BCD-SCA", "bcd_sca"), FlightMethod("heuristic", "hover_heuristic")]


def _multi_uav_baselines(env_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> list[Any]:
    """BCD-SCA and the cyclic hover heuristic of several UAVs (``baselines.multi_uav_bcd``), each
    designing a ``multi_uav_bcd.Draw`` and flown through the env; the bound is the report's
    (``multi_uav_bound.configuration_bound``)."""
    module = "baselines.multi_uav_bcd"
    return [FlightMethod("BCD-SCA", "bcd_sca", module=module), FlightMethod("heuristic", "heuristic", module=module)]


def _phase_model(env_kwargs: Mapping[str, Any]) -> Any:
    return make_phase_model(**{k: v for k, v in env_kwargs.items() if k in PHASE_ARGUMENTS})


@dataclass(frozen=True)
class Part:
    """A registered part of a setting, as the env kwargs make it.

    Attributes:
        name: the key in ``PARTS`` and in ``Setting.parts``.
        read: ``read(env_id, env_kwargs) -> value``: the part these kwargs of ``env_id`` make
            (with no kwargs: the one ``env_id``'s env has by itself).
        examples: a value -> env kwargs that make it (the pairwise resolution test's inputs).
    """

    name: str
    read: Callable[[str, Mapping[str, Any]], str]
    examples: Callable[[], Mapping[str, Mapping[str, Any]]]


def _variant_of(env_id: str) -> Any:
    spec = registry.get(env_id)
    name = spec.kwargs.get("variant") if spec is not None else None
    return get_variant(name) if name is not None else None


def _phase_part(env_id: str, kwargs: Mapping[str, Any]) -> str:
    """``"bits"``, ``"csi"`` or ``"bits+csi"`` (phase_bits, csi_error > 0), each after ``"practical+"``
    on the practical RIS (``phase_mode="practical"`` or a ``beta_*``: ``"practical"`` alone), else
    the phase mode."""
    practical = kwargs.get("phase_mode") == PRACTICAL or any(kwargs.get(k) is not None for k in BETA_ARGUMENTS)
    present = (
        ("practical", practical),
        ("bits", kwargs.get("phase_bits") is not None),
        ("csi", bool(kwargs.get("csi_error"))),
    )
    kinds = [kind for kind, given in present if given]
    if kinds:
        return "+".join(kinds)
    if kwargs.get("phase_mode") is not None:
        return str(kwargs["phase_mode"])
    variant = _variant_of(env_id)
    mode = getattr(variant, "phase_mode", "optimal") if variant is not None else "optimal"
    return str(getattr(mode, "name", mode))


def _phase_examples() -> dict[str, dict[str, Any]]:
    """Every registered phase mode (``PHASE_MODELS``), and the realistic-RIS models of the kwargs."""
    modes: dict[str, dict[str, Any]] = {name: {"phase_mode": name} for name in PHASE_MODELS}
    return {
        **modes,
        "bits": {"phase_bits": 1},
        "csi": {"csi_error": 0.1},
        "bits+csi": {"phase_bits": 1, "csi_error": 0.1},
        "practical+bits": {"phase_mode": "practical", "phase_bits": 1},
        "practical+csi": {"phase_mode": "practical", "csi_error": 0.1},
    }


def _objective_part(env_id: str, kwargs: Mapping[str, Any]) -> str:
    goal = kwargs.get("objective")
    if goal is None:
        variant = _variant_of(env_id)
        goal = getattr(variant, "objective", "rate") if variant is not None else "rate"
    return str(getattr(goal, "name", goal))


def _objective_examples() -> dict[str, dict[str, Any]]:
    return {name: {"objective": name} for name in OBJECTIVES}


PARTS: dict[str, Part] = {}
"""The parts a setting is resolved by, by name (``register_part`` adds one)."""


def register_part(part: Part) -> Part:
    """Add ``part`` to ``PARTS`` (a name registered twice is an error)."""
    if part.name in PARTS and PARTS[part.name] != part:
        raise ValueError(f"part {part.name!r} is registered already")
    PARTS[part.name] = part
    return part


for _part in (
    Part("phase", _phase_part, _phase_examples),
    Part("objective", _objective_part, _objective_examples),
    Part(
        "motion",
        lambda env_id, kwargs: "fixed" if kwargs.get("user_speed") is None else "moving",
        lambda: {"fixed": {}, "moving": {"user_speed": 1.0}},
    ),
    Part(
        "limit",
        lambda env_id, kwargs: "none" if kwargs.get("a_max") is None else "a_max",
        lambda: {"none": {}, "a_max": {"a_max": 5.0}},
    ),
):
    register_part(_part)


def parts_of(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> dict[str, str]:
    """Every registered part that ``env_kwargs`` of ``env_id`` make, by part name."""
    kwargs = dict(env_kwargs or {})
    return {name: part.read(env_id, kwargs) for name, part in PARTS.items()}


def serves(setting: Setting, parts: Mapping[str, str]) -> bool:
    """Whether ``setting`` serves every part of ``parts`` (an unnamed part: its env's own)."""
    own = parts_of(setting.env_id)
    return all(value in setting.parts.get(name, (own[name],)) for name, value in parts.items())


SETTINGS: dict[str, Setting] = {}
"""Every setting, by name."""


def register_setting(setting: Setting) -> Setting:
    """Add ``setting`` to ``SETTINGS`` (a name registered twice is an error, as is a part no
    ``register_part`` registered)."""
    if setting.name in SETTINGS and SETTINGS[setting.name] != setting:
        raise ValueError(f"setting {setting.name!r} is registered already")
    unknown = sorted(set(setting.parts) - set(PARTS))
    if unknown:
        raise ValueError(f"setting {setting.name!r}: parts {unknown} are not registered (PARTS has {', '.join(PARTS)})")
    SETTINGS[setting.name] = setting
    return setting


def lazy(module: str, attribute: str) -> Callable[..., Any]:
    """``module.attribute`` called when called, the module imported then (a family whose
    module needs an extra: cvxpy stays unloaded until it runs)."""

    def call(*args: Any, **kwargs: Any) -> Any:
        return getattr(importlib.import_module(module), attribute)(*args, **kwargs)

    call.__qualname__ = call.__name__ = f"{module}.{attribute}"
    return call


for _setting in (
    Setting(
        "b-bit RIS",
        "RisUav-v0",
        _bits_baselines,
        reference=("SCA, quantise after", "SCA, quantisation-aware"),
        parts={"phase": ("bits",)},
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
        parts={"phase": ("csi",)},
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
        # Dinkelbach-SCA flies under the scenario's acceleration bound (the objective's own by default).
        parts={"objective": ("energy_efficiency",), "limit": ("none", "a_max")},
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
            parts={"motion": ("moving",)},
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
            parts={"phase": (phase,)},
            compare="composition",
            plots=("min rate against b and against eps: BCD-SCA and the hover heuristic (baselines.composition)",),
        )
        for env_id in ("RisUavMultiUser-v0", "RisUavMultiUserRandom-v0")
        for name, phase in (("b-bit RIS", "bits"), ("imperfect CSI", "csi"))
    ),
    Setting(
        "paper",
        "RisUav-v0",
        _paper_baselines,
        reference=("JT&PB",),
        # Random or zero phases: the policy flies them, the baselines eq. (12)'s.
        parts={"phase": ("optimal", "random", "zero")},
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
        parts={"phase": ("optimal", "random", "zero")},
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
        # the estimate), moving users theirs (above): the parts tell them apart.
        expert="designs",
        evaluation="schedule",
        compare="schedule",
        figures="schedule",
        plots=("one draw's top views, slots coloured by served user", "min rate against T"),
    ),
    Setting(
        "multi-UAV",
        "RisUavMultiUav-v0",
        _multi_uav_baselines,
        reference=("BCD-SCA",),
        # The env's max-min objective (the variant names none, so its own part reads "rate").
        parts={"objective": ("rate", "maxmin")},
        compare="multi-uav",
        plots=("min rate of BCD-SCA, the cyclic hover heuristic and the bound per fleet (baselines.multi_uav_report)",),
    ),
    Setting(
        "practical RIS",
        "RisUav-v0",
        lazy("baselines.practical", "methods"),
        reference=("SCA, matched",),
        # The phase-dependent amplitude (``phases.PracticalPhases``), alone, on a b-bit RIS or on
        # the estimate: its own designs (the ideal-model SCA flown on it, the matched SCA).
        parts={"phase": ("practical", "practical+bits", "practical+csi", "practical+bits+csi")},
        expert="practical hover",
        compare="practical",
        figures="practical",
        plots=(
            "R-bar against beta_min and alpha: SCA ideal model, SCA matched, HT (baselines.practical_sweep)",
            "the same with the agent's curve (ris-uav figures --sweep practical.json --clones ...)",
        ),
    ),
):
    register_setting(_setting)


def load_plugins() -> None:
    """Load the settings from outside the package (``ris_uav_env.plugins``): an entry point
    that names a ``Setting``, a ``Family`` or a ``Part`` registers it (a module registers its
    own when imported)."""
    for found in plugins.load_plugins().values():
        for register, kind in ((register_part, Part), (register_setting, Setting), (register_family, Family)):
            if isinstance(found, kind):
                register(found)


def _described(parts: Mapping[str, str], env_id: str) -> str:
    own = parts_of(env_id)
    named = [f"{k}={v}" for k, v in parts.items() if v != own[k]]
    return " with ".join(named) if named else "the env's own parts"


def _served(setting: Setting) -> str:
    own = parts_of(setting.env_id)
    values = {**{k: (v,) for k, v in own.items()}, **setting.parts}
    named = [f"{k}={'|'.join(v)}" for k, v in values.items() if tuple(v) != (own[k],)]
    return f"{setting.name}: {', '.join(named) or 'its own parts'}"


def setting_of(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> Setting:
    """The setting of ``env_id`` made with ``env_kwargs``: the one registered setting of
    ``env_id`` that serves every part (``PARTS``) the kwargs make, whatever the order of
    registration; kwargs that are no part (``T``, a sampler's range) do not choose.

    Raises:
        ValueError: one line: for an unknown id (``ris_uav_env.plugins.check_env_id``), an id
            with no setting, or parts that no setting of the id serves together (naming the
            parts and what each setting of the id serves).
    """
    load_plugins()
    kwargs = dict(env_kwargs or {})
    ours = [s for s in SETTINGS.values() if s.env_id == env_id]
    if not ours:
        plugins.check_env_id(env_id)
        ids = sorted({s.env_id for s in SETTINGS.values()})
        raise ValueError(f"--env {env_id}: no setting registered for it (baselines.settings has {', '.join(ids)})")
    parts = parts_of(env_id, kwargs)
    found = [s for s in ours if serves(s, parts)]
    if len(found) > 1:
        names = " and ".join(repr(s.name) for s in found)
        raise ValueError(f"--env {env_id} --env-kwargs {kwargs}: settings {names} both serve these parts")
    if not found:
        raise ValueError(
            f"--env {env_id} --env-kwargs {kwargs}: no setting of these env kwargs serves "
            f"{_described(parts, env_id)} ({env_id} has {'; '.join(_served(s) for s in ours)})"
        )
    return found[0]


COMMAND_FIELDS: tuple[str, ...] = ("expert", "evaluation", "compare", "figures")
"""The ``Setting`` fields that name a family of a command: ``ris-uav imitate | evaluate | compare | figures``."""


@dataclass(frozen=True)
class Family:
    """A way of serving settings in one command, registered with ``register_family``.

    Attributes:
        command: the ``Setting`` field that names it (``COMMAND_FIELDS``).
        name: the family's name there.
        configure: ``configure(parser)``: its options (``add_family_options`` puts every
            family's on the command).
        run: what the command calls with the arguments and ``family_arguments``' defaults:
            ``run(args, setting, policies, env_kwargs, json_path)`` for ``evaluation``,
            ``run(args, setting, env_kwargs)`` for ``expert``, ``run(args)`` for ``compare``
            and ``run(args, setting)`` for ``figures`` (``args.env_kwargs`` parsed); an int
            exit status.
    """

    command: str
    name: str
    configure: Configure
    run: Callable[..., int | None]


FAMILIES: dict[str, dict[str, Family]] = {command: {} for command in COMMAND_FIELDS}
"""Every command's families, by name."""


def register_family(family: Family) -> Family:
    """Add ``family`` to ``FAMILIES`` (a name registered twice in a command is an error)."""
    if family.command not in FAMILIES:
        raise ValueError(f"family {family.name!r}: command {family.command!r} is none of {', '.join(FAMILIES)}")
    table = FAMILIES[family.command]
    if family.name in table and table[family.name] != family:
        raise ValueError(f"{family.command} family {family.name!r} is registered already")
    table[family.name] = family
    return family


def families(command: str) -> dict[str, Family]:
    """``command``'s families (those from outside the package loaded first)."""
    load_plugins()
    return dict(FAMILIES[command])


def family_options(command: str) -> dict[str, Configure]:
    """Family name -> its ``configure``, for ``add_family_options`` and ``family_arguments``."""
    return {name: family.configure for name, family in families(command).items()}


def family_of(setting: Setting, command: str) -> str:
    """The name of ``setting``'s family for ``command`` (``"evaluation"``, ``"expert"``,
    ``"compare"``, ``"figures"``); ``ValueError``, one line, where none is named."""
    name = getattr(setting, command)
    if name is None:
        raise ValueError(
            f"{setting.env_id} ({setting.name}): no {command} registered for this setting in baselines.settings"
        )
    return str(name)


def family_for(setting: Setting, command: str) -> Family:
    """``setting``'s registered ``Family`` for ``command``; ``ValueError``, one line, where none is
    named or the one named is not registered."""
    name = family_of(setting, command)
    known = families(command)
    if name not in known:
        raise ValueError(
            f"{setting.env_id} ({setting.name}): {command} family {name!r} is not registered"
            f"{did_you_mean(name, known)}; registered: {', '.join(known)}"
        )
    return known[name]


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

"""``ris-uav compare``: a setting's optimiser baselines (``--env``, ``--env-kwargs``), reported by
the setting's compare family (``Setting.compare``, ``baselines.settings``).

The method library it reports with, ``baselines.compare`` (``Method``, ``compare``), sits below the
settings table; this command sits above both, with the others.
"""

from __future__ import annotations

import argparse

from baselines.settings import (
    Family,
    add_family_options,
    family_arguments,
    family_for,
    family_options,
    lazy,
    register_family,
    setting_of,
)
from ris_uav_env.options import add_env_kwargs_argument, parse_env_kwargs

COMPARE_FAMILIES: dict[str, str] = {
    "variants": "baselines.variants",
    "schedule": "baselines.multiuser.report",
    "energy": "baselines.energy.scores",
    "moving": "baselines.mobility.sweep",
    "composition": "baselines.composition",
    "instances": "baselines.instances",
    "practical": "baselines.practical_sweep",
    "multi-uav": "baselines.multi_uav_report",
}
"""``ris-uav compare``'s own families (``Setting.compare``) -> the module with their ``configure`` and
``run``, imported when the command runs (``settings.lazy``): the b-bit and CSI sweeps of ``RisUav-v0``;
the multi-user baselines against T; Dinkelbach-SCA and its heuristics against T; the moving-users
baselines against the user speed; the multi-user baselines against b and eps; SCA and the heuristic
on drawn instances; the practical RIS's designs against beta_min and alpha; several UAVs' BCD-SCA,
heuristic and bound per fleet. A family from outside
registers a ``settings.Family("compare", ...)``."""
SWEEPS_ITS_SETTINGS = ("variants", "schedule")
"""The families whose report makes its envs itself: they take no env kwargs."""

for _name, _module in COMPARE_FAMILIES.items():
    register_family(Family("compare", _name, lazy(_module, "configure"), lazy(_module, "run")))


def configure(parser: argparse.ArgumentParser) -> None:
    """``ris-uav compare``: the options of every family; ``--env`` picks the setting."""
    parser.add_argument("--env", default="RisUav-v0", help="the setting's Gymnasium id (default: %(default)s)")
    add_env_kwargs_argument(
        parser,
        "env arguments of the setting (KEY=VALUE items or one JSON object); the b-bit/CSI and"
        " multi-user sweeps set their own",
    )
    add_family_options(parser, family_options("compare"))


def run(args: argparse.Namespace) -> int:
    """The setting's baselines report (``Setting.compare``), with that family's options; the
    family's ``run`` gets the env kwargs parsed (``args.env_kwargs``)."""
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    setting = setting_of(args.env, env_kwargs)
    family = family_for(setting, "compare")
    what = f"{args.env} ({setting.name})"
    if env_kwargs and family.name in SWEEPS_ITS_SETTINGS:
        raise ValueError(
            f"--env-kwargs {env_kwargs}: the {family.name!r} report of {what} sweeps its settings itself (see --help)"
        )
    chosen = family_arguments(args, family_options("compare"), family.name, what)
    chosen.env_kwargs = env_kwargs
    return int(family.run(chosen) or 0)

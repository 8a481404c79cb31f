"""The ``ris-uav`` command line: one subcommand per module, imported only when run.

It lives in ``agents``, the top layer, because its commands span every layer; the core
package and ``baselines`` never import it (their modules run standalone through
``ris_uav_env.records.standalone``)."""

from __future__ import annotations

import argparse
import functools
import importlib
import importlib.util
import re
import shlex
import sys
from importlib import metadata
from typing import Any, NoReturn

from gymnasium.envs.registration import registry

from ris_uav_env.records import USER_ERRORS, one_line
from ris_uav_env.registry import did_you_mean

# Each module defines ``configure(parser)`` (cheap: no heavy imports) and ``run(args) -> int``.
COMMANDS: dict[str, tuple[str, str]] = {
    "train": ("agents.train", "train PPO or SAC on a RisUav env (Stable-Baselines3; PPO in JAX with --backend jax)"),
    "evaluate": ("agents.evaluate", "trained policies of any setting (--env) against its optimiser baselines"),
    "imitate": ("agents.imitation", "clone a policy of any setting (--env) by DAgger from its expert"),
    "compare": (
        "agents.compare",
        "a setting's optimiser baselines (--env): the b-bit/CSI sweeps, BCD-SCA against T, b and eps,"
        " EE against T, R-bar against the user speed, instances",
    ),
    "figures": ("agents.figures", "a setting's report figures (--env) from committed records, with trained policies"),
    "reproduce": ("agents.reproduce", "reproduce the paper's Figs. 2 and 3 (SCA, T/NPB, HT, upper bound)"),
    "sca-scaling": ("baselines.scaling", "time SCA against N and compare its forms (cone vs linearised, DPP)"),
    "sweep": ("agents.sweep", "train one run per (configuration, seed), locally or as Ray Tune trials; one table"),
    "animate": ("agents.animate", "an animated GIF of one flight of a trained policy (the env's rgb_array frames)"),
    "bench": ("agents.bench", "throughput benchmarks: single/vector env vs CartPole, SB3 adapter vs DummyVecEnv"),
    "benchmark": (
        "agents.benchmark",
        "a policy or a training recipe scored on the benchmark's tasks: ratio to the optimiser, normalised"
        " score, IQM and probability of improvement (rliable)",
    ),
}
"""Every command serves every setting through ``--env`` and ``--env-kwargs`` (``baselines.settings``);
none is named after one."""


DESCRIPTION = """\
ris-uav: the RIS-assisted UAV downlink of Li et al. (IEEE WCL 2020) as Gymnasium envs
({ids}),
with the paper's SCA baselines and Stable-Baselines3 agents.

Start with:
  ris-uav reproduce --quick            the paper's Figs. 2 and 3 in a smoke run (seconds)
  ris-uav train --algo ppo             train a PPO agent on RisUav-v0
  ris-uav evaluate --model MODEL.zip   score trained policies against their setting's baselines
  ris-uav compare --env RisUavMultiUser-v0   a setting's optimiser baselines (any --env, --env-kwargs)

Results go to a new folder under runs/ (runs/<command>-<timestamp>/) unless --out (or --json)
names a place; files of an earlier run there are replaced only with --overwrite.
`ris-uav COMMAND --help` gives a command's options."""

IMPORT_NAMES = {"pyyaml": "yaml"}
"""Install names whose import name is not the install name with - read as _."""


INVALID_CHOICE = re.compile(r"invalid choice: '(?P<value>[^']*)' \(choose from (?P<choices>.*)\)$")
"""argparse's words for a value none of the choices (a command, ``--algo``), which get a close match."""


class _OneLineParser(argparse.ArgumentParser):
    """Argument errors as one line, ``ris-uav COMMAND: error: ...``, exit status 2, a value
    none of the choices with the close one (``did you mean 'train'?``); no abbreviated options
    (``--timestep`` is not ``--timesteps``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, allow_abbrev=False, **kwargs)

    def error(self, message: str) -> NoReturn:
        found = INVALID_CHOICE.search(message)
        if found is not None:
            message += did_you_mean(found["value"], re.findall(r"'([^']*)'", found["choices"]))
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def package_ids() -> list[str]:
    """The Gymnasium ids this package registers (importing ``ris_uav_env`` registers them)."""
    return [i for i, spec in registry.items() if str(spec.entry_point).startswith("ris_uav_env")]


@functools.cache
def package_extras() -> dict[str, list[str]]:
    """Import name -> the optional extras of pyproject.toml that install it, in their order there
    (read from the installed metadata: the one list is pyproject.toml's)."""
    try:
        requirements = metadata.requires("ris-uav-env") or []
    except metadata.PackageNotFoundError:
        return {}
    extras: dict[str, list[str]] = {}
    for requirement in requirements:
        spec, _, marker = requirement.partition(";")
        found = re.search(r"extra\s*==\s*[\"']([^\"']+)[\"']", marker)
        name = re.split(r"[\s\[<>=!~;]", spec.strip(), maxsplit=1)[0].lower()
        if found is None or found.group(1) == "all":
            continue
        module = IMPORT_NAMES.get(name, name.replace("-", "_"))
        extras.setdefault(module, []).append(found.group(1))
    return extras


COMMAND_EXTRAS: dict[str, tuple[str, ...]] = {
    "train": ("agents",),
    "evaluate": ("agents", "baselines"),
    "imitate": ("agents", "baselines"),
    "compare": ("baselines",),
    "figures": ("agents", "baselines"),
    "reproduce": ("baselines",),
    "sca-scaling": ("baselines",),
    "sweep": ("agents",),
    "bench": ("agents", "baselines"),
    "benchmark": ("agents", "baselines"),
}
"""The extras each command runs on: named together when one of them is missing, and the one
named for a package that several extras install (matplotlib, tqdm)."""


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def missing_extra(exc: ImportError, command: str | None = None) -> str | None:
    """``needs the X extra ...`` when ``exc`` is a package of an optional extra not installed;
    the command's other extras that lack a package are named with it."""
    module = (getattr(exc, "name", None) or "").split(".")[0]
    if not isinstance(exc, ModuleNotFoundError) or not module:
        return None
    extras = package_extras()
    if module not in extras:
        return None
    needed = COMMAND_EXTRAS.get(command or "", ())
    first = next((e for e in needed if e in extras[module]), extras[module][0])
    names = [first] + [
        e for e in needed if e != first and not all(_installed(m) for m, of in extras.items() if e in of)
    ]
    plural = "s" if len(names) > 1 else ""
    return (
        f"needs the {' and '.join(names)} extra{plural} (no module {module!r}): "
        f'pip install "ris-uav-env[{",".join(names)}]"'
    )


def _unavailable_extras(command: str) -> str | None:
    """``needs the X extra`` when a package of the extras ``command`` runs on is not installed,
    found without importing the command (``find_spec``): how the top-level ``--help`` lists it."""
    extras = package_extras()
    needed = COMMAND_EXTRAS.get(command, ())
    missing = [m for m, of in extras.items() if any(e in of for e in needed) and not _installed(m)]
    if not missing:
        return None
    return missing_extra(ModuleNotFoundError(f"No module named {missing[0]!r}", name=missing[0]), command)


def _command_of(argv: list[str]) -> str | None:
    """The subcommand ``argv`` names (its first word that is not an option), or None."""
    return next((word for word in argv if not word.startswith("-")), None)


def build_parser(only: str | None = "*") -> argparse.ArgumentParser:
    """The parser of every command (``only="*"``), or of the one command ``only`` names, the
    others listed by their help line alone, so that ``ris-uav --help`` (``only=None``) imports no
    command's module (torch, cvxpy and SB3 stay unloaded). A command whose module needs an extra
    that is not installed is listed all the same, with the line that says so as its
    ``_unavailable`` default (``main`` refuses it with that line, ``--help`` included)."""
    description = DESCRIPTION.format(ids=", ".join(package_ids()))
    parser = _OneLineParser(prog="ris-uav", description=description, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_OneLineParser)
    for name, (module, help_text) in COMMANDS.items():
        if only != "*" and name != only:
            needs = _unavailable_extras(name)
            listed = sub.add_parser(name, help=help_text if needs is None else f"{help_text} ({needs.split(' (')[0]})")
            listed.set_defaults(_unavailable=needs, _module=module)
            continue
        try:
            configure = importlib.import_module(module).configure
            # Its options may come from modules of an extra (the families of ``compare``): a
            # scratch parser finds out before the command is listed.
            configure(argparse.ArgumentParser(add_help=False))
        except ImportError as exc:
            needs = missing_extra(exc, name)
            if needs is None:
                raise
            placeholder = sub.add_parser(name, help=f"{help_text} ({needs.split(' (')[0]})", add_help=False)
            placeholder.set_defaults(_unavailable=needs)
            continue
        sub_parser = sub.add_parser(name, help=help_text, description=help_text)
        configure(sub_parser)
        sub_parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
        sub_parser.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None, program: str = "ris-uav") -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args, unknown = build_parser(_command_of(argv)).parse_known_args(argv)
    if getattr(args, "_unavailable", None):
        print(f"ris-uav {args.command}: error: {args._unavailable}", file=sys.stderr)
        return 2
    if unknown:
        # Named by the subcommand, as its own parser would (argparse leaves them to the top).
        words = " ".join(unknown)
        print(f"ris-uav {args.command}: error: unrecognized arguments: {words} (see --help)", file=sys.stderr)
        return 2
    # What the run records as its command: ``ris-uav ...``, or ``python -m MODULE ...``.
    args.command_line = (
        shlex.join([program, *argv]) if program == "ris-uav" else shlex.join([*shlex.split(program), *argv[1:]])
    )
    try:
        return int(importlib.import_module(args._module).run(args) or 0)
    except USER_ERRORS as exc:
        if args.debug:
            raise
        needs = missing_extra(exc, args.command) if isinstance(exc, ImportError) else None
        print(f"ris-uav {args.command}: error: {needs or one_line(exc)}", file=sys.stderr)
        return 2


def run_standalone(command: str, argv: list[str] | None = None) -> int:
    """``python -m MODULE [ARGS]`` of a subcommand's module: the same as ``ris-uav COMMAND [ARGS]``."""
    module = COMMANDS[command][0]
    return main([command, *(sys.argv[1:] if argv is None else argv)], program=f"python -m {module}")


if __name__ == "__main__":
    sys.exit(main())

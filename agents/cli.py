"""The ``ris-uav`` command line: one subcommand per module, imported only when run.

It lives in ``agents``, the top layer, because its commands span every layer; the core
package and ``baselines`` never import it (their modules run standalone through
``ris_uav_env.records.standalone``)."""

from __future__ import annotations

import argparse
import importlib
import shlex
import sys
from typing import NoReturn

# Each module defines ``configure(parser)`` (cheap: no heavy imports) and ``run(args) -> int``.
COMMANDS: dict[str, tuple[str, str]] = {
    "train": ("agents.train", "train PPO or SAC on a RisUav env (Stable-Baselines3)"),
    "evaluate": ("agents.evaluate", "compare trained policies with SCA, the heuristic and the upper bound"),
    "reproduce": ("agents.reproduce", "reproduce the paper's Figs. 2 and 3 (SCA, T/NPB, HT, upper bound)"),
    "sca-scaling": ("baselines.scaling", "time SCA against N and compare its forms (cone vs linearised, DPP)"),
    "imitate": (
        "agents.imitation",
        "clone a RisUavRandom-v0 (or --env RisUav-v0) policy by DAgger from a hover expert",
    ),
    "imitate-multiuser": ("agents.multiuser_imitation", "clone a RisUavMultiUser-v0 policy from optimiser designs"),
    "generalist": ("agents.generalist", "evaluate a RisUavRandom-v0 generalist against per-instance SCA and JT&PB"),
    "sweep": ("agents.sweep", "train one run per (configuration, seed), locally or as Ray Tune trials; one table"),
    "variants": ("baselines.variants", "R-bar against b-bit phases and CSI error: SCA baselines, heuristic, bound"),
    "variants-figures": ("agents.variants_figures", "the realistic-RIS figures with trained policies added"),
    "variants-agent": (
        "agents.variants_eval",
        "policies on a b-bit or imperfect-CSI variant against that variant's SCA baselines",
    ),
    "animate": ("agents.animate", "an animated GIF of one flight of a trained policy (the env's rgb_array frames)"),
    "bench": ("agents.bench", "throughput benchmarks: single/vector env vs CartPole, SB3 adapter vs DummyVecEnv"),
}


class _OneLineParser(argparse.ArgumentParser):
    """Argument errors as one line, ``ris-uav COMMAND: error: ...``, exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


# The project's own errors: bad input, missing files, refused operations. Anything else is a
# bug and keeps its traceback.
USER_ERRORS = (
    ValueError,
    FileNotFoundError,
    FileExistsError,
    NotADirectoryError,
    PermissionError,
    RuntimeError,
    ImportError,  # an optional extra that is not installed (the message says how to install it)
)


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="ris-uav", description=__doc__)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_OneLineParser)
    for name, (module, help_text) in COMMANDS.items():
        sub_parser = sub.add_parser(name, help=help_text, description=help_text)
        importlib.import_module(module).configure(sub_parser)
        sub_parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
        sub_parser.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None, program: str = "ris-uav") -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args, unknown = build_parser().parse_known_args(argv)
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
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"ris-uav {args.command}: error: {message}", file=sys.stderr)
        return 2


def run_standalone(command: str, argv: list[str] | None = None) -> int:
    """``python -m MODULE [ARGS]`` of a subcommand's module: the same as ``ris-uav COMMAND [ARGS]``."""
    module = COMMANDS[command][0]
    return main([command, *(sys.argv[1:] if argv is None else argv)], program=f"python -m {module}")


if __name__ == "__main__":
    sys.exit(main())

"""The ``kintsugi`` command line."""

from __future__ import annotations

import argparse
import os
import sys

from . import commands, commands_edit, commands_kb, commands_report, commands_trace, errors
from .engine import ENGINE_CHOICES, ENGINE_ENV
from .errors import KintsugiError
from .harness import commands as harness_commands

EPILOG = "exit codes:\n" + "\n".join(f"  {code:>3}  {text}" for code, text in errors.EXIT_CODES.items())


class _Parser(argparse.ArgumentParser):
    """argparse exits with 2 on usage errors; 2 means a KB error here, so use 64."""

    def error(self, message: str):  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(errors.EXIT_USAGE, f"{self.prog}: error: {message}\n")


#: Every subcommand group, in help order. Each module exposes ``register(add)`` where
#: ``add(name, help, func)`` returns the subcommand's parser. Command modules never
#: import this module, so there is no cli/commands cycle. The command line is the one
#: place that composes the core with the harness (the editing loop's commands).
COMMAND_GROUPS = (
    commands_kb.register,  # check, fmt, compile, solve
    commands.register,  # run, ablate, domains, episodes
    commands_edit.register,  # apply, verify, gate
    harness_commands.register,  # evolve, repair, export
    commands_edit.register_audit,  # diff-schema, ledger
    commands_trace.register,  # trace
    commands_report.register,  # report
)


#: the commands that decide states, and so take ``--engine``
DECIDING_COMMANDS = ("solve", "run", "ablate", "verify", "gate", "evolve", "repair", "episodes")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="kintsugi",
        description="White-box policy engine: typed, layered KBs compiled to answer-set programs.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    def add(name: str, help: str, func):
        sp = sub.add_parser(name, help=help, description=help, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
        sp.set_defaults(func=func)
        if name in DECIDING_COMMANDS:
            sp.add_argument(
                "--engine", choices=ENGINE_CHOICES,
                help="decision path: fast (default: the compiled program evaluated in Python, clingo where it does not apply)"
                " or clingo (a fresh clingo solve for every decision); also $KINTSUGI_ENGINE",
            )
        return sp

    for register in COMMAND_GROUPS:
        register(add)
    return p


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
    parser = build_parser()
    args = parser.parse_args(argv)
    previous = os.environ.get(ENGINE_ENV)
    if getattr(args, "engine", None):
        os.environ[ENGINE_ENV] = args.engine  # worker processes inherit it
    try:
        return int(args.func(args) or 0)
    except KintsugiError as e:
        print(str(e) if not hasattr(e, "render") else e.render(), file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    finally:
        if getattr(args, "engine", None):
            if previous is None:
                os.environ.pop(ENGINE_ENV, None)
            else:
                os.environ[ENGINE_ENV] = previous


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""The ``colorstation`` command line.

Each sub-command lives in its own module of this package with a
``register(subparsers)`` function that adds its parser and sets ``func``.
Heavy imports happen inside the command, so ``--help`` stays fast. Other
packages (the GUI) add commands through the ``colorstation.commands`` entry
point group, so the engine never imports them.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from importlib.metadata import entry_points

from colorstation.cache.location import cache_dir_text
from colorstation.errors import ColorstationError, JournalWarning, SceneWarning

_PYTHON_SHOWWARNING = warnings.showwarning
COMMAND_MODULES = (
    "compensate",
    "demo",
    "bench",
    "instrument",
    "measure",
    "track",
    "calibrate",
    "validate",
    "register",
    "plan",
)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The whole parser, or with ``command`` (a built-in sub-command) only that one's.

    Registering one sub-command skips importing the others and scanning the
    installed packages' entry points, which is most of a call's start-up
    before the command itself imports what it needs.
    """
    parser = argparse.ArgumentParser(
        prog="colorstation",
        description="Colour-critical spatial augmented reality: compensate, measure, track, review.",
        epilog=f"Kernels compile once and LUT set-up is cached in {cache_dir_text()} "
        "($COLORSTATION_CACHE moves it); `colorstation bench startup` shows where start-up time goes.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in (command,) if command in COMMAND_MODULES else COMMAND_MODULES:
        try:
            module = importlib.import_module(f"colorstation.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"colorstation.cli.{name}":
                raise
            continue
        module.register(sub)
    if command in COMMAND_MODULES:
        return parser
    for ep in entry_points(group="colorstation.commands"):
        try:
            register = ep.load()
        except ImportError as exc:
            sub.add_parser(ep.name, help=f"unavailable: {exc}")
            continue
        register(sub)
    return parser


def add_command_with_actions(
    subparsers, name: str, help: str, description: str | None, *, dest: str = "action", metavar: str = "ACTION"
):
    """Add sub-command ``name`` whose first word is a required ACTION (``args.action``, or ``dest``); returns
    the action subparsers. ``description`` (the command module's docstring) keeps its line breaks."""
    parser = subparsers.add_parser(
        name, help=help, description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    actions = parser.add_subparsers(dest=dest, metavar=metavar)
    actions.required = True
    return actions


def print_warnings(prog: str) -> None:
    """Show :class:`SceneWarning` (unknown keys, doubtful values) and :class:`JournalWarning` (a session's
    journal repaired) as one ``PROG: warning: ...``
    line on stderr instead of Python's two-line ``file:line: SceneWarning`` form; other
    warnings keep Python's form. Calling it again only changes ``prog``."""

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, (SceneWarning, JournalWarning)):
            print(f"{prog}: warning: {message}", file=sys.stderr, flush=True)
        else:
            _PYTHON_SHOWWARNING(message, category, filename, lineno, file, line)

    warnings.showwarning = show


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    print_warnings(f"colorstation {args.command}")
    try:
        code = args.func(args)
    except ColorstationError as exc:
        print(f"colorstation {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"colorstation {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())

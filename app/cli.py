"""The ``raycast`` console script.

``raycast [view] [FILE] [options]`` opens the viewer (on the showcase scene without a
FILE); ``raycast render | info | bench ...`` go to the headless ``raycaster.cli``, which
never imports a window. Options may come before or after FILE or the command.

Which of the two is meant is decided here, by ``route``, from the words alone and before
anything is imported that could open a window: the first word that is not an option or
an option's value is the command or the file. A word that is neither is a one-line
error, exit status 2.

Ctrl-C at any moment ends the script with exit status 130 and the one line
``raycast: interrupted``, never a traceback (``raycaster.interrupts``): the handler is
installed before anything slow is imported (numpy and numba take most of a second).
"""
from __future__ import annotations

# Nothing above the handler may be slow to import: it must be in place before numpy
# (``import raycaster`` loads its submodules lazily).
import os
import sys

from raycaster.interrupts import INTERRUPT_STATUS, INTERRUPTED, ending, exit_interrupted, install


def _started_as_script() -> bool:
    """Whether this process is the ``raycast`` script or ``python -m app`` (not a
    program that imports this module, such as the tests)."""
    top = sys.modules.get("__main__")
    spec = getattr(top, "__spec__", None)
    if spec is not None:
        return spec.name == "app.__main__"
    return os.path.basename(getattr(top, "__file__", None) or "").startswith("raycast")


if _started_as_script():
    install()

# isort: split
import argparse  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass  # noqa: E402

from raycaster.userio import CliError, print_error  # noqa: E402

VIEW = "view"


@dataclass(frozen=True)
class Route:
    """Where a command line goes: ``to`` is ``"viewer"``, ``"core"`` (``raycaster.cli``)
    or ``"help"``; ``argv`` is what that one is given."""

    to: str
    argv: list[str]


def _value_options(parser: argparse.ArgumentParser) -> dict[str, bool]:
    """Each option string of ``parser`` -> whether it takes a value."""
    return {s: a.nargs != 0 for a in parser._actions for s in a.option_strings}


def _takes_value(token: str, options: dict[str, bool]) -> bool | None:
    """Whether option ``token`` takes the next word as its value (argparse's unique
    prefixes of long options included); None for an option the viewer does not know."""
    if "=" in token and token.startswith("--"):
        return False  # --opt=value: the value is in this word
    if token in options:
        return options[token]
    names = [o for o in options if o.startswith(token)] if token.startswith("--") else []
    return options[names[0]] if len(names) == 1 else None


def route(argv: list[str], commands: list[str] | None = None,
          is_file: Callable[[str], bool] = os.path.isfile) -> Route:
    """Decide where ``raycast ARGV`` goes, without side effects.

    ``commands`` are the headless commands (default: those of ``raycaster.cli``); a
    command or ``view`` found after some options is moved to the front for the core's
    parser, or dropped for the viewer's. An option the viewer does not know, before any
    file or command, leaves the words to the viewer's parser, which names it. Raises
    CliError when the first word is neither a command nor an existing file.
    """
    from .options import build_parser, core_commands

    argv = list(argv)
    commands = list(core_commands()) if commands is None else list(commands)
    options = _value_options(build_parser())
    i, only_files = 0, False
    while i < len(argv):
        word = argv[i]
        if word == "--" and not only_files:
            only_files = True
        elif word.startswith("-") and len(word) > 1 and not only_files:
            if word in ("-h", "--help"):
                return Route("help", [])
            takes = _takes_value(word, options)
            if takes is None:
                return Route("viewer", argv)
            i += int(takes)
        else:
            rest = argv[:i] + argv[i + 1:]
            if not only_files and word in commands:
                return Route("core", [word, *rest])
            if not only_files and word == VIEW:
                return Route("viewer", rest)
            if is_file(word):
                return Route("viewer", argv)
            if os.path.isdir(word):
                raise CliError(f"{word}: is a folder, not a scene or mesh file")
            if os.path.splitext(word)[1] or os.sep in word:  # a file's name, not a mistyped command
                raise CliError(f"{word}: no such file")
            raise CliError(f"{word!r} is neither a command ({', '.join([*commands, VIEW])}) nor a file")
        i += 1
    return Route("viewer", argv)


def main(argv: list[str] | None = None) -> int:
    """Run ``raycast ARGV`` (default: the process's arguments) and return the exit
    status. In the script Ctrl-C never returns here (``exit_interrupted``); a
    KeyboardInterrupt that reaches this function all the same (a caller's own, in a
    program that imports this one) is the one line and 130, or as the script
    (``argv`` None) ends the process the same way."""
    try:
        status = _run(list(sys.argv[1:] if argv is None else argv))
        if argv is None:  # the script: the process ends now
            ending(status)
        return status
    except KeyboardInterrupt:
        if argv is None:
            exit_interrupted()
        print(INTERRUPTED, file=sys.stderr)
        return INTERRUPT_STATUS


def _run(argv: list[str]) -> int:
    try:
        where = route(argv)
    except CliError as exc:
        print_error(exc)
        return 2
    if where.to == "help":
        from .options import build_parser

        build_parser().print_help()
        return 0
    if where.to == "core":
        from raycaster.cli import run as core_run

        return core_run(where.argv)
    from raycaster.userio import start_compiling_early

    start_compiling_early()  # the viewer's imports take a second: a first run compiles meanwhile
    from .viewer import main as view_main

    return view_main(where.argv)


if __name__ == "__main__":
    sys.exit(main())

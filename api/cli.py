"""Command-line interface ``slipfit`` (SPEC section 9), and its one error boundary.

Every subcommand is a module of :mod:`slipfit.commands` with ``add_parser(subparsers)``, which
registers its parser and sets ``func`` (called with the parsed arguments, returning the exit
code).  :func:`main` imports only the module of the command it runs (the others are listed in
``slipfit --help`` from :data:`slipfit.commands.SUBCOMMANDS`), so that start-up costs only what
that command needs.

Errors (:func:`main`): invalid input of any command (a ValueError, which every validation of the
package raises, an unreadable or unwritable path, a bad option) is ONE line on stderr,
``slipfit <command>: error: <what, which field or file, which value>``, exit 2.  Anything else
is a bug of slipfit: its traceback, a line asking to report it with the version, exit 70.
``--debug`` shows the traceback of input errors too.  Exit codes: 0 success, 1 a status other
than "solved" (a fallen gait, a failed fit), 2 invalid input, 70 internal error, 130
interrupted.
"""
from __future__ import annotations

import argparse
import os
import sys
import traceback
import warnings
from typing import NoReturn, Sequence

from slipfit.commands import SUBCOMMANDS, command_module
from slipfit.commands.common import EXIT_FAILED, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_INVALID

#: Exceptions that are the user's input (a value, a file, a folder), not a bug.
USER_ERRORS = (ValueError, OSError)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line ``<prog>: error: <message>`` (exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_INVALID, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``slipfit`` parser, one subcommand per entry of :data:`slipfit.commands.SUBCOMMANDS`.

    ``only``: give the whole parser of that subcommand alone (importing its module) and list the
    others by name and help line only; ``""``: every subcommand by name and help line (enough
    for ``slipfit --help`` and an unknown command).  None (default): every subcommand in full.
    """
    from slipfit import __version__

    parser = Parser(
        prog="slipfit", description="Fit and simulate SLIP walking models with a moving centre of "
                                    "pressure (non-dimensional model, SI outputs with a subject).",
        epilog="Exit codes: 0 done, 1 a status other than solved, 2 invalid input (one line on "
               "stderr), 70 internal error (please report), 130 interrupted.")
    parser.add_argument("--version", action="version", version=f"slipfit {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an input error too")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for command in SUBCOMMANDS:
        if only is None or command.name == only:
            p = command_module(command.name).add_parser(sub)
            p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                           help="show the Python traceback of an input error too")
        else:
            sub.add_parser(command.name, help=command.help)
    return parser


def command_of(argv: Sequence[str]) -> str:
    """The subcommand named in ``argv`` (the first argument not an option: the main parser's
    options take no value), or ``""`` when there is none or it is not a known subcommand."""
    names = {c.name for c in SUBCOMMANDS}
    for arg in argv:
        if arg == "--":
            break
        if not arg.startswith("-"):
            return arg if arg in names else ""
    return ""


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line; an OSError as ``<file>: <reason>``."""
    if isinstance(exc, OSError) and exc.strerror:
        files = [f for f in (exc.filename, exc.filename2) if f is not None]
        text = (": ".join([*map(str, files), exc.strerror]) if files else exc.strerror)
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(part.strip() for part in text.splitlines() if part.strip())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``slipfit`` console script; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(command_of(argv))
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_INVALID
    name = f"slipfit {args.command}"

    def one_line_warning(message, category, filename, lineno, file=None, line=None):
        print(f"{name}: warning: {one_line(message) if isinstance(message, BaseException) else message}",
              file=sys.stderr if file is None else file)

    with warnings.catch_warnings():  # restores the warning display when done (main() in tests)
        if not args.debug:
            warnings.showwarning = one_line_warning
        return _run(args, name)


def _run(args: argparse.Namespace, name: str) -> int:
    """``args.func(args)`` inside the error boundary (see the module docstring)."""
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader of stdout went away (``slipfit ... | head``): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_FAILED
    except USER_ERRORS as exc:
        if args.debug:
            traceback.print_exc()
        print(f"{name}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_INVALID
    except Exception as exc:  # a bug of slipfit, not of the input
        from slipfit import __version__

        traceback.print_exc()
        print(f"{name}: internal error ({type(exc).__name__}: {one_line(exc)}); this is a bug in "
              f"slipfit {__version__}: please report it with the command and the traceback above",
              file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

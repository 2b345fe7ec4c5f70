"""The ``encircle`` command line: a thin layer over the library, one module per command.

Subcommands::

    encircle run   [--scenario NAME_OR_TOML] [--strategy NAME] [--evader NAME] [--seed INT]
                   [--norm {inf,2}] [--max-steps INT] [--out DIR] [--format {npz,json}]
                   [--no-plot] [--animate [gif|mp4]] [--fps N] [--stride K] [--quiet]
    encircle egp   [--scenario NAME_OR_TOML] [--sectors M] [--out DIR] [--no-plot]
    encircle list
    encircle --version
    encircle --kernels {auto,python,numba} COMMAND ...

``run`` plays one game (:func:`encircle.simulate.simulate`), prints its summary, writes the
episode to ``<out>/<scenario>-<strategy>-<evader>-seed<k>.npz`` (or ``.json``) and a figure
of it (:func:`encircle.viz.plot_episode`) next to it as ``.png``. ``egp`` runs Algorithm 1
(:func:`encircle.partition.find_egp`) on the scenario's initial state; finding that no
EGP exists is an answer (exit status 0), not an error.

Each command lives in its own module of this package (:data:`COMMAND_MODULES`), with
``register(subparsers)``; this module holds the parser, the error policy shared by every
command and entry point (:func:`run_parser`) and nothing else.

Exit status: 0 on success; 2 on bad input (any :class:`~encircle.errors.EncircleError`,
an unwritable output, or an argparse usage error), reported as one line
``encircle: error: <message>`` on stderr; 130 when interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from encircle import __version__
from encircle.errors import EncircleError

__all__ = [
    "main",
    "build_parser",
    "run_parser",
    "one_line",
    "Parser",
    "PROG",
    "EXIT_USAGE",
    "COMMAND_MODULES",
]

PROG = "encircle"
#: Exit status for bad input (argparse uses the same for usage errors).
EXIT_USAGE = 2
#: Exit status after Ctrl-C (128 + SIGINT), as shells report it.
EXIT_INTERRUPTED = 130

#: Modules that add further subcommands. Each has ``register(subparsers) -> None``, which
#: adds its parsers with ``set_defaults(handler=f)``, ``f(args, out: TextIO) -> int``. The
#: modules must be light to import (argparse only); handlers import what they need.
COMMAND_MODULES: tuple[str, ...] = (
    "encircle.cli.run",
    "encircle.cli.egp",
    "encircle.cli.listing",
    "encircle.cli.viz",
    "encircle.cli.view",
    "encircle.cli.bench",
    "encircle.cli.verify",
    "encircle.cli.experiments",
)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line, like every other error."""

    def error(self, message: str) -> NoReturn:
        """Exit with status 2 and the message on one line."""
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of the ``encircle`` command.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = Parser(
        prog=PROG,
        description=(
            "Encirclement-guaranteed cooperative pursuit with tube MPC "
            "(Wang, Chen, Pan and Zhang, IROS 2021)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    parser.add_argument(
        "--kernels",
        choices=("auto", "python", "numba"),
        default=None,
        help=(
            "backend of the compiled kernels (default: $ENCIRCLE_KERNELS, else auto: Numba, "
            "when installed, in batched runs and sweeps only; numba: everywhere); results are "
            "the same with every backend"
        ),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for module_name in COMMAND_MODULES:
        module = importlib.import_module(module_name)
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``encircle`` command.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; ``sys.argv[1:]`` when None.

    Returns
    -------
    int
        The exit status: 0 on success, 2 on bad input or usage, 130 when interrupted.
    """
    return run_parser(build_parser(), argv)


def run_parser(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    """Parse ``argv`` with ``parser`` and run the chosen handler, with the CLI's error rules.

    Shared by :func:`main` and the module entry points (``python -m encircle.experiments``):
    one-line errors on stderr, exit status 2 on bad input, 130 when interrupted.
    """
    try:
        args = parser.parse_args(None if argv is None else list(argv))
    except SystemExit as exc:  # --help, --version and usage errors: argparse has printed
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if getattr(args, "handler", None) is None:
        parser.print_help(sys.stdout)
        print(f"{PROG}: error: a command is required (see `{PROG} --help`)", file=sys.stderr)
        return EXIT_USAGE
    try:
        _choose_kernels(getattr(args, "kernels", None))
        status: int = args.handler(args, sys.stdout)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader closed the pipe (e.g. `| head`): stop quietly
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - replaces the closed stream
        return 0
    except (EncircleError, OSError) as exc:
        print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    return status


def _choose_kernels(name: str | None) -> None:
    """Apply ``--kernels`` (and pass it to worker processes), or check the variable."""
    from encircle import kernels

    if name is None:
        kernels.check_environment()
        return
    kernels.set_backend(name)  # type: ignore[arg-type]
    os.environ[kernels.ENV_VAR] = name


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (an unwritable path named as such)."""
    text = " ".join(str(exc).split())
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f"cannot write {str(exc.filename)!r}: {exc.strerror}"
    return text or type(exc).__name__


# kept for modules written against the old name
_Parser = Parser

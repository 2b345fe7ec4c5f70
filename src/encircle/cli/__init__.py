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
``encircle: error: <message>`` on stderr; 3 on an internal error (any other exception: a
bug), reported as one line ``encircle: internal error: <type>: <message>; please report
it`` (``ENCIRCLE_DEBUG=1`` re-raises it, with its traceback); 130 when interrupted.

A reader that closes standard output early (``encircle run | head -1``) does not stop a
command: what it prints is dropped from then on, its files are written all the same and
the exit status is the command's own.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn, TextIO, cast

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
    "EXIT_INTERNAL",
    "DEBUG_ENV_VAR",
    "COMMAND_MODULES",
]

PROG = "encircle"
#: Exit status for bad input (argparse uses the same for usage errors).
EXIT_USAGE = 2
#: Exit status after an internal error: an exception that is not an ``EncircleError`` (a bug).
EXIT_INTERNAL = 3
#: Exit status after Ctrl-C (128 + SIGINT), as shells report it.
EXIT_INTERRUPTED = 130
#: Set to ``1`` to re-raise internal errors with their traceback (for developers).
DEBUG_ENV_VAR = "ENCIRCLE_DEBUG"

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
        The exit status: 0 on success, 2 on bad input or usage, 3 on an internal error
        (a bug), 130 when interrupted.
    """
    return run_parser(build_parser(), argv)


def run_parser(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    """Parse ``argv`` with ``parser`` and run the chosen handler, with the CLI's error rules.

    Shared by :func:`main` and the module entry points (``python -m encircle.experiments``):
    one-line errors on stderr, exit status 2 on bad input, 3 on an internal error (any
    exception that is not an :class:`~encircle.errors.EncircleError`; re-raised when the
    environment variable ``ENCIRCLE_DEBUG`` is ``1``), 130 when interrupted. The handler
    prints through a stream that drops its output once the reader has closed standard
    output, so the command still writes its files and returns its own status.
    """
    try:
        args = parser.parse_args(None if argv is None else list(argv))
    except SystemExit as exc:  # --help, --version and usage errors: argparse has printed
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if getattr(args, "handler", None) is None:
        parser.print_help(sys.stdout)
        _say(f"{PROG}: error: a command is required (see `{PROG} --help`)")
        return EXIT_USAGE
    out = _PipeSafeOutput(sys.stdout)
    try:
        _choose_kernels(getattr(args, "kernels", None))
        status: int = args.handler(args, cast(TextIO, out))
        out.flush()
    except KeyboardInterrupt:
        _say(f"{PROG}: interrupted")
        return EXIT_INTERRUPTED
    except (EncircleError, OSError) as exc:
        _say(f"{PROG}: error: {one_line(exc)}")
        return EXIT_USAGE
    except Exception as exc:  # a bug: one line all the same, unless a developer asks
        if os.environ.get(DEBUG_ENV_VAR, "") == "1":
            raise
        _say(
            f"{PROG}: internal error: {type(exc).__name__}: {one_line(exc)}; please report it "
            f"(set {DEBUG_ENV_VAR}=1 for the traceback)"
        )
        return EXIT_INTERNAL
    finally:
        if out.broken:
            _silence_stdout()
    return status


class _PipeSafeOutput(io.TextIOBase):
    """Standard output for a handler: once the reader has gone, writes are dropped.

    ``encircle run | head -1`` closes the pipe after one line; a plain ``print`` would then
    raise :class:`BrokenPipeError` before the command has written its files. This stream
    swallows that error (and every later write), so the command runs to its end.
    """

    def __init__(self, stream: TextIO) -> None:
        super().__init__()
        self._stream = stream
        #: Whether the reader has closed the stream (nothing is written from then on).
        self.broken = False

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        if not self.broken:
            try:
                self._stream.write(text)
            except BrokenPipeError:
                self.broken = True
        return len(text)

    def flush(self) -> None:
        if not self.broken:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self.broken = True

    def isatty(self) -> bool:
        return bool(self._stream.isatty())

    @property
    def encoding(self) -> str:  # type: ignore[override]
        return str(getattr(self._stream, "encoding", None) or "utf-8")


def _silence_stdout() -> None:
    """Point standard output at the null device once its reader has gone.

    Exiting then does not flush into the closed pipe (and report ``Exception ignored ...
    BrokenPipeError``).
    """
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, io.UnsupportedOperation):  # not a real file (in-process)
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - replaces the closed stream


def _say(message: str) -> None:
    """Print one line on stderr; a closed stderr is not an error of its own."""
    with contextlib.suppress(OSError):
        print(message, file=sys.stderr)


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
        if isinstance(exc, (FileExistsError, NotADirectoryError)):
            # a folder to create (or go through) is a file: say so, as check_out_dir does
            blocked = Path(str(exc.filename))
            found = next((a for a in (blocked, *blocked.parents) if a.is_file()), None)
            if found is not None:
                text = (
                    f"cannot write {str(exc.filename)!r}: {str(found)!r} is a file, not a directory"
                )
    return text or type(exc).__name__


# kept for modules written against the old name
_Parser = Parser

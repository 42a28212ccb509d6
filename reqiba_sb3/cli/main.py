"""The ``reqiba`` command line: one subcommand per module, imported only when used.

Each subcommand module defines ``add_arguments(parser: argparse.ArgumentParser) -> None`` and
``run(args: argparse.Namespace) -> int``.

Errors a user can cause (a bad value, a missing or damaged file, a config over the memory budget,
...) print one line ``reqiba <command>: error: <message>`` to stderr and exit with status 2, as
argparse's own errors do; ``reqiba --debug <command> ...`` shows the traceback instead. Warnings
print as one line ``reqiba <command>: warning: <message>``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, TextIO

from reqiba_sb3.common.errors import ReqibaError, one_line
from reqiba_sb3.common.process import set_up_process

#: subcommand -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "demo": (
        "reqiba_sb3.cli.demo",
        "main job: the shipped models against every baseline, then train REQIBA, evaluate it, plot",
    ),
    "train": ("reqiba_sb3.cli.train", "train a (Double) DQN policy on Reqiba-v0"),
    "evaluate": ("reqiba_sb3.cli.evaluate", "evaluate schemes and trained models on held-out seeds"),
    "sweep": ("reqiba_sb3.cli.sweep", "run a paper-figure parameter sweep"),
    "ipnn-dataset": ("reqiba_sb3.cli.ipnn_dataset", "generate the IPNN Monte-Carlo dataset"),
    "ipnn-train": ("reqiba_sb3.cli.ipnn_train", "(re)train the interference prediction network"),
    "prior-train": ("reqiba_sb3.cli.prior_train", "(re)train the prior static classifier baseline"),
    "appendix": ("reqiba_sb3.cli.appendix", "the paper's Appendix: the SINR CDF under Nakagami fading"),
}
#: Exit status of a command that failed on its input (argparse's too).
USAGE_ERROR = 2
#: Exit status after Ctrl-C (128 + SIGINT, as shells report it).
INTERRUPTED = 130
#: Exceptions that report bad input: one line, no traceback. A bad value or file raises a
#: :class:`~reqiba_sb3.common.errors.ReqibaError`; a file that cannot be opened or written an ``OSError``;
#: a scenario or buffer too large for the machine a ``MemoryError``. Other exceptions (a plain
#: ``ValueError`` or ``KeyError`` included) are bugs and keep their traceback.
USER_ERRORS: tuple[type[BaseException], ...] = (ReqibaError, OSError, MemoryError)


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="reqiba", description="REQIBA on Reqiba-v0: train, evaluate, sweep, demo.")
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    wanted = None
    if argv:
        wanted = next((a for a in argv if not a.startswith("-")), None)
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == wanted:  # only the chosen subcommand's module is imported
            importlib.import_module(module).add_arguments(p)
    return parser


def run_command(args: argparse.Namespace) -> int:
    """Run a parsed command; errors propagate (``main`` turns the user's into one line)."""
    module = importlib.import_module(SUBCOMMANDS[args.command][0])
    return int(module.run(args) or 0)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``reqiba`` console script.

    :param argv: the arguments (default ``sys.argv[1:]``).
    :return: 0 on success, :data:`USAGE_ERROR` (2) when the input was refused.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    set_up_process()  # allocator and BLAS threads: faster, nothing computed changes (reqiba_sb3.common.process)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    prog = f"reqiba {args.command}"
    if args.debug:
        return run_command(args)
    try:
        with one_line_warnings(prog):
            return run_command(args)
    except USER_ERRORS as err:
        print(f"{prog}: error: {error_text(err)}", file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return INTERRUPTED


def error_text(err: BaseException) -> str:
    """The exception's message on one line of at most :data:`~reqiba_sb3.common.errors.MAX_MESSAGE_CHARS`
    characters, control characters escaped (``MemoryError`` gets a hint; an ``OSError`` names its file;
    empty messages name the type)."""
    if isinstance(err, MemoryError):
        detail = one_line(str(err), 120)
        return f"out of memory{': ' + detail if detail else ''} (use a smaller scenario or --hyperparams buffer_size)"
    text = str(err)
    if isinstance(err, OSError) and err.filename is not None:
        name = os.fsdecode(err.filename) if isinstance(err.filename, bytes | os.PathLike) else str(err.filename)
        if name not in text:  # "[Errno 27] File too large" alone does not say which file
            text = f"{name}: {err.strerror or text}"
    return one_line(text) or type(err).__name__


@contextmanager
def one_line_warnings(prog: str) -> Iterator[None]:
    """Show warnings as ``<prog>: warning: <message>`` (one line each) inside the block."""

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        print(f"{prog}: warning: {' '.join(str(message).split())}", file=sys.stderr if file is None else file)

    saved: Any = warnings.showwarning
    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = saved


if __name__ == "__main__":
    raise SystemExit(main())

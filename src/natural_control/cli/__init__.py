"""The ``natural-control`` command line."""

from __future__ import annotations

import argparse
import faulthandler
import os
import re
import signal
import sys
import warnings
from collections.abc import Callable, Sequence
from functools import partial

from .. import __version__
from ..infra.errors import ECHO_LIMIT, InputError, did_you_mean, echo
from ..infra.limits import limit_blas_threads
from .catalogue import (
    REPRESENTATIONS_HELP,
    add_experiments_arguments,
    add_info_arguments,
    add_representations_arguments,
)
from .images import IMAGES_HELP, REPRESENT_HELP, add_images_arguments, add_represent_arguments
from .run import add_reproduce_arguments, add_run_arguments, add_values_arguments
from .scorecard import SCORECARD_HELP, add_scorecard_arguments


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2, and which takes
    no abbreviation of an option (``--rad`` is not ``--radius``: a later option could make it mean another).
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **{"allow_abbrev": False, **kwargs})

    def error(self, message: str) -> None:  # type: ignore[override]
        """Raise argparse's complaint as one InputError line, long values shortened and a near choice suggested."""
        message = re.sub(
            rf"'([^']{{{ECHO_LIMIT - 1},}})'", lambda m: echo(m.group(1)), message
        )  # argparse echoes values whole
        choice = re.fullmatch(r"(.*invalid choice: '([^']*)') \(choose from (.*)\)", message)
        if choice:  # argparse before 3.12 suggests nothing
            names = re.findall(r"'([^']*)'", choice[3])
            message = f"{choice[1]}{did_you_mean(choice[2], names)}; choose one of {', '.join(names)}"
        raise InputError(f"{message} (see '{self.prog} --help').")


COMMANDS: dict[str, tuple[str, Callable[[Parser], None]]] = {
    "values": ("exact optimal and greedy values of every state (CSV)", add_values_arguments),
    "run": ("run one experiment of the paper (CSV, PNG, JSON)", add_run_arguments),
    "reproduce": ("run every experiment and write an index page", add_reproduce_arguments),
    "represent": (REPRESENT_HELP, add_represent_arguments),
    "images": (IMAGES_HELP, add_images_arguments),
    "representations": (REPRESENTATIONS_HELP, add_representations_arguments),
    "scorecard": (SCORECARD_HELP, add_scorecard_arguments),
    "experiments": ("list the experiments: paper figure, time, memory and disk per scale", add_experiments_arguments),
    "info": ("versions, BLAS, usable CPUs and memory, disk and cache, for bug reports", add_info_arguments),
}
"""Sub-command -> (one-line help, function adding its arguments)."""
RENAMED = "the command 'benchmark' is now 'scorecard' (natural-control scorecard --representation NAME ...)."
"""What ``natural-control benchmark`` answers, in one line and exit status 2."""


def build_parser(argv: Sequence[str] | None = None) -> Parser:
    """The command line. Given ``argv``, only the sub-command it names gets its arguments (so
    that a command imports only what it uses) and ``run NAME`` only NAME's settings; without
    ``argv``, every sub-command gets all of its arguments.
    """
    parser = Parser(prog="natural-control", description=__doc__)
    parser.add_argument("--version", action="version", version=f"natural-control {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    chosen = argv[0] if argv else None
    for command, (summary, add_arguments) in COMMANDS.items():
        if command == "run" and chosen == "run" and len(argv) > 1:
            add_arguments = partial(add_run_arguments, name=argv[1])
        sub = subparsers.add_parser(command, help=summary)
        if argv is None or command == chosen:
            add_arguments(sub)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, so that it cleans up as after Ctrl-C."""


def terminate(signum: int, frame) -> None:
    """The SIGTERM handler: raise ``Terminated`` where the program is, so that it cleans up as after Ctrl-C."""
    raise Terminated


def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line on stderr, without the source line Python prints under it."""
    print(f"natural-control: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: run a sub-command; bad input gives one line on stderr and exit status 2, a
    warning one line; Ctrl-C or SIGTERM clean up, say so and exit 130 or 143.
    """
    faulthandler.enable(sys.__stderr__)  # a native crash (BLAS, LAPACK) prints the Python stack on fd 2
    previous = signal.signal(signal.SIGTERM, terminate)
    with warnings.catch_warnings():
        warnings.showwarning = show_warning
        # an image over Pillow's limit gets check_pixels' one line (what it is, how to read it), not Pillow's warning too
        warnings.filterwarnings(
            "ignore", message=r"Image size \(\d+ pixels\) exceeds limit"
        )  # Pillow's, not imported here
        try:
            return dispatch(argv)
        finally:
            signal.signal(signal.SIGTERM, previous)


def unrecognised(parser: Parser, args: argparse.Namespace, extra: list[str]) -> str:
    """The message for arguments no option takes: for ``run NAME`` and ``scorecard``, the setting they lack."""
    from ..engine.registry import EXPERIMENTS

    option = next((word for word in extra if word.startswith("--")), None)
    if getattr(args, "command", None) == "run" and args.name in EXPERIMENTS and option is not None:
        from ..engine.runner import no_setting

        return no_setting(EXPERIMENTS[args.name], option[2:].split("=")[0])
    if getattr(args, "command", None) == "scorecard" and option is not None:
        from ..scorecard.settings import no_setting as no_scorecard_setting

        return no_scorecard_setting(option[2:].split("=")[0])
    return f"unrecognized arguments: {' '.join(echo(word) for word in extra)} (see '{parser.prog} --help')."


def dispatch(argv: Sequence[str] | None) -> int:
    """Parse ``argv`` and run its sub-command, turning bad input and interruptions into exit statuses."""
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        if argv[:1] == ["benchmark"]:
            raise InputError(RENAMED)
        parser = build_parser(argv)
        args, extra = parser.parse_known_args(argv)
        if extra:
            raise InputError(unrecognised(parser, args, extra))
        with limit_blas_threads():  # the CPUs this process may use (affinity, cgroup quota), unless the user chose
            return args.func(args)
    except InputError as error:
        print(f"natural-control: error: {error}", file=sys.stderr)
        return 2
    except MemoryError:
        print(
            "natural-control: error: ran out of memory; ask for less (the estimate before the work refuses "
            "such requests unless --force is given).",
            file=sys.stderr,
        )
        return 2
    except BrokenPipeError:  # the reader went away (natural-control experiments | head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # Python's recipe: no error at exit
        return 128 + signal.SIGPIPE
    except KeyboardInterrupt as interrupt:
        terminated = isinstance(interrupt, Terminated)
        print(
            f"natural-control: interrupted{' (SIGTERM)' if terminated else ''}; rerun the same command to continue.",
            file=sys.stderr,
        )
        return 128 + (signal.SIGTERM if terminated else signal.SIGINT)

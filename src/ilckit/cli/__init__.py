"""The ``ilckit`` command line.

Every error a user can cause prints one line, ``ilckit: error: ...``, naming the
field and the fix, and exits with code 2; no traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from ilckit.errors import IlckitError  # imports no numpy

# ilckit's linear algebra is many small problems (per-DOF fits, 6x6 matrices): OpenBLAS threads
# only contend for the cores (the Q/L identification of a 3 s log: 2.2 s on one thread, 12 s on
# two). Set before numpy loads; an explicit setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one ``ilckit: error:`` line and exit code 2."""

    def error(self, message: str) -> NoReturn:  # noqa: D102
        self.exit(2, f"ilckit: error: {message}; see {self.prog} --help\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ilckit``."""
    from ilckit.cli import calibrate, check, identify, learn, report, reproduce, simulate, sweep, update

    parser = _Parser(prog="ilckit", description="Iterative learning control for robot manipulators.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    simulate.add_parsers(sub)
    learn.add_parsers(sub)
    check.add_parsers(sub)
    reproduce.add_parsers(sub)
    update.add_parsers(sub)
    sweep.add_parsers(sub)
    calibrate.add_parsers(sub)
    identify.add_parsers(sub)
    report.add_parsers(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ilckit``; returns the exit code (2 for user errors)."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv  # what was typed: a command tells a flag given from its default (learn --spec)
    try:
        return int(args.func(args))
    except IlckitError as exc:
        print(f"ilckit: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ilckit: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (ilckit ... | head): no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())

"""``ilckit report DIR [--out report.html]``: the interactive HTML report of a run, a reproduction or a sweep."""

from __future__ import annotations

import argparse
from pathlib import Path

from ilckit.cli.common import check_output_path


def cmd_report(args: argparse.Namespace) -> int:
    """Write the report and print its path and size."""
    from ilckit.report import write_report

    if args.out is not None:
        check_output_path(args.out, "out", (".html", ".htm"))
    path = write_report(Path(args.folder), args.out, video=not args.no_video, progress=not args.quiet)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
    return 0


def add_report_options(parser: argparse.ArgumentParser) -> None:
    """``--no-report`` / ``--no-video`` for the commands that write a report after their run."""
    parser.add_argument("--no-report", action="store_true", help="do not write report.html after the run")
    parser.add_argument("--no-video", action="store_true", help="report.html without videos (faster)")


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``report``."""
    p = sub.add_parser("report", help="write the interactive HTML report of a learn, reproduce or sweep folder")
    p.add_argument("folder", help="the --out folder of ilckit learn, reproduce or sweep")
    p.add_argument("--out", help="HTML file to write (default: FOLDER/report.html)")
    p.add_argument("--no-video", action="store_true", help="leave out the videos (faster)")
    p.add_argument("--quiet", action="store_true", help="print only the result and errors")
    p.set_defaults(func=cmd_report)

"""``swingopt-report DIR [--out FILE]``: build a run folder's HTML report.

Prints the report's path; on a :class:`~swingopt.pipeline.errors.SwingoptError`
prints its message to stderr and exits with
:data:`~swingopt.pipeline.errors.EXIT_CODE`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from swingopt.pipeline.errors import EXIT_CODE, SwingoptError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swingopt-report",
        description="Build the self-contained HTML report of a swingopt run folder from its MCAP artefacts.",
    )
    p.add_argument("run_dir", type=Path, metavar="DIR", help="run folder holding the *.mcap artefacts")
    p.add_argument("--out", type=Path, default=None, metavar="FILE", help="output file (default: DIR/report.html)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``swingopt-report``.

    Args:
        argv: arguments without the program name (default: ``sys.argv[1:]``).

    Returns:
        0 on success, :data:`EXIT_CODE` on a swingopt error.
    """
    args = _parser().parse_args(argv)
    from swingopt.reports.builder import build_report

    try:
        path = build_report(args.run_dir, args.out)
    except SwingoptError as exc:
        print(f"swingopt-report: error: {exc}", file=sys.stderr)
        return EXIT_CODE
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``swingopt-report DIR [--out FILE] [--include FILE.mcap ...]``: build a run folder's HTML report.

``--include`` adds artefacts of other runs, e.g. the extended offline preset beside
the paper's: ``swingopt-report runs/paper --include runs/ext/offline.mcap``.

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
from swingopt.reports.builder import build_report


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swingopt-report",
        description="Build the self-contained HTML report of a swingopt run folder from its MCAP artefacts.",
    )
    p.add_argument("run_dir", type=Path, metavar="DIR", help="run folder holding the *.mcap artefacts")
    p.add_argument("--out", type=Path, default=None, metavar="FILE", help="output file (default: DIR/report.html)")
    p.add_argument("--include", type=Path, nargs="+", action="extend", default=[], metavar="FILE.mcap",
                   help="artefact files of other runs to add (e.g. runs/ext/offline.mcap); may be repeated")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``swingopt-report``.

    Args:
        argv: arguments without the program name (default: ``sys.argv[1:]``).

    Returns:
        0 on success, :data:`EXIT_CODE` on a swingopt error.
    """
    args = _parser().parse_args(argv)
    try:
        path = build_report(args.run_dir, args.out, include=args.include)
    except SwingoptError as exc:
        print(f"swingopt-report: error: {exc}", file=sys.stderr)
        return EXIT_CODE
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

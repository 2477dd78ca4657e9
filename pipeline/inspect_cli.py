"""``swingopt-inspect``: validate swingopt MCAP artefacts and print a JSON summary.

Usage::

    swingopt-inspect outputs/run/keypose.mcap
    python -m swingopt.pipeline.inspect_cli a.mcap b.mcap
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

from .artefacts import Artefact, read_artefact
from .errors import EXIT_CODE, ArtefactError

_EPILOG = """\
output (one FILE: a JSON object; several FILEs: a JSON array of objects):
  {"file": ..., "stage": ...,
   "provenance": {"stage", "fingerprint", "config_yaml" (YAML text), "inputs" {name: sha256},
                  "package_version", "wall_time_s", "created_utc"},
   "channels": [{"topic", "schema", "messages"}],
   "attachments": [{"name", "bytes"}],
   "metadata": [record names]}

Each file is fully validated first (start/end magic, every CRC, summary, provenance).
exit status: 0 all files valid; 2 at least one file is missing, truncated, corrupt,
foreign or from another stage (the reason is printed to stderr; valid files are
still summarised).
"""


def summarize(art: Artefact) -> dict[str, Any]:
    """Return the JSON-ready summary of a loaded artefact."""
    return {
        "file": str(art.path),
        "stage": art.stage,
        "provenance": asdict(art.provenance),
        "channels": [
            {"topic": c.topic, "schema": c.schema_name, "messages": c.message_count}
            for c in sorted(art.channels.values(), key=lambda c: c.topic)
        ],
        "attachments": [{"name": n, "bytes": len(b)} for n, b in sorted(art.attachments.items())],
        "metadata": sorted(art.metadata),
    }


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swingopt-inspect",
        description="Validate swingopt MCAP artefacts and print their provenance, channels, "
        "attachments and metadata as JSON.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("files", nargs="+", metavar="FILE.mcap", help="artefact file(s) to inspect")
    p.add_argument(
        "--stage", default=None, metavar="NAME", help="require every file to be written by stage NAME"
    )
    p.add_argument(
        "--indent", type=int, default=2, metavar="N", help="JSON indentation (default 2; 0 or less: one line)"
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI.

    Args:
        argv: arguments without the program name (default: ``sys.argv[1:]``).

    Returns:
        0 if every file is valid, :data:`~swingopt.pipeline.errors.EXIT_CODE` otherwise.
    """
    args = _parser().parse_args(argv)
    summaries: list[dict[str, Any]] = []
    status = 0
    for f in args.files:
        try:
            summaries.append(summarize(read_artefact(f, expected_stage=args.stage)))
        except ArtefactError as e:
            print(f"swingopt-inspect: {e}", file=sys.stderr)
            status = EXIT_CODE
    indent = args.indent if args.indent > 0 else None
    if summaries:
        doc: Any = summaries[0] if len(args.files) == 1 else summaries
        print(json.dumps(doc, indent=indent))
    return status


if __name__ == "__main__":
    raise SystemExit(main())

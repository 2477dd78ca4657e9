"""swingopt.pipeline: the framework that carries data from conf to stage to artefact to report.

Modules:
    errors: the exception root :class:`SwingoptError` and its data-carrying subclasses.
    atomic: atomic file writes (temporary file + rename).
    config: structured-config dataclasses that validate values up front.
    artefacts: MCAP artefact writer and validating reader.
    runner: orders stages, skips finished ones, records provenance.
    cli: the ``swingopt`` Hydra application.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("swingopt")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+unknown"

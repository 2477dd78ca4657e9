"""The composed configuration for tests: conf/*.yaml (the one source of defaults) plus overrides, as Hydra's CLI composes it."""

from __future__ import annotations

import copy
import functools
from typing import Any

from swingopt.pipeline.config import compose


@functools.cache
def _composed(overrides: tuple[str, ...]) -> Any:
    return compose(list(overrides))[0]


def conf(*overrides: str) -> Any:
    """The validated config of ``swingopt <overrides>`` (a fresh copy: tests may change it)."""
    return copy.deepcopy(_composed(tuple(overrides)))

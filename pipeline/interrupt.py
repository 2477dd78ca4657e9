"""Ctrl-C that reaches the user even through solvers that swallow it.

Some solvers catch ``KeyboardInterrupt`` raised in their Python callbacks and stop with a
status (CasADi's IPOPT prints ``KeyboardInterruptException`` and returns). :func:`watch`
installs a SIGINT handler that records the interrupt and raises ``KeyboardInterrupt`` as
usual; long loops call :func:`check` after such a solve, which raises again, so the run
ends with "interrupted" (exit 130) and writes no artefact.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

_state = {"interrupted": False}


def _handler(signum: int, frame: FrameType | None) -> None:
    _state["interrupted"] = True
    raise KeyboardInterrupt


@contextlib.contextmanager
def watch() -> Iterator[None]:
    """Record SIGINT for the duration of a run (main thread only; elsewhere a no-op)."""
    _state["interrupted"] = False
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, _handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _state["interrupted"] = False


def check() -> None:
    """Raise ``KeyboardInterrupt`` if Ctrl-C came since :func:`watch` began (call after a solver returns)."""
    if _state["interrupted"]:
        raise KeyboardInterrupt

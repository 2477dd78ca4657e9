"""Robot descriptions and robot-side models (JAXON, racket), dynamics, contact, kinematics and trajectories.

PyBullet prints its build time to stderr when it is first imported; this package imports it
once with that stream muted, so that a command's stderr holds only its own lines (an error is
one line).
"""

import os
import sys


def _import_pybullet_quietly() -> None:
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # no real stderr (e.g. captured by a test runner): nothing to mute
        import pybullet  # imported here only to load it once (no stream to mute)

        return
    sys.stderr.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        import pybullet  # noqa: F401 - the banner goes to /dev/null; every later import is silent
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


_import_pybullet_quietly()

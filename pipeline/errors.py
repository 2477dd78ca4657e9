"""One exception root for everything swingopt reports to a user.

Every subclass carries the data that explains the failure (the key or file, the
offending value, and what is allowed) as attributes, and formats a message that
states all three. The CLI catches :class:`SwingoptError`, prints the message and
exits with :data:`EXIT_CODE`; no artefact is written for a failed stage.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

EXIT_CODE = 2
"""Process exit status for a :class:`SwingoptError` (Python's own crashes exit 1)."""


def _fmt_allowed(allowed: Any, limit: int = 40) -> str:
    if isinstance(allowed, str):
        return allowed
    if isinstance(allowed, Iterable):
        items = [str(a) for a in allowed]
        if len(items) > limit:
            items = items[:limit] + [f"... ({len(items) - limit} more)"]
        return ", ".join(items)
    return str(allowed)


def _allowed(allowed: Any) -> str:
    """``"; allowed: ..."`` when ``allowed`` is given, else ``""``."""
    return f"; allowed: {_fmt_allowed(allowed)}" if allowed else ""


def _detail(detail: str, form: str = " ({})") -> str:
    """``detail`` in ``form`` when given, else ``""``."""
    return form.format(detail) if detail else ""


class SwingoptError(Exception):
    """Root of all errors that swingopt raises on purpose."""


class ConfigError(SwingoptError):
    """A configuration value is invalid.

    Attributes:
        key: dotted config key, e.g. ``robot.racket.length``.
        value: the value given.
        allowed: what would have been accepted (text or a list of options).
    """

    def __init__(self, key: str, value: Any, allowed: Any, detail: str = "") -> None:
        self.key, self.value, self.allowed, self.detail = key, value, allowed, detail
        super().__init__(f"config key '{key}' has invalid value {value!r}; allowed: {_fmt_allowed(allowed)}{_detail(detail)}")


class UnknownKeyError(ConfigError):
    """A config key the schema does not know (a ``+key=...`` override, an experiment file).

    Attributes:
        key, value: as :class:`ConfigError`; ``allowed`` lists the valid keys at that level.
        suggestion: the nearest valid key (or "").
    """

    def __init__(self, key: str, value: Any, valid: Sequence[str], suggestion: str = "") -> None:
        self.key, self.value, self.allowed, self.detail, self.suggestion = key, value, list(valid), "unknown key", suggestion
        hint = f"; did you mean '{suggestion}'?" if suggestion else ""
        SwingoptError.__init__(self, f"config key '{key}' is not in the schema{hint} (keys there: {_fmt_allowed(list(valid))})")


class KeyPoseError(SwingoptError):
    """A key pose names an unknown joint, misses a joint, or violates a joint limit.

    Attributes:
        key: config key of the key pose table, e.g. ``keypose.poses_deg.RARM_JOINT9``.
        joint: the joint name concerned.
        value: the offending value (name, or angle in degrees).
        allowed: valid joint names, or the joint's range in degrees.
    """

    def __init__(self, key: str, joint: str, value: Any, allowed: Any, detail: str = "") -> None:
        self.key, self.joint, self.value, self.allowed, self.detail = key, joint, value, allowed, detail
        super().__init__(f"key pose '{key}': joint {joint!r} value {value!r} is not valid; allowed: {_fmt_allowed(allowed)}"
                         + _detail(detail))


class RobotModelError(SwingoptError):
    """A robot folder, robot.yaml or URDF is missing or malformed.

    Attributes:
        path: the file or folder concerned.
        problem: what is wrong with it.
        allowed: what would have been accepted.
    """

    def __init__(self, path: str | Path, problem: str, allowed: Any = "") -> None:
        self.path, self.problem, self.allowed = Path(path), problem, allowed
        super().__init__(f"robot file '{path}': {problem}{_allowed(allowed)}")


class ArtefactError(SwingoptError):
    """An MCAP artefact is truncated, corrupt, foreign, or from the wrong stage.

    Attributes:
        path: the artefact file.
        problem: what is wrong with it.
    """

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path, self.problem = Path(path), problem
        super().__init__(f"artefact '{path}': {problem}")


class StageError(SwingoptError):
    """A stage cannot run: unknown name, missing input, or a cycle.

    Attributes:
        stage: stage name.
        problem: what is wrong.
        allowed: valid stage names or the inputs it needs.
    """

    def __init__(self, stage: str, problem: str, allowed: Any = "") -> None:
        self.stage, self.problem, self.allowed = stage, problem, allowed
        super().__init__(f"stage '{stage}': {problem}{_allowed(allowed)}")


class SolverError(SwingoptError):
    """A numerical solver failed or stopped short of its tolerance.

    Attributes:
        solver: solver name (e.g. ``CLARABEL``).
        status: the solver's own status string.
        detail: the constraint family, time or joint with the worst violation, when known.
        family: the hard constraint family that the solved swing violates on the dense check (the solver itself may
            report success), or None when the solver failed.
    """

    def __init__(self, solver: str, status: str, detail: str = "", family: str | None = None) -> None:
        self.solver, self.status, self.detail, self.family = solver, status, detail, family
        super().__init__(f"solver {solver} ended with status '{status}'{_detail(detail, ': {}')}")


def check_names(key: str, given: Sequence[str], valid: Sequence[str]) -> None:
    """Raise :class:`ConfigError` for the first name in ``given`` not in ``valid``."""
    valid_set = set(valid)
    for name in given:
        if name not in valid_set:
            raise ConfigError(key, name, sorted(valid_set))


class InfeasibleError(SwingoptError):
    """A constraint family cannot be met at all with the given settings.

    Attributes:
        family: the constraint family (``zmp``, ``collision``, ...).
        key: the config key that makes it infeasible.
        value: its value.
        allowed: what could be met.
    """

    def __init__(self, family: str, key: str, value: Any, allowed: Any, detail: str = "") -> None:
        self.family, self.key, self.value, self.allowed, self.detail = family, key, value, allowed, detail
        super().__init__(f"constraint family '{family}' cannot be met: config key '{key}' = {value!r}; "
                         f"allowed: {_fmt_allowed(allowed)}{_detail(detail)}")

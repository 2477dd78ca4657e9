"""The settings of one validation run, built from the ``validate`` config (conf/validate/default.yaml).

Each class mirrors a section of :class:`~swingopt.stages.validate.config.ValidateConf`
under the config keys' names and holds no default of its own: build it from the composed config
with its ``of`` constructor (``RunSpec.of(conf.validate, "nominal")``) or, for the sections mirrored
field for field (:data:`StabiliserGains`, :data:`FailureLimits`, :data:`BallSpec`, generated from
their schemas), with :func:`mirror` (``mirror(BallSpec, conf.validate.ball)``).
What a run sets beyond the config (its label, a mass scale, a delay, a push, the ball, a
least end time) is passed explicitly by whoever builds the run (the stage, the robustness
cases, the online stage).
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass
from typing import Any, TypeVar

from swingopt.stages.validate.config import BallConf, StabiliserConf, ValidateConf, ValidateLimitsConf

T = TypeVar("T")


def mirror(cls: type[T], section: Any, **extra: Any) -> T:
    """``cls`` built from the config ``section``: every key of the section under its name, plus ``extra``.

    Raises:
        TypeError: the section's keys and ``extra`` do not name exactly the fields of ``cls``.
    """
    fields = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    keys = {f.name for f in dataclasses.fields(section)} & (fields - set(extra))
    missing = fields - keys - set(extra)
    if missing:
        raise TypeError(f"{cls.__name__}: fields {sorted(missing)} are neither in the config section nor given")
    return cls(**{k: getattr(section, k) for k in keys}, **extra)


@dataclass(frozen=True)
class SimSettings:
    """Physics of one run (``validate.time_step_s``, ``friction_mu``, ``solver_iterations``).

    Attributes:
        time_step_s: fixed step [s] (1 kHz).
        friction_mu: floor-sole friction coefficient mu. Bullet multiplies the two bodies'
            coefficients, so the floor gets mu and every robot link 1.0.
        solver_iterations: PyBullet constraint-solver iterations per step.
        mass_scale: factor on every link mass and inertia (robustness runs; 1 = nominal; not a config key).
    """

    time_step_s: float
    friction_mu: float
    solver_iterations: int
    mass_scale: float

    @classmethod
    def of(cls, v: ValidateConf) -> SimSettings:
        """The nominal physics of the config (mass scale 1)."""
        return mirror(cls, v, mass_scale=1.0)


def frozen_mirror(schema: type, name: str, doc: str) -> type:
    """A frozen dataclass ``name`` with exactly the fields of the config ``schema`` (its keys and types, no defaults;
    build it with :func:`mirror`): the field list is the schema's, so the two cannot drift apart."""
    hints = typing.get_type_hints(schema)
    return dataclasses.make_dataclass(name, [(f.name, hints[f.name]) for f in dataclasses.fields(schema)], frozen=True,
                                      namespace={"__doc__": doc, "__module__": __name__, "__qualname__": name})


if typing.TYPE_CHECKING:  # to a type checker each is its schema (the same fields and types)
    StabiliserGains: typing.TypeAlias = StabiliserConf
    FailureLimits: typing.TypeAlias = ValidateLimitsConf
    BallSpec: typing.TypeAlias = BallConf
else:
    StabiliserGains = frozen_mirror(StabiliserConf, "StabiliserGains", """Gains of the ZMP stabiliser (``validate.stabiliser``;
        the law in stabiliser.py, the keys and units in config.py's StabiliserConf).""")
    FailureLimits = frozen_mirror(ValidateLimitsConf, "FailureLimits", """Thresholds of the failure checks (``validate.limits``;
        their meaning in measure.py, the keys and units in config.py's ValidateLimitsConf).""")
    BallSpec = frozen_mirror(BallConf, "BallSpec", """The tennis ball and its incoming path (``validate.ball``; ball.py, the
        keys and units in config.py's BallConf).""")


@dataclass(frozen=True)
class Push:
    """A horizontal push on the root link: force (3,) [N] world, from ``time_s`` (swing time; None: t_h) for
    ``duration_s`` [s] (``validate.robustness.push_forces_n``, ``push_duration_s``)."""

    force_n: tuple[float, float, float]
    time_s: float | None
    duration_s: float


@dataclass(frozen=True)
class BallAim:
    """Where the ball meets the racket at t_h: the sweet spot's position (3,) [m] and face normal (3,) there (the
    online stage's moved target; a run without one aims at the plan's sweet spot at t_h as it is at the launch)."""

    sweet_spot_m: tuple[float, float, float]
    normal: tuple[float, float, float]


@dataclass(frozen=True)
class ReferenceSettings:
    """How the plan is sampled (:func:`~swingopt.stages.validate.reference.build_reference`).

    Attributes:
        time_step_s: the control step [s] (the reference's sample step).
        time_scale: s > 0; s > 1 runs the same path faster.
        feedforward_split: ground wrench split of the feed-forward (``cone`` or ``cop``).
        friction_mu: friction coefficient of the ``cone`` split's pyramids (the floor's).
    """

    time_step_s: float
    time_scale: float
    feedforward_split: str
    friction_mu: float

    @classmethod
    def of(cls, v: ValidateConf) -> ReferenceSettings:
        return mirror(cls, v)


@dataclass(frozen=True)
class RunSpec:
    """Everything one run depends on besides the plan.

    Attributes (config keys of ``validate``, see config.py):
        sim, gains, feedforward, delay_compensation (``model``, ``first_order`` or ``none``), stabiliser, limits,
        settle_s, hold_s, stop_on_failure, tail_s, progress_every_s, collision_scope, model_period_s.

    Attributes (the run's own):
        model: the controller's model of the physics (the config's nominal: a run that perturbs ``sim``, as the
            robustness cases do, leaves it): its mass matrix sizes the PD's mass-matrix groups, and
            ``delay_compensation: model`` steps it through the pending commands (controller_model.py).
        label: name of the run in log lines and artefacts.
        delay_s: actuation delay [s] (torques act this long after they are computed).
        push: optional push on the root.
        ball: optional tennis ball.
        ball_aim: where the ball meets the racket at t_h (None: the plan's sweet spot at t_h at the launch).
        min_end_s: the run goes on at least to this swing time [s], failure or not (None: no minimum);
            the stage sets t_h + ``POST_HIT_S`` for the runs it compares with and without the ball.
    """

    sim: SimSettings
    gains: dict[str, dict[str, float]]
    feedforward: bool
    delay_compensation: str
    stabiliser: StabiliserGains
    limits: FailureLimits
    settle_s: float
    hold_s: float
    stop_on_failure: bool
    tail_s: float
    progress_every_s: float
    collision_scope: str
    model_period_s: float
    model: SimSettings
    label: str
    delay_s: float
    push: Push | None
    ball: BallSpec | None
    ball_aim: BallAim | None
    min_end_s: float | None

    @classmethod
    def of(cls, v: ValidateConf, label: str) -> RunSpec:
        """The nominal run of the config: no push, no delay, no ball, no least end time."""
        return mirror(cls, v, sim=SimSettings.of(v), model=SimSettings.of(v), gains={g: dict(x) for g, x in v.gains.items()},
                      stabiliser=mirror(StabiliserGains, v.stabiliser), limits=mirror(FailureLimits, v.limits), label=label,
                      delay_s=0.0, push=None, ball=None, ball_aim=None, min_end_s=None)

"""A reference that can change while the simulation runs (the online stage's modified swing, issue 9).

:func:`~swingopt.stages.validate.run.simulate` runs on a :class:`LiveReference`: its own copy of the plan,
whose arrays every part of the loop reads per step (the tracker's joint targets and velocities, the
feed-forward torques, the stabiliser's planned ZMP, COM and leg maps, the fall check's root height and
tilt, the ball's aim at its launch). A :class:`ReferenceHook` is called at the start of every control step,
before the reference is read, with what the robot measured; it may :meth:`LiveReference.splice` new samples
in from the current one on (samples already executed are never changed)::

    class Online:
        def __call__(self, state: Measured, live: LiveReference) -> None:
            if state.swing and state.k >= self.next_k:
                spline = self.modify(state.t)                        # the QP of Eqs. 17-19
                live.splice(self.builder.build(spline, from_time=state.t, to_time=state.t + self.dt))
                self.next_k += self.every

    res = simulate(sm, ref, spec, hook=Online(...))

The splices are logged (:attr:`LiveReference.splices`) and the executed plan is the run's
:attr:`~swingopt.stages.validate.run.RunResult.reference`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from swingopt.stages.validate.reference import SAMPLED, Reference
from swingopt.stages.validate.simulation import ContactPoint
from swingopt.stages.validate.stabiliser import Sensors


@dataclass
class Measured:
    """What the robot measured at the start of one control step (what a hook sees; a snapshot made every step,
    not frozen only because that costs 4 us a step: a hook must not change it).

    Attributes:
        step: control step from the start of the run (standing included).
        k: the reference sample this step tracks (0 while standing, the last one while holding).
        t: swing time [s] (negative while standing, beyond t_f while holding).
        swing: the swing has started (t >= 0).
        q_joints, qd_joints: (n_joints,) measured joint positions [rad] and velocities [rad/s], model order.
        root_position: (3,) root link frame position [m]; root_rotation: (3, 3) its rotation.
        contacts: every contact point of the robot.
        sensors: what the stabiliser measures (ZMP, sole forces, COM and its velocity, root roll-pitch-yaw).
    """

    step: int
    k: int
    t: float
    swing: bool
    q_joints: np.ndarray
    qd_joints: np.ndarray
    root_position: np.ndarray
    root_rotation: np.ndarray
    contacts: list[ContactPoint]
    sensors: Sensors


class ReferenceHook(Protocol):
    """Called at the start of every control step, before the reference is read; may splice the reference."""

    def __call__(self, state: Measured, live: LiveReference) -> None: ...


@dataclass(frozen=True)
class Splice:
    """One splice: at control ``step`` the samples ``first`` .. ``stop - 1`` were replaced."""

    step: int
    first: int
    stop: int


class LiveReference:
    """The reference of one run: a copy of the plan whose samples can be replaced from the current one on.

    Args:
        plan: the whole plan (``start`` 0); it is copied, so the caller's reference never changes.

    Attributes:
        reference: the run's own :class:`Reference`; its arrays are changed in place by :meth:`splice`, so the
            stabiliser and the loop, which hold it, read the new samples.
        open_from: the first sample not yet executed (the loop sets it before each hook call).
        splices: every splice so far.
    """

    def __init__(self, plan: Reference) -> None:
        if plan.start != 0:
            raise ValueError(f"a live reference starts from a whole plan (start 0), got start {plan.start}")
        self.reference = plan.copy()
        self.open_from = 0
        self.step = 0
        self.splices: list[Splice] = []

    def splice(self, part: Reference, first: int | None = None) -> None:
        """Replace the samples of ``part`` from ``first`` (default its first sample) on by its values.

        Args:
            part: samples ``part.start`` .. ``part.stop - 1`` of a plan with the same t_h, t_f, time scale, step
                and soles (e.g. :func:`~swingopt.stages.validate.reference.build_reference` with ``from_time``).
            first: the first sample to replace (an index of the whole plan, within ``part``).

        Raises:
            ValueError: ``part`` belongs to another plan or grid, or ``first`` is a sample already executed.
        """
        ref = self.reference
        first = part.start if first is None else first
        if (part.hit_time_s, part.duration_s, part.time_scale, part.time_step_s) != (ref.hit_time_s, ref.duration_s,
                                                                                   ref.time_scale, ref.time_step_s):
            raise ValueError("splice: the new samples belong to a plan with another t_h, t_f, time scale or step")
        if part.soles is not ref.soles and any(not np.array_equal(part.soles[s].position, ref.soles[s].position)
                                               or part.soles[s].yaw != ref.soles[s].yaw for s in ref.soles):
            raise ValueError("splice: the new samples belong to a plan with other soles")
        if not (part.start <= first < part.stop <= ref.stop):
            raise ValueError(f"splice: sample {first} is not within the new samples {part.start}..{part.stop - 1} "
                             f"of the plan's 0..{ref.stop - 1}")
        if first < self.open_from:
            raise ValueError(f"splice: sample {first} was already executed (the run is at sample {self.open_from})")
        src, dst = slice(first - part.start, part.stop - part.start), slice(first, part.stop)
        if not np.array_equal(part.t[src], ref.t[dst]):
            raise ValueError("splice: the new samples' times are not the plan's")
        for name in SAMPLED:
            getattr(ref, name)[dst] = getattr(part, name)[src]
        for side, m in ref.leg_map.items():
            m[dst] = part.leg_map[side][src]
        self.splices.append(Splice(self.step, first, part.stop))

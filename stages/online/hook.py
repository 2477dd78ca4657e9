"""The online loop inside the PyBullet run: at each update time, modify the plan, then update the tracker's reference.

:class:`OnlineHook` is the run's reference hook (:class:`~swingopt.stages.validate.live.ReferenceHook`), called at the
start of every control step. At an update's control step (t_c = k dt) it asks the method for an update
(:meth:`~swingopt.stages.online.modifier.Modifier.update`) and, once the plan differs from the offline one, puts the
current plan's samples in from t_c on (:meth:`~swingopt.stages.validate.live.LiveReference.splice`): the joint
targets, the feed-forward torques, the stabiliser's planned ZMP and COM all follow.

The reference update is incremental: an update puts in only the samples up to the next update, since the next
update replaces everything after it; from the last update (t_end) on the final plan is put in :data:`CHUNK_S` ahead
(the first window at least to t_h's sample, which the ball's launch aims at), chunk by chunk, to t_f. With
``online.reference_update: exact`` (:class:`~swingopt.stages.online.linear.ExactReference`) they are the validate
builder's (:meth:`~swingopt.stages.validate.reference.ReferenceBuilder.build` with ``from_time`` / ``to_time``: each
the value the whole build of the current plan gives, to about 1e-12), 70-130 ms a window here; with ``first_order``
(:class:`~swingopt.stages.online.linear.RecentredReference`) the first-order step from a recent plan's exact samples,
well under a millisecond but not faithful for large modifications (see :mod:`.linear`).
While every update is ``unchanged`` nothing is spliced, so a zero Delta r leaves the run bit-identical to the
validate stage's.

Every update is recorded (:class:`UpdateRecord`) with its wall times: the method's parts (IK, QP) and the
reference update (the window build and the splice). A method's background job (the balance method's
re-linearisation, :meth:`~swingopt.stages.online.balance.BalanceModifier.run_background`) runs after the update's
timing: on the robot it would run beside the loop, not in it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from swingopt.stages.online.modifier import Modifier, Target, UpdateResult
from swingopt.stages.online.physics import LiveReference, Measured, Reference
from swingopt.stages.online.plan import SwingPlan
from swingopt.stages.online.schedule import Schedule, TargetPath

CHUNK_S = 0.1
"""After the last update the final plan's samples are put in this far ahead (or Delta t, if longer), chunk by chunk [s]."""


class ReferenceUpdate(Protocol):
    """Samples ``first`` .. ``stop - 1`` of the plan with control points ``ctrl`` (:mod:`.linear`: exact or first-order)."""

    def window(self, ctrl: np.ndarray, first: int, stop: int) -> Reference: ...

    def tick(self, k: int, ctrl: np.ndarray) -> bool:
        """Called every control step once the plan changed; True when the samples put in should be rebuilt."""
        ...


@dataclass(frozen=True)
class UpdateRecord:
    """One update as it happened in the run.

    Attributes:
        index: the update's number.
        sample: its control sample k (t_c = k dt).
        current_time_s: t_c [s] (swing time).
        target: (3,) r(t_c) [m].
        result: the method's result.
        reference_time_s: wall time of the reference update (window build and splice) [s] (0: nothing spliced).
        reference_samples: the samples spliced.
        arm_ctrl: (n_ctrl, n_arm) the arm's control points after the update [rad].
        total_time_s: wall time of the whole update (method and reference) [s].
        cpu_time_s: the thread's CPU time over the whole update [s] (far below the wall time: the process was preempted).
    """

    index: int
    sample: int
    current_time_s: float
    target: np.ndarray
    result: UpdateResult
    reference_time_s: float
    reference_samples: int
    arm_ctrl: np.ndarray
    total_time_s: float
    cpu_time_s: float


class OnlineHook:
    """Modify the plan at the scheduled control steps and keep the run's reference the current plan's.

    Args:
        plan: the offline plan.
        modifier: the method (a fresh object: it keeps this case's plan); prepared here for the schedule.
        target: the target path.
        schedule: the update steps.
        reference: samples windows of the current plan at the control rate (exact or first-order).
        n_samples: samples of the whole reference (the last is t_f).

    Attributes:
        records: every update so far.
        chunk_times_s: wall times of the reference work between updates [s]: the final plan's chunks after t_end and
            the samples put in again from a new exact anchor (first-order update).
    """

    def __init__(self, plan: SwingPlan, modifier: Modifier, target: TargetPath, schedule: Schedule, reference: ReferenceUpdate,
                 n_samples: int) -> None:
        self.plan, self.modifier, self.target, self.schedule, self.reference = plan, modifier, target, schedule, reference
        self.n_samples = n_samples
        self.dt = schedule.time_step_s
        self.records: list[UpdateRecord] = []
        self.chunk_times_s: list[float] = []
        self.changed = False
        self._next_update = 0
        self._covered_to = 0
        self._next_chunk: int | None = None
        self._chunk = max(schedule.period_samples, int(round(CHUNK_S / self.dt)))
        self._hit_sample = int(round(plan.hit_time_s / self.dt))
        modifier.prepare([t * plan.time_scale for t in schedule.times_s])
        self._background = getattr(modifier, "run_background", None)
        if self._background is not None:
            modifier.defer_background = True  # type: ignore[attr-defined]

    def __call__(self, state: Measured, live: LiveReference) -> None:
        if not state.swing:
            return
        k = state.k
        if self._next_update < len(self.schedule.samples) and k == self.schedule.samples[self._next_update]:
            self._update(k, live)
        elif self._next_chunk is not None and k == self._next_chunk:
            t0 = time.perf_counter()
            self._next_chunk = self._splice(k, k + self._chunk - 1, live)
            self.chunk_times_s.append(time.perf_counter() - t0)
        if self.changed and self.reference.tick(k, np.asarray(self.modifier.ctrl)) and self._covered_to > k:
            t0 = time.perf_counter()
            self._splice(k, self._covered_to - 1, live)  # the same samples, from the new anchor
            self.chunk_times_s.append(time.perf_counter() - t0)

    def _update(self, k: int, live: LiveReference) -> None:
        i = self._next_update
        self._next_update += 1
        t0, c0 = time.perf_counter(), time.thread_time()
        t_c = k * self.dt
        r = self.target.at(t_c)
        res = self.modifier.update(t_c * self.plan.time_scale, Target(r, self.plan.hit_normal))
        self.changed = self.changed or res.applied
        ref_time, n = 0.0, 0
        if self.changed:
            last = self._next_update >= len(self.schedule.samples)
            # the last update's window reaches t_h's sample: what the ball's launch aims at (validate.ball.aim)
            stop = max(k + self._chunk - 1, self._hit_sample) if last else self.schedule.samples[self._next_update]
            t1 = time.perf_counter()
            end = self._splice(k, stop, live)
            ref_time, n = time.perf_counter() - t1, end - k
            self._next_chunk = end if last else None
        arm = np.array(self.modifier.ctrl)[:, self.plan.arm_columns]
        self.records.append(UpdateRecord(i, k, t_c, r, res, ref_time, n, arm, time.perf_counter() - t0, time.thread_time() - c0))
        if self._background is not None:  # a method's background job (balance: re-linearisation) runs after the update's timing
            self._background()

    def _splice(self, first: int, last: int, live: LiveReference) -> int:
        """Put the current plan's samples ``first`` .. ``last`` (clipped to the plan) into the run; returns the first
        sample not put in."""
        stop = min(last + 1, self.n_samples)
        live.splice(self.reference.window(np.asarray(self.modifier.ctrl), first, stop))
        self._covered_to = stop
        return stop

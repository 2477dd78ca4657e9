"""Measurements of one simulated swing, the failure checks and the verdict.

Per control step the :class:`Recorder` stores what the robot did (1 kHz arrays) and the
:class:`Monitor` checks the failure conditions as the run goes (so a run can stop at its
first failure). Failure causes (machine-readable :attr:`Verdict.cause`):

=====================  ============================================================
``fall``               root height below plan by more than ``fall_height_drop_m``, or the
                       root's z axis tilted from the plan's by more than ``fall_tilt_deg``
``non_sole_contact``   any robot link other than the two feet touches the floor
``self_collision``     a contact between two robot links (the kept pairs)
``slip``               a sole moved more than ``max_slip_m`` or turned more than ``max_slip_yaw_deg``
``zmp_outside``        the measured ZMP left the planned support polygon by more than ``zmp_tolerance_m``
                       (edge margin min_e (c_e - n_e . p): inside, the distance to the boundary)
``torque_saturation``  a joint's torque was clipped at its peak torque for longer than ``max_saturation_s``
``velocity_limit``     a joint moved faster than its velocity limit x (1 + ``velocity_tolerance``) for longer
                       than ``max_overspeed_s``
``racket_error``       sweet-spot position error at t_h above ``max_racket_error_m``
``speed_error``        normal speed at t_h off the plan by more than ``max_speed_error`` (fraction of
                       max(planned speed, 1 m/s): a slow plan is judged in absolute terms)
=====================  ============================================================

Every check fails strictly beyond its threshold (a value at the threshold passes). When several
causes first happen at the same time, the verdict names the one listed first above.

``impact_overspeed`` (:data:`IMPACT_CAUSE`) is not a failure. A ball hit back-drives the racket arm:
the impulse, not the plan or the controller, spins a joint past its limit for a few ms (the
paper_cwc ball run: RARM_JOINT7 at 5.99 rad/s against 4.0 rad/s, 16 ms after the contact). A real
robot's joint is back-driven the same way by a hit; what matters after it is the balance, which the
other checks go on judging (and the report compares with and without the ball). So an overspeed
that starts within ``impact_window_s`` of the ball's first contact with the racket is recorded as an
:class:`Impact` with its peak and duration, and does not count towards ``velocity_limit``; if the
joint is still too fast when the window closes, its ``velocity_limit`` timer starts then (an arm that
keeps spinning is a failure again). A joint already too fast at the contact keeps its timer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swingopt.stages.validate.messages import Failure, FloorContact, Impact, SelfContact, Verdict
from swingopt.stages.validate.settings import FailureLimits
from swingopt.stages.validate.stabiliser import HalfPlanes

CAUSES = ("fall", "non_sole_contact", "self_collision", "slip", "zmp_outside", "torque_saturation", "velocity_limit",
          "racket_error", "speed_error")
"""Every failure cause the validator can name, in the order that breaks a tie in time."""
IMPACT_CAUSE = "impact_overspeed"
"""A joint back-driven by the ball (recorded as an :class:`Impact`, not a failure; see the module docstring)."""

SPEED_FLOOR_M_S = 1.0
"""Planned speeds below this are compared in absolute terms (a fraction of this speed) [m/s]."""

__all__ = ["CAUSES", "IMPACT_CAUSE", "Failure", "Impact", "Monitor", "Recorder", "Verdict", "lift_intervals"]


@dataclass
class Recorder:
    """Per-step arrays of one run (appended by the simulation loop, then stacked by :meth:`arrays`)."""

    rows: dict[str, list] = field(default_factory=dict)

    def add(self, **values) -> None:
        for k, v in values.items():
            self.rows.setdefault(k, []).append(v)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, dtype=float) for k, v in self.rows.items()}


class Monitor:
    """On-line failure checks; :attr:`failures` keeps the first event of each cause, in time order.

    Args:
        limits: thresholds.
        hull: (k, 2) planned support polygon [m].
        effort: (n_joints,) peak torques [N m]; velocity: (n_joints,) velocity limits [rad/s].
        joint_names: model joint names; dt: control period [s].
    """

    def __init__(self, limits: FailureLimits, hull: np.ndarray, effort: np.ndarray, velocity: np.ndarray,
                 joint_names: list[str], dt: float) -> None:
        self.poly = HalfPlanes.of(hull)
        self.lim, self.hull, self.effort, self.names, self.dt = limits, hull, effort, joint_names, dt
        self.velocity = np.asarray(velocity, float)
        self.failures: list[Failure] = []
        self.saturated_for = np.zeros(len(effort))
        self.overspeed_for = np.zeros(len(effort))
        self.self_contacts: list[SelfContact] = []
        self.non_sole_contacts: list[FloorContact] = []
        self._seen_pairs: set = set()
        self.min_zmp_margin = np.inf
        self.min_zmp_margin_time: float | None = None
        self.contact_s: float | None = None
        self._impacts: dict[int, dict] = {}

    def _fail(self, cause: str, t: float, detail: str) -> None:
        if all(f.cause != cause for f in self.failures):
            self.failures.append(Failure(cause, float(t), detail))

    def ball_contact(self, t: float) -> None:
        """The ball first touched the racket at swing time ``t`` [s]: the impact window opens."""
        if self.contact_s is None:
            self.contact_s = float(t)

    def check(self, t: float, *, root_z: float, root_z_ref: float, tilt_deg: float, contacts, sole_links: dict,
              slip_m: dict, slip_yaw_deg: dict, zmp: np.ndarray, tau_desired: np.ndarray, qd: np.ndarray) -> None:
        """Check one step (swing time ``t`` [s]) and record any failure."""
        self._check_fall(t, root_z, root_z_ref, tilt_deg)
        self._check_contacts(t, contacts, set(sole_links.values()))
        lim = self.lim
        for side in slip_m:
            if slip_m[side] > lim.max_slip_m:
                self._fail("slip", t, f"{side} sole slid {slip_m[side] * 100:.1f} cm (limit {lim.max_slip_m * 100:.1f} cm)")
            if abs(slip_yaw_deg[side]) > lim.max_slip_yaw_deg:
                self._fail("slip", t, f"{side} sole turned {slip_yaw_deg[side]:.1f} deg (limit {lim.max_slip_yaw_deg} deg)")
        if np.all(np.isfinite(zmp)):
            d = self.poly.margin(zmp)
            if d < self.min_zmp_margin:
                self.min_zmp_margin, self.min_zmp_margin_time = d, float(t)
            if d < -lim.zmp_tolerance_m:
                self._fail("zmp_outside", t, f"measured ZMP {-d * 100:.1f} cm outside the support polygon")
        sat = np.abs(tau_desired) > self.effort
        self.saturated_for = np.where(sat, self.saturated_for + self.dt, 0.0)
        j = int(np.argmax(self.saturated_for))
        if self.saturated_for[j] > lim.max_saturation_s:
            self._fail("torque_saturation", t, f"{self.names[j]} at its peak torque {self.effort[j]:.0f} N m for more than "
                                               f"{lim.max_saturation_s * 1000:.0f} ms")
        self._check_speed(t, qd)

    def _check_fall(self, t: float, root_z: float, root_z_ref: float, tilt_deg: float) -> None:
        lim = self.lim
        if root_z < root_z_ref - lim.fall_height_drop_m:
            self._fail("fall", t, f"root height {root_z:.3f} m, {root_z_ref - root_z:.3f} m below plan (limit {lim.fall_height_drop_m} m)")
        if tilt_deg > lim.fall_tilt_deg:
            self._fail("fall", t, f"root tilted {tilt_deg:.1f} deg from the plan (limit {lim.fall_tilt_deg} deg)")

    def _check_contacts(self, t: float, contacts, feet: set) -> None:
        for c in contacts:
            if c.other == "floor" and c.link not in feet:
                if c.link not in {x.link for x in self.non_sole_contacts}:
                    self.non_sole_contacts.append(FloorContact(c.link, float(t)))
                self._fail("non_sole_contact", t, f"{c.link} touches the floor")
            elif c.other not in ("floor", "ball"):
                pair = tuple(sorted((c.link, c.other)))
                if pair not in self._seen_pairs:
                    self._seen_pairs.add(pair)
                    self.self_contacts.append(SelfContact(list(pair), float(t), float(c.normal_force)))
                self._fail("self_collision", t, f"{pair[0]} touches {pair[1]}")

    def _check_speed(self, t: float, qd: np.ndarray) -> None:
        """``velocity_limit``, and the ball's back-driven joints (``impact_overspeed``) within the impact window."""
        lim = self.lim
        over = np.abs(qd) / self.velocity > 1 + lim.velocity_tolerance
        if self.contact_s is not None and t <= self.contact_s + lim.impact_window_s + 1e-9:
            for joint in np.flatnonzero(over & (self.overspeed_for == 0)):
                self._impact(int(joint), t, abs(float(qd[joint])))
            driven = np.zeros(len(over), bool)
            driven[list(self._impacts)] = True
            over = over & ~driven
        self.overspeed_for = np.where(over, self.overspeed_for + self.dt, 0.0)
        j = int(np.argmax(self.overspeed_for))
        if self.overspeed_for[j] > lim.max_overspeed_s:
            self._fail("velocity_limit", t, f"{self.names[j]} at {abs(qd[j]):.2f} rad/s for more than {lim.max_overspeed_s * 1000:.0f} ms, "
                                            f"limit {self.velocity[j]:.1f} rad/s")

    def _impact(self, j: int, t: float, speed: float) -> None:
        rec = self._impacts.setdefault(j, {"start_s": float(t), "peak_rad_s": 0.0, "peak_time_s": float(t), "duration_s": 0.0})
        rec["duration_s"] += self.dt
        if speed > rec["peak_rad_s"]:
            rec["peak_rad_s"], rec["peak_time_s"] = speed, float(t)

    @property
    def impacts(self) -> list[Impact]:
        """The joints the ball back-drove (``impact_overspeed``), in the order they started."""
        if self.contact_s is None:
            return []
        return [Impact(self.names[j], float(self.contact_s), r["start_s"], r["peak_rad_s"], r["peak_time_s"],
                       float(self.velocity[j]), r["duration_s"]) for j, r in sorted(self._impacts.items(), key=lambda x: x[1]["start_s"])]

    def check_standing(self, t: float, *, root_z: float, root_z_ref: float, tilt_deg: float, contacts, sole_links: dict) -> None:
        """Fall and non-sole contact checks while standing before the swing (``t`` < 0 [s])."""
        lim, feet = self.lim, set(sole_links.values())
        if root_z < root_z_ref - lim.fall_height_drop_m or tilt_deg > lim.fall_tilt_deg:
            self._fail("fall", t, f"fell while standing in the initial pose before the swing (root {root_z_ref - root_z:.3f} m low, "
                                  f"tilted {tilt_deg:.1f} deg)")
        for c in contacts:
            if c.other == "floor" and c.link not in feet:
                self._fail("non_sole_contact", t, f"{c.link} touches the floor while standing before the swing")

    def check_hit(self, t_h: float, position_error_m: float, speed: float, speed_ref: float) -> None:
        """End-of-swing checks at t_h: racket position and normal speed against the plan."""
        if position_error_m > self.lim.max_racket_error_m:
            self._fail("racket_error", t_h, f"sweet spot {position_error_m * 100:.1f} cm from the plan at t_h "
                                            f"(limit {self.lim.max_racket_error_m * 100:.0f} cm)")
        err = abs(speed - speed_ref) / max(abs(speed_ref), SPEED_FLOOR_M_S)
        if err > self.lim.max_speed_error:
            self._fail("speed_error", t_h, f"normal speed {speed:.2f} m/s at t_h against {speed_ref:.2f} m/s planned "
                                           f"({err * 100:.1f} %, limit {self.lim.max_speed_error * 100:.0f} %)")

    def verdict(self) -> Verdict:
        """Success, or the earliest failure (a tie in time: the cause listed first in :data:`CAUSES`)."""
        impacts = ", ".join(f"{i.joint} {i.peak_rad_s:.2f} rad/s for {i.duration_s * 1000:.0f} ms" for i in self.impacts)
        impacts = f"; the ball back-drove {impacts} ({IMPACT_CAUSE}, not a failure)" if impacts else ""
        if not self.failures:
            return Verdict(True, None, None, "no fall, no self-collision, every check passed" + impacts)
        first = min(self.failures, key=lambda f: (f.time_s, CAUSES.index(f.cause)))
        others = [f.cause for f in sorted(self.failures, key=lambda f: f.time_s) if f is not first]
        more = f"; later also: {', '.join(others)}" if others else ""
        return Verdict(False, first.cause, first.time_s, first.detail + more)


def lift_intervals(t: np.ndarray, height: np.ndarray, threshold: float) -> list[list[float]]:
    """[start, end] times [s] of the intervals where ``height`` > ``threshold``."""
    up = height > threshold
    out, start = [], None
    for ti, u in zip(t, up):
        if u and start is None:
            start = float(ti)
        elif not u and start is not None:
            out.append([start, float(ti)])
            start = None
    if start is not None:
        out.append([start, float(t[-1])])
    return out

"""Measurements of one simulated swing, the failure checks and the verdict.

Per control step the :class:`Recorder` stores what the robot did (1 kHz arrays); the
:class:`Monitor` checks the failure conditions as the run goes (so a run can stop at
its first failure), and :func:`summarise` turns the arrays into the figures of
validate.mcap. Failure causes (machine-readable :attr:`Verdict.cause`):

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
                       than ``max_overspeed_s`` (a ball impact back-drives the wrist for a few ms: not a failure)
``racket_error``       sweet-spot position error at t_h above ``max_racket_error_m``
``speed_error``        normal speed at t_h off the plan by more than ``max_speed_error`` (fraction of
                       max(planned speed, 1 m/s): a slow plan is judged in absolute terms)
=====================  ============================================================
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from swingopt.stages.validate.config import ValidateLimitsConf
from swingopt.stages.validate.stabiliser import HalfPlanes

CAUSES = ("fall", "non_sole_contact", "self_collision", "slip", "zmp_outside", "torque_saturation", "velocity_limit",
          "racket_error", "speed_error")
"""Every failure cause the validator can name."""

SPEED_FLOOR_M_S = 1.0
"""Planned speeds below this are compared in absolute terms (a fraction of this speed) [m/s]."""


FailureLimits = ValidateLimitsConf
"""Thresholds of the failure checks (``validate.limits``): one definition, the structured config's."""


@dataclass(frozen=True)
class Verdict:
    """The outcome of one run.

    Attributes:
        success: no failure.
        cause: the first failure's cause (one of :data:`CAUSES`), or None.
        time_s: swing time of the first failure [s], or None.
        detail: a sentence naming what, where and how much.
    """

    success: bool
    cause: str | None
    time_s: float | None
    detail: str

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Failure:
    """One failure event: cause, swing time [s] and detail."""

    cause: str
    time_s: float
    detail: str


@dataclass
class Recorder:
    """Per-step arrays of one run (appended by the simulation loop, then stacked by :meth:`arrays`)."""

    names: tuple[str, ...] = ("t", "q", "qd", "tau", "zmp", "zmp_ref", "zmp_target", "foot_fz", "sole_xy", "sole_yaw",
                              "toe_height", "heel_height", "com", "sweet_spot", "sweet_spot_velocity", "normal", "stab")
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
        self.lim, self.hull, self.effort, self.velocity, self.names, self.dt = limits, hull, effort, velocity, joint_names, dt
        self.failures: list[Failure] = []
        self.saturated_for = np.zeros(len(effort))
        self.overspeed_for = np.zeros(len(effort))
        self.self_contacts: list[dict] = []
        self.non_sole_contacts: list[dict] = []
        self._seen_pairs: set = set()
        self.min_zmp_margin = np.inf
        self.min_zmp_margin_time = None

    def _fail(self, cause: str, t: float, detail: str) -> None:
        if all(f.cause != cause for f in self.failures):
            self.failures.append(Failure(cause, float(t), detail))

    def check(self, t: float, *, root_z: float, root_z_ref: float, tilt_deg: float, contacts, sole_links: dict,
              slip_m: dict, slip_yaw_deg: dict, zmp: np.ndarray, tau_desired: np.ndarray, qd: np.ndarray) -> None:
        """Check one step (swing time ``t`` [s]) and record any failure."""
        lim = self.lim
        if root_z < root_z_ref - lim.fall_height_drop_m:
            self._fail("fall", t, f"root height {root_z:.3f} m, {root_z_ref - root_z:.3f} m below plan (limit {lim.fall_height_drop_m} m)")
        if tilt_deg > lim.fall_tilt_deg:
            self._fail("fall", t, f"root tilted {tilt_deg:.1f} deg from the plan (limit {lim.fall_tilt_deg} deg)")
        feet = set(sole_links.values())
        for c in contacts:
            if c.other == "floor" and c.link not in feet:
                if c.link not in {x["link"] for x in self.non_sole_contacts}:
                    self.non_sole_contacts.append({"link": c.link, "time_s": float(t)})
                self._fail("non_sole_contact", t, f"{c.link} touches the floor")
            elif c.other not in ("floor", "ball"):
                pair = tuple(sorted((c.link, c.other)))
                if pair not in self._seen_pairs:
                    self._seen_pairs.add(pair)
                    self.self_contacts.append({"pair": list(pair), "time_s": float(t), "normal_force_n": c.normal_force})
                self._fail("self_collision", t, f"{pair[0]} touches {pair[1]}")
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
            self._fail("torque_saturation", t, f"{self.names[j]} at its peak torque {self.effort[j]:.0f} N m for more than {lim.max_saturation_s * 1000:.0f} ms")
        over = np.abs(qd) / self.velocity
        self.overspeed_for = np.where(over > 1 + lim.velocity_tolerance, self.overspeed_for + self.dt, 0.0)
        j = int(np.argmax(self.overspeed_for))
        if self.overspeed_for[j] > lim.max_overspeed_s:
            self._fail("velocity_limit", t, f"{self.names[j]} at {abs(qd[j]):.2f} rad/s for more than {lim.max_overspeed_s * 1000:.0f} ms, "
                                            f"limit {self.velocity[j]:.1f} rad/s")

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
            self._fail("racket_error", t_h, f"sweet spot {position_error_m * 100:.1f} cm from the plan at t_h (limit {self.lim.max_racket_error_m * 100:.0f} cm)")
        err = abs(speed - speed_ref) / max(abs(speed_ref), SPEED_FLOOR_M_S)
        if err > self.lim.max_speed_error:
            self._fail("speed_error", t_h, f"normal speed {speed:.2f} m/s at t_h against {speed_ref:.2f} m/s planned ({err * 100:.1f} %, limit {self.lim.max_speed_error * 100:.0f} %)")

    def verdict(self) -> Verdict:
        """Success, or the earliest failure."""
        if not self.failures:
            return Verdict(True, None, None, "no fall, no self-collision, every check passed")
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

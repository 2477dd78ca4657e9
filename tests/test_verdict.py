"""The validator's failure checks (stages/validate/measure.py) on crafted measurements: every cause just inside and
just beyond its threshold (the composed config's ``validate.limits``), the earliest-failure tie rule, and the
ball's ``impact_overspeed`` (recorded with its peak and duration, not a failure)."""

from __future__ import annotations

import numpy as np
import pytest
from configs import conf

from swingopt.stages.validate.measure import CAUSES, IMPACT_CAUSE, Monitor
from swingopt.stages.validate.settings import FailureLimits, mirror
from swingopt.stages.validate.simulation import ContactPoint

LIM = mirror(FailureLimits, conf().validate.limits)
DT = 1e-3
HULL = np.array([[-0.1, -0.2], [0.1, -0.2], [0.1, 0.2], [-0.1, 0.2]])
NAMES = ["J0", "J1", "J2"]
EFFORT = np.array([100.0, 50.0, 20.0])
VELOCITY = np.array([4.0, 6.0, 9.0])
FEET = {"left": "LLEG_LINK5", "right": "RLEG_LINK5"}
EPS = 1e-6


def monitor() -> Monitor:
    return Monitor(LIM, HULL, EFFORT, VELOCITY, NAMES, DT)


def calm(**changes) -> dict:
    """Measurements of a step that passes every check, with ``changes``."""
    state = dict(root_z=0.8, root_z_ref=0.8, tilt_deg=0.0, contacts=[ContactPoint(FEET["left"], "floor", np.zeros(3), 500.0)],
                 sole_links=FEET, slip_m={"left": 0.0, "right": 0.0}, slip_yaw_deg={"left": 0.0, "right": 0.0},
                 zmp=np.zeros(2), tau_desired=np.zeros(3), qd=np.zeros(3))
    return {**state, **changes}


def causes(m: Monitor) -> list[str]:
    return [f.cause for f in m.failures]


def one_step(**changes) -> list[str]:
    m = monitor()
    m.check(0.5, **calm(**changes))
    return causes(m)


STEP_CASES = {
    "fall (height)": ("fall", lambda d: dict(root_z=0.8 - LIM.fall_height_drop_m - d)),
    "fall (tilt)": ("fall", lambda d: dict(tilt_deg=LIM.fall_tilt_deg + d)),
    "slip (slide)": ("slip", lambda d: dict(slip_m={"left": 0.0, "right": LIM.max_slip_m + d})),
    "slip (turn)": ("slip", lambda d: dict(slip_yaw_deg={"left": -(LIM.max_slip_yaw_deg + d), "right": 0.0})),
    "zmp_outside": ("zmp_outside", lambda d: dict(zmp=np.array([0.1 + LIM.zmp_tolerance_m + d, 0.0]))),
}


@pytest.mark.parametrize("case", STEP_CASES)
def test_a_one_step_cause_fails_just_beyond_its_threshold_and_passes_just_inside(case):
    cause, beyond = STEP_CASES[case]
    assert one_step(**beyond(EPS)) == [cause]
    assert one_step(**beyond(-EPS)) == []


def test_a_floor_contact_fails_for_any_link_but_the_feet_and_a_link_pair_contact_fails_except_with_the_ball():
    assert one_step(contacts=[ContactPoint(FEET["right"], "floor", np.zeros(3), 1.0)]) == []
    m = monitor()
    m.check(0.4, **calm(contacts=[ContactPoint("RARM_LINK7", "floor", np.zeros(3), 1e-3)]))
    assert causes(m) == ["non_sole_contact"] and m.non_sole_contacts[0].link == "RARM_LINK7"
    assert one_step(contacts=[ContactPoint("RACKET", "ball", np.zeros(3), 50.0)]) == []
    m = monitor()
    m.check(0.6, **calm(contacts=[ContactPoint("RARM_LINK7", "CHEST_LINK1", np.zeros(3), 2.0)]))
    assert causes(m) == ["self_collision"] and m.self_contacts[0].pair == ["CHEST_LINK1", "RARM_LINK7"]
    assert m.verdict().time_s == 0.6


def _held(steps: int, **changes) -> Monitor:
    m = monitor()
    for i in range(steps):
        m.check(i * DT, **calm(**changes))
    return m


@pytest.mark.parametrize("cause, limit_s, beyond", [
    ("torque_saturation", LIM.max_saturation_s, lambda d: dict(tau_desired=np.array([0.0, 50.0 * (1 + d), 0.0]))),
    ("velocity_limit", LIM.max_overspeed_s, lambda d: dict(qd=np.array([0.0, 0.0, -9.0 * (1 + LIM.velocity_tolerance) * (1 + d)]))),
])
def test_a_held_cause_fails_just_beyond_its_level_and_its_duration(cause, limit_s, beyond):
    n = int(round(limit_s / DT))
    assert causes(_held(n + 1, **beyond(EPS))) == [cause]  # 1 ms beyond the allowed duration
    assert causes(_held(n - 1, **beyond(EPS))) == []  # 1 ms short of it
    assert causes(_held(5 * n, **beyond(-EPS))) == []  # just inside the level, however long
    m = _held(n - 1, **beyond(EPS))  # the duration restarts after a step inside the level
    m.check(1.0, **calm(**beyond(-EPS)))
    for i in range(n - 1):
        m.check(1.0 + (i + 1) * DT, **calm(**beyond(EPS)))
    assert causes(m) == []


@pytest.mark.parametrize("cause, at_hit", [
    ("racket_error", lambda d: (LIM.max_racket_error_m + d, 10.0, 10.0)),
    ("speed_error", lambda d: (0.0, 10.0 * (1 - LIM.max_speed_error - d), 10.0)),
    ("speed_error", lambda d: (0.0, 10.0 * (1 + LIM.max_speed_error + d), 10.0)),
    ("speed_error", lambda d: (0.0, 0.4 + LIM.max_speed_error + d, 0.4)),  # a slow plan: judged against 1 m/s
])
def test_the_hit_checks_fail_just_beyond_their_thresholds(cause, at_hit):
    for d, expect in ((EPS, [cause]), (-EPS, [])):
        m = monitor()
        m.check_hit(1.3, *at_hit(d))
        assert causes(m) == expect, (cause, d)


def test_standing_checks_name_a_fall_and_a_floor_contact_before_the_swing():
    m = monitor()
    m.check_standing(-0.2, root_z=0.8 - LIM.fall_height_drop_m + EPS, root_z_ref=0.8, tilt_deg=LIM.fall_tilt_deg - EPS,
                     contacts=[], sole_links=FEET)
    assert m.verdict().success
    m.check_standing(-0.1, root_z=0.8, root_z_ref=0.8, tilt_deg=LIM.fall_tilt_deg + EPS,
                     contacts=[ContactPoint("LARM_LINK7", "floor", np.zeros(3), 1.0)], sole_links=FEET)
    v = m.verdict()
    assert (v.cause, v.time_s) == ("fall", -0.1) and "before the swing" in v.detail and "non_sole_contact" in v.detail


def test_the_earliest_failure_is_the_verdict_and_a_tie_goes_to_the_cause_listed_first():
    m = monitor()
    m.check_hit(1.0, LIM.max_racket_error_m * 2, 10.0, 10.0)  # racket_error at 1.0 s, recorded first
    m.check(1.0, **calm(root_z=0.0))  # a fall at the same time, recorded after it
    m.check(1.2, **calm(slip_m={"left": 1.0, "right": 0.0}))
    assert causes(m) == ["racket_error", "fall", "slip"]
    assert CAUSES.index("fall") < CAUSES.index("racket_error")
    v = m.verdict()
    assert (v.success, v.cause, v.time_s) == (False, "fall", 1.0)
    assert v.detail.endswith("later also: racket_error, slip")
    m = monitor()
    m.check(0.9, **calm(slip_m={"left": 1.0, "right": 0.0}))
    m.check(0.95, **calm(root_z=0.0))
    assert m.verdict().cause == "slip"  # earlier wins over listed first
    m.check(0.95, **calm(root_z=0.0, tilt_deg=90.0))
    assert [f.cause for f in m.failures].count("fall") == 1  # one event per cause: the first


def _overspeed(m: Monitor, t0: float, steps: int, speed: float, joint: int = 2) -> None:
    qd = np.zeros(3)
    qd[joint] = speed
    for i in range(steps):
        m.check(t0 + i * DT, **calm(qd=qd))


def test_a_joint_back_driven_by_the_ball_within_the_window_is_an_impact_not_a_velocity_limit():
    n_window = int(round(LIM.impact_window_s / DT))
    over = 9.0 * (1 + LIM.velocity_tolerance) * 1.5
    m = monitor()
    m.ball_contact(1.3)
    _overspeed(m, 1.3, 3, -2 * over)  # the hit: 3 ms at twice the speed
    _overspeed(m, 1.303, 2, 0.0)
    _overspeed(m, 1.305, n_window - 10, over)  # the recovery: longer than max_overspeed_s, within the window
    assert causes(m) == [] and m.verdict().success
    (imp,) = m.impacts
    assert (imp.joint, imp.contact_s, imp.start_s, imp.limit_rad_s) == ("J2", 1.3, 1.3, 9.0)
    assert imp.peak_rad_s == pytest.approx(2 * over) and imp.peak_time_s == 1.3
    assert imp.duration_s == pytest.approx((3 + n_window - 10) * DT)
    assert IMPACT_CAUSE in m.verdict().detail and IMPACT_CAUSE not in CAUSES


def test_overspeed_after_the_window_or_before_the_contact_is_still_a_velocity_limit():
    n_window, n_over = int(round(LIM.impact_window_s / DT)), int(round(LIM.max_overspeed_s / DT))
    over = 9.0 * (1 + LIM.velocity_tolerance) * 1.5
    m = monitor()  # still spinning when the window closes: the timer starts then
    m.ball_contact(1.3)
    _overspeed(m, 1.3, n_window + n_over + 2, over)
    (f,) = m.failures
    window_end = 1.3 + (n_window + 1) * DT  # the first step after the window
    assert f.cause == "velocity_limit" and window_end + (n_over - 1) * DT - 1e-9 <= f.time_s <= window_end + n_over * DT + 1e-9
    assert m.impacts[0].duration_s == pytest.approx((n_window + 1) * DT)
    m = monitor()  # starting just after the window: the plan's overspeed
    m.ball_contact(1.3)
    _overspeed(m, 1.3 + (n_window + 1) * DT, n_over + 1, over)
    assert causes(m) == ["velocity_limit"] and m.impacts == []
    m = monitor()  # too fast already at the contact: its timer goes on
    _overspeed(m, 1.29, 10, over)
    m.ball_contact(1.3)
    _overspeed(m, 1.3, n_over, over)
    assert causes(m) == ["velocity_limit"] and m.impacts == []

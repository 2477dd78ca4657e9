"""Synthetic ``offline.mcap`` artefacts for report tests (made-up but plausible numbers, real format).

:func:`write_offline_artefact` writes every channel and attachment of the offline
artefact schema, as the stage's typed messages (:mod:`swingopt.stages.offline.messages`):
a bell-shaped racket normal speed peaking just after t_h, arm
joint velocities that approach (but stay within) their limits around t_h, a ZMP
path inside the double-support polygon, a constraint-margin record, a solver log
and a snapshot strip PNG drawn with Pillow.

The numbers of each preset are in :data:`PRESETS`; the summary written to the
file is computed from the samples, so tests should read it back (or use
:func:`expected_summary`).
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw
from report_fixtures import JOINT_NAMES, ROOT_DOFS, SEC, provenance

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.stages.keypose.messages import SoleOnFloor, SupportPolygon
from swingopt.stages.offline.messages import (
    CHANNELS,
    MARGINS_TOPIC,
    SAMPLES_TOPIC,
    SOLVER_TOPIC,
    SPLINE_TOPIC,
    SUMMARY_TOPIC,
    SUPPORT_TOPIC,
    BSplineMessage,
    ConstraintMargins,
    FamilyMargin,
    OfflineSummary,
    SolverLog,
    SolverRun,
    SwingSample,
)

DOF_NAMES: list[str] = ROOT_DOFS + JOINT_NAMES
DURATION_S = 2.6
RATE_HZ = 500
DEGREE = 5
N_CTRL = 14
ARM_JOINTS = [f"RARM_JOINT{i}" for i in range(8)]
ARM_LIMITS_RAD_S = [5.2, 4.8, 6.0, 5.5, 7.0, 6.5, 8.0, 8.0]
"""Velocity limits of RARM_JOINT0..7 [rad/s]; every other joint has 4.0 rad/s."""

PRESETS: dict[str, dict[str, float]] = {
    # hit time, speed peak time, peak normal speed, width of the bell, fraction of each arm limit used at the peak
    "paper": {"hit_time_s": 1.584, "peak_time_s": 1.59, "peak_speed_m_s": 14.32, "width_s": 0.16, "arm_use": 0.93,
              "bound_m_s": 17.45, "iterations": 38, "wall_time_s": 41.7},
    "extended": {"hit_time_s": 1.552, "peak_time_s": 1.556, "peak_speed_m_s": 16.87, "width_s": 0.14,
                 "arm_use": 0.99, "bound_m_s": 18.9, "iterations": 57, "wall_time_s": 73.2},
}

MARGIN_FAMILIES: list[tuple[str, str, str, float, str, bool]] = [
    # name, quantity, unit, worst margin, where, hard
    ("joint_position", "distance to the nearest joint limit", "rad", 0.0412, "RARM_JOINT3 (upper)", True),
    ("joint_velocity", "limit minus |joint velocity|", "rad/s", 0.0637, "RARM_JOINT4", True),
    ("sole_position", "-|sole position error|", "m", -2.1e-9, "left sole", True),
    ("sole_rotation", "-|sole rotation error|", "rad", -3.4e-9, "right sole", True),
    ("zmp", "distance of the ZMP inside the support polygon", "m", 0.0231, "toe edge", True),
    ("collision", "clearance of the racket to the body", "m", 0.0418, "racket/RLEG_LINK3", True),
    ("torque", "limit minus |joint torque|", "N m", 12.6, "RLEG_JOINT3", True),
    ("friction", "friction cone margin", "N", 38.2, "right sole", False),
    ("yaw_moment", "yaw moment margin", "N m", 4.41, "left sole", False),
]
VIOLATED_MARGIN = -0.0127
"""Worst margin written for a family listed in ``violated``."""


def _strip_png(n_frames: int = 6, width: int = 96, height: int = 140) -> bytes:
    """A strip of stick-figure snapshots with the racket arm swinging forward."""
    img = Image.new("RGB", (n_frames * width, height), (246, 247, 250))
    draw = ImageDraw.Draw(img)
    for k in range(n_frames):
        x0 = k * width + width // 2
        hip, neck = (x0, 80), (x0, 40)
        draw.line([hip, neck], fill=(60, 70, 90), width=4)
        draw.ellipse([x0 - 9, 20, x0 + 9, 38], outline=(60, 70, 90), width=3)
        draw.line([hip, (x0 - 14, 128)], fill=(60, 70, 90), width=4)
        draw.line([hip, (x0 + 14, 128)], fill=(60, 70, 90), width=4)
        a = math.radians(-150 + 240 * k / max(1, n_frames - 1))
        hand = (x0 + 30 * math.cos(a), 46 + 30 * math.sin(a))
        head = (hand[0] + 26 * math.cos(a), hand[1] + 26 * math.sin(a))
        draw.line([neck, hand], fill=(200, 60, 50), width=4)
        draw.line([hand, head], fill=(40, 80, 190), width=3)
        draw.ellipse([head[0] - 8, head[1] - 8, head[0] + 8, head[1] + 8], outline=(40, 80, 190), width=2)
        draw.text((k * width + 4, 4), f"{DURATION_S * k / (n_frames - 1):.1f}s", fill=(90, 90, 90))
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()


def _gauss(t: np.ndarray, tc: float, w: float) -> np.ndarray:
    return np.exp(-(((t - tc) / w) ** 2))


def _gauss_integral(t: np.ndarray, tc: float, w: float) -> np.ndarray:
    erf = np.vectorize(math.erf)
    return 0.5 * math.sqrt(math.pi) * w * (erf((t - tc) / w) - math.erf(-tc / w))


def _samples(p: dict[str, float]) -> dict[str, np.ndarray]:
    """Time series of one preset: q, qd, qdd, speed, sweet spot, ZMP and COM."""
    t = np.round(np.arange(0, int(round(DURATION_S * RATE_HZ)) + 1) / RATE_HZ, 6)
    tc, w = p["peak_time_s"], p["width_s"]
    n = len(DOF_NAMES)
    amp = np.full(n, 0.3)
    amp[:6] = [0.01, 0.005, -0.02, 0.01, 0.03, 0.25]
    for i, j in enumerate(ARM_JOINTS):
        sign = 1.0 if i % 2 == 0 else -1.0
        amp[DOF_NAMES.index(j)] = sign * p["arm_use"] * ARM_LIMITS_RAD_S[i] * (1.0 - 0.05 * i)
    g = _gauss(t, tc, w)
    qd = g[:, None] * amp[None, :]
    qdd = (-2.0 * (t - tc) / w**2 * g)[:, None] * amp[None, :]
    q = _gauss_integral(t, tc, w)[:, None] * amp[None, :]
    q[:, 2] += 0.95
    speed = p["peak_speed_m_s"] * _gauss(t, tc, 1.6 * w)
    # the sweet spot travels on a horizontal circle of radius R around the shoulder at the normal speed
    radius = 1.2
    theta = -2.5 + p["peak_speed_m_s"] / radius * _gauss_integral(t, tc, 1.6 * w)
    sweet = np.stack([radius * np.cos(theta), -0.3 + radius * np.sin(theta), np.full_like(t, 1.1)], axis=1)
    tangent = np.stack([-np.sin(theta), np.cos(theta), np.zeros_like(t)], axis=1)
    sweet_v = tangent * speed[:, None]
    phase = 2.0 * math.pi * t / DURATION_S
    zmp = np.stack([0.015 + 0.05 * np.sin(phase) * g + 0.01 * np.sin(phase),
                     -0.02 + 0.09 * np.sin(0.5 * phase) * (1.0 - 0.5 * g)], axis=1)
    com = np.stack([0.01 + 0.02 * np.sin(phase), -0.01 + 0.04 * np.sin(0.5 * phase), 0.88 + 0.01 * np.cos(phase)],
                   axis=1)
    return {"t": t, "q": q, "qd": qd, "qdd": qdd, "speed": speed, "sweet": sweet, "sweet_v": sweet_v,
            "zmp": zmp, "com": com}


def expected_summary(preset: str = "paper") -> dict:
    """The ``/offline/summary`` message :func:`write_offline_artefact` writes for ``preset``."""
    p = PRESETS[preset]
    s = _samples(p)
    k = int(np.argmax(s["speed"]))
    at_hit = float(np.interp(p["hit_time_s"], s["t"], s["speed"]))
    return {
        "preset": preset,
        "hit_time_s": p["hit_time_s"],
        "speed_at_hit_m_s": at_hit,
        "peak_speed_m_s": float(s["speed"][k]),
        "peak_time_s": float(s["t"][k]),
        "speed_bound_m_s": p["bound_m_s"],
        "speed_ratio_to_bound": at_hit / p["bound_m_s"],
        "binding_at_hit": ["joint_velocity:RARM_JOINT4", "joint_position:RARM_JOINT3"],
        "bound_saturated": ["RARM_JOINT4"],
        "paper": {"hit_time_s": 1.596, "peak_speed_m_s": 14.6},
        "settings": {"degree": DEGREE, "n_ctrl": N_CTRL, "duration_s": DURATION_S, "grid_rate_hz": 1000.0,
                     "solver": "SLSQP", "free_hit_time": True, "preset": preset},
    }


def _solver_log(p: dict[str, float], final_speed: float) -> SolverLog:
    n_it = int(p["iterations"])
    history = []
    for i in range(n_it + 1):
        frac = 1.0 - math.exp(-5.0 * i / n_it)
        speed = 3.0 + (final_speed - 3.0) * frac
        viol = 10.0 ** (-1.0 - 8.0 * i / n_it)
        history.append([i, -speed, speed, viol])
    history[0][3] = 0.35
    status = "Optimization terminated successfully"
    return SolverLog(solver="SLSQP (scipy)", status=status, success=True, iterations=n_it, wall_time_s=p["wall_time_s"],
                     n_fun=n_it + 9, n_jac=n_it + 1, fun_time_s=round(0.31 * p["wall_time_s"], 3),
                     jac_time_s=round(0.58 * p["wall_time_s"], 3), history=history,
                     runs=[SolverRun(n_it, status, p["wall_time_s"], "slsqp", True)], grid_size=53, refine_solver="slsqp", warnings=[])


def _margins(violated: Sequence[str], families: Sequence[str] | None = None) -> ConstraintMargins:
    fams: list[FamilyMargin] = []
    for name, quantity, unit, margin, where, hard in MARGIN_FAMILIES:
        if families is not None and name not in families:
            continue
        bad = name in violated
        m = VIOLATED_MARGIN if bad else margin
        fams.append(FamilyMargin(name, quantity, m, unit, 1e-6, where, None if name.startswith("sole") else 1.58 - 0.01 * len(fams),
                                 not bad and m >= -1e-6, hard))
    return ConstraintMargins(1000.0, fams)


def _sole_corners(cx: float, cy: float) -> list[list[float]]:
    return [[cx - 0.1, cy - 0.07], [cx + 0.14, cy - 0.07], [cx + 0.14, cy + 0.07], [cx - 0.1, cy + 0.07]]


def write_offline_artefact(path: Path, preset: str = "paper", violated: Sequence[str] = (),
                           with_strip: bool = True, families: Sequence[str] | None = None) -> Path:
    """Write a synthetic ``offline.mcap`` following the offline artefact schema.

    Args:
        path: destination file.
        preset: ``"paper"`` or ``"extended"`` (see :data:`PRESETS`).
        violated: constraint families written with a negative margin and ``ok`` false.
        with_strip: attach ``swing_strip.png``.
        families: the constraint families written to ``/offline/margins`` (default: every
            one of :data:`MARGIN_FAMILIES`).

    Returns:
        ``path``.
    """
    p = PRESETS[preset]
    s = _samples(p)
    summary = expected_summary(preset)
    n_j = len(JOINT_NAMES)
    vlim = [4.0] * n_j
    for j, lim in zip(ARM_JOINTS, ARM_LIMITS_RAD_S):
        vlim[JOINT_NAMES.index(j)] = lim
    inner = DURATION_S * np.arange(1, N_CTRL - DEGREE) / (N_CTRL - DEGREE)
    knots = [0.0] * (DEGREE + 1) + inner.tolist() + [DURATION_S] * (DEGREE + 1)
    ctrl_t = np.linspace(0.0, DURATION_S, N_CTRL)
    ctrl = np.array([np.interp(ctrl_t, s["t"], s["q"][:, k]) for k in range(len(DOF_NAMES))]).T
    left, right = _sole_corners(0.0, 0.12), _sole_corners(0.02, -0.12)
    hull = [right[0], right[1], left[2], left[3]]
    with ArtefactWriter(path, "offline") as w:
        for topic, cls in CHANNELS.items():
            w.add_channel(topic, cls)
        w.write(SPLINE_TOPIC, BSplineMessage(
            dof_names=DOF_NAMES, degree=DEGREE, n_ctrl=N_CTRL, knots=knots, control_points=ctrl.tolist(), hit_time_s=p["hit_time_s"],
            duration_s=DURATION_S, root_convention="root xyz in world [m], then roll-pitch-yaw [rad]",
            velocity_limits_rad_s=vlim, lower_rad=[-2.0] * n_j, upper_rad=[2.0] * n_j,
        ), 0)
        for i, t in enumerate(s["t"]):
            w.write(SAMPLES_TOPIC, SwingSample(
                t=float(t), q=s["q"][i], qd=s["qd"][i], qdd=s["qdd"][i], sweet_spot=s["sweet"][i], sweet_spot_velocity=s["sweet_v"][i],
                normal_speed=float(s["speed"][i]), zmp=s["zmp"][i], com=s["com"][i],
            ), int(round(float(t) * SEC)))
        w.write(MARGINS_TOPIC, _margins(violated, families), 0)
        w.write(SOLVER_TOPIC, _solver_log(p, summary["speed_at_hit_m_s"]), 0)
        w.write(SUMMARY_TOPIC, OfflineSummary(**summary), 0)
        support = SupportPolygon(SoleOnFloor([0.0, 0.12, 0.0], 0.0, left), SoleOnFloor([0.02, -0.12, 0.0], 0.0, right), hull)
        w.write(SUPPORT_TOPIC, support, 0)
        w.attach("robot.urdf", b"<robot name='jaxon_test'/>", "application/xml")
        if with_strip:
            w.attach("swing_strip.png", _strip_png(), "image/png")
        w.set_provenance(provenance("offline", inputs={"keypose.mcap": "cd" * 32}))
    return path

"""Section renderer for the ``keypose`` stage.

Shows, for the three key poses (initial, hitting, final): the Table I angles
against the IK-solved angles per joint, the IK residuals of both soles for the
solved and the literal Table I pose, the pose pictures and a 3-D link-box view,
and the support polygon of the double-support stance.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from swingopt.reports import figures
from swingopt.reports.sections import Section
from swingopt.reports.sections.generic import esc, fmt_sci, html_table, image_gallery

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact

STAGE = "keypose"
POSES_TOPIC = "/keypose/poses"
SUPPORT_TOPIC = "/keypose/support"
TF_TOPIC = "/tf"
SCENE_TOPIC = "/robot/scene"
POSE_PNGS = ("pose_initial.png", "pose_hitting.png", "pose_final.png")
DEVIATION_THRESHOLD_DEG = 1.0
"""Joints whose solved angle differs from Table I by more than this are highlighted."""

RESIDUAL_KEYS: tuple[tuple[str, str], ...] = (
    ("left_sole_position_m", "left sole pos [m]"),
    ("left_sole_rotation_rad", "left sole rot [rad]"),
    ("right_sole_position_m", "right sole pos [m]"),
    ("right_sole_rotation_rad", "right sole rot [rad]"),
    ("joint_limit_violation_rad", "limit violation [rad]"),
)


def _deg(value: float) -> str:
    return f"{float(value):.2f}"


def joint_table_html(poses: Sequence[Mapping[str, Any]], threshold_deg: float = DEVIATION_THRESHOLD_DEG) -> str:
    """Table of every joint: Table I, solved and difference for each pose.

    Rows of joints held at Table I are marked ``fixed``; difference cells with
    ``|diff| > threshold_deg`` get the class ``dev``.
    """
    first = poses[0]
    names = list(first["joint_names"])
    headers = ["joint", "range [deg]"]
    top: list[tuple[str, int]] = [("", 2)]
    for p in poses:
        headers += ["Table I", "solved", "diff"]
        top.append((f"{p['name']} [deg]", 3))
    rows, classes = [], []
    for j, name in enumerate(names):
        fixed = bool(first["fixed"][j])
        label = esc(name) + (' <span class="badge">fixed</span>' if fixed else "")
        row: list[Any] = [(label, "name"), f"{_deg(first['lower_deg'][j])} … {_deg(first['upper_deg'][j])}"]
        for p in poses:
            t, s = float(p["table_deg"][j]), float(p["solved_deg"][j])
            d = s - t
            row += [_deg(t), _deg(s), (f"{d:+.2f}", "dev" if abs(d) > threshold_deg else "num")]
        rows.append(row)
        classes.append("fixed" if fixed else "")
    return html_table(headers, rows, classes, cls="data joints", header_rows=[top])


def residual_table_html(poses: Sequence[Mapping[str, Any]]) -> str:
    """IK residuals of the solved pose and of the literal Table I pose, per pose."""
    headers = ["pose", "angles"] + [label for _, label in RESIDUAL_KEYS] + ["iterations", "weighted RMS dev [deg]"]
    rows = []
    for p in poses:
        for kind, key in (("solved", "residuals"), ("Table I", "table_residuals")):
            res = p.get(key, {})
            row: list[Any] = [p["name"], kind] + [(fmt_sci(res.get(k, "–")), "num") for k, _ in RESIDUAL_KEYS]
            if kind == "solved":
                row += [p.get("iterations", "–"), f"{float(p.get('weighted_rms_deviation_deg', float('nan'))):.3f}"]
            else:
                row += ["", ""]
            rows.append(row)
    return html_table(headers, rows, cls="data residuals")


def support_html(support: Mapping[str, Any]) -> str:
    """Sole placement table and the support polygon top view."""
    rows = []
    for side in ("left_sole", "right_sole"):
        sole = support[side]
        x, y, z = (float(v) for v in sole["xyz"])
        rows.append([side.replace("_", " "), f"{x:.4f}", f"{y:.4f}", f"{z:.4f}", f"{math.degrees(float(sole['yaw_rad'])):.2f}"])
    table = html_table(["sole", "x [m]", "y [m]", "z [m]", "yaw [deg]"], rows, cls="data soles")
    fig = figures.support_polygon_figure(
        support["left_sole"]["corners_xy"], support["right_sole"]["corners_xy"], support["hull_xy"]
    )
    return table + figures.figure_html(fig)


def render_keypose(art: Artefact) -> Section:
    """Render the keypose artefact (see the module docstring)."""
    poses = [msg for _, msg in sorted(art.messages(POSES_TOPIC), key=lambda tm: (tm[1].get("index", 0), tm[0]))]
    parts: list[str] = []
    labels = [str(p["name"]) for p in poses]
    if poses:
        parts.append(
            f"<h3>Joint angles: Table I vs solved</h3>"
            f'<p class="note">Rows marked <span class="badge">fixed</span> are held at Table I; '
            f"differences above {DEVIATION_THRESHOLD_DEG:g}° are highlighted.</p>"
            + joint_table_html(poses)
        )
        devs = {p["name"]: [float(s) - float(t) for s, t in zip(p["solved_deg"], p["table_deg"])] for p in poses}
        parts.append(figures.figure_html(figures.joint_deviation_figure(poses[0]["joint_names"], devs)))
        parts.append("<h3>IK residuals</h3>" + residual_table_html(poses))
    else:
        parts.append(f'<p class="note">channel {esc(POSES_TOPIC)} is missing or empty</p>')

    parts.append("<h3>Key poses</h3>")
    pngs = [(name.removeprefix("pose_").removesuffix(".png"), art.attachments[name])
            for name in POSE_PNGS if name in art.attachments]
    if pngs:
        parts.append(image_gallery(pngs))
    if SCENE_TOPIC in art.channels and TF_TOPIC in art.channels:
        tf_msgs = [m for _, m in sorted(art.messages(TF_TOPIC), key=lambda tm: tm[0])]
        tf_labels = labels if len(labels) == len(tf_msgs) else [f"pose {i}" for i in range(len(tf_msgs))]
        fig = figures.robot_boxes_figure(art.first(SCENE_TOPIC), tf_msgs, tf_labels)
        parts.append(figures.figure_html(fig))

    if SUPPORT_TOPIC in art.channels:
        parts.append("<h3>Support polygon</h3>" + support_html(art.first(SUPPORT_TOPIC)))
    return Section(stage=STAGE, title="Key poses (Table I → IK)", html="".join(parts))



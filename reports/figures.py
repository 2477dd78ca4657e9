"""Reusable plotly figure helpers for swingopt reports.

Every helper returns a :class:`plotly.graph_objects.Figure`; :func:`figure_html`
turns one into an HTML fragment that relies on the single inline copy of
plotly.js that the report template carries.

Units: metres and radians in, metres and degrees on the axes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go

PLOT_CONFIG: dict[str, Any] = {"displaylogo": False, "responsive": True}
"""Plotly config used for every figure of a report."""

TEMPLATE = "plotly_white"
POSE_SPACING_M = 1.2
"""Offset along world y between the copies of the robot in :func:`robot_boxes_figure`."""

# Box corners as bit patterns (bit0: x, bit1: y, bit2: z) and the 12 triangles of its 6 faces.
_UNIT_CORNERS = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], float) - 0.5
_QUADS = ((0, 2, 6, 4), (1, 3, 7, 5), (0, 1, 5, 4), (2, 3, 7, 6), (0, 1, 3, 2), (4, 5, 7, 6))
BOX_TRIANGLES = np.array([t for a, b, c, d in _QUADS for t in ((a, b, c), (a, c, d))], int)
"""The (12, 3) vertex indices of a box's triangles, for vertices ordered as bit patterns."""


def figure_html(fig: go.Figure) -> str:
    """Render ``fig`` as an HTML fragment without plotly.js (the report inlines it once).

    Args:
        fig: the figure.

    Returns:
        A ``<div>`` holding a ``plotly-graph-div`` and the script that draws it.
    """
    return fig.to_html(full_html=False, include_plotlyjs=False, config=PLOT_CONFIG)


def quat_to_matrix(quat_xyzw: Sequence[float]) -> np.ndarray:
    """Return the 3x3 rotation matrix of a quaternion ``(x, y, z, w)`` (normalised first).

    Raises:
        ValueError: the quaternion has zero norm.
    """
    q = np.asarray(quat_xyzw, float)
    n = np.linalg.norm(q)
    if n == 0.0:
        raise ValueError(f"quaternion {list(quat_xyzw)} has zero norm")
    x, y, z, w = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def box_vertices(center: Sequence[float], rotation: np.ndarray, size: Sequence[float]) -> np.ndarray:
    """Return the (8, 3) corners of a box, ordered to match :data:`BOX_TRIANGLES`.

    Args:
        center: box centre in the target frame [m].
        rotation: 3x3 rotation of the box in the target frame.
        size: full edge lengths ``(x, y, z)`` [m].
    """
    local = _UNIT_CORNERS * np.asarray(size, float)
    return local @ np.asarray(rotation).T + np.asarray(center, float)


def _xyz(d: Mapping[str, float]) -> list[float]:
    return [float(d["x"]), float(d["y"]), float(d["z"])]


def _xyzw(d: Mapping[str, float]) -> list[float]:
    return [float(d["x"]), float(d["y"]), float(d["z"]), float(d["w"])]


def world_frames(tf_msg: Mapping[str, Any]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Map child frame id to ``(rotation, translation)`` in world for one FrameTransforms message.

    Raises:
        ValueError: a transform's parent is not ``"world"``.
    """
    frames: dict[str, tuple[np.ndarray, np.ndarray]] = {"world": (np.eye(3), np.zeros(3))}
    for tf in tf_msg.get("transforms", []):
        if tf.get("parent_frame_id") != "world":
            raise ValueError(
                f"transform to {tf.get('child_frame_id')!r} has parent {tf.get('parent_frame_id')!r}; "
                "allowed: 'world' (flat world transforms only)"
            )
        frames[tf["child_frame_id"]] = (quat_to_matrix(_xyzw(tf["rotation"])), np.array(_xyz(tf["translation"])))
    return frames


def _rgb(color: Mapping[str, float]) -> str:
    r, g, b = (int(round(255 * float(color.get(k, 0.5)))) for k in ("r", "g", "b"))
    return f"rgb({r},{g},{b})"


def robot_boxes_figure(
    scene_msg: Mapping[str, Any],
    tf_msgs: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
    spacing_m: float = POSE_SPACING_M,
    title: str = "Key poses (link boxes)",
) -> go.Figure:
    """3-D figure of the robot's link boxes, one copy per pose, side by side along y.

    Each pose is one ``Mesh3d`` trace (8 vertices and 12 triangles per box). A box is
    placed by the world transform of its entity's frame (from that pose's
    FrameTransforms message) composed with the cube's pose inside the frame.

    Args:
        scene_msg: a foxglove.SceneUpdate message with one entity per link frame.
        tf_msgs: one foxglove.FrameTransforms message per pose; all parents ``"world"``.
        labels: one label per pose (same length as ``tf_msgs``).
        spacing_m: offset along world y between consecutive poses [m].
        title: figure title.

    Raises:
        ValueError: lengths differ, a transform's parent is not world, or an entity's
            frame has no transform.
    """
    if len(labels) != len(tf_msgs):
        raise ValueError(f"{len(labels)} labels for {len(tf_msgs)} poses; allowed: one label per pose")
    fig = go.Figure()
    for k, (tf_msg, label) in enumerate(zip(tf_msgs, labels)):
        frames = world_frames(tf_msg)
        offset = np.array([0.0, k * spacing_m, 0.0])
        verts: list[np.ndarray] = []
        tris: list[np.ndarray] = []
        colors: list[str] = []
        alphas: list[float] = []
        for ent in scene_msg.get("entities", []):
            frame = ent.get("frame_id", "world")
            if frame not in frames:
                raise ValueError(
                    f"pose {label!r}: entity {ent.get('id')!r} is in frame {frame!r} which has no transform; "
                    f"allowed: {', '.join(sorted(frames))}"
                )
            rot_f, pos_f = frames[frame]
            for cube in ent.get("cubes", []):
                rot_c = quat_to_matrix(_xyzw(cube["pose"]["orientation"]))
                pos_c = np.array(_xyz(cube["pose"]["position"]))
                center = rot_f @ pos_c + pos_f + offset
                tris.append(BOX_TRIANGLES + 8 * len(verts))
                verts.append(box_vertices(center, rot_f @ rot_c, _xyz(cube["size"])))
                color = cube.get("color", {})
                colors.extend([_rgb(color)] * len(BOX_TRIANGLES))
                alphas.append(float(color.get("a", 1.0)))
        if not verts:
            continue
        v = np.vstack(verts)
        t = np.vstack(tris)
        fig.add_trace(
            go.Mesh3d(
                x=v[:, 0], y=v[:, 1], z=v[:, 2], i=t[:, 0], j=t[:, 1], k=t[:, 2],
                facecolor=colors, opacity=float(np.mean(alphas)), flatshading=True,
                name=label, showlegend=True, hoverinfo="name",
            )
        )
        fig.add_trace(
            go.Scatter3d(
                x=[float(np.mean(v[:, 0]))], y=[float(np.mean(v[:, 1]))], z=[float(v[:, 2].max()) + 0.15],
                mode="text", text=[label], showlegend=False, hoverinfo="skip", textfont={"size": 14},
            )
        )
    fig.update_layout(
        title=title, template=TEMPLATE, height=560, margin={"l": 0, "r": 0, "t": 40, "b": 0},
        scene={
            "aspectmode": "data",
            "xaxis": {"title": {"text": "x [m]"}},
            "yaxis": {"title": {"text": "y [m]"}},
            "zaxis": {"title": {"text": "z [m]"}},
            "camera": {"eye": {"x": 1.9, "y": 0.0, "z": 0.5}},
        },
        legend={"orientation": "h"},
    )
    return fig


def _closed(points: Sequence[Sequence[float]]) -> tuple[list[float], list[float]]:
    pts = [list(map(float, p)) for p in points]
    if pts:
        pts.append(pts[0])
    return [p[0] for p in pts], [p[1] for p in pts]


def support_polygon_figure(
    left_corners_xy: Sequence[Sequence[float]],
    right_corners_xy: Sequence[Sequence[float]],
    hull_xy: Sequence[Sequence[float]],
    zmp_xy: Sequence[Sequence[float]] | Sequence[float] | None = None,
    title: str = "Support polygon (top view)",
) -> go.Figure:
    """Top view of both soles, their convex hull and optionally a ZMP point or path.

    Args:
        left_corners_xy: the left sole's corners ``[[x, y], ...]`` in world [m].
        right_corners_xy: the right sole's corners [m].
        hull_xy: the support polygon (convex hull of both soles) [m].
        zmp_xy: one ``[x, y]`` point or a path ``[[x, y], ...]`` [m], or None.
        title: figure title.
    """
    fig = go.Figure()
    for name, corners, color in (
        ("left sole", left_corners_xy, "rgba(31,119,180,0.35)"),
        ("right sole", right_corners_xy, "rgba(214,39,40,0.35)"),
    ):
        x, y = _closed(corners)
        fig.add_trace(go.Scatter(x=x, y=y, mode="lines", fill="toself", fillcolor=color, name=name,
                                 line={"color": color.replace("0.35", "1")}))
    x, y = _closed(hull_xy)
    fig.add_trace(go.Scatter(x=x, y=y, mode="lines", name="support polygon",
                             line={"color": "#333", "dash": "dash", "width": 2}))
    if zmp_xy is not None and len(zmp_xy) > 0:
        pts = np.atleast_2d(np.asarray(zmp_xy, float))
        fig.add_trace(go.Scatter(x=pts[:, 0], y=pts[:, 1], mode="markers+lines" if len(pts) > 1 else "markers",
                                 name="ZMP", marker={"color": "#2ca02c", "size": 8}))
    fig.update_layout(
        title=title, template=TEMPLATE, height=480, margin={"l": 60, "r": 20, "t": 40, "b": 50},
        xaxis={"title": {"text": "x [m]"}},
        yaxis={"title": {"text": "y [m]"}, "scaleanchor": "x", "scaleratio": 1},
    )
    return fig


def joint_deviation_figure(
    joint_names: Sequence[str],
    deviations_deg: Mapping[str, Sequence[float]],
    threshold_deg: float = 1.0,
    title: str = "Solved minus Table I joint angle",
) -> go.Figure:
    """Grouped bar chart of per-joint deviations, one bar group per pose.

    Args:
        joint_names: joint names (x axis).
        deviations_deg: pose label to per-joint deviation [deg].
        threshold_deg: drawn as a band of +/- this value.
        title: figure title.
    """
    fig = go.Figure()
    for label, dev in deviations_deg.items():
        fig.add_trace(go.Bar(x=list(joint_names), y=[float(d) for d in dev], name=label))
    fig.add_hrect(y0=-threshold_deg, y1=threshold_deg, fillcolor="rgba(0,0,0,0.07)", line_width=0)
    fig.update_layout(
        title=title, template=TEMPLATE, height=420, barmode="group",
        margin={"l": 60, "r": 20, "t": 40, "b": 120},
        yaxis={"title": {"text": "difference [deg]"}}, xaxis={"tickangle": -60},
        legend={"orientation": "h", "y": 1.08},
    )
    return fig

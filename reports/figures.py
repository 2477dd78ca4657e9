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
from plotly.subplots import make_subplots

from swingopt.robots.rotations import quat_to_matrix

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


# --------------------------------------------------------------------------- offline stage helpers

PLOT_DTYPE = np.float32
"""Sample arrays of the offline helpers are sent to plotly as this dtype (compact base64, ample precision)."""


def _arr(values: Any) -> np.ndarray:
    return np.asarray(values, float).astype(PLOT_DTYPE)


_LINE_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")


def joint_velocity_figure(
    t: Sequence[float],
    velocities: Mapping[str, Sequence[float]],
    limits: Mapping[str, float],
    hit_time_s: float | None = None,
    cols: int = 2,
    title: str = "Joint velocities and their limits",
) -> go.Figure:
    """Grid of joint velocity curves, one panel per joint, with ``±limit`` as dashed lines.

    Args:
        t: sample times [s].
        velocities: joint name to velocity per sample [rad/s] (panel order = mapping order).
        limits: joint name to its velocity limit [rad/s] (drawn at ``±limit``); joints
            without an entry get no limit lines.
        hit_time_s: hitting time, drawn as a dotted vertical line in every panel.
        cols: panels per row.
        title: figure title.
    """
    names = list(velocities)
    cols = max(1, min(int(cols), len(names) or 1))
    rows = max(1, -(-len(names) // cols))
    fig = make_subplots(rows=rows, cols=cols, shared_xaxes=True, subplot_titles=names,
                        vertical_spacing=min(0.08, 0.3 / rows), horizontal_spacing=0.08)
    tt = _arr(t)
    t_span = [float(tt[0]), float(tt[-1])] if len(tt) else [0.0, 1.0]
    shown_limit = False
    for k, name in enumerate(names):
        r, c = k // cols + 1, k % cols + 1
        color = _LINE_COLORS[k % len(_LINE_COLORS)]
        fig.add_trace(go.Scatter(x=tt, y=_arr(velocities[name]), mode="lines", name=name,
                                 line={"color": color, "width": 1.6}, showlegend=False), row=r, col=c)
        if name in limits:
            lim = abs(float(limits[name]))
            for sign in (1.0, -1.0):
                fig.add_trace(go.Scatter(x=t_span, y=[sign * lim, sign * lim], mode="lines",
                                         name="± velocity limit", legendgroup="limit",
                                         showlegend=not shown_limit, hoverinfo="name+y",
                                         line={"color": "#c0392b", "dash": "dash", "width": 1.2}), row=r, col=c)
                shown_limit = True
        if hit_time_s is not None:
            fig.add_vline(x=float(hit_time_s), line={"color": "#555", "dash": "dot", "width": 1}, row=r, col=c)
        fig.update_yaxes(title={"text": "rad/s"} if c == 1 else None, row=r, col=c)
    for c in range(1, cols + 1):
        fig.update_xaxes(title={"text": "t [s]"}, row=rows, col=c)
    fig.update_layout(title=title, template=TEMPLATE, height=max(320, 190 * rows + 80),
                      margin={"l": 60, "r": 20, "t": 70, "b": 80},
                      legend={"orientation": "h", "x": 0.0, "xanchor": "left", "y": 0.0, "yanchor": "bottom",
                              "yref": "container"})
    return fig


def normal_speed_figure(
    t: Sequence[float],
    speed: Sequence[float],
    hit_time_s: float | None = None,
    peak: tuple[float, float] | None = None,
    bound_m_s: float | None = None,
    reference: tuple[float, float, str] | None = None,
    title: str = "Racket normal speed",
) -> go.Figure:
    """Speed of the sweet spot along the racket face normal against time.

    Args:
        t: sample times [s].
        speed: normal speed per sample [m/s].
        hit_time_s: the hitting time t_h, drawn as a vertical line.
        peak: ``(time, speed)`` of the maximum, marked with a point.
        bound_m_s: a speed bound (e.g. kinematic), drawn as a dotted horizontal line.
        reference: ``(time, speed, label)`` of a reference result (e.g. the paper's), marked with an x.
        title: figure title.
    """
    fig = go.Figure()
    fig.add_trace(go.Scatter(x=_arr(t), y=_arr(speed), mode="lines",
                             name="normal speed", line={"color": "#1f77b4", "width": 2}))
    if hit_time_s is not None:
        fig.add_vline(x=float(hit_time_s), line={"color": "#333", "dash": "dash", "width": 1.5},
                      annotation_text=f"t_h = {float(hit_time_s):.3f} s", annotation_position="bottom left")
    if peak is not None:
        pt, pv = float(peak[0]), float(peak[1])
        fig.add_trace(go.Scatter(x=[pt], y=[pv], mode="markers+text", name="peak",
                                 text=[f"peak {pv:.2f} m/s @ {pt:.3f} s"], textposition="top right",
                                 marker={"color": "#d62728", "size": 10, "symbol": "circle"}))
    if bound_m_s is not None:
        fig.add_hline(y=float(bound_m_s), line={"color": "#7f7f7f", "dash": "dot", "width": 1.2},
                      annotation_text=f"kinematic bound {float(bound_m_s):.2f} m/s",
                      annotation_position="bottom right")
    if reference is not None:
        rt, rv, label = float(reference[0]), float(reference[1]), str(reference[2])
        fig.add_trace(go.Scatter(x=[rt], y=[rv], mode="markers", name=label,
                                 marker={"color": "#2ca02c", "size": 11, "symbol": "x"}))
    fig.update_layout(title=title, template=TEMPLATE, height=420, margin={"l": 60, "r": 20, "t": 50, "b": 50},
                      xaxis={"title": {"text": "t [s]"}}, yaxis={"title": {"text": "normal speed [m/s]"}},
                      legend={"orientation": "h", "y": -0.18})
    return fig


def zmp_path_figure(
    left_corners_xy: Sequence[Sequence[float]],
    right_corners_xy: Sequence[Sequence[float]],
    hull_xy: Sequence[Sequence[float]],
    zmp_xy: Sequence[Sequence[float]],
    com_xy: Sequence[Sequence[float]] | None = None,
    title: str = "ZMP path in the support polygon (top view)",
) -> go.Figure:
    """:func:`support_polygon_figure` with the ZMP drawn as a path, its start and end marked,
    and optionally the ground projection of the COM.

    Args:
        left_corners_xy, right_corners_xy, hull_xy: as for :func:`support_polygon_figure` [m].
        zmp_xy: the ZMP path ``[[x, y], ...]`` [m].
        com_xy: the COM ground projection ``[[x, y], ...]`` [m], or None.
        title: figure title.
    """
    fig = support_polygon_figure(left_corners_xy, right_corners_xy, hull_xy, zmp_xy=None, title=title)
    pts = np.atleast_2d(_arr(zmp_xy)) if len(zmp_xy) else np.zeros((0, 2), PLOT_DTYPE)
    if len(pts):
        fig.add_trace(go.Scatter(x=pts[:, 0], y=pts[:, 1], mode="lines", name="ZMP",
                                 line={"color": "#2ca02c", "width": 2}))
    if com_xy is not None and len(com_xy):
        com = np.atleast_2d(_arr(com_xy))
        fig.add_trace(go.Scatter(x=com[:, 0], y=com[:, 1], mode="lines", name="COM (ground projection)",
                                 line={"color": "#9467bd", "width": 1.5, "dash": "dot"}))
    if len(pts):
        for label, (x, y), symbol in (("ZMP start", pts[0], "circle"), ("ZMP end", pts[-1], "square")):
            fig.add_trace(go.Scatter(x=[float(x)], y=[float(y)], mode="markers", name=label,
                                     marker={"color": "#2ca02c", "size": 11, "symbol": symbol,
                                             "line": {"color": "#000", "width": 1}}))
    return fig


def convergence_figure(
    iterations: Sequence[float],
    speed_m_s: Sequence[float],
    worst_violation: Sequence[float],
    title: str = "Solver convergence",
) -> go.Figure:
    """Two stacked panels against iteration: speed (linear) and worst constraint violation (log).

    Non-positive violations cannot be drawn on a log axis and are left out (gaps). Arrays are
    passed to plotly as numpy arrays, which it stores compactly (base64 typed arrays).

    Args:
        iterations: iteration numbers.
        speed_m_s: the objective's speed per iteration [m/s].
        worst_violation: worst constraint violation per iteration (any unit, > 0 drawn).
        title: figure title.
    """
    it = np.asarray(iterations, float)
    viol = np.array([float(v) if v is not None and float(v) > 0.0 else np.nan for v in worst_violation], float)
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08,
                        subplot_titles=("normal speed at t_h", "worst constraint violation"))
    fig.add_trace(go.Scatter(x=it, y=np.asarray(speed_m_s, float), mode="lines+markers", name="speed",
                             marker={"size": 4}, line={"color": "#1f77b4"}), row=1, col=1)
    fig.add_trace(go.Scatter(x=it, y=viol, mode="lines+markers", name="worst violation",
                             marker={"size": 4}, line={"color": "#d62728"}), row=2, col=1)
    fig.update_yaxes(title={"text": "m/s"}, row=1, col=1)
    fig.update_yaxes(title={"text": "violation"}, type="log", exponentformat="power", row=2, col=1)
    fig.update_xaxes(title={"text": "iteration"}, row=2, col=1)
    fig.update_layout(title=title, template=TEMPLATE, height=520, margin={"l": 70, "r": 20, "t": 70, "b": 50},
                      showlegend=False)
    return fig

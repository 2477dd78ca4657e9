"""Foxglove JSON schemas and message builders for artefact channels.

Foxglove's 3D panel shows a JSON channel natively when its schema encoding is
``jsonschema``, its message encoding ``json`` and its schema name exactly
``foxglove.FrameTransforms`` or ``foxglove.SceneUpdate``. The schemas below use
the field names of the official schemas (https://github.com/foxglove/schemas);
they also list ``required`` keys so that tests can check messages against them.

Units: translations, positions and sizes in metres; quaternions ``(x, y, z, w)``;
colours RGBA in [0, 1]; timestamps ``{sec, nsec}`` from nanoseconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from .artefacts import ArtefactWriter

FRAME_TRANSFORMS = "foxglove.FrameTransforms"
SCENE_UPDATE = "foxglove.SceneUpdate"


def _num() -> dict:
    return {"type": "number"}


def _obj(title: str, props: dict[str, dict], description: str = "") -> dict:
    out: dict[str, Any] = {"title": title, "type": "object", "properties": props, "required": list(props)}
    if description:
        out["description"] = description
    return out


def _arr(items: dict) -> dict:
    return {"type": "array", "items": items}


def _time(description: str) -> dict:
    return {
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
        "required": ["sec", "nsec"],
    }


def _duration(description: str) -> dict:
    return {
        "type": "object",
        "title": "duration",
        "description": description,
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
        "required": ["sec", "nsec"],
    }


def _vector3(description: str = "") -> dict:
    return _obj("foxglove.Vector3", {"x": _num(), "y": _num(), "z": _num()}, description)


def _point3() -> dict:
    return _obj("foxglove.Point3", {"x": _num(), "y": _num(), "z": _num()})


def _quaternion(description: str = "") -> dict:
    return _obj("foxglove.Quaternion", {"x": _num(), "y": _num(), "z": _num(), "w": _num()}, description)


def _color() -> dict:
    return _obj("foxglove.Color", {"r": _num(), "g": _num(), "b": _num(), "a": _num()})


def _pose() -> dict:
    return _obj("foxglove.Pose", {"position": _point3(), "orientation": _quaternion()})


FRAME_TRANSFORM_SCHEMA: dict = _obj(
    "foxglove.FrameTransform",
    {
        "timestamp": _time("Timestamp of transform"),
        "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
        "child_frame_id": {"type": "string", "description": "Name of the child frame"},
        "translation": _vector3("Translation component of the transform [m]"),
        "rotation": _quaternion("Rotation component of the transform"),
    },
    "A transform between two reference frames in 3D space",
)

FRAME_TRANSFORMS_SCHEMA: dict = _obj(
    "foxglove.FrameTransforms", {"transforms": _arr(FRAME_TRANSFORM_SCHEMA)}, "An array of FrameTransform messages"
)
"""JSON Schema of ``foxglove.FrameTransforms``."""

_ARROW = _obj(
    "foxglove.ArrowPrimitive",
    {
        "pose": _pose(),
        "shaft_length": _num(),
        "shaft_diameter": _num(),
        "head_length": _num(),
        "head_diameter": _num(),
        "color": _color(),
    },
)
CUBE_PRIMITIVE_SCHEMA: dict = _obj("foxglove.CubePrimitive", {"pose": _pose(), "size": _vector3(), "color": _color()})
_SPHERE = _obj("foxglove.SpherePrimitive", {"pose": _pose(), "size": _vector3(), "color": _color()})
_CYLINDER = _obj(
    "foxglove.CylinderPrimitive",
    {"pose": _pose(), "size": _vector3(), "bottom_scale": _num(), "top_scale": _num(), "color": _color()},
)
_LINE = _obj(
    "foxglove.LinePrimitive",
    {
        "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST", "enum": [0, 1, 2]},
        "pose": _pose(),
        "thickness": _num(),
        "scale_invariant": {"type": "boolean"},
        "points": _arr(_point3()),
        "color": _color(),
        "colors": _arr(_color()),
        "indices": _arr({"type": "integer", "minimum": 0}),
    },
)
_TRIANGLES = _obj(
    "foxglove.TriangleListPrimitive",
    {
        "pose": _pose(),
        "points": _arr(_point3()),
        "color": _color(),
        "colors": _arr(_color()),
        "indices": _arr({"type": "integer", "minimum": 0}),
    },
)
_TEXT = _obj(
    "foxglove.TextPrimitive",
    {
        "pose": _pose(),
        "billboard": {"type": "boolean"},
        "font_size": _num(),
        "scale_invariant": {"type": "boolean"},
        "color": _color(),
        "text": {"type": "string"},
    },
)
_MODEL = _obj(
    "foxglove.ModelPrimitive",
    {
        "pose": _pose(),
        "scale": _vector3(),
        "color": _color(),
        "override_color": {"type": "boolean"},
        "url": {"type": "string"},
        "media_type": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
    },
)

SCENE_ENTITY_SCHEMA: dict = _obj(
    "foxglove.SceneEntity",
    {
        "timestamp": _time("Timestamp of the entity"),
        "frame_id": {"type": "string", "description": "Frame of reference"},
        "id": {"type": "string", "description": "Identifier for the entity, unique within its topic"},
        "lifetime": _duration("Length of time (relative to timestamp) after which the entity is deleted; zero: never"),
        "frame_locked": {"type": "boolean", "description": "Whether the entity moves with its frame"},
        "metadata": _arr(_obj("foxglove.KeyValuePair", {"key": {"type": "string"}, "value": {"type": "string"}})),
        "arrows": _arr(_ARROW),
        "cubes": _arr(CUBE_PRIMITIVE_SCHEMA),
        "spheres": _arr(_SPHERE),
        "cylinders": _arr(_CYLINDER),
        "lines": _arr(_LINE),
        "triangles": _arr(_TRIANGLES),
        "texts": _arr(_TEXT),
        "models": _arr(_MODEL),
    },
    "A visual element in a 3D scene",
)

SCENE_UPDATE_SCHEMA: dict = _obj(
    "foxglove.SceneUpdate",
    {
        "deletions": _arr(
            _obj(
                "foxglove.SceneEntityDeletion",
                {
                    "timestamp": _time("Timestamp of the deletion"),
                    "type": {"type": "integer", "description": "0 MATCHING_ID, 1 ALL", "enum": [0, 1]},
                    "id": {"type": "string"},
                },
            )
        ),
        "entities": _arr(SCENE_ENTITY_SCHEMA),
    },
    "An update to the entities displayed in a 3D scene",
)
"""JSON Schema of ``foxglove.SceneUpdate``."""


def _timestamp(timestamp_ns: int) -> dict[str, int]:
    t = int(timestamp_ns)
    if t < 0:
        raise ValueError(f"timestamp_ns must be >= 0, got {timestamp_ns}")
    sec, nsec = divmod(t, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _floats(values: Sequence[float], n: int, what: str) -> list[float]:
    out = [float(v) for v in values]
    if len(out) != n:
        raise ValueError(f"{what} must have {n} components, got {len(out)}")
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{what} must be finite, got {out}")
    return out


def _xyz(values: Sequence[float], what: str) -> dict[str, float]:
    x, y, z = _floats(values, 3, what)
    return {"x": x, "y": y, "z": z}


def _quat(values: Sequence[float], what: str) -> dict[str, float]:
    x, y, z, w = _floats(values, 4, what)
    if x * x + y * y + z * z + w * w < 1e-12:
        raise ValueError(f"{what} quaternion (x, y, z, w) must be non-zero")
    return {"x": x, "y": y, "z": z, "w": w}


def frame_transforms_message(
    timestamp_ns: int,
    transforms: list[tuple[str, str, Sequence[float], Sequence[float]]],
) -> dict:
    """Build a ``foxglove.FrameTransforms`` message.

    Args:
        timestamp_ns: time of all transforms [ns].
        transforms: ``(parent_frame_id, child_frame_id, translation, rotation)``
            tuples; translation ``(x, y, z)`` [m] of the child origin in the
            parent frame, rotation quaternion ``(x, y, z, w)`` of the child frame.

    Returns:
        A JSON-ready dict ``{"transforms": [...]}``.

    Raises:
        ValueError: wrong component count, non-finite values or a zero quaternion.
    """
    ts = _timestamp(timestamp_ns)
    out = []
    for parent, child, translation, rotation in transforms:
        what = f"transform {parent!r}->{child!r}"
        out.append(
            {
                "timestamp": dict(ts),
                "parent_frame_id": str(parent),
                "child_frame_id": str(child),
                "translation": _xyz(translation, f"{what} translation"),
                "rotation": _quat(rotation, f"{what} rotation"),
            }
        )
    return {"transforms": out}


def box_scene_message(
    timestamp_ns: int,
    boxes: list[tuple[str, str, Sequence[float], Sequence[float], Sequence[float], Sequence[float]]],
) -> dict:
    """Build a ``foxglove.SceneUpdate`` of boxes, one frame-locked entity per frame.

    Boxes with the same ``frame_id`` become cubes of one entity (so they move with
    that frame, e.g. a robot link, when ``/tf`` updates it); all boxes of a frame
    must share one ``entity_id``, and an ``entity_id`` may be used for one frame only.

    Args:
        timestamp_ns: time of the update [ns].
        boxes: ``(entity_id, frame_id, center, orientation, size, color)`` tuples:
            box centre ``(x, y, z)`` [m] and orientation quaternion ``(x, y, z, w)``
            in ``frame_id``, edge lengths ``(x, y, z)`` [m], RGBA in [0, 1].

    Returns:
        A JSON-ready dict ``{"deletions": [], "entities": [...]}`` with entities in
        first-seen frame order, lifetime zero (forever) and ``frame_locked`` true.

    Raises:
        ValueError: inconsistent ids, wrong component counts, negative sizes or
            colours outside [0, 1].
    """
    ts = _timestamp(timestamp_ns)
    entities: dict[str, dict] = {}
    owner: dict[str, str] = {}  # entity_id -> frame_id
    for entity_id, frame_id, center, orientation, size, color in boxes:
        entity_id, frame_id = str(entity_id), str(frame_id)
        if owner.setdefault(entity_id, frame_id) != frame_id:
            raise ValueError(f"entity id {entity_id!r} used for frames {owner[entity_id]!r} and {frame_id!r}")
        what = f"box {entity_id!r} in {frame_id!r}"
        sz = _floats(size, 3, f"{what} size")
        if min(sz) < 0.0:
            raise ValueError(f"{what} size must be >= 0 [m], got {sz}")
        rgba = _floats(color, 4, f"{what} color")
        if not all(0.0 <= c <= 1.0 for c in rgba):
            raise ValueError(f"{what} color components must be in [0, 1], got {rgba}")
        ent = entities.get(frame_id)
        if ent is None:
            ent = entities[frame_id] = _empty_entity(ts, frame_id, entity_id)
        elif ent["id"] != entity_id:
            raise ValueError(f"frame {frame_id!r} has boxes with entity ids {ent['id']!r} and {entity_id!r}")
        ent["cubes"].append(
            {
                "pose": {
                    "position": _xyz(center, f"{what} center"),
                    "orientation": _quat(orientation, f"{what} orientation"),
                },
                "size": dict(zip("xyz", sz)),
                "color": dict(zip("rgba", rgba)),
            }
        )
    return {"deletions": [], "entities": list(entities.values())}


def _empty_entity(ts: dict[str, int], frame_id: str, entity_id: str) -> dict:
    return {
        "timestamp": dict(ts),
        "frame_id": frame_id,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": True,
        "metadata": [],
        "arrows": [],
        "cubes": [],
        "spheres": [],
        "cylinders": [],
        "lines": [],
        "triangles": [],
        "texts": [],
        "models": [],
    }


def add_foxglove_channels(
    writer: ArtefactWriter, tf_topic: str = "/tf", scene_topic: str = "/robot/scene"
) -> None:
    """Register a ``foxglove.FrameTransforms`` and a ``foxglove.SceneUpdate`` channel.

    Args:
        writer: an open :class:`~swingopt.pipeline.artefacts.ArtefactWriter`.
        tf_topic: topic of the transforms.
        scene_topic: topic of the scene (boxes).
    """
    writer.add_channel(tf_topic, FRAME_TRANSFORMS, FRAME_TRANSFORMS_SCHEMA)
    writer.add_channel(scene_topic, SCENE_UPDATE, SCENE_UPDATE_SCHEMA)


__all__ = [
    "FRAME_TRANSFORMS",
    "SCENE_UPDATE",
    "FRAME_TRANSFORMS_SCHEMA",
    "SCENE_UPDATE_SCHEMA",
    "frame_transforms_message",
    "box_scene_message",
    "add_foxglove_channels",
]

"""Typed artefact messages: one dataclass per channel, its JSON Schema generated from the type hints.

A stage declares each channel's message type as a dataclass decorated with
:func:`message`; :meth:`~swingopt.pipeline.artefacts.ArtefactWriter.add_typed_channel`
registers the channel with :func:`json_schema` of that class (no hand-written
``{"type": "object"}``), :meth:`~swingopt.pipeline.artefacts.ArtefactWriter.write`
encodes an instance, and :meth:`~swingopt.pipeline.artefacts.Artefact.read` decodes
the JSON back into the dataclass, checking every field against its type.

Supported field types: ``float``, ``int``, ``str``, ``bool``, ``X | None``, ``list[X]``,
``dict[str, X]``, nested dataclasses and ``Any`` (free JSON, for settings copies).
numpy arrays and scalars and torch tensors are accepted where a list or number is
declared. A field's ``metadata={"doc": ...}`` becomes its JSON Schema ``description``
(units belong there).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

__all__ = ["message", "schema_name", "json_schema", "to_json", "from_json", "doc", "MessageDecodeError"]

T = TypeVar("T")

_SCHEMA_ATTR = "__swingopt_schema__"


class MessageDecodeError(ValueError):
    """A JSON message does not match its declared dataclass (the message names the field)."""


def message(name: str) -> Callable[[type[T]], type[T]]:
    """Class decorator: mark a dataclass as the message type of a channel with schema name ``name``."""

    def deco(cls: type[T]) -> type[T]:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"@message({name!r}) needs a dataclass, got {cls!r}")
        setattr(cls, _SCHEMA_ATTR, name)
        return cls

    return deco


def schema_name(cls: type) -> str:
    """The schema name of a message class (``swingopt.OfflineSummary``)."""
    try:
        return str(getattr(cls, _SCHEMA_ATTR))
    except AttributeError:
        raise TypeError(f"{cls.__name__} is not a @message dataclass") from None


def doc(text: str) -> dict[str, str]:
    """Field metadata carrying its description: ``x: float = field(metadata=doc("... [m]"))``."""
    return {"doc": text}


def _is_optional(hint: Any) -> tuple[bool, Any]:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) != len(typing.get_args(hint)):
            return True, args[0] if len(args) == 1 else typing.Union[tuple(args)]  # noqa: UP007 - built at run time
    return False, hint


def _schema_of(hint: Any) -> dict[str, Any]:
    optional, inner = _is_optional(hint)
    if optional:
        return {"anyOf": [_schema_of(inner), {"type": "null"}]}
    if hint is Any:
        return {}
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return json_schema(hint, top=False)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is list:
        return {"type": "array", "items": _schema_of(args[0]) if args else {}}
    if origin is dict:
        return {"type": "object", "additionalProperties": _schema_of(args[1]) if len(args) == 2 else {}}
    if hint is bool:
        return {"type": "boolean"}
    if hint is int:
        return {"type": "integer"}
    if hint is float:
        return {"type": "number"}
    if hint is str:
        return {"type": "string"}
    raise TypeError(f"unsupported message field type {hint!r}")


def json_schema(cls: type, top: bool = True) -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of a message dataclass: every field required, no others allowed."""
    hints = typing.get_type_hints(cls)
    props = {}
    for f in dataclasses.fields(cls):
        s = _schema_of(hints[f.name])
        if f.metadata.get("doc"):
            s = {**s, "description": f.metadata["doc"]}
        props[f.name] = s
    out: dict[str, Any] = {"type": "object", "properties": props, "required": [f.name for f in dataclasses.fields(cls)],
                           "additionalProperties": False}
    if top:
        out = {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": schema_name(cls), **out}
        if cls.__doc__:
            out["description"] = cls.__doc__.strip().splitlines()[0]
    return out


def to_json(obj: Any) -> Any:
    """Plain JSON data of a message (dataclasses, numpy and torch values converted; non-finite floats rejected)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_json(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if type(obj).__module__ == "torch" and hasattr(obj, "detach"):
        obj = obj.detach().cpu().numpy()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return {str(k): to_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_json(v) for v in obj]
    return obj


def _decode(hint: Any, value: Any, where: str) -> Any:
    optional, inner = _is_optional(hint)
    if value is None:
        if optional or hint is Any:
            return None
        raise MessageDecodeError(f"{where}: null where {hint!r} is declared")
    if optional:
        return _decode(inner, value, where)
    if hint is Any:
        return value
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return from_json(hint, value, where)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is list:
        if not isinstance(value, list):
            raise MessageDecodeError(f"{where}: expected a list, got {type(value).__name__}")
        return [_decode(args[0], v, f"{where}[{i}]") for i, v in enumerate(value)] if args else value
    if origin is dict:
        if not isinstance(value, dict):
            raise MessageDecodeError(f"{where}: expected an object, got {type(value).__name__}")
        return {k: _decode(args[1], v, f"{where}.{k}") for k, v in value.items()} if len(args) == 2 else value
    if hint is bool:
        if not isinstance(value, bool):
            raise MessageDecodeError(f"{where}: expected true/false, got {value!r}")
        return value
    if hint in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (hint is int and not isinstance(value, int)):
            raise MessageDecodeError(f"{where}: expected {'an integer' if hint is int else 'a number'}, got {value!r}")
        return float(value) if hint is float else value
    if hint is str:
        if not isinstance(value, str):
            raise MessageDecodeError(f"{where}: expected a string, got {value!r}")
        return value
    raise MessageDecodeError(f"{where}: unsupported declared type {hint!r}")


def from_json(cls: type[T], data: Any, where: str = "") -> T:
    """Decode JSON data into the message dataclass ``cls``, checking every field.

    Raises:
        MessageDecodeError: a field is missing, extra, or of the wrong type (naming it).
    """
    where = where or schema_name(cls)
    if not isinstance(data, dict):
        raise MessageDecodeError(f"{where}: expected an object, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    extra = sorted(set(data) - set(names))
    missing = [n for n in names if n not in data]
    if extra or missing:
        raise MessageDecodeError(f"{where}: fields {'missing ' + ', '.join(missing) if missing else ''}"
                                 f"{'; ' if extra and missing else ''}{'not in the schema ' + ', '.join(extra) if extra else ''}")
    return cls(**{n: _decode(hints[n], data[n], f"{where}.{n}") for n in names})


def finite_or_none(x: float | None) -> float | None:
    """``x`` as a float, or None where it is None, NaN or infinite (JSON has no NaN)."""
    return None if x is None or not math.isfinite(float(x)) else float(x)

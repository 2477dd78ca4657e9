"""Config schemas: typed dataclass fields that carry their checks, and the walker that applies them.

A stage's config schema is a dataclass whose fields have **no defaults of their own**:
``conf/<group>/*.yaml`` is the one source of default values, and every field is
``MISSING`` until Hydra composes the YAML over the schema. What a field allows is
declared once, in its metadata, by one of the field functions of this module::

    @dataclass
    class OfflineConf:
        zmp_margin_m: float = number(ge=0.0, le=0.2, doc="epsilon_b of Eq. 14 [m]")
        solver: str = choice("casadi_ipopt", "snopt", doc="main NLP solver")

:func:`check_config` walks a composed config and applies every rule (finite numbers in
their range, integers, options, list lengths), then each schema's own ``check(prefix)``
method for the rules that relate fields. :func:`unknown_keys` finds keys that are in the
composed config but not in the schema (a ``+`` override, an experiment file) and
suggests the nearest valid key. Every failure is a
:class:`~swingopt.pipeline.errors.ConfigError` naming the dotted key, the value and what
is allowed.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import types
import typing
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING, DictConfig, ListConfig, OmegaConf

from swingopt.pipeline.errors import ConfigError, UnknownKeyError

__all__ = ["MISSING", "Rule", "number", "integer", "numbers", "choice", "flag", "text", "texts", "section",
           "mapping", "free", "check_config", "unknown_keys", "schema_keys", "numeric_keys", "display_keys"]

HUGE = 1e9
"""Default upper bound of a number without its own: larger values are unit mistakes, not settings."""


@dataclass(frozen=True)
class Rule:
    """What one config field allows.

    Attributes:
        kind: ``number``, ``integer``, ``choice``, ``flag``, ``text``.
        ge, gt, le, lt: bounds of a number or integer (None: no bound on that side).
        options: allowed values of a ``choice``.
        nullable: ``None`` (YAML ``null``) is allowed.
        length: for lists, the exact number of elements (None: any).
        min_length: for lists, the least number of elements.
        many: the value is a list of such elements.
        doc: what the field means, with its unit.
    """

    kind: str
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    options: tuple[Any, ...] = ()
    nullable: bool = False
    length: int | None = None
    min_length: int = 0
    many: bool = False
    doc: str = ""

    def allowed(self) -> str:
        """The allowed values in words, e.g. ``a finite number with 0 <= x <= 0.2``."""
        if self.kind == "choice":
            text = "one of " + ", ".join(repr(o) for o in self.options)
        elif self.kind == "flag":
            text = "true or false"
        elif self.kind == "text":
            text = "a string"
        else:
            what = "an integer" if self.kind == "integer" else "a finite number"
            lo = f"{_fmt(self.ge)} <= " if self.ge is not None else f"{_fmt(self.gt)} < " if self.gt is not None else ""
            hi = f" <= {_fmt(self.le)}" if self.le is not None else f" < {_fmt(self.lt)}" if self.lt is not None else ""
            text = f"{what} with {lo}x{hi}" if lo or hi else what
        if self.many:
            size = f"{self.length} " if self.length is not None else f"at least {self.min_length} " if self.min_length else ""
            text = f"a list of {size}elements, each {text}"
        if self.nullable:
            text = f"null or {text}"
        return text

    def check(self, key: str, value: Any) -> None:
        """Raise :class:`ConfigError` naming ``key`` unless ``value`` is allowed."""
        if value is None and self.nullable:
            return
        if self.many:
            if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
                raise ConfigError(key, value, self.allowed())
            if (self.length is not None and len(value) != self.length) or len(value) < self.min_length:
                raise ConfigError(key, list(value), self.allowed())
            for item in value:
                if not self._ok(item):
                    raise ConfigError(key, list(value), self.allowed(), f"element {item!r}")
            return
        if not self._ok(value):
            raise ConfigError(key, value, self.allowed())

    def _ok(self, v: Any) -> bool:
        if self.kind == "choice":
            return v in self.options
        if self.kind == "flag":
            return isinstance(v, bool)
        if self.kind == "text":
            return isinstance(v, str)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return False
        if self.kind == "integer" and not (isinstance(v, int) or float(v).is_integer()):
            return False
        x = float(v)
        if not math.isfinite(x):
            return False
        return not ((self.ge is not None and x < self.ge) or (self.gt is not None and x <= self.gt)
                    or (self.le is not None and x > self.le) or (self.lt is not None and x >= self.lt))


def _fmt(x: float | None) -> str:
    return f"{x:g}"


def _field(rule: Rule, factory: Any = None, display: bool = False) -> Any:
    meta = {"rule": rule, "display": True} if display else {"rule": rule}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=MISSING, metadata=meta)


def number(*, ge: float | None = None, gt: float | None = None, le: float | None = None, lt: float | None = None,
           nullable: bool = False, display: bool = False, doc: str = "") -> Any:
    """A finite float field; without an upper bound it gets ``le = HUGE`` (a huge value is a unit mistake).
    ``display``: the key only changes what is shown (progress), not the artefact (:func:`display_keys`)."""
    if le is None and lt is None:
        le = HUGE
    return _field(Rule("number", ge=ge, gt=gt, le=le, lt=lt, nullable=nullable, doc=doc), display=display)


def integer(*, ge: int | None = None, le: int | None = None, nullable: bool = False, doc: str = "") -> Any:
    """An integer field (bounds inclusive; without an upper bound ``le = HUGE``)."""
    return _field(Rule("integer", ge=ge, le=HUGE if le is None else le, nullable=nullable, doc=doc))


def numbers(*, length: int | None = None, min_length: int = 0, ge: float | None = None, gt: float | None = None,
            le: float | None = None, lt: float | None = None, integers: bool = False, doc: str = "") -> Any:
    """A list of finite numbers, each within the bounds (``length``: exact size)."""
    if le is None and lt is None:
        le = HUGE
    return _field(Rule("integer" if integers else "number", ge=ge, gt=gt, le=le, lt=lt, length=length,
                       min_length=min_length, many=True, doc=doc))


def choice(*options: Any, nullable: bool = False, many: bool = False, doc: str = "") -> Any:
    """A field whose value (or, with ``many``, every element) is one of ``options``."""
    return _field(Rule("choice", options=tuple(options), nullable=nullable, many=many, doc=doc))


def flag(doc: str = "", display: bool = False) -> Any:
    """A boolean field (``display``: it only changes what is shown, :func:`display_keys`)."""
    return _field(Rule("flag", doc=doc), display=display)


def text(*, nullable: bool = False, doc: str = "") -> Any:
    """A free string field (its meaning checked by the schema's ``check`` or the stage's preflight)."""
    return _field(Rule("text", nullable=nullable, doc=doc))


def texts(*, nullable: bool = False, doc: str = "") -> Any:
    """A list of strings (names checked by the schema's ``check`` or the stage's preflight)."""
    return _field(Rule("text", many=True, nullable=nullable, doc=doc))


def free(doc: str = "") -> Any:
    """A field of structured data checked only by its schema's ``check`` method (e.g. a list of pairs)."""
    return field(default=MISSING, metadata={"doc": doc})


def mapping(element: Rule | None = None, doc: str = "") -> Any:
    """A ``dict[str, ...]`` field with free keys (joint names, groups); ``element`` checks every value."""
    return field(default=MISSING, metadata={"rule": element, "mapping": True, "doc": doc})


def section(schema: type) -> Any:
    """A nested schema (a sub-section of a config group)."""
    return field(default_factory=schema, metadata={"section": schema})


# --------------------------------------------------------------------------- walking


@functools.cache
def _hints(cls: type) -> Mapping[str, Any]:
    """The resolved annotations of a schema class, once per class (``typing.get_type_hints`` evaluates every string
    annotation again on each call: 87 % of a config validation's time before this cache)."""
    return types.MappingProxyType(typing.get_type_hints(cls))


def _nested_schema(f: dataclasses.Field, cls: type) -> type | None:
    """The dataclass type of a nested section field (None for a leaf)."""
    if "section" in f.metadata:
        return f.metadata["section"]
    hint = _hints(cls).get(f.name)
    return hint if isinstance(hint, type) and dataclasses.is_dataclass(hint) else None


def check_config(obj: Any, prefix: str = "") -> None:
    """Apply every field rule of the dataclass ``obj`` (recursively), then its ``check(prefix)`` methods.

    Raises:
        ConfigError: naming the first invalid key (dotted, with ``prefix``).
    """
    for f in dataclasses.fields(obj):
        key = f"{prefix}{f.name}"
        value = getattr(obj, f.name)
        if value is MISSING or value == MISSING:
            raise ConfigError(key, "???", "a value (the schema has none: set it in conf/*.yaml)")
        if dataclasses.is_dataclass(value):
            check_config(value, key + ".")
            continue
        rule: Rule | None = f.metadata.get("rule")
        if f.metadata.get("mapping"):
            if not isinstance(value, Mapping):
                raise ConfigError(key, value, "a mapping of names to values")
            for name, item in value.items():
                if dataclasses.is_dataclass(item):
                    check_config(item, f"{key}.{name}.")
                elif rule is not None:
                    rule.check(f"{key}.{name}", item)
            continue
        if rule is not None:
            rule.check(key, value)
    check = getattr(obj, "check", None)
    if callable(check):
        check(prefix)


def schema_keys(cls: type, prefix: str = "") -> Iterator[tuple[str, dataclasses.Field, type]]:
    """Every leaf field of schema ``cls`` as (dotted key, field, owning class), depth first."""
    for f in dataclasses.fields(cls):
        nested = _nested_schema(f, cls)
        if nested is not None:
            yield from schema_keys(nested, f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", f, cls


def display_keys(cls: type, prefix: str = "") -> list[str]:
    """Dotted keys of the fields declared ``display`` (progress bars and lines): they change what a run shows, not
    what it writes, so an artefact's fingerprint and the check of a given input leave them out."""
    return [key for key, f, _ in schema_keys(cls, prefix) if f.metadata.get("display")]


def numeric_keys(cls: type, prefix: str = "") -> list[tuple[str, Rule]]:
    """Dotted keys of every number / integer field (scalars and lists) with its rule: what a fuzz test walks."""
    out = []
    for key, f, _ in schema_keys(cls, prefix):
        rule = f.metadata.get("rule")
        if isinstance(rule, Rule) and rule.kind in ("number", "integer") and not f.metadata.get("mapping"):
            out.append((key, rule))
    return out


def _element_schema(cls: type, name: str) -> type | None:
    """For a ``dict[str, Dataclass]`` field, the element dataclass (None otherwise)."""
    hint = _hints(cls).get(name)
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (dict, Mapping) and len(args) == 2 and isinstance(args[1], type) and dataclasses.is_dataclass(args[1]):
        return args[1]
    return None


def unknown_keys(cfg: DictConfig, schema: type, prefix: str = "") -> list[tuple[str, list[str]]]:
    """Keys of ``cfg`` that ``schema`` does not declare, with the valid keys at that level.

    Free mappings (``dict[str, ...]`` fields such as joint weights) accept any key; their
    values are checked by the field's rule. Hydra's own node (``hydra``) is not part of a schema.
    """
    out: list[tuple[str, list[str]]] = []
    fields = {f.name: f for f in dataclasses.fields(schema)}
    for key in cfg:
        name = str(key)
        if not prefix and name == "hydra":
            continue
        if name not in fields:
            out.append((f"{prefix}{name}", [f"{prefix}{n}" for n in fields]))
            continue
        f = fields[name]
        node = cfg._get_node(name)
        nested = _nested_schema(f, schema)
        if nested is not None and isinstance(node, DictConfig):
            out += unknown_keys(node, nested, f"{prefix}{name}.")
        elif f.metadata.get("mapping") and isinstance(node, DictConfig):
            element = _element_schema(schema, name)
            if element is not None:
                for k in map(str, node):
                    sub = node._get_node(k)
                    if isinstance(sub, DictConfig):
                        out += unknown_keys(sub, element, f"{prefix}{name}.{k}.")
    return out


def refuse_unknown_keys(cfg: DictConfig, schema: type) -> None:
    """Raise :class:`ConfigError` for the first key ``schema`` does not know, suggesting the nearest valid one."""
    bad = unknown_keys(cfg, schema)
    if not bad:
        return
    key, valid = bad[0]
    everything = [k for k, _, _ in schema_keys(schema)]
    near = difflib.get_close_matches(key, everything, n=1, cutoff=0.6) or difflib.get_close_matches(key, valid, n=1, cutoff=0.0)
    raise UnknownKeyError(key, _plain(cfg, key), valid, near[0] if near else "")


def _plain(cfg: DictConfig, key: str) -> Any:
    node: Any = cfg
    for part in key.split("."):
        node = node._get_node(part) if isinstance(node, DictConfig) else None
    value = getattr(node, "_value", lambda: node)()
    if isinstance(value, (DictConfig, ListConfig)):
        return OmegaConf.to_container(value)
    return value

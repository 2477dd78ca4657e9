"""The stage registry: the stages and hooks installed, found through entry points.

A stage registers itself with one line in its package's ``pyproject.toml``::

    [project.entry-points."swingopt.stages"]
    offline = "swingopt.stages.offline:OfflineStage"

and a hook (a step after the stages, such as the HTML report) under ``swingopt.hooks``.
The framework (``pipeline/``) names no stage: the config schema, the stage order, the
``inputs`` keys and the report sections all come from this registry. Tests build a
registry of their own with :meth:`Registry.of`.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import dataclass
from importlib.metadata import entry_points

from swingopt.pipeline.errors import StageError
from swingopt.pipeline.schema import display_keys
from swingopt.pipeline.stage import Hook, Stage

STAGE_GROUP = "swingopt.stages"
"""Entry-point group of the stages."""

HOOK_GROUP = "swingopt.hooks"
"""Entry-point group of the hooks run after the stages."""


@dataclass(frozen=True)
class Registry:
    """Installed stages and hooks.

    Attributes:
        stages: stage classes by name, in data-flow order (every stage after the ones it requires or runs after).
        hooks: hook classes by name.
    """

    stages: dict[str, type[Stage]]
    hooks: dict[str, type[Hook]]

    @classmethod
    def of(cls, stages: Iterable[type[Stage]], hooks: Iterable[type[Hook]] = ()) -> Registry:
        """A registry of the given classes (data-flow order: topological over ``requires`` and ``after``, ties by name).

        Raises:
            StageError: two stages with one name, a stage requiring an unknown stage, or a cycle.
        """
        by_name: dict[str, type[Stage]] = {}
        for s in stages:
            if s.name in by_name and by_name[s.name] is not s:
                raise StageError(s.name, f"is registered twice ({by_name[s.name].__module__} and {s.__module__})")
            by_name[s.name] = s
        for s in by_name.values():
            for dep in s.requires:
                if dep not in by_name:
                    raise StageError(s.name, f"requires unknown stage {dep!r}", sorted(by_name))
        order: list[str] = []
        visiting: set[str] = set()

        def visit(name: str) -> None:
            if name in order:
                return
            if name in visiting:
                raise StageError(name, "is part of a dependency cycle")
            visiting.add(name)
            stage = by_name[name]
            for dep in sorted(set(stage.requires) | {a for a in stage.after if a in by_name}):
                visit(dep)
            visiting.discard(name)
            order.append(name)

        for name in sorted(by_name):
            visit(name)
        return cls({n: by_name[n] for n in order}, {h.name: h for h in hooks})

    def order(self) -> tuple[str, ...]:
        """Stage names in data-flow order."""
        return tuple(self.stages)

    def groups(self) -> dict[str, type]:
        """Config group -> schema of every stage and hook that has one.

        Raises:
            StageError: two components claim one config group.
        """
        out: dict[str, type] = {}
        owner: dict[str, str] = {}
        for comp in [*self.stages.values(), *self.hooks.values()]:
            if comp.config_group is None or comp.config_schema is None:
                continue
            if comp.config_group in out:
                raise StageError(comp.name, f"claims config group {comp.config_group!r} of {owner[comp.config_group]!r}")
            out[comp.config_group] = comp.config_schema
            owner[comp.config_group] = comp.name
        return out

    def display_keys(self) -> frozenset[str]:
        """Dotted keys (``group.key``) of every group's display-only fields (:func:`~swingopt.pipeline.schema.display_keys`)."""
        return frozenset(k for group, schema in self.groups().items() for k in display_keys(schema, f"{group}."))


def _load(group: str) -> list[type]:
    found = []
    for ep in sorted(entry_points(group=group), key=lambda e: e.name):
        obj = ep.load()
        if getattr(obj, "name", None) != ep.name:
            raise StageError(ep.name, f"entry point {ep.value!r} loads {obj!r}, whose name is {getattr(obj, 'name', None)!r}")
        found.append(obj)
    return found


@functools.lru_cache(maxsize=1)
def load_registry() -> Registry:
    """The installed registry (entry points of :data:`STAGE_GROUP` and :data:`HOOK_GROUP`), read once per process.

    Raises:
        StageError: no stage is installed, or the stages are inconsistent.
    """
    stages = _load(STAGE_GROUP)
    if not stages:
        raise StageError("*", f"no stage is installed (entry-point group {STAGE_GROUP!r}); reinstall: pip install -e .")
    return Registry.of(stages, _load(HOOK_GROUP))

"""docs/artefacts.md against the message dataclasses of the offline, validate, online, patterns and accuracy stages.

For each stage's ``CHANNELS``: the section ``### <stage>.mcap`` has one table row per channel, naming the channel's
schema and every field of its dataclass; every dataclass nested in a channel's message (a field of dataclass type, or a
list / optional / dict of one) defined in that stage's ``messages.py``, other than a channel's own message, has all
of its fields named in one table row or one paragraph of the section.
"""

from __future__ import annotations

import dataclasses
import importlib
import typing
from pathlib import Path

import pytest

from swingopt.pipeline.messages import schema_name

DOCS = Path(__file__).resolve().parents[1] / "docs" / "artefacts.md"
STAGES = ("offline", "validate", "online", "patterns", "accuracy")
NO_FIELD_CHECK = {"/validate/support", "/offline/support", "/patterns/support"}
"""Channels that reuse keypose's SupportPolygon: their rows say "as in keypose.mcap"."""


def _section(stage: str, text: str) -> str:
    start = text.index(f"### {stage}.mcap")
    end = text.find("\n### ", start + 1)
    return text[start:] if end < 0 else text[start:end]


def _rows(section: str, stage: str) -> dict[str, str]:
    return {line.split("|")[1].strip().strip("`"): line for line in section.splitlines() if line.startswith(f"| `/{stage}/")}


def _nested(cls: type, module: str) -> list[tuple[str, type]]:
    """(field name, dataclass) of every dataclass of ``module`` reachable from ``cls``'s fields, depth first."""
    out: list[tuple[str, type]] = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        todo, seen = [hints[f.name]], []
        while todo:
            t = todo.pop()
            todo += list(typing.get_args(t))
            if dataclasses.is_dataclass(t) and isinstance(t, type) and t.__module__ == module and t not in seen:
                seen.append(t)
        for t in seen:
            out.append((f.name, t))
            out += _nested(t, module)
    return out


def _undocumented(stage: str, text: str) -> list[str]:
    mod = importlib.import_module(f"swingopt.stages.{stage}.messages")
    section = _section(stage, text)
    rows = _rows(section, stage)
    blocks = [line for line in section.splitlines() if line.startswith("|")]
    blocks += [b for b in section.split("\n\n") if not b.lstrip().startswith("|")]
    problems = [f"{stage}: channels {sorted(set(mod.CHANNELS) ^ set(rows))} in only one of CHANNELS and the table"]
    if set(rows) == set(mod.CHANNELS):
        problems = []
    for topic, cls in mod.CHANNELS.items():
        row = rows.get(topic, "")
        if f"`{schema_name(cls)}`" not in row:
            problems.append(f"{topic}: schema {schema_name(cls)} not named")
        if topic in NO_FIELD_CHECK:
            continue
        problems += [f"{topic}: field {f.name}" for f in dataclasses.fields(cls) if f"`{f.name}`" not in row]
        for _, sub in dict.fromkeys(_nested(cls, mod.__name__)):
            if sub in mod.CHANNELS.values():  # a channel's message: its own row documents it
                continue
            missing = min(([f.name for f in dataclasses.fields(sub) if f"`{f.name}`" not in block] for block in blocks), key=len)
            problems += [f"{topic}: {sub.__name__}.{name}" for name in missing]
    return problems


@pytest.mark.parametrize("stage", STAGES)
def test_docs_name_every_channel_and_field_of_the_stage_messages(stage: str) -> None:
    problems = _undocumented(stage, DOCS.read_text())
    assert not problems, "\n".join(problems)


def test_the_check_sees_a_field_missing_from_the_docs() -> None:
    """Docs without a channel field, or without a field of a nested record, are reported (the check is not vacuous)."""
    text = DOCS.read_text()
    assert _undocumented("offline", text.replace("`refine_solver`", "refine solver")) == ["/offline/solver: field refine_solver"]
    online = _section("online", text)
    assert online.count("`ik_qp_max_s`") == 1  # named in the latency paragraph only
    assert _undocumented("online", text.replace("`ik_qp_max_s`", "ik_qp_max_s")) == [
        "/online/cases: LatencyFigures.ik_qp_max_s", "/online/sweep: LatencyFigures.ik_qp_max_s"]  # the sweep's cases

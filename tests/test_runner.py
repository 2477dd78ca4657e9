"""The runner on a small fake registry: order, cycles, given inputs, fingerprints, force, stale inputs, the run-dir lock."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any, ClassVar

import pytest

from swingopt.pipeline import runner
from swingopt.pipeline.artefacts import read_artefact, read_provenance
from swingopt.pipeline.errors import ArtefactError, ConfigError, StageError
from swingopt.pipeline.registry import Registry
from swingopt.pipeline.rundir import RunDirLock
from swingopt.pipeline.stage import Stage, StageContext

CALLS: list[str] = []


class _Writes(Stage):
    """Writes one message holding its group's value and what it read."""

    channels: ClassVar[dict[str, type]] = {}

    def run(self, ctx: StageContext, out: Any) -> None:
        CALLS.append(self.name)
        seen = {dep: read_artefact(p).first(f"/{dep}/v")["value"] for dep, p in ctx.inputs.items()}
        out.add_channel(f"/{self.name}/v", "test.V", {"type": "object"})
        out.write(f"/{self.name}/v", {"value": ctx.conf.groups.get(self.name, 0), "seen": seen}, 0)


class A(_Writes):
    name = "a"
    config_keys = ("groups.a",)


class B(_Writes):
    name = "b"
    requires = ("a",)
    config_keys = ("groups.b",)


class C(_Writes):
    name = "c"
    requires = ("b",)
    config_keys = ("groups.c",)


REG = Registry.of([C, A, B])


def _conf(stages=("c",), force=False, given=None, **groups: int) -> tuple[Any, dict[str, Any]]:
    vals = {"a": 1, "b": 2, "c": 3, **groups}
    conf = SimpleNamespace(stages=list(stages), force=force, groups=vals, inputs=SimpleNamespace(given=lambda: dict(given or {})))
    return conf, {"groups": dict(vals)}


def _run(tmp_path: Path, **kw: Any) -> dict[str, str]:
    CALLS.clear()
    conf, d = _conf(**kw)
    res = runner.run_stages(conf, d, tmp_path, REG)
    return {r.name: r.status for r in res.records}


def test_registry_orders_by_data_flow_and_refuses_cycles_and_unknown_requires() -> None:
    assert REG.order() == ("a", "b", "c")

    class Loop1(_Writes):
        name = "x"
        requires = ("y",)

    class Loop2(_Writes):
        name = "y"
        requires = ("x",)

    with pytest.raises(StageError, match="cycle"):
        Registry.of([Loop1, Loop2])

    class Orphan(_Writes):
        name = "z"
        requires = ("nope",)

    with pytest.raises(StageError, match="unknown stage 'nope'"):
        Registry.of([Orphan])


def test_plan_adds_what_a_stage_needs_and_skips_given_inputs() -> None:
    assert runner.plan(["c"], REG) == ["a", "b", "c"]
    assert runner.plan(["b", "a"], REG) == ["a", "b"]
    assert runner.plan(["c"], REG, provided=("b",)) == ["c"]
    with pytest.raises(StageError, match="'d'.*not an installed stage.*a, b, c"):
        runner.plan(["d"], REG)


def test_rerun_skips_and_a_change_recomputes_that_stage_and_what_follows(tmp_path: Path) -> None:
    assert _run(tmp_path) == {"a": "ran", "b": "ran", "c": "ran"} and CALLS == ["a", "b", "c"]
    assert _run(tmp_path) == {"a": "skipped", "b": "skipped", "c": "skipped"} and CALLS == []
    assert _run(tmp_path, b=20) == {"a": "skipped", "b": "ran", "c": "ran"}
    assert read_artefact(tmp_path / "c.mcap").first("/c/v")["seen"] == {"b": 20}
    assert _run(tmp_path, b=20, force=True) == {"a": "ran", "b": "ran", "c": "ran"}


def test_fingerprint_changes_exactly_with_config_input_or_version(monkeypatch: pytest.MonkeyPatch) -> None:
    d = {"groups": {"a": 1, "b": 2}}
    base = runner.fingerprint("b", d, ("groups.b",), {"a": "x" * 64})
    assert runner.fingerprint("b", {"groups": {"a": 9, "b": 2}}, ("groups.b",), {"a": "x" * 64}) == base  # a group it does not read
    assert runner.fingerprint("b", {"groups": {"a": 1, "b": 3}}, ("groups.b",), {"a": "x" * 64}) != base  # its config
    assert runner.fingerprint("b", d, ("groups.b",), {"a": "y" * 64}) != base  # an input's content
    monkeypatch.setattr(runner, "__version__", "99.0")
    assert runner.fingerprint("b", d, ("groups.b",), {"a": "x" * 64}) != base  # the package version


def test_upstream_rerun_with_identical_content_keeps_what_follows(tmp_path: Path) -> None:
    """Fingerprints use content digests: a recomputed 'a' with the same content (other timestamps) keeps b and c."""
    _run(tmp_path)
    (tmp_path / "a.mcap").unlink()
    assert _run(tmp_path) == {"a": "ran", "b": "skipped", "c": "skipped"}


def test_given_input_is_used_and_must_match_this_runs_config(tmp_path: Path) -> None:
    other = tmp_path / "other"
    _run(other, stages=("b",), b=5)
    run = tmp_path / "run"
    assert _run(run, given={"b": str(other / "b.mcap")}, b=5) == {"c": "ran"}
    assert read_artefact(run / "c.mcap").first("/c/v")["seen"] == {"b": 5}
    with pytest.raises(ArtefactError, match=r"groups\.b \(file 5, run 7\)"):
        _run(tmp_path / "run2", given={"b": str(other / "b.mcap")}, b=7)
    assert not list((tmp_path / "run2").glob("*.mcap"))


def test_a_corrupt_artefact_is_recomputed(tmp_path: Path) -> None:
    """A half-written or damaged artefact (a killed run) is not trusted: its stage runs again, and what follows."""
    _run(tmp_path)
    data = (tmp_path / "b.mcap").read_bytes()
    (tmp_path / "b.mcap").write_bytes(data[: len(data) // 2])
    assert _run(tmp_path) == {"a": "skipped", "b": "ran", "c": "skipped"}  # same content again: c is kept


def test_second_lock_on_a_run_dir_is_refused_naming_the_holder(tmp_path: Path) -> None:
    with RunDirLock(tmp_path), pytest.raises(ConfigError, match=r"hydra\.run\.dir.*in use by the run of pid \d+"), RunDirLock(tmp_path):
        pass
    with RunDirLock(tmp_path):  # released
        pass
    assert read_provenance(tmp_path / "none.mcap") is None


def test_display_keys_change_no_fingerprint_and_no_input_check() -> None:
    """Progress bars and lines (schema fields declared ``display``) leave the fingerprint and the given-input check as
    they are; a key the stage's result depends on still changes both (the real registry and config)."""
    from configs import conf  # only here: the composed project config (the other tests use a fake registry)
    from omegaconf import OmegaConf

    from swingopt.pipeline.provenance import Provenance
    from swingopt.pipeline.registry import load_registry

    reg = load_registry()
    display = reg.display_keys()
    assert {"offline.progress", "patterns.progress", "accuracy.progress", "validate.progress_every_s"} <= display
    assert "offline.zmp_margin_m" not in display and "offline.render" not in display

    def plain(*overrides: str) -> dict:
        return OmegaConf.to_container(OmegaConf.structured(conf(*overrides)), resolve=True)  # type: ignore[return-value]

    offline = reg.stages["offline"]
    base, quiet, other = plain(), plain("offline.progress=false"), plain("offline.zmp_margin_m=0.03")
    fp = [runner.fingerprint("offline", d, offline.config_keys, {"keypose": "x" * 64}, display) for d in (base, quiet, other)]
    assert fp[0] == fp[1] != fp[2]
    assert runner.fingerprint("offline", base, offline.config_keys, {"keypose": "x" * 64}) != runner.fingerprint(
        "offline", quiet, offline.config_keys, {"keypose": "x" * 64})  # without the display keys it would change
    made = Provenance(stage="offline", fingerprint=fp[0], config_yaml=runner._config_yaml(base, offline.config_keys), inputs={},
                      package_version="0", wall_time_s=0.0, created_utc="")
    runner.check_given_input(offline, made, quiet, Path("offline.mcap"), display)
    with pytest.raises(ArtefactError, match=r"offline\.zmp_margin_m \(file 0\.02, run 0\.03\)"):
        runner.check_given_input(offline, made, other, Path("offline.mcap"), display)
    with pytest.raises(ArtefactError, match=r"offline\.progress"):
        runner.check_given_input(offline, made, quiet, Path("offline.mcap"))

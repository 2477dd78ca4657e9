"""Every config composes; the schemas hold no defaults of their own; every numeric key refuses what its rule refuses.

YAML (conf/) is the one source of default values: a schema field either has no default (MISSING) or a
default equal to what the composed YAML gives. The fuzz test walks every numeric key of every group and
gives it NaN, +-inf, 0, a negative, a huge value and a wrong type: each is refused naming the key unless
the key's declared rule allows it.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
from omegaconf import MISSING, OmegaConf
from omegaconf.errors import OmegaConfBaseException

import swingopt.conf as conf_pkg
from swingopt.pipeline.config import compose, root_schema, validate
from swingopt.pipeline.errors import ConfigError
from swingopt.pipeline.registry import load_registry
from swingopt.pipeline.schema import numeric_keys, schema_keys

CONF_DIR = Path(conf_pkg.__path__[0])
GROUP_OPTIONS = sorted((d.name, f.stem) for d in CONF_DIR.iterdir() if d.is_dir() and not d.name.startswith("_")
                       for f in d.glob("*.yaml"))


def test_every_group_has_a_schema_and_every_option_is_found() -> None:
    groups = {g for g, _ in GROUP_OPTIONS}
    assert groups - {"experiment"} <= set(load_registry().groups()), groups
    assert ("offline", "paper_cwc") in GROUP_OPTIONS and ("offline", "extended") in GROUP_OPTIONS


@pytest.mark.parametrize("group, option", GROUP_OPTIONS, ids=[f"{g}={o}" for g, o in GROUP_OPTIONS])
def test_every_config_option_composes_and_validates(group: str, option: str) -> None:
    typed, cfg = compose([f"{group}={option}"])
    assert not OmegaConf.missing_keys(cfg), OmegaConf.missing_keys(cfg)
    if group != "experiment":
        assert getattr(typed, group) is not None


def test_schema_defaults_are_missing_or_equal_the_composed_yaml() -> None:
    """No schema value disagrees with conf/*.yaml (today's YAML holds every value: the schema none)."""
    _, cfg = compose([])
    plain = OmegaConf.to_container(cfg, resolve=True)
    with_default = []
    for key, f, _ in schema_keys(root_schema()):
        if f.default is not dataclasses.MISSING and f.default != MISSING:
            value: object = plain
            for part in key.split("."):
                value = value[part]  # type: ignore[index]
            assert value == f.default, f"{key}: schema default {f.default!r}, YAML {value!r}"
            with_default.append(key)
    assert all(k.startswith("inputs.") for k in with_default), with_default  # only 'not given' (null) inputs


def _bad_values() -> list[tuple[str, object]]:
    return [("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf), ("zero", 0), ("negative", -1.0), ("huge", 1e12),
            ("text", "abc")]


CASES = [(key, rule, name, value) for key, rule in numeric_keys(root_schema()) for name, value in _bad_values()]


def test_fuzz_every_numeric_key_refuses_what_its_rule_refuses() -> None:
    """In-process, every numeric key x every bad value: refused naming the key, or allowed by its declared rule."""
    _, base = compose([])
    t0 = time.perf_counter()
    refused = accepted = 0
    for key, rule, name, value in CASES:
        cfg = copy.deepcopy(base)
        node_value = [value] * rule.length if rule.many and rule.length else [value] if rule.many else value
        try:
            OmegaConf.update(cfg, key, node_value, force_add=False)
            validate(cfg)
        except OmegaConfBaseException as e:  # the schema's type check (the CLI exits 2 for these too)
            assert name == "text" or "must" in str(e) or key.split(".")[-1] in str(e), (key, name, e)
            refused += 1
            continue
        except ConfigError as e:
            assert key in str(e), (key, name, str(e))
            refused += 1
            continue
        assert name not in ("nan", "inf", "-inf", "huge", "text"), (key, name, "accepted")
        items = node_value if isinstance(node_value, list) else [node_value]
        assert all(rule._ok(v) for v in items), (key, name, "accepted outside its rule")
        accepted += 1
    assert refused >= 5 * len(numeric_keys(root_schema())) and accepted + refused == len(CASES)
    assert time.perf_counter() - t0 < 120


SAMPLE = ["offline.zmp_margin_m=nan", "offline.max_iterations=-5", "validate.friction_mu=inf", "keypose.tolerance=0",
          "robot.racket.mass=1e12", "validate.ball.radius_m=abc", "offline.grid_rate_hz=-1", "torch_threads=0"]


@pytest.mark.parametrize("override", SAMPLE)
def test_fuzz_sample_through_the_command_exits_2_fast_naming_the_key(tmp_path: Path, override: str) -> None:
    run = tmp_path / "run"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "swingopt.pipeline.cli", f"hydra.run.dir={run}", "stages=[offline,validate]", override],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 2, proc.stderr
    assert override.split("=")[0] in proc.stderr
    assert not list(run.glob("*.mcap")) if run.exists() else True
    assert elapsed < 5, elapsed  # issue 12's bound: process start, imports and composition (0.8-1.0 s measured here)

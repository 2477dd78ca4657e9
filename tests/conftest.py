"""Shared fixtures: the assembled JAXON + racket model and one full pipeline run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from configs import conf

QUICK = "stages=[model,keypose]"
"""The 5-second run (model and keypose stages): ``swingopt`` alone runs the whole card (offline, validate, online)."""


def swingopt_cmd(*args: str, cwd: Path, timeout: float = 300, env_extra: dict | None = None) -> subprocess.CompletedProcess:
    """Run the ``swingopt`` CLI (as ``python -m swingopt.pipeline.cli``) and capture its output."""
    env = {**os.environ, "HYDRA_FULL_ERROR": "1", **(env_extra or {})}
    return subprocess.run([sys.executable, "-m", "swingopt.pipeline.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=env)


@pytest.fixture(scope="session")
def swing_model():
    from swingopt.robots.loader import build_swing_model

    return build_swing_model(conf().robot)


@pytest.fixture(scope="session")
def swing(swing_model):
    """The swing model under the short name the dynamics tests use."""
    return swing_model


@pytest.fixture(scope="session")
def tree(swing_model):
    """Rigid-body tree (full dynamics) of the swing model."""
    from swingopt.robots.dynamics import RigidBodyTree

    return RigidBodyTree(swing_model.kinematics, swing_model.urdf)


@pytest.fixture(scope="session")
def pipeline_run(tmp_path_factory) -> Path:
    """Run dir of one quick ``swingopt stages=[model,keypose]`` run (model, keypose, report)."""
    base = tmp_path_factory.mktemp("pipeline")
    run_dir = base / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run_dir}", QUICK, cwd=base)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return run_dir

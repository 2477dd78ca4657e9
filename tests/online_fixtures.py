"""A real ``offline.mcap`` for the online tests without the offline stage's minutes: the gentle hand-made plan.

:func:`write_gentle_offline` writes the channels the online stage reads (``/offline/spline``, ``/offline/support``,
the assembled ``robot.urdf``) of the gentle plan of validate_plans.py (the keypose artefact's initial pose held, the
racket arm's shoulder moving and back, t_h = 0.9 s) under the provenance of this test config (so the runner accepts
it as ``inputs.offline``). ``drop_arm`` renames the racket-arm joints in the spline: a swing without a racket arm.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml
from validate_plans import gentle_spline

from swingopt.pipeline import __version__
from swingopt.pipeline.artefacts import ArtefactWriter, read_artefact
from swingopt.pipeline.config import compose, group_of
from swingopt.pipeline.provenance import Provenance
from swingopt.stages.keypose.messages import KeyPose, SupportPolygon
from swingopt.stages.offline.messages import SPLINE_TOPIC, SUPPORT_TOPIC, BSplineMessage

OFFLINE_GROUPS = ("robot", "keypose", "offline")
"""The config groups the offline stage's provenance records (its ``config_keys``)."""
HIT_TIME_S = 0.9


def gentle_message(sm, keypose_mcap: Path) -> tuple[BSplineMessage, SupportPolygon]:
    """The gentle plan on the keypose artefact's initial pose and its soles."""
    kp = read_artefact(keypose_mcap, expected_stage="keypose")
    q0 = np.array(kp.read("/keypose/poses", KeyPose)[0][1].q)
    return gentle_spline(sm, q0, n_ctrl=11, hit_time_s=HIT_TIME_S), kp.read_first("/keypose/support", SupportPolygon)


def write_gentle_offline(path: Path, sm, keypose_mcap: Path, drop_arm: bool = False, overrides: tuple[str, ...] = ()) -> Path:
    """``path`` <- an offline artefact of the gentle plan (see the module docstring)."""
    spline, support = gentle_message(sm, keypose_mcap)
    if drop_arm:
        arm = set(sm.desc.racket_arm)
        spline = replace(spline, dof_names=[f"{n}_X" if n in arm else n for n in spline.dof_names])
    _, cfg = compose(list(overrides))
    config = yaml.safe_dump({g: group_of(cfg, g) for g in OFFLINE_GROUPS}, sort_keys=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    with ArtefactWriter(path, "offline") as out:
        out.add_channel(SPLINE_TOPIC, BSplineMessage)
        out.add_channel(SUPPORT_TOPIC, SupportPolygon)
        out.write(SPLINE_TOPIC, spline, 0)
        out.write(SUPPORT_TOPIC, support, 0)
        out.attach("robot.urdf", sm.urdf.encode(), "application/xml")
        out.set_provenance(Provenance(stage="offline", fingerprint="gentle-plan", config_yaml=config, inputs={},
                                      package_version=__version__, wall_time_s=0.0, created_utc="2026-01-01T00:00:00+00:00"))
    return path

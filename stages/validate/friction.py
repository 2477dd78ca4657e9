"""The plan's friction certificate: the least mu that holds its ground wrench in the soles' contact wrench cone.

A controller-independent figure: whatever tracks it, a plan that needs more friction than the floor gives
must slip or tip.
"""

from __future__ import annotations

import numpy as np
import torch

from swingopt.pipeline.messages import finite_or_none
from swingopt.robots import contact
from swingopt.robots.dynamics import RigidBodyTree
from swingopt.robots.loader import SwingModel
from swingopt.robots.wrench_cone import friction_needed
from swingopt.stages.validate.messages import FrictionCertificate
from swingopt.stages.validate.reference import Reference

FRICTION_RATE_HZ = 50.0
"""Rate of the plan's friction certificate (:func:`plan_friction`)."""


def plan_friction(sm: SwingModel, ref: Reference, floor_mu: float, rate_hz: float = FRICTION_RATE_HZ) -> FrictionCertificate:
    """The friction the plan itself needs, at ``rate_hz``.

    At each sample the planned ground wrench (full dynamics) must lie in both soles' contact
    wrench cone (:mod:`swingopt.robots.wrench_cone`); the least mu that holds it is compared
    with the floor's ``floor_mu``. ``max_mu`` is None where no mu up to 3 holds it (or none does
    because the ZMP leaves the soles); ``mu`` has None at such samples.
    """
    step = max(1, int(round(1 / (rate_hz * ref.time_step_s))))
    idx = np.arange(0, len(ref.t), step)
    tree = RigidBodyTree(sm.kinematics, sm.urdf)
    with torch.no_grad():
        f, n = contact.ground_wrench(tree, *(torch.as_tensor(a[idx]) for a in (ref.q, ref.qd, ref.qdd)))
    mu = friction_needed(f.numpy(), n.numpy(), ref.soles, {side: sm.desc.soles[side] for side in ref.soles})
    above = mu > floor_mu + 1e-9
    k = int(np.argmax(mu))
    return FrictionCertificate(
        floor_mu=floor_mu, max_mu=finite_or_none(mu[k]), max_time_s=float(ref.t[idx[k]]),
        above_floor_s=float(above.sum() * step * ref.time_step_s),
        first_above_s=float(ref.t[idx[np.argmax(above)]]) if above.any() else None,
        t=ref.t[idx].tolist(), mu=[finite_or_none(m) for m in mu])

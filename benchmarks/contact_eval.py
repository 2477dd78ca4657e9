"""Wall time of the contact constraints on JAXON + racket: joint torques, forward and backward.

Run: ``python benchmarks/contact_eval.py [--samples 53 1300] [--repeats 5] [--threads 0]``.
For each T it prints the median wall time of :func:`swingopt.robots.contact.joint_torques`
with the foot wrenches of :func:`~swingopt.robots.contact.foot_wrenches` (forward, no
grad), of forward + one reverse-mode backward pass of ``tau.sum()`` w.r.t. (q, qd, qdd),
and of forward + backward of all margins (friction and yaw of both soles, torque
margins), on a smooth random trajectory (feet not constrained; timing only). On a shared
or small machine ``--threads 1`` gives the steadier figures.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from _common import _median_time, default_robot, parse_timing_args, trajectory  # benchmarks/ is on sys.path when run as a script

from swingopt.robots.contact import (
    foot_wrenches,
    friction_margin,
    joint_torques,
    sole_torsion_radius,
    torque_margin,
    yaw_margin,
)
from swingopt.robots.support import SolePose


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, nargs="+", default=[53, 1300])
    args = parse_timing_args(parser, argv)
    sm, tree = default_robot()
    soles = {s: SolePose(s, sm.desc.soles[s].frame, np.array([0.0, y, 0.0]), 0.0) for s, y in (("left", 0.1), ("right", -0.1))}
    frames = {s: p.frame for s, p in soles.items()}
    centers = {s: p.position for s, p in soles.items()}
    rho = sole_torsion_radius(sm.desc.soles["left"].x_range, sm.desc.soles["left"].y_range)
    effort = sm.kinematics.limits.effort
    print(f"JAXON + racket: {tree.n_links} links, n_dof = {sm.kinematics.n_dof}, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads, median of {args.repeats}")
    for samples in args.samples:
        q, qd, qdd = trajectory(sm.kinematics.n_dof, samples)
        leaves = [x.clone().requires_grad_(True) for x in (q, qd, qdd)]

        def torques(a, b, c) -> torch.Tensor:
            lm = tree.link_motion(a, b, c)  # one forward pass shared by both
            return joint_torques(tree, a, b, c, foot_wrenches(tree, a, b, c, soles, motion=lm), frames, centers=centers, motion=lm)

        # the loop's values bound as defaults: each closure is timed in the iteration that defines it
        def forward(q=q, qd=qd, qdd=qdd) -> None:
            with torch.no_grad():
                torques(q, qd, qdd)

        def forward_backward(leaves=leaves) -> None:
            for x in leaves:
                x.grad = None
            torques(*leaves).sum().backward()

        def margins_forward_backward(leaves=leaves) -> None:
            for x in leaves:
                x.grad = None
            lm = tree.link_motion(*leaves)
            feet = foot_wrenches(tree, *leaves, soles, motion=lm)
            tau = joint_torques(tree, *leaves, feet, frames, centers=centers, motion=lm)
            out = torque_margin(tau, effort, 0.8).sum()
            for f, n in feet.values():
                out = out + friction_margin(f, 0.5).sum() + yaw_margin(f, n, 0.5, rho).sum()
            out.backward()

        t_f = _median_time(forward, args.repeats)
        t_fb = _median_time(forward_backward, args.repeats)
        t_all = _median_time(margins_forward_backward, args.repeats)
        print(f"T = {samples:5d}: joint_torques (+ foot_wrenches) forward {1e3 * t_f:8.2f} ms | "
              f"forward + backward {1e3 * t_fb:8.2f} ms | all margins forward + backward {1e3 * t_all:8.2f} ms")


if __name__ == "__main__":
    main()

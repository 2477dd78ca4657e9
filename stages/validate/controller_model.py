"""The controller's own model of the robot: the mass matrix its PD is sized on, and the state its next command will
act on under an actuation delay (a Smith predictor).

A second PyBullet world holds the controller's nominal model of the robot and the floor (the plan's URDF at mass
scale 1, the config's friction, the same self-collision filter: :attr:`~swingopt.stages.validate.settings.RunSpec.model`).
A run opens it when the controller needs it, i.e. when the run's masses differ from the model's or its delay is
met with ``validate.delay_compensation: model``:

* **mass matrix**: the mass-matrix groups' PD (arms, head: stages/validate/tracking.py) takes its inertias from the
  model at the measured posture, not from the plant, so a run with every mass x1.1 tests a controller that does not
  know it (the feed-forward is the plan's, computed on the model, too);
* **delay prediction**: under an actuation delay of d control steps, the torque computed now acts d steps from now,
  after the d commands already sent. At every control step the model is put in the measured state (the base pose
  and velocity and the joints', as the run's state estimate), stepped through the d pending commands, and its joint
  state is what the feedback acts on: where the robot will be when the command lands, so the loop keeps the phase
  margin it has without the delay. The plant and the model differ by whatever the run perturbs (mass scale,
  friction, a push); under a delay alone they are the same equations, and the prediction is the plant's own future
  to 1.8 mrad in a loaded leg after 10 steps that move the joints up to 133 mrad (tests/test_validate_sim.py; the two
  worlds' contact solutions part after the copy, even from rest, by an amount this session did not trace further).

Measured on the robust_bernstein swing (15.55 m/s at t_h 1.177 s). The mass matrix: the plant's or the model's
give the same verdicts under mass x0.9 / x1.1 (the sweet spot 1.8 / 5.1 cm from the plan at t_h with the
model's, 1.9 / 5.0 with the plant's). The prediction: the first-order prediction (the arms' and head's
q + q' d) falls standing under 10 ms (as every plan did, also with each gain set tried: legs kd up to 40 or kp
400-800, torso kd up to 60, arms at 3-7.5 Hz, the legs as a 4 Hz mass-matrix group); with this
predictor the 10 ms run succeeds at 15.54 m/s with the sweet spot 1.1 mm from the plan at t_h (1.09 mm undelayed),
its control loop taking 15.1 s against 3.8 s undelayed (d physics steps per control step; 10.5 s at 5 ms).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace

import numpy as np

from swingopt.robots.loader import SwingModel
from swingopt.stages.validate.reference import Reference
from swingopt.stages.validate.settings import RunSpec
from swingopt.stages.validate.simulation import Simulation
from swingopt.stages.validate.world import World, open_world


class ControllerModel:
    """A world of the controller's nominal model: its mass matrix (``sim.joint_mass_matrix_inverse``), and its state
    stepped through the pending commands.

    Args:
        model: the model's simulation (the robot holding the plant's URDF and joint order).
        world: the world that owns ``model`` and is closed with the predictor (None: close ``model`` alone).
    """

    def __init__(self, model: Simulation, world: World | None = None) -> None:
        self.sim, self.world = model, world

    @classmethod
    def open(cls, sm: SwingModel, ref: Reference, spec: RunSpec) -> ControllerModel:
        """The model of a run: a world of ``spec.model`` physics (without the run's ball or push), its
        self-collision pairs chosen from the plan's key poses as in the run's own world."""
        world = open_world(sm, ref, replace(spec, sim=spec.model, ball=None, push=None))
        return cls(world.sim, world)

    def predict(self, plant: Simulation, pending: Iterable[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """The joint positions and velocities (n_joints,) [rad, rad/s] after the ``pending`` torques (each (n_joints,)
        [N m], in the order they act, one control step each) from the plant's measured state."""
        model = self.sim
        model.set_state(plant.state())
        for tau in pending:
            model.apply_torques(tau)
            model.step()
        return model.joint_state()

    def close(self) -> None:
        """Disconnect the model's world."""
        (self.world if self.world is not None else self.sim).close()

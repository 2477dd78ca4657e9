"""Stage ``model``: the robot URDF assembled with its racket, mass properties and limits (``model.mcap``)."""

"""Stage ``validate``: does the planned swing survive PyBullet physics with a ZMP stabiliser?

Modules, one concept each: :mod:`.simulation` (client, floor, robot, filters, motors),
:mod:`.reference` (the plan at 1 kHz, feed-forward torques), :mod:`.tracking` (joint PD),
:mod:`.stabiliser` (Kajita-style ZMP stabiliser), :mod:`.measure` (measurements, failure
checks, verdict), :mod:`.ball` (tennis ball), :mod:`.run` (one run), :mod:`.robustness`
(perturbed re-runs), :mod:`.pictures` (snapshot strip, GIF) and :mod:`.stage` (the artefact).
"""

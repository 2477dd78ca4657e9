"""Pipeline stages, in data-flow order: conf -> stage -> artefact (``<stage>.mcap``) -> next stage.

=========  ===================================================  ==============
stage      what it computes                                     reads
=========  ===================================================  ==============
model      robot URDF + racket, mass properties                  -
keypose    Table I key poses with fixed flat feet (IK)           model
offline    optimal B-spline swing, Eqs. 9-15, verified at 1 kHz  keypose
validate   the swing in PyBullet with a ZMP stabiliser: verdict  offline
=========  ===================================================  ==============

Each stage is a package (``stages/<name>/``: ``stage.py`` the :class:`~swingopt.pipeline.stage.Stage`,
``config.py`` its schema, ``messages.py`` its channels, ``report.py`` its report section),
registered by one entry point in ``pyproject.toml`` (``[project.entry-points."swingopt.stages"]``)
and configured by its group ``conf/<group>/``. See docs/architecture.md.
"""

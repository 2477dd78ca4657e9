# swingopt main config.  Run: swingopt [key=value ...]   (swingopt --help lists the groups)
defaults:
  - swingopt_schema
  - robot: jaxon
  - keypose: table1
  - offline: paper
  - validate: default
  - _self_
  - experiment: null

# Stages to run; the stages they need are added automatically.
# Implemented: model, keypose, offline (about a minute: stages=[offline]), validate (PyBullet: stages=[validate]).
stages: [model, keypose]
# Recompute stages even when their artefact in the run dir is up to date.
force: false
# torch intra-op threads per job (1 is fastest for these batch sizes on 2 cores; measured in docs/solver_choice.md)
torch_threads: 1
# Use existing artefacts instead of running their stages, e.g. inputs.model=/path/to/model.mcap
inputs:
  model: null
  keypose: null
  offline: null

report:
  enabled: true
  filename: report.html
  # artefacts of other runs to add, e.g. [runs/ext/offline.mcap] (paper and extended offline presets side by side)
  include: []

hydra:
  job:
    chdir: false
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}

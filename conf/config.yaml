# swingopt main config.  Run: swingopt [key=value ...]   (swingopt --help lists the groups)
# Every value lives in these YAML files; the schemas in the code (each stage's config.py) hold only types and checks.
defaults:
  - swingopt_schema
  - robot: jaxon
  - keypose: table1
  - offline: paper
  - validate: default
  - online: default
  - patterns: default
  - accuracy: default
  - _self_
  - experiment: null

# Stages to run; the stages they need are added automatically (model, keypose, offline, validate).
# offline takes about two minutes (stages=[offline]); validate runs the swing in PyBullet (stages=[validate]).
stages: [model, keypose]
# Recompute stages even when their artefact in the run dir is up to date.
force: false
# torch intra-op threads per job (1 is fastest for these batch sizes on 2 cores; measured in docs/solver_choice.md)
torch_threads: 1
# Existing artefacts instead of running their stages: inputs.<stage>=/path/to/<stage>.mcap (null: not given)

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
  callbacks:
    multirun_status:   # a failed job leaves error.txt and the others go on; the command then exits 2
      _target_: swingopt.pipeline.callbacks.MultirunStatus

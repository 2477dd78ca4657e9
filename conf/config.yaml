# swingopt main config.  Run: swingopt [key=value ...]   (swingopt --help lists the groups)
# Every value lives in these YAML files; the schemas in the code (each stage's config.py) hold only types and checks.
defaults:
  - swingopt_schema
  - robot: jaxon
  - keypose: table1
  - offline: paper_cwc     # the paper's problem plus the contact wrench cone: the swing that executes in PyBullet
  - validate: default
  - online: default
  - patterns: default
  - accuracy: default
  - _self_
  - experiment: null

# Stages to run; the stages they need are added automatically (model, keypose, offline, validate).
# The default is the whole card on the embedded robot: about 3 min on 2 cores (172 s measured: offline ~2-2.5 min,
# validate ~15 s, online's one case); stages=[model,keypose] is the 5-second run, offline=paper the paper's own preset.
stages: [model, keypose, offline, validate, online]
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

# TactiSkill root config. `python -m tactiskill` composes this; every ablation is an override.
defaults:
  - robot: inspire
  - dataset: synthetic
  - env: default
  - obs: default
  - reward: full
  - _self_

seed: 0
task: demo            # demo: short batched-physics demo (training lands with the training issue)

demo:
  num_worlds: 16
  seconds: 3.0
  object_mass: 0.1      # kg

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${task}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false

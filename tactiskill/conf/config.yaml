# TactiSkill root config. `python -m tactiskill` composes this; every ablation is an override.
defaults:
  - robot: inspire
  - dataset: synthetic
  - env: default
  - obs: default
  - reward: full
  - algo: residual
  - base: replay
  - logger: wandb
  - experiment: quickstart
  - _self_
  - sweep: null            # sweep=ablation|tactile_weights|smoke (with -m): a sweep's grid or Optuna search

config_version: 12  # the config schema (tactiskill/migrate.py upgrades saved configs of older runs)
seed: 0
device: cpu           # the policy, the critic and the PPO update: cpu | cuda (the env follows its physics: env.backend, env.warp_device)
task: train           # train: PPO + final evaluation (the quickstart) | demo: a short batched-physics demo
resume: null          # a run directory to continue from its last checkpoint (its saved config is used)

demo:
  num_envs: 16
  seconds: 3.0
  object_mass: 0.1      # kg

hydra:
  run:
    dir: ${tactiskill.run_dir:${resume},outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}_${task}}  # resume=<dir>: that dir
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  output_subdir: ${tactiskill.output_subdir:${resume},${hydra.run.dir}}  # a resume or a refused launch keeps the run's own .hydra/
  job:
    name: tactiskill       # the help header and <run>/tactiskill.log
    chdir: false

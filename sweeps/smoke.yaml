# @package _global_
# A seconds-per-trial Optuna sweep to check an install (and what the tests run):
#   python -m tactiskill -m sweep=smoke
defaults:
  - override /hydra/sweeper: optuna
  - override /experiment: smoke
  - override /logger: csv
  - _self_
env:
  num_envs: 8
algo:
  horizon: 16
  minibatches: 2
  epochs: 2
experiment:
  total_frames: 256
  eval_every: 1
  eval_splits: [eval]
hydra:
  sweep:
    dir: outputs/sweeps/${hydra.sweeper.study_name}-${now:%Y-%m-%d_%H-%M-%S}  # name one to resume its study
    subdir: ${hydra.job.num}
  sweeper:
    study_name: smoke
    storage: null                  # null: <hydra.sweep.dir>/<study_name>.journal
    direction: maximize
    metric: policy/eval/return     # the summed eval reward: it moves with reward.w_a, so pruning is visible
    n_trials: 4
    n_jobs: 1
    seeds: [0]
    sampler: {name: random, seed: 0}
    pruner: {name: median, n_startup_trials: 1, n_warmup_steps: 0}
    params:
      reward.w_a: interval(0.0, 5.0)

# @package _global_
# Optuna search over the tactile reward: python -m tactiskill -m sweep=tactile_weights
# (hydra.sweeper.n_trials=..., hydra/launcher=joblib for parallel local trials, submitit for SLURM).
defaults:
  - override /hydra/sweeper: optuna
  - _self_
experiment:
  eval_every: 50              # intermediate eval metrics reported to the pruner
hydra:
  sweep:
    dir: outputs/sweeps/${hydra.sweeper.study_name}-${now:%Y-%m-%d_%H-%M-%S}  # name one to resume its study
    subdir: ${hydra.job.num}
  sweeper:
    study_name: tactile_weights
    storage: null               # <hydra.sweep.dir>/tactile_weights.journal; or postgresql://... for many workers
    direction: maximize
    metric: policy/eval/success_tac
    n_trials: 32
    n_jobs: 1
    seeds: [0, 1]
    sampler: {name: tpe, seed: 0, n_startup_trials: 8}
    pruner: {name: median, n_startup_trials: 4, n_warmup_steps: 1}
    params:
      reward.w_g: interval(0.0, 2.0)
      reward.w_a: interval(0.0, 3.0)
      reward.w_s: tag(log, interval(0.001, 1.0))
      reward.sigma: interval(0.5, 8.0)
      reward.delta: interval(0.25, 3.0)

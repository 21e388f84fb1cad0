# @package _global_
# The paper's ablation (Table 2): five reward variants x three seeds with Hydra's basic sweeper, into a
# directory of its own per launch (a run directory holds one run: a launch never mixes into an old one).
#   python -m tactiskill -m sweep=ablation
#   python -m tactiskill.report                 (the latest sweep; or runs=[outputs/sweeps/ablation-<time>])
hydra:
  sweep:
    dir: outputs/sweeps/ablation-${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    config:
      override_dirname:
        exclude_keys: [sweep, hydra.sweep.dir, logger, experiment.video]  # run directories: reward=full,seed=0
  sweeper:
    params:
      reward: full,no_bonus,no_align,no_safety,kinematic
      seed: 0,1,2

# @package _global_
# The paper's ablation (Table 2): five reward variants x three seeds with Hydra's basic sweeper.
#   python -m tactiskill -m +sweep=ablation
#   python -m tactiskill.report outputs/sweeps/ablation --out outputs/sweeps/ablation
hydra:
  sweep:
    dir: outputs/sweeps/ablation
    subdir: ${hydra.job.override_dirname}
  sweeper:
    params:
      reward: full,no_bonus,no_align,no_safety,kinematic
      seed: 0,1,2

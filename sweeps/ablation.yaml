# @package _global_
# The paper's ablation (Table 2) on the benchmark (dataset=bench, 73 sequences + 8 held-out): five reward
# variants x three seeds x the three configurations (right hand, left hand, bimanual; one policy each),
# at the benchmark's CPU budget (experiment=bench; experiment=bench_gpu algo=ppo_paper on a GPU;
# experiment=smoke to check the whole grid in minutes), with Hydra's basic sweeper, into a directory of
# its own per launch (a run directory holds one run: a launch never mixes into an old one).
#   python -m tactiskill -m sweep=ablation
#   python -m tactiskill.report split=train      (the latest sweep: the benchmark, configurations pooled)
#   python -m tactiskill.report split=eval       (its held-out sequences: generalisation)
defaults:
  - override /dataset: bench
  - override /experiment: bench
  - _self_
experiment:
  eval_splits: [train, eval]     # whatever the budget: every benchmark sequence from frame 0, then the held-out
hydra:
  sweep:
    dir: outputs/sweeps/ablation-${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    config:
      override_dirname:
        exclude_keys: [sweep, hydra.sweep.dir, logger, experiment.video]  # run directories: reward=full,robot=inspire,seed=0
  sweeper:
    params:                      # the first varies slowest: a stopped study has whole seeds, every row in each
      seed: 0,1,2
      robot: inspire,inspire_left,inspire_bimanual
      reward: full,no_bonus,no_align,no_safety,kinematic

# @package _global_
# The paper's PPO table (appendix): batch 32768 (1024 worlds x 32 steps), minibatch 8192, 5 epochs, lr 3e-4,
# MLPs [512, 256, 128] (GPU scale).
defaults:
  - /algo/residual@algo
  - _self_
env:
  num_envs: 1024
algo:
  name: ppo_paper
  horizon: 32
  actor_cells: [512, 256, 128]
  critic_cells: [512, 256, 128]
  minibatches: 4
  epochs: 5
  lr: 3.0e-4

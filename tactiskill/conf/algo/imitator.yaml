# @package _global_
# Stage 1: the kinematic imitation base policy. Hand-only tracking (objects parked, object terminations
# off, reward=imitation) across many sequences; the policy outputs the whole command (18 per hand).
defaults:
  - /algo/residual@algo
  - override /reward: imitation
  - override /env: hand_only
  - _self_
env:
  num_envs: 64             # stage 1 keeps the sizes it was built with: 64 worlds x 32 steps, [512, 256, 128]
algo:
  name: imitator
  stage: imitator
  horizon: 32
  actor_cells: [512, 256, 128]
  critic_cells: [512, 256, 128]
  residual_l2_coef: 0.0    # no prior: the stage-1 policy outputs the whole command, not a residual
  residual:
    finger_scale: 1.0
    wrist: true
    wrist_scale: 1.0
    log_std_init: -1.0
    init_gain: 0.01
    smoothing: 0.0         # stage 1's action is all residual (a zero base): no low-pass on the whole command

# @package _global_
# Stage 1: the kinematic imitation base policy. Hand-only tracking (objects parked, object terminations
# off, reward=imitation) across many sequences; the policy outputs the whole command (18 per hand).
defaults:
  - /algo/residual@algo
  - override /reward: imitation
  - override /env: hand_only
  - _self_
algo:
  name: imitator
  stage: imitator
  residual_l2_coef: 0.0    # no prior: the stage-1 policy outputs the whole command, not a residual
  residual:
    finger_scale: 1.0
    wrist: true
    wrist_scale: 1.0
    log_std_init: -1.0
    init_gain: 0.01
    smoothing: 0.0         # stage 1's action is all residual (a zero base): no low-pass on the whole command

# Stage 2 (default): PPO on a residual over a frozen base (paper §4.2), sized for a 2-core CPU: 128 worlds
# (env.num_envs) x 16 steps = 2048 frames a batch, networks [256, 128, 64]. The paper's sizes, [512, 256, 128]
# and 1024 worlds x 32 steps, are algo=ppo_paper; stage 1 is algo=imitator.
name: residual
stage: residual            # residual (over base=...) | imitator (stage 1: no base, hand-only tracking)
horizon: 16                # env steps per world and iteration: a batch is env.num_envs x horizon frames
minibatches: 4             # minibatches per epoch (each batch / minibatches frames)
epochs: 5
lr: 3.0e-4
lr_schedule: adaptive      # adaptive (KL target, as the kinematic baseline) | linear | constant
kl_target: 0.01
kl_estimator: sample       # the KL the adaptive schedule reads: sample (mean log-ratio of the batch's actions)
                           # | analytic (exact Gaussian KL at the batch's states, as rl_games)
critic_lr: 3.0e-4          # the critic's own constant lr (null: follows the actor's schedule)
gamma: 0.99
lmbda: 0.95
clip_epsilon: 0.2
clip_value: true
critic_coef: 1.0
entropy_coef: 0.0
max_grad_norm: 1.0         # clipped separately for actor and critic
bounds_loss_coef: 1.0      # x sum relu(|base + scale * mu| - 1)^2: keeps the mean command inside the box
residual_l2_coef: 1.0      # x sum mu^2: pulls the residual mean toward 0 (the base) unless advantages disagree
residual_l2_gate: ${oc.select:reward.residual_l2_gate,all}  # all: every residual dim | free: only fingers the
                           # human is not pressing with (F_human < reward.tau; reads the human's force, so
                           # refused under a reward with tactile: false)
reward_scale: 0.1          # rewards x this before GAE (returns O(10-100); the critic predicts them normalised)
actor_cells: [256, 128, 64]   # hidden widths of the actor's MLP (ELU); the paper's [512, 256, 128]: algo=ppo_paper
critic_cells: [256, 128, 64]
residual:
  finger_scale: 0.25       # action units (joint range / 2) per residual unit (the baseline uses 2 over a
                           # learned imitator; over PD replay the useful corrections are ~0.05 units:
                           # pressing 2 N needs ~0.01 rad at kp 10, a 1.5 mm pad gap ~0.03 rad)
  gate: ${oc.select:reward.residual_gate,contact}  # contact: a finger's residual acts only while the human presses with it
                           # (F_human > reward.tau) or its fingertip is within gate_distance of the object,
                           # the other fingers follow the base exactly | none: every finger, always
  gate_distance: 0.005     # m, human fingertip-object distance that opens the gate
  wrist: false             # also learn a wrist residual (6 per hand)
  wrist_scale: 1.0
  smoothing: 0.3           # a in [0, 1): the residual low-passed before the servos, r_t = a r_{t-1} + (1 - a)
                           # (action - base_action), restarting at each reset (0: off)
  log_std_init: -1.6       # initial residual std 0.2 (x finger_scale = 0.05 action units, ~0.04 rad)
  init_gain: 0.01          # last actor layer: the policy starts as its base
collector:
  workers: 1               # > 1: a TorchRL MultiSyncCollector over that many env processes
  overlap: false           # true: one env process collects the next batch while this one updates (CPU only;
                           # a policy lag of one update, deterministic: tactiskill/collect.py)

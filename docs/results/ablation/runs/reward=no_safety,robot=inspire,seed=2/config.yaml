robot:
  name: inspire
  hands:
  - right
  actuation: independent
dataset:
  name: bench
  root: null
  num_sequences: 81
  holdout: 8
  balance: true
  seed: 1
  version: 3
  split: train
  sequences: null
  max_sequences: null
  workers: null
  retarget:
    keypoint_scale: 1.0
    wrist_offset:
    - 0.0
    - 0.0
    - -0.045
    iters: 150
    lr: 0.02
    smooth_q: 0.001
    smooth_p: 1.0
    rot_prior: 0.001
    contact_distance: 0.04
    force_threshold: 0.3
    refine: true
    refine_iters: 80
    anchor_weight: 25.0
    propagation_fit: 0.5
    surface_weight: 30.0
    pad_squeeze: 0.0005
    inactive_weight: 0.3
    clearance: 0.004
    penetration_weight: 300.0
    penetration_iters: 160
    segment_weight: 0.0
    transfer_weight: 0.0
    segment_threshold: 0.0
    segment_regions: null
    edge_weight: 0.0
    edge_margin: 0.01
    table_weight: 0.0
    table_z: 0.0
    opposition_weight: 0.0
    depth_gain: 0.04
    depth_max: 0.25
    consistency_distance: 0.005
    smooth_fix: 1.0
    collision_model: full
  grasp_search:
    iters: 0
    samples: 32
    elites: 6
    pos_std: 0.015
    rot_std: 0.15
    depth_std: 0.1
    pos_max: 0.04
    rot_max: 0.35
    depth_min: -0.15
    depth_max: 0.3
    yaw_std: 0.0
    yaw_max: 0.4
    ramp_s: 0.25
    prior: 0.1
    force_weight: 1.0
    seed: 0
    restarts: 1
    base: replay
env:
  num_envs: 128
  substeps: 2
  rsi: true
  rsi_max_fraction: 0.98
  grace_steps: 8
  tip_threshold:
  - 0.04
  - 0.045
  - 0.05
  - 0.06
  - 0.06
  level1_threshold: 0.07
  level2_threshold: 0.08
  obj_pos_threshold: 0.02
  obj_rot_threshold_deg: 30.0
  terminate_on_hand: true
  terminate_on_object: true
  missed_contact: true
  missed_contact_distance: 0.005
  missed_contact_steps: 3
  curriculum_start: 1.0
  curriculum_end: 0.7
  curriculum_steps: 3200.0
  wrist_pos_range: 0.04
  wrist_rot_range: 0.3
  wrist_lead: true
  contact_threshold: 0.3
  finger_segments:
  - tip
  - middle
  - proximal
  garage:
  - 3.0
  - 0.0
  - 0.0
  num_threads: null
  max_linvel: 20.0
  max_angvel: 200.0
  hand_only: false
  gravity_curriculum_steps: 1920.0
  friction_scale_start: 3.0
  friction_curriculum_steps: 1920.0
  finger_force_limit: null
  force_set_gain: 0.005
  object_friction: null
  backend: mujoco
  warp_device: cpu
  warp_nconmax: 128
  warp_njmax: 512
  wrist:
    kp_pos: 2000.0
    kv_pos: 40.0
    force_limit: 40.0
    kp_rot: 1000.0
    kv_rot: 20.0
    torque_limit: 3.0
    armature: 0.1
obs:
  future_horizon: 1
  actor:
  - proprio
  - future_ref
  - bps
  - tactile_target
  critic:
  - proprio
  - future_ref
  - bps
  - tactile_target
  - privileged
reward:
  name: no_safety
  w_g: 0.6
  w_a: 1.4
  w_s: 0.01
  w_p: 0.0
  tau: 0.3
  f_max: 40.0
  sigma: 5.0
  delta: 1.0
  lam: 0.5
  terms:
    wrist_pos:
      weight: 0.1
      k: 40.0
    wrist_rot:
      weight: 0.6
      k: 1.0
    tip_thumb:
      kernel: fingertip
      weight: 0.9
      k: 100.0
      finger: thumb
    tip_index:
      kernel: fingertip
      weight: 0.8
      k: 90.0
      finger: index
    tip_middle:
      kernel: fingertip
      weight: 0.75
      k: 80.0
      finger: middle
    tip_ring:
      kernel: fingertip
      weight: 0.6
      k: 60.0
      finger: ring
    tip_pinky:
      kernel: fingertip
      weight: 0.6
      k: 60.0
      finger: pinky
    joints_level1:
      weight: 0.5
      k: 50.0
    joints_level2:
      weight: 0.3
      k: 40.0
    wrist_linvel:
      weight: 0.1
      k: 1.0
    wrist_angvel:
      weight: 0.05
      k: 1.0
    joints_vel:
      weight: 0.1
      k: 1.0
    finger_power:
      weight: 0.5
      k: 10.0
    wrist_power:
      weight: 0.5
      k: 2.0
    object_pos:
      weight: 5.0
      k: 80.0
    object_rot:
      weight: 3.0
      k: 3.0
    object_linvel:
      weight: 0.1
      k: 1.0
    object_angvel:
      weight: 0.1
      k: 1.0
    contact: null
    guidance:
      weight: 0.6
      tau: 0.3
    alignment:
      weight: 1.4
      sigma: 5.0
    safety: null
    safety_penalty: null
algo:
  name: residual
  stage: residual
  horizon: 16
  minibatches: 4
  epochs: 5
  lr: 0.0003
  lr_schedule: adaptive
  kl_target: 0.01
  kl_estimator: sample
  critic_lr: 0.0003
  gamma: 0.99
  lmbda: 0.95
  clip_epsilon: 0.2
  clip_value: true
  critic_coef: 1.0
  entropy_coef: 0.0
  max_grad_norm: 1.0
  bounds_loss_coef: 1.0
  residual_l2_coef: 1.0
  residual_l2_gate: all
  reward_scale: 0.1
  actor_cells:
  - 256
  - 128
  - 64
  critic_cells:
  - 256
  - 128
  - 64
  residual:
    finger_scale: 0.25
    gate: contact
    gate_distance: 0.005
    wrist: false
    wrist_scale: 1.0
    smoothing: 0.3
    log_std_init: -1.6
    init_gain: 0.01
  collector:
    workers: 1
    overlap: false
base:
  kind: replay
  checkpoint: null
logger:
  backends:
  - csv
  project: tactiskill
  offline: true
  group: null
experiment:
  name: bench
  total_frames: 3000000
  checkpoint_every: 25
  eval_every: 0
  eval_splits:
  - train
  - eval
  video: true
config_version: 12
seed: 2
device: cpu
task: train
resume: null
demo:
  num_envs: 16
  seconds: 3.0
  object_mass: 0.1
provenance:
  commit: f126e334d21294da76d7710d8cf3a184158567c9
  dirty: false
  overrides:
  - seed=2
  - robot=inspire
  - reward=no_safety
  - sweep=ablation
  - logger=csv
  host: vm
  python: 3.11.7
  packages:
    tactiskill: 0.1.0
    torch: 2.13.0+cpu
    torchrl: 0.15.0
    tensordict: 0.15.7
    mujoco: 4.0.1
    numpy: 2.4.6
    hydra-core: 1.3.8
    optuna: 5.1.0
    coacd: 1.0.14
    trimesh: 5.2.5
  cpu:
    machine: x86_64
    processor: AMD EPYC
    pin:
      ATEN_CPU_CAPABILITY: avx2
      NPY_DISABLE_CPU_FEATURES: X86_V4 AVX512_ICL AVX512_SPR
    features:
    - SSE42
    - AVX
    - FMA3
    - AVX2
    - AVX512F
    numpy:
    - X86_V3
    torch: AVX2

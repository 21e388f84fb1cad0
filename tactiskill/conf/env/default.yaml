# HandObjectTrackingEnv settings (the fields of tactiskill.envs.config.EnvConfig, plus num_envs and num_threads).
num_envs: 128              # worlds stepped together (more amortise the per-step Python work over more physics)
substeps: 2
rsi: true
rsi_max_fraction: 0.98
grace_steps: 8
tip_threshold: [0.04, 0.045, 0.05, 0.06, 0.06]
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
finger_segments: [tip, middle, proximal]
garage: [3.0, 0.0, 0.0]      # m, where objects outside a world's demo are parked (0.6 m apart, 1 m up)
num_threads: null
max_linvel: 20.0             # m/s, faster wrists/objects end the episode as a physics failure
max_angvel: 200.0            # rad/s
hand_only: false             # stage 1 (algo=imitator): objects parked, hand tracking only
gravity_curriculum_steps: 1920.0   # env steps of gravity 0 -> 1 in training (baseline; 0: always full)
friction_scale_start: 3.0          # object friction x3 at the start of training ...
friction_curriculum_steps: 1920.0  # ... -> x1 linearly over these env steps (0: no relaxation)
finger_force_limit: null           # N per finger [thumb, index, middle, ring, pinky]: a finger stops flexing
                                   # at it, as the real hand's FORCE_SET (null: the servos' torque limits only)
force_set_gain: 0.005              # rad of pull-back per N above the limit and control step (FORCE_SET's loop)
object_friction: null              # every object's sliding friction (null: each object's manifest friction, else 1.0; the hand's is 1.0, MuJoCo uses the max)
backend: mujoco                    # physics: mujoco (mujoco.rollout, CPU threads) | warp (MuJoCo Warp, pip install -e '.[gpu]')
warp_device: cpu                   # backend=warp: the Warp device, cuda:0 (speed) or cpu (development, tests)
warp_nconmax: 128                  # backend=warp: contacts allocated per world; a world needing more ends as a physics failure
warp_njmax: 512                    # backend=warp: constraint rows allocated per world (likewise)
wrist:                       # bounded Cartesian PD of the floating wrist toward its mocap target
  kp_pos: 2000.0             # N/m
  kv_pos: 40.0               # N·s/m
  force_limit: 40.0          # N
  kp_rot: 1000.0             # N·m/rad (100x a finger joint's: a squeezing hand does not turn away)
  kv_rot: 20.0               # N·m·s/rad
  torque_limit: 3.0          # N·m (bounded: objects are held through contact only)
  armature: 0.1              # kg, kg·m² on the wrist's free joint (an arm's reflected inertia; keeps
                             # kp_rot 1000 stable at the 1/120 s step)

# The embedded default: synthetic TactiDex generated on first use into the cache.
name: synthetic
root: null                   # null: the cached default dataset; or a TactiDex-format root
num_sequences: 36
holdout: null                # sequences of the eval split (null: ~10% of each of RH, LH and BiH)
balance: false               # true: a third of the sequences from each of RH, LH and BiH (false: as accepted)
seed: 0
version: 4                   # the synthetic data's version (3: as the ablation benchmark was made, the egg on its pole)
split: train
sequences: null              # null: every sequence of the split that has the robot's hands
max_sequences: null
workers: null                # processes that retarget uncached sequences (null: min(CPU cores, 4); 1: in-process)
retarget:                    # human hand -> Inspire (tactiskill.retarget.retarget.RetargetConfig)
  keypoint_scale: 1.0        # scale of the human keypoints about the wrist before fitting
  wrist_offset: [0.0, 0.0, -0.045]  # m, the robot base relative to the human wrist (wrist frame)
  iters: 150                 # Adam iterations of the kinematic fit
  lr: 0.02                   # its learning rate
  smooth_q: 1.0e-3           # temporal smoothness weight of the joints
  smooth_p: 1.0              # temporal smoothness weight of the wrist position
  rot_prior: 1.0e-3          # pull of the wrist rotation toward the human's
  contact_distance: 0.04     # m: a pressing finger is placed on the surface if the human fingertip is this
                             # close (the glove's force includes the middle and proximal phalanges)
  force_threshold: 0.3       # N: a finger presses above this human force
  refine: true               # the tactile-constrained refinement (false: the kinematic fit alone)
  refine_iters: 80           # iterations of the reference-grasp optimisation
  anchor_weight: 25.0        # pull of the reference grasp's fingertips (object frame) during propagation
  propagation_fit: 0.5       # weight of the human keypoints during propagation (relative to the fit)
  surface_weight: 30.0       # attraction of pressing pads to the surface
  pad_squeeze: 0.0005        # m: how far an attracted pad is placed inside the surface
  inactive_weight: 0.3       # attraction weight of fingers the human does not press with
  clearance: 0.004           # m: the distance non-contact hand samples keep from the object
  penetration_weight: 300.0  # weight of the penetration fix
  penetration_iters: 160     # iterations of the smooth penetration fix (converged; 40 is not)
  segment_weight: ${oc.select:robot.retarget.segment_weight,0.0}  # attraction of the palm / proximal links where the
                             # glove says they press, relative to the pads' (0: the pads alone, the paper's
                             # refinement; robot=inspire_bimanual: 1)
  transfer_weight: ${oc.select:robot.retarget.transfer_weight,0.0}  # pull of each pressing pad / link onto the
                             # surface point the human presses, relative to the pads' attraction (0: anywhere on
                             # the surface; robot=inspire_bimanual: 1)
  segment_threshold: 0.0     # N a palm / proximal glove region must carry for its link to be attracted
                             # (0: force_threshold, as the pads)
  segment_regions: null      # the glove regions whose links the segment terms attract, e.g. [thumb_proximal,
                             # thumb_middle] (null: all: palm, thumb_proximal, thumb_middle, <finger>_proximal)
  edge_weight: 0.0           # push of the pressing pads off the object's sharp edges (> 30 degrees), relative
                             # to the pads' attraction (0: off, the paper's)
  edge_margin: 0.01          # m, a pad contact this close to a sharp edge is pushed off it
  table_weight: 0.0          # keeps the hand above the table top, relative to the object penetration term
                             # (0: the refinement knows no table, the paper's)
  table_z: 0.0               # m, the table top's height in the world frame
  opposition_weight: 0.0     # pull of the thumb's pad onto the surface point across the object from the pressing
                             # fingers, relative to the pads' attraction (0: off, the paper's)
  depth_gain: 0.04           # rad of flexion per N the human presses with, added to the command the replay
                             # bases send (q_cmd; the posture q stays the tracked reference; 0: q_cmd = q)
  depth_max: 0.25            # rad, the largest commanded depth
  consistency_distance: 0.005  # m: a finger counts as touching in the contact-consistency report
  smooth_fix: 1.0            # temporal smoothness of the penetration fix (joints; wrist x100, rotation)
  collision_model: full      # full: every collision geom of the MuJoCo hand (pads = the distal links);
                             # dataset=synthetic_sparse: hand-placed finger points
grasp_search:                # a wrist and finger offset per sequence, searched in the physics so that the PD replay
                             # of the command reference tracks the object (tactiskill.envs.grasp_search)
  iters: 0                   # cross-entropy iterations (0: off, the references as retargeted, the paper's)
  samples: 32                # candidates per iteration, one simulated world each
  elites: 6                  # the best candidates each iteration's distribution is fitted to
  pos_std: 0.015             # m, initial spread of the wrist translation (wrist frame)
  rot_std: 0.15              # rad, initial spread of the wrist rotation (wrist frame)
  depth_std: 0.1             # rad, initial spread of each finger's extra flexion (command reference only)
  pos_max: 0.04              # m, bound of each translation component
  rot_max: 0.35              # rad, bound of each rotation component
  depth_min: -0.15           # rad, bounds of the extra flexion
  depth_max: 0.3
  yaw_std: 0.0               # rad, initial spread of the thumb's yaw turn, its opposition (0: not searched)
  yaw_max: 0.4               # rad, bound of the yaw turn
  ramp_s: 0.25               # s, the offset's ramp before a hand's first contact and after its last
  prior: 0.1                 # weight of the offset's size (mean square, in spreads) in the search's cost
  force_weight: 1.0          # weight of the fingers' force error against the human's (in 3 N, SR_tac's MTFE bound) in the cost
  seed: 0                    # the search's random generator
  restarts: 1                # searches from seeds seed, seed + 1, ... (each cached); the lowest cost is kept
  base: replay               # the base the candidates are rolled out with: replay, or force (needs base=force; its
                             # settings; the extra flexion is then not searched, the force loop sets it)

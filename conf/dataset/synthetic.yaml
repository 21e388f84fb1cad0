# The embedded default: synthetic TactiDex generated on first use into the cache.
name: synthetic
root: null                   # null: the cached default dataset; or a TactiDex-format root
num_sequences: 36
seed: 0
split: train
sequences: null              # null: every sequence of the split that has the robot's hands
max_sequences: null
workers: null                # processes that retarget uncached sequences (null: min(CPU cores, 4); 1: in-process)
retarget:
  keypoint_scale: 1.0
  refine: true
  collision_model: full      # full: refine against every collision geom of the hand (palm and thumb links
                             # included), pads = the distal links' geometry | sparse: hand-placed finger
                             # points, pad = tip site - depth (README: retargeting)
  penetration_iters: 160     # iterations of the full model's smooth penetration fix (converged; 40 is not)
  contact_distance: 0.04     # m: a pressing finger is placed on the surface if the human fingertip is this
                             # close (the glove's force includes the middle and proximal phalanges)

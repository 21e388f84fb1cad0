# The default env with a wrist 100x stiffer in rotation (1000 N·m/rad), stable through the reflected
# inertia of an arm (armature 0.1 on the wrist's free joint; stable in the rollouts of benchmarks/lifts.py
# measured so far), the torque still bounded at 3 N·m so objects
# are held only through contact. With base=force: python benchmarks/lifts.py --base force env=stiff_wrist
defaults: [default]
wrist:
  kp_rot: 1000.0
  kv_rot: 20.0
  armature: 0.1

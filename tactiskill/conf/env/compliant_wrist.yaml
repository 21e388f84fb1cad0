# The default env with the wrist of earlier releases: as stiff in rotation as one finger joint
# (10 N·m/rad) and no arm inertia. A squeezing hand turns away from the object instead of holding it.
defaults: [default]
wrist:
  kp_rot: 10.0
  kv_rot: 0.3
  armature: 0.0

# Kinematic Base (ManipTrans): no tactile terms; its fingertip contact term instead; object rotation
# weight 1.0 as in the baseline.
defaults: [full]
name: kinematic
terms:
  object_rot: {weight: 1.0, k: 3.0}
  contact: {weight: 1.0, near: 0.02, far: 0.03}
  guidance: null
  alignment: null
  safety: null

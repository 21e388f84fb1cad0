# Kinematic Base (ManipTrans): no tactile terms; its fingertip contact term instead; object rotation
# weight 1.0 as in the baseline. Nothing the policy sees or does derives from the human's tactile signal:
# obs=kinematic (the tactile slot carries the human fingertip-object distance), the residual acts on
# every finger (residual_gate: none) and its L2 prior covers every dimension (residual_l2_gate: all).
defaults:
  - full
  - override /obs@_global_.obs: kinematic
name: kinematic
tactile: false               # the reward reads no human force; algo and obs keys below follow it
residual_gate: none          # algo.residual.gate under this reward
residual_l2_gate: all        # algo.residual_l2_gate under this reward
terms:
  object_rot: {weight: 1.0, k: 3.0}
  contact: {weight: 1.0, near: 0.02, far: 0.03}
  guidance: null
  alignment: null
  safety: null
  safety_penalty: null

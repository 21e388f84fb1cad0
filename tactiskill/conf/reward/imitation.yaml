# Stage 1 (imitator): the kinematic baseline's stage-1 terms only (no object, contact or tactile terms).
defaults: [full]
name: imitation
terms:
  object_pos: null
  object_rot: null
  object_linvel: null
  object_angvel: null
  guidance: null
  alignment: null
  safety: null
  safety_penalty: null

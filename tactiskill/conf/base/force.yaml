# PD replay of the reference whose fingers seek the human's force from contact onset to release
# (tactiskill.policies.bases.ForceBase): a closed loop on each finger's measured force, capped at the real
# Inspire hand's per-finger force limits (FORCE_SET).
kind: force
checkpoint: null
gain: 0.01                 # rad of flexion per N of force error and control step (integral gain)
ceiling: 7.0               # N, a finger's force limit (the real hand's fingers reach ~6.5-7 N)
thumb_ceiling: 13.0        # N, the thumb's (~13 N)
tau: ${reward.tau}         # N, the human presses with a finger above this force
max_offset: 0.5            # rad, the largest flexion past the reference
min_offset: -0.05          # rad, the most a finger may open from the reference (where its posture alone presses harder than the human)
release: 0.1               # of max_offset per step, how fast the offset goes when the human lets go

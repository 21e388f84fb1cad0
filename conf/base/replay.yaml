# PD replay of the retargeted reference (fingers = next reference frame, wrist on the reference).
kind: replay
grip: 0.0                  # rad/N extra flexion toward the human force (0: pure kinematic replay)
checkpoint: null

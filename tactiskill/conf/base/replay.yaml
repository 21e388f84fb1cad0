# PD replay of the retargeted reference (fingers = next reference frame, wrist on the reference).
kind: replay
checkpoint: null

# PD replay of the command reference (fingers = the next frame's posture plus the commanded depth of
# dataset.retarget.depth_gain; wrist on the reference). With depth_gain 0: the posture alone.
kind: replay
checkpoint: null

# A tiny run for tests and for checking an install (seconds of training).
defaults: [quickstart]
name: smoke
total_frames: 1024
checkpoint_every: 1
eval_every: 0
eval_splits: [eval]
video: false

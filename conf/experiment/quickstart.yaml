# The default run: residual over PD replay on the embedded synthetic data, single right hand,
# about 14 minutes on 2 CPU cores (fresh clone, install and data preparation included; measured
# 14 min 20 s with retargeting in 2 processes: install 1.4 min, data 0.9, retargeting 3.3, training 8.1
# at 1650 frames/s, evaluation and video 1.2; the same machine trained at 2160 frames/s another day).
name: quickstart
total_frames: 800_000
checkpoint_every: 10       # iterations
eval_every: 0              # iterations between evaluations during training (0: only at the end)
eval_splits: [eval, train] # the final evaluation: every listed split from frame 0, policy and base
video: true                # render a rollout video of the first eval sequence

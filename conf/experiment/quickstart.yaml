# The default run: residual over PD replay on the embedded synthetic data, single right hand,
# about 13-14 minutes on 2 CPU cores (fresh clone, install and data preparation included; measured
# with the current defaults 13 min 24 s: install 1.4 min, data 0.9, retargeting in 2 processes 2.7,
# training 7.5 at 1800 frames/s, evaluation and video 0.7; earlier defaults 13 min 4 s and 14 min 20 s,
# with training at 1720 and 1650 frames/s).
name: quickstart
total_frames: 800_000
checkpoint_every: 10       # iterations
eval_every: 0              # iterations between evaluations during training (0: only at the end)
eval_splits: [eval, train] # the final evaluation: every listed split from frame 0, policy and base
video: true                # render a rollout video of the first eval sequence

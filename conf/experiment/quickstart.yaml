# The default run: residual over PD replay on the embedded synthetic data, single right hand,
# about 13-14 minutes on 2 CPU cores (fresh clone, install and data preparation included; measured
# 13 min 4 s: install 1.2 min, data 0.7, retargeting in 2 processes 2.6, training 7.9 at 1720 frames/s,
# evaluation and video 0.7; another day 14 min 20 s, with training at 1650 frames/s; both before
# dataset.retarget.contact_distance became 0.04, which changes what is retargeted, not its cost).
name: quickstart
total_frames: 800_000
checkpoint_every: 10       # iterations
eval_every: 0              # iterations between evaluations during training (0: only at the end)
eval_splits: [eval, train] # the final evaluation: every listed split from frame 0, policy and base
video: true                # render a rollout video of the first eval sequence

# The default run: residual over PD replay on the embedded synthetic data, single right hand, about
# 6-18 minutes on 2 CPU cores (depending on the host and its speed at the time; fresh clone, install
# and data preparation included). Measured on an Intel host: 13 min 24 s (install 1.4 min, data 0.9,
# retargeting in 2 processes 2.7, training 7.5 at 1800 frames/s, evaluation and video 0.7) and
# 16 min 57 s (1.6, 1.1, 4.0, 9.2 at 1450 frames/s, 0.8) before the retargeting's sample culling; with
# it, on a slow hour of the host, 17 min 44 s (1.9, 1.4, 2.7, 10.8 at 1260 frames/s, 0.8), the same
# closing metrics. With the leaner PPO update and the uncompiled install: 13 min 45 s (0.7, 1.3 with
# the first imports, 2.3, 8.5 at 1570 frames/s, 0.6), the same closing metrics again. On an AMD EPYC
# host (2026-12-16), fresh clone with the contact-gated residual: 5 min 45 s (0.3, 0.5, 0.9, 3.7 at
# 3570 frames/s, 0.3); with the residual low-passed (env.residual_smoothing 0.3): 5 min 54 s (0.3,
# 0.5, 0.9, 3.8 at 3482 frames/s, 0.3).
name: quickstart
total_frames: 800_000
checkpoint_every: 10       # iterations
eval_every: 0              # iterations between evaluations during training (0: only at the end)
eval_splits: [eval, train] # the final evaluation: every listed split from frame 0, policy and base
video: true                # render a rollout video of the first eval sequence

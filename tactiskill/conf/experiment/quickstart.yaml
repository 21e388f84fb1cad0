# The default run: a residual over PD replay of the command reference on the embedded synthetic data,
# single right hand; a fresh clone's `make run` prints its wall time by phase at the end.
name: quickstart
total_frames: 400_000
checkpoint_every: 10       # iterations
eval_every: 0              # iterations between evaluations during training (0: only at the end)
eval_splits: [eval, train] # the final evaluation: every listed split from frame 0, policy and base
video: true                # render a rollout video of the first eval sequence

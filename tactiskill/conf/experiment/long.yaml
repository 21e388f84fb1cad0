# A longer CPU run (about an hour on 2 cores), evaluated every 50 iterations.
defaults: [quickstart]
name: long
total_frames: 10_000_000
checkpoint_every: 25
eval_every: 50

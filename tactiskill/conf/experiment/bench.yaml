# The benchmark's CPU budget (dataset=bench; sweep=ablation chooses both): one policy per configuration
# (RH, LH, BiH) and seed, trained on all of its configuration's benchmark sequences. 5 rows x 3 seeds
# x 3 configurations = 45 runs, most of a day on 2 CPU cores (docs/experiments/bench.md).
defaults: [quickstart]
name: bench
total_frames: 3_000_000
checkpoint_every: 25       # iterations
eval_every: 0              # only at the end: the benchmark from frame 0, then its held-out split
eval_splits: [train, eval] # dataset=bench: train = the 73 benchmark sequences, eval = the 8 held-out

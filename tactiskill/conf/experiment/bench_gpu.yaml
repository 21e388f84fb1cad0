# The benchmark at the paper's PPO scale, meant for one GPU (with algo=ppo_paper: 1024 worlds x 32 steps
# a batch, minibatch 8192, 5 epochs): 2000 iterations per configuration and seed. The physics still runs
# on the CPU backend (of the order of 10 h a run on 2 cores, not timed; docs/experiments/bench.md).
#   python -m tactiskill -m sweep=ablation experiment=bench_gpu algo=ppo_paper
defaults: [bench]
name: bench_gpu
total_frames: 65_536_000
checkpoint_every: 100

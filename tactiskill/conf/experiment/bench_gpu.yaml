# The benchmark at the paper's PPO scale, meant for one GPU (with algo=ppo_paper: 1024 worlds x 32 steps
# a batch, minibatch 8192, 5 epochs): 2000 iterations per configuration and seed. On a GPU the physics and
# the env run on MuJoCo Warp (docs/gpu.md); on the CPU backend a run is of the order of 10 h on 2 cores.
#   python -m tactiskill -m sweep=ablation experiment=bench_gpu algo=ppo_paper device=cuda:0 env.backend=warp env.warp_device=cuda:0
defaults: [bench]
name: bench_gpu
total_frames: 65_536_000
checkpoint_every: 100

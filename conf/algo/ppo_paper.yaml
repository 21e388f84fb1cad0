# The paper's PPO table (appendix): batch 32768, minibatch 8192, 5 epochs, lr 3e-4 (GPU scale;
# use with env.num_envs=1024 or more).
defaults: [residual]
name: ppo_paper
frames_per_batch: 32768
minibatch: 8192
epochs: 5
lr: 3.0e-4

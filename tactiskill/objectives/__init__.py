"""PPO objectives (asymmetric actor-critic, residual over a frozen base)."""

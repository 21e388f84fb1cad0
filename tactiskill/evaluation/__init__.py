"""Evaluation: batched rollouts from frame 0, the paper's metrics per episode, plots and videos."""

"""Reward kernels (registered, unweighted) and the composer that applies YAML weights."""

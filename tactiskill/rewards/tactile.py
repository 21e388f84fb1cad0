"""The paper's three tactile reward terms as pure functions (no simulator needed).

Inputs are force tensors whose **last dimension is the fingers** (N); each function returns the
per-sample value over the leading dimensions.
"""

from __future__ import annotations

import torch


def guidance(f_sim: torch.Tensor, f_human: torch.Tensor, tau: float) -> torch.Tensor:
    """Tactile guidance (contact bonus): mean_i 1[f_sim_i > tau] · 1[f_human_i > tau]. Range [0, 1]."""
    return ((f_sim > tau) & (f_human > tau)).to(f_sim.dtype).mean(-1)


def alignment(f_sim: torch.Tensor, f_human: torch.Tensor, sigma: float) -> torch.Tensor:
    """Human-like alignment: mean_i (1 - tanh(|f_sim_i - f_human_i| / sigma)). Range (0, 1]; sigma in N."""
    return (1.0 - torch.tanh((f_sim - f_human).abs() / sigma)).mean(-1)


def excess(f_sim: torch.Tensor, f_human: torch.Tensor, delta: float, f_max: float) -> torch.Tensor:
    """Σ_i max(0, f_sim_i - L_i)², L_i = min(f_human_i + delta, f_max), in N²: the force above the safety limit."""
    return (torch.relu(f_sim - torch.clamp(f_human + delta, max=f_max)) ** 2).sum(-1)


def safety(f_sim: torch.Tensor, f_human: torch.Tensor, delta: float, lam: float, f_max: float) -> torch.Tensor:
    """Contact safety: exp(-lam · Σ_i max(0, f_sim_i - L_i)²), L_i = min(f_human_i + delta, f_max). Range (0, 1]."""
    return torch.exp(-lam * excess(f_sim, f_human, delta, f_max))

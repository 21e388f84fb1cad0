"""Running observation normaliser: y = clip((x - mean) / sqrt(var + eps), -clip, clip).

Statistics are buffers (saved with the module, exported with the policy) updated from collected
batches by the training loop only (``update``), never during a forward pass, so evaluation and
deployment see fixed statistics. The update is the parallel (Chan et al.) merge of batch moments.
"""

from __future__ import annotations

import torch
from torch import nn


class RunningNorm(nn.Module):
    def __init__(self, dim: int, clip: float = 5.0, eps: float = 1e-5):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        self.register_buffer("count", torch.tensor(0.0, dtype=torch.float64))
        self.clip, self.eps = float(clip), float(eps)

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        x = x.reshape(-1, x.shape[-1]).to(self.mean.dtype)
        if not torch.all(torch.isfinite(x)):
            raise FloatingPointError("RunningNorm.update: non-finite observation in the batch")
        n = float(x.shape[0])
        if n == 0:
            return
        b_mean, b_var = x.mean(0), x.var(0, unbiased=False)
        tot = float(self.count) + n
        delta = b_mean - self.mean
        self.mean += delta * (n / tot)
        m2 = self.var * float(self.count) + b_var * n + delta.pow(2) * float(self.count) * n / tot
        self.var.copy_(m2 / tot)
        self.count.fill_(tot)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = (x - self.mean) / torch.sqrt(self.var + self.eps)
        return y.clamp(-self.clip, self.clip)

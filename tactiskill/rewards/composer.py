"""The reward composer: weights from ``conf/reward/*.yaml`` times registered kernels, summed.

A term is ``{kernel: <registered name>, weight: <float>, <kernel kwargs>...}``; a term set to ``null``
(or with weight 0) is skipped, which is how ablations remove a component. Every weighted term is
returned so the env writes it as ``reward_<term>`` and loggers show ``reward/<term>``.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from .kernels import KERNELS


class RewardComposer:
    def __init__(self, terms: Mapping):
        self.terms = {}
        for name, spec in (terms or {}).items():
            if spec is None:
                continue
            spec = dict(spec)
            kernel = spec.pop("kernel", name)
            if kernel not in KERNELS:
                raise KeyError(f"reward.terms.{name}: unknown kernel {kernel!r}; registered: {sorted(KERNELS)}")
            weight = spec.pop("weight", None)
            if weight is None:
                raise KeyError(f"reward.terms.{name}: missing 'weight'")
            if float(weight) == 0.0:
                continue
            self.terms[name] = (KERNELS[kernel], float(weight), spec)
        if not self.terms:
            raise ValueError("reward: no active terms")

    @property
    def active_terms(self) -> list[str]:
        return list(self.terms)

    def __call__(self, ctx) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        out, total = {}, None
        for name, (fn, w, kw) in self.terms.items():
            val = w * fn(ctx, **kw)
            out[name] = val
            total = val if total is None else total + val
        # a sum of finite terms is finite, and a non-finite term makes the sum non-finite: one check
        if not bool(torch.isfinite(total).all()):
            bad = [n for n, v in out.items() if not bool(torch.isfinite(v).all())] or ["(sum overflow)"]
            raise FloatingPointError(f"reward term(s) {bad} not finite")
        return total, out

    def table(self) -> str:
        rows = [f"{'term':<16}{'kernel':<16}{'weight':>8}  params"]
        for name, (fn, w, kw) in self.terms.items():
            rows.append(f"{name:<16}{fn.__name__:<16}{w:>8.3f}  {kw}")
        return "\n".join(rows)

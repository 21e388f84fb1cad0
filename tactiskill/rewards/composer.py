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
            if hasattr(KERNELS[kernel], "error") and "k" not in spec:
                raise KeyError(f"reward.terms.{name}: kernel {kernel!r} needs 'k' (the exp(-k·error) scale)")
            self.terms[name] = (KERNELS[kernel], float(weight), spec)
        if not self.terms:
            raise ValueError("reward: no active terms")
        # exp(-k·error) terms are evaluated together; the others one by one
        self._exp = [n for n, (fn, _, _) in self.terms.items() if hasattr(fn, "error")]
        self._exp_calls = [(self.terms[n][0].error, {p: v for p, v in self.terms[n][2].items() if p != "k"})
                           for n in self._exp]
        self._neg_k = torch.tensor([-float(self.terms[n][2]["k"]) for n in self._exp])
        self._w_exp = torch.tensor([self.terms[n][1] for n in self._exp])
        self._other = [(n, *self.terms[n]) for n in self.terms if n not in self._exp]
        self.deferred = False  # True (the env on a device-resident backend): the finiteness check waits for check()
        self._finite = None  # each term's finiteness since the last check() (deferred only)

    def to(self, device) -> RewardComposer:
        """Put the composer's constants on ``device`` (the env's)."""
        self._neg_k, self._w_exp = self._neg_k.to(device), self._w_exp.to(device)
        return self

    @property
    def active_terms(self) -> list[str]:
        return list(self.terms)

    def __call__(self, ctx) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Weighted terms and their sum. Terms of :func:`~.kernels.exp_kernel` kernels are evaluated together:
        their errors stacked, then one exp / sum-over-hands / weighting for all of them (the same values
        as calling each kernel, in a handful of ops instead of a few per term)."""
        out, total = {}, None
        if self._exp:
            errs = torch.stack([err(ctx, **params) for err, params in self._exp_calls])  # [T, N, H]
            vals = torch.exp(errs * self._neg_k[:, None, None]).sum(-1) * self._w_exp[:, None]
            out.update(zip(self._exp, vals.unbind(0)))
            total = vals.sum(0)
        for name, fn, w, kw in self._other:
            out[name] = w * fn(ctx, **kw)
            total = out[name] if total is None else total + out[name]
        out = {name: out[name] for name in self.terms}  # config order
        if not self.deferred:  # a sum of finite terms is finite, a non-finite term makes it not: one check
            if not bool(torch.isfinite(total).all()):
                self._raise([bool(torch.isfinite(v).all()) for v in out.values()])
        else:  # on the device path the flags stay on the device (no host sync per step) until check() reads them
            finite = torch.stack([torch.isfinite(v).all() for v in out.values()])
            self._finite = finite if self._finite is None else self._finite & finite
        return total, out

    def check(self) -> None:
        """Raise if a term was not finite since the last check (``deferred``: the device path's per-step
        check waits for this; the trainer calls it once per collected batch, the evaluation per rollout)."""
        if self._finite is not None:
            finite, self._finite = self._finite, None
            if not bool(finite.all()):
                self._raise(finite.tolist())

    def _raise(self, finite: list[bool]):
        bad = [n for n, ok in zip(self.terms, finite) if not ok] or ["(sum overflow)"]
        raise FloatingPointError(f"reward term(s) {bad} not finite")

    def table(self) -> str:
        rows = [f"{'term':<16}{'kernel':<16}{'weight':>8}  params"]
        for name, (fn, w, kw) in self.terms.items():
            rows.append(f"{name:<16}{fn.__name__:<16}{w:>8.3f}  {kw}")
        return "\n".join(rows)

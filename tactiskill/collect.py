"""Collecting training batches: TorchRL's collector in the training process, several env processes, or
one env process that collects the next batch while the training process updates on this one.

``algo.collector.workers=1`` (the default): a TorchRL :class:`~torchrl.collectors.Collector` steps the
env in this process, with the policy the update changes in place: strictly on-policy, collection and
update in turn. ``workers > 1``: a :class:`~torchrl.collectors.MultiSyncCollector` over that many env
processes, each with ``env.num_envs / workers`` worlds.

``algo.collector.overlap=true``: :class:`OverlapCollector`, one env process running the same TorchRL
collector, so that on 2 cores the physics and the env's per-step Python work of batch k+1 run beside
the update on batch k instead of after it. The price is a policy lag of one update: batch k+1 is
collected with the weights from before the update on batch k (its stored log-probabilities are those of
the weights that acted, which PPO's ratio and clip use as usual), deterministically: the collector
receives the weights at fixed points (it waits for them rather than reading them as they change), so a
seed gives the same run every time. The first two batches (the normaliser's and the first update's) are
collected in turn, as without overlap.
"""

from __future__ import annotations

import os
import queue
import traceback

import torch
import torch.multiprocessing as mp
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.envs import EnvCreator, ExplorationType


def make_collector(cfg: DictConfig, env, policy, frames_per_batch: int, actor=None, started=None):
    """The collector ``algo.collector`` asks for (module docstring); ``actor``: the module whose weights the
    update changes, which an overlapping collector copies into its own process; ``started``: an
    :class:`OverlapCollector` started earlier (:func:`start_overlap`) to attach instead of a new one."""
    workers, overlap = int(cfg.algo.collector.workers), bool(cfg.algo.collector.overlap)
    device = torch.device(cfg.device)  # the policy and the stored batch (the PPO update's); the env stays on its own
    if workers > 1 and device.type != "cpu":
        raise ValueError(f"algo.collector.workers={workers} collects in CPU processes; with device={cfg.device} keep 1")
    if overlap and (device.type != "cpu" or env.device.type != "cpu"):
        raise ValueError(f"algo.collector.overlap=true collects in a CPU process; with device={cfg.device} and "
                         f"env.backend={cfg.env.backend} keep it false")
    if overlap:
        if workers > 1:
            raise ValueError(f"algo.collector.overlap=true runs one collection process; got algo.collector.workers={workers}"
                             " (set workers=1)")
        if actor is None:
            raise ValueError("an overlapping collector needs the actor whose weights it copies")
        col = started if started is not None else OverlapCollector(cfg, frames_per_batch)
        if col.frames_per_batch != int(frames_per_batch):
            raise ValueError(f"the collection process was started for {col.frames_per_batch} frames a batch, "
                             f"not {frames_per_batch}")
        col.attach(env, actor)
        return col
    if workers <= 1:
        return _in_turn(env, policy, frames_per_batch, device)
    n = int(cfg.env.num_envs)
    if n % workers:
        raise ValueError(f"env.num_envs={n} must be divisible by algo.collector.workers={workers}")
    from .envs.factory import make_env

    make = EnvCreator(lambda: make_env(cfg=cfg, num_envs=n // workers, seed=int(cfg.seed)))
    return MultiSyncCollector([make] * workers, policy, frames_per_batch=frames_per_batch, total_frames=-1,
                              exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False)


def _in_turn(env, policy, frames_per_batch: int, device: torch.device) -> Collector:
    """TorchRL's collector in this process (the policy is feed-forward, with no recurrent state: the
    collector must not add env transforms)."""
    return Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=-1,
                     exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False,
                     env_device=env.device, policy_device=device, storing_device=device)


def update_threads(cfg: DictConfig, threads: int) -> int:
    """The update's torch threads out of ``threads``: one fewer with ``algo.collector.overlap`` (the
    collection process's physics threads run beside it)."""
    return max(1, threads - 1) if bool(cfg.algo.collector.overlap) else threads


def _env_state(env) -> dict:
    """What a checkpoint keeps of the collecting side: the env's reset generator and step count, and torch's
    global generator (the policy's exploration noise)."""
    be = env.base_env
    return {"env_rng": be._rng.get_state(), "env_steps": int(be.env_steps), "torch_rng": torch.get_rng_state()}


def _set_env_state(env, state: dict) -> None:
    be = env.base_env
    be._rng.set_state(state["env_rng"])
    be.env_steps = int(state["env_steps"])
    torch.set_rng_state(state["torch_rng"])


def start_overlap(cfg: DictConfig) -> OverlapCollector | None:
    """With ``algo.collector.overlap``, the collection process started now (it builds its env while this
    process builds its own), for :func:`make_collector` to attach; else None."""
    if not bool(cfg.algo.collector.overlap):
        return None
    return OverlapCollector(cfg, int(cfg.env.num_envs) * int(cfg.algo.horizon))


def _command(commands, parent: int):
    """The next command; None (stop) also when the training process is gone (killed: this process, no
    longer its child, would otherwise wait for ever)."""
    while True:
        try:
            return commands.get(timeout=2.0)
        except queue.Empty:
            if os.getppid() != parent:
                return None


def _worker(cfg: dict, frames_per_batch: int, parent: int, commands, results) -> None:
    """The collection process: the training process's env and policy rebuilt from its config; the first
    command is the training side's env state (:func:`_env_state`) at the point it attaches, then one batch
    per command (the actor's weights to collect with; None ends it)."""
    try:
        from .envs.factory import make_env
        from .policies.factory import build_policy, load_imitator

        torch.set_num_threads(1)  # as the training process while it collects: the physics threads own the cores
        c = OmegaConf.create(cfg)
        env = make_env(cfg=c, seed=int(c.seed))
        policy, actor, _ = build_policy(c, env, load_imitator(c))
        if (state := _command(commands, parent)) is None:
            return
        _set_env_state(env, state)  # where the training process would have made its collector
        col = _in_turn(env, policy, frames_per_batch, torch.device("cpu"))
        batches = iter(col)
        while (weights := _command(commands, parent)) is not None:
            actor.load_state_dict(weights)
            data = next(batches)
            results.put(("batch", data.clone(), _env_state(env)))
        col.shutdown()
        env.close()
    except BaseException:  # noqa: BLE001 - reported to the training process, which raises it
        results.put(("error", traceback.format_exc(), None))


class OverlapCollector:
    """One env process collecting batch k+1 while this process updates on batch k (module docstring).

    Iterating yields batches as a TorchRL collector does; :meth:`update_policy_weights_` (called after each
    update, as for any collector) starts the overlap. After each batch the env of this process takes the
    collecting env's state (:func:`_env_state`), so checkpoints and the curriculum read it as without
    overlap."""

    def __init__(self, cfg: DictConfig, frames_per_batch: int, timeout_s: float = 600.0):
        self.env = self.actor = None
        self.frames_per_batch, self.timeout_s = int(frames_per_batch), float(timeout_s)
        ctx = mp.get_context("spawn")  # a fresh interpreter: a fork would inherit this process's thread pools
        self._commands, self._results = ctx.Queue(), ctx.Queue()
        self._proc = ctx.Process(target=_worker, daemon=True, name="tactiskill-collector",
                                 args=(OmegaConf.to_container(cfg, resolve=True), int(frames_per_batch),
                                       os.getpid(), self._commands, self._results))
        self._proc.start()
        self._in_flight = self._overlap = False

    def attach(self, env, actor) -> None:
        """Collect from here on with ``actor``'s weights, continuing ``env``'s state as it is now (the
        collection process's env takes it), and mirror the state back into ``env`` after each batch."""
        self.env, self.actor = env, actor
        self._commands.put(_env_state(env))

    def __iter__(self):
        while True:
            yield self._next()

    def _next(self):
        if not self._in_flight:
            self._start()
        data, state = self._receive()
        _set_env_state(self.env, state)
        if self._overlap:
            self._start()
        return data

    def _start(self) -> None:
        self._commands.put({k: v.detach().clone() for k, v in self.actor.state_dict().items()})
        self._in_flight = True

    def _receive(self):
        waited = 0.0
        while True:
            try:
                kind, payload, state = self._results.get(timeout=5.0)
                break
            except queue.Empty:
                waited += 5.0
                if not self._proc.is_alive():
                    raise RuntimeError(f"the collection process (algo.collector.overlap=true) died with exit code "
                                       f"{self._proc.exitcode} before returning a batch") from None
                if waited >= self.timeout_s:
                    raise TimeoutError(f"the collection process returned no batch in {self.timeout_s:.0f} s") from None
        self._in_flight = False
        if kind == "error":
            raise RuntimeError(f"the collection process (algo.collector.overlap=true) failed:\n{payload}")
        return payload, state

    def update_policy_weights_(self, *args, **kwargs) -> None:
        """From now on each batch handed out starts the next one with the weights of that moment."""
        self._overlap = True

    def shutdown(self) -> None:
        if self._proc is None:
            return
        if self._proc.is_alive():
            self._commands.put(None)
            self._proc.join(timeout=5.0 if not self._in_flight else 1.0)
            if self._proc.is_alive():  # still collecting a batch nobody will read
                self._proc.terminate()
                self._proc.join(timeout=5.0)
        self._proc = None

"""Process pools of the data pipeline (synthetic generation, grasp search, retargeting).

Workers are forked (spawn would re-run a user's unguarded script in every worker) and each runs one
OpenMP thread. A forked child inherits the parent's OpenMP thread pool as a record without its
threads: once the parent has run any parallel torch operation, the first parallel region in the child
(torch's, or CoACD's convex decomposition, which shares torch's libgomp) waits forever for them. With
one thread no team is formed, and the workers of a pool already share the cores.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import torch


def single_thread() -> None:
    torch.set_num_threads(1)


def process_pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(int(workers), mp_context=multiprocessing.get_context("fork"), initializer=single_thread)

"""The loaders of :class:`~radar_pyg.data.datamodule.RadarDataModule`: :func:`window_loader`
(one split's PyG ``DataLoader``), the sampler of distributed evaluation and the
``worker_init_fn`` of every loader.

Distributed runs (``torch.distributed`` initialised, world size > 1): val / test / predict
loaders use :class:`EvalDistributedSampler`, so every window is evaluated on exactly one
process; :func:`distributed_rank_world` tells the data module whether it runs distributed.
:class:`LoaderWorkerInit`: one torch thread per loader worker, Lightning's worker seeding kept.
"""

from __future__ import annotations

import os
from typing import Iterator

import torch
from torch.utils.data import DistributedSampler, WeightedRandomSampler
from torch_geometric.loader import DataLoader


class EvalDistributedSampler(DistributedSampler):
    """Indices ``rank, rank + R, ...`` of ``range(len(dataset))`` for process ``rank`` of
    ``R = num_replicas``: over all ranks every index exactly once, no padding (ranks differ
    by at most one window), no shuffling. Every rank needs a window (DDP syncs buffers in
    the first forward pass; a rank without a batch would hang): ``0 < len < R`` is a
    ``ValueError``. Lightning's ``UnrepeatedDistributedSampler`` splits the same way, but it
    sits with Lightning's internals (``lightning.pytorch.overrides``) and fails a bare assert.
    """

    def __init__(self, dataset, num_replicas: int | None = None, rank: int | None = None) -> None:
        super().__init__(dataset, num_replicas=num_replicas, rank=rank, shuffle=False, drop_last=False)
        n = len(dataset)
        if 0 < n < self.num_replicas:
            raise ValueError(
                f"EvalDistributedSampler: {n} window(s) cannot be spread over {self.num_replicas} "
                "processes (each needs one); evaluate on fewer devices or a larger split"
            )
        self.total_size = n
        self.num_samples = len(range(self.rank, n, self.num_replicas))

    def __iter__(self) -> Iterator[int]:
        return iter(range(self.rank, self.total_size, self.num_replicas))


def distributed_rank_world() -> tuple[int, int]:
    """``(rank, world_size)`` of the initialised default process group, else ``(0, 1)``."""
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        return torch.distributed.get_rank(), torch.distributed.get_world_size()
    return 0, 1


class LoaderWorkerInit:
    """``worker_init_fn`` of the loaders: one torch thread per loader worker, then, when
    ``seed_everything(..., workers=True)`` asked for it (``PL_SEED_WORKERS``), Lightning's
    worker seeding (Lightning adds it only to loaders without a ``worker_init_fn``)."""

    def __init__(self, rank: int = 0) -> None:
        self.rank = int(rank)

    def __call__(self, worker_id: int) -> None:
        torch.set_num_threads(1)
        if int(os.environ.get("PL_SEED_WORKERS", 0)):
            from lightning.fabric.utilities.seed import pl_worker_init_function

            pl_worker_init_function(worker_id, rank=self.rank)


def window_loader(
    dataset,
    batch_size: int,
    num_workers: int,
    train: bool,
    repeat_factors: torch.Tensor | None = None,
    rank_world: tuple[int, int] | None = None,
) -> DataLoader:
    """One split's PyG ``DataLoader`` of windows (``dropped_pos`` batched with its own vector).

    Training: shuffled, or drawn with replacement in proportion to ``repeat_factors`` (one
    per window; Lightning wraps the sampler under DDP). Evaluation: in order, split over the
    processes by :class:`EvalDistributedSampler` when ``rank_world`` (default
    :func:`distributed_rank_world`) has more than one. Persistent workers when
    ``num_workers > 0``, each initialised by :class:`LoaderWorkerInit`.
    """
    rank, world = distributed_rank_world() if rank_world is None else rank_world
    sampler, shuffle = None, train
    if not train and world > 1:
        sampler = EvalDistributedSampler(dataset, world, rank)
    if train and repeat_factors is not None:
        sampler, shuffle = WeightedRandomSampler(repeat_factors, len(dataset), replacement=True), False
    return DataLoader(
        dataset,
        batch_size=batch_size,
        shuffle=shuffle,
        sampler=sampler,
        num_workers=num_workers,
        persistent_workers=num_workers > 0,
        follow_batch=["dropped_pos"],
        worker_init_fn=LoaderWorkerInit(rank),
    )

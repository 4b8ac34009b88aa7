"""radar_pyg.data.loaders: every evaluation window on one process (distributed runs), Lightning's
DDP keeping that sampler, loader workers of one thread seeded as Lightning seeds them."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from fixtures_datamodule import make_dm, small_root
from radar_pyg.data import datamodule as datamodule_module
from radar_pyg.data.datamodule import EvalDistributedSampler, LoaderWorkerInit


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    return small_root(tmp_path_factory.mktemp("loaders"))


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("cache")


@pytest.mark.parametrize("size, world", [(7, 2), (1, 1), (11, 3), (0, 2)])
def test_eval_sampler_partitions_the_indices_exactly(size, world):
    per_rank = [list(EvalDistributedSampler(range(size), num_replicas=world, rank=r)) for r in range(world)]
    flat = [i for indices in per_rank for i in indices]
    assert sorted(flat) == list(range(size))  # nothing missing, nothing twice
    assert [len(EvalDistributedSampler(range(size), world, r)) for r in range(world)] == [len(i) for i in per_rank]
    assert max(map(len, per_rank)) - min(map(len, per_rank)) <= 1
    if size % world:  # what the sampler avoids: torch's DistributedSampler repeats windows
        padded = [
            i
            for r in range(world)
            for i in torch.utils.data.DistributedSampler(range(size), num_replicas=world, rank=r, shuffle=False)
        ]
        assert len(padded) > len(set(padded)) == size


def test_eval_sampler_needs_a_window_per_rank():
    with pytest.raises(ValueError, match="2 window.*over 3 processes.*fewer devices"):
        EvalDistributedSampler(range(2), num_replicas=3, rank=0)


def test_distributed_eval_loaders_score_every_window_once(root, cache, monkeypatch):
    """Two simulated ranks: val / test / predict windows split exactly; train left to Lightning."""
    dm = make_dm(root, cache, features="raw")
    seen = {"val": [], "test": [], "predict": []}
    for rank in (0, 1):
        monkeypatch.setattr(datamodule_module, "_distributed_rank_world", lambda r=rank: (r, 2))
        assert dm.train_dataloader().sampler.__class__.__name__ == "RandomSampler"
        for split, loader in (
            ("val", dm.val_dataloader()),
            ("test", dm.test_dataloader()),
            ("predict", dm.predict_dataloader()),
        ):
            assert isinstance(loader.sampler, EvalDistributedSampler) and loader.sampler.rank == rank
            seen[split] += [(b.sequence[g], int(b.window[g])) for b in loader for g in range(b.num_graphs)]
    for split, windows in seen.items():
        subset = dm.subsets["test" if split == "predict" else split]
        everything = [(subset[i].sequence, int(subset[i].window)) for i in range(len(subset))]
        assert len(windows) == len(set(windows)) and sorted(windows) == sorted(everything), split
    assert len(seen["val"]) % 2 == 1  # an odd split: torch's DistributedSampler would repeat one


def test_lightning_ddp_keeps_the_eval_sampler():
    """Lightning (use_distributed_sampler=True) injects its own sampler only where the loader's is
    not a DistributedSampler; for predict it rebuilds the loader but keeps the sampler's indices."""
    from lightning.pytorch import Trainer
    from lightning.pytorch.trainer.connectors.data_connector import _process_dataloader
    from lightning.pytorch.trainer.states import RunningStage, TrainerFn
    from torch_geometric.data import Data
    from torch_geometric.loader import DataLoader

    windows = [Data(pos=torch.zeros(1, 3), k=torch.tensor([k])) for k in range(7)]
    trainer = Trainer(
        accelerator="cpu",
        devices=2,
        strategy="ddp",
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
    )
    assert trainer._accelerator_connector.is_distributed
    ours = DataLoader(windows, batch_size=2, sampler=EvalDistributedSampler(windows, num_replicas=2, rank=1))
    assert trainer._data_connector._requires_distributed_sampler(DataLoader(windows, batch_size=2))
    assert not trainer._data_connector._requires_distributed_sampler(ours)
    for stage, fn in (
        (RunningStage.VALIDATING, TrainerFn.VALIDATING),
        (RunningStage.TESTING, TrainerFn.TESTING),
        (RunningStage.PREDICTING, TrainerFn.PREDICTING),
    ):
        loader = _process_dataloader(trainer, fn, stage, ours)
        assert [b.k.tolist() for b in loader] == [[1, 3], [5]], stage


def test_loader_workers_run_one_thread_and_keep_lightnings_seeding(root, cache, monkeypatch):
    from lightning.fabric.utilities.seed import pl_worker_init_function

    dm = make_dm(root, cache, features="raw")
    for loader in (dm.train_dataloader(), dm.val_dataloader(), dm.test_dataloader()):
        assert isinstance(loader.worker_init_fn, LoaderWorkerInit)
    threads = torch.get_num_threads()
    try:
        monkeypatch.setenv("PL_SEED_WORKERS", "1")  # as seed_everything(..., workers=True) sets it
        torch.manual_seed(5)
        LoaderWorkerInit(rank=1)(3)
        ours = (torch.get_num_threads(), torch.initial_seed(), torch.rand(1))
        torch.manual_seed(5)
        pl_worker_init_function(3, rank=1)
        assert ours[0] == 1 and ours[1] == torch.initial_seed() and torch.equal(ours[2], torch.rand(1))
    finally:
        torch.set_num_threads(threads)

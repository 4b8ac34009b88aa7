"""NuScenesWindows (radar_pyg.data.nuscenes_dataset): the nuScenes windows in the processed
cache, equal to the reader's windows, reused on the second construction, ready for the
RadarScenes transforms (FixedPoints to the thesis's 625 points)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from radar_pyg.data.nuscenes_dataset import NuScenesWindows
from radar_pyg.io.nuscenes import NuScenesRoot, iter_windows
from radar_pyg.transforms.fixed_points import FixedPoints

SEED, N_SCENES, DURATION = 3, 2, 6.0


def test_cached_windows_equal_the_readers_and_are_reused(simulated_nuscenes, tmp_path):
    dataroot = simulated_nuscenes(N_SCENES, DURATION, SEED)
    ds = NuScenesWindows(dataroot, cache_dir=tmp_path, num_workers=0)
    root = NuScenesRoot(dataroot)
    windows = [w for s in root.scenes() for w in iter_windows(root, s)]
    assert len(ds) == len(windows) and ds.processed_sequences == root.scenes()
    for i in (0, len(ds) - 1):
        d, w = ds[i], windows[i]
        np.testing.assert_array_equal(d.pos[:, 0].numpy(), w.fields["x"])
        assert d.y.tolist() == w.fields["class_id"].tolist() and d.uuid == w.fields["uuid"].tolist()
        np.testing.assert_array_equal(d.vx_comp.numpy(), w.fields["vx_comp"])
    total = torch.bincount(torch.cat([ds[i].y for i in range(len(ds))]), minlength=4)
    assert torch.equal(ds.class_counts(), total) and ds.num_classes == 4
    again = NuScenesWindows(dataroot, cache_dir=tmp_path, num_workers=0)
    assert again.processed_sequences == [] and len(again) == len(ds)
    train = NuScenesWindows(dataroot, split="train", cache_dir=tmp_path, num_workers=0)
    assert train.sequence_names == root.scenes("train") and 0 < len(train) < len(ds)
    fixed = FixedPoints(625, static_class=3, seed=0)(ds[3].clone())
    assert fixed.pos.shape[0] == 625 and fixed.vx_comp.shape[0] == 625


def test_a_pre_transform_worker_processes_cannot_take_is_a_one_line_error(simulated_nuscenes, tmp_path):
    dataroot = simulated_nuscenes(N_SCENES, DURATION, SEED)
    with pytest.raises(ValueError, match=r"^pre_transform .* cannot be sent to worker processes .*num_workers=0$"):
        NuScenesWindows(dataroot, cache_dir=tmp_path, pre_transform=lambda d: d, num_workers=2)
    assert not list(tmp_path.rglob("*.pt"))  # nothing processed, nothing half-written

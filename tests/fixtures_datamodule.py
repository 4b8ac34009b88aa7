"""A small RadarScenes root and the RadarDataModule the data-module tests build on it."""

from __future__ import annotations

from pathlib import Path

from fixtures_radarscenes import write_root
from radar_pyg.data.datamodule import RadarDataModule

TRAIN = [f"sequence_{i}" for i in (1, 2, 3, 4, 5)]
TEST = ["sequence_6", "sequence_7"]


def small_root(folder: Path, relabelled=()) -> Path:
    """5 train + 2 validation (= test) sequences of 1.2 s (3 windows each, 150-175 detections
    a window), :func:`fixtures_radarscenes.write_root`; in ``relabelled`` the pedestrian is a CAR."""
    categories = {**{n: "train" for n in TRAIN}, **{n: "validation" for n in TEST}}
    return write_root(folder / "radarscenes", categories, relabelled=relabelled)


def make_dm(root, cache, **kw) -> RadarDataModule:
    """A data module of 120 points a window, batch 2, loading in the process, 20 % of the train
    sequences validating; ``kw`` overrides; prepared and set up for ``fit``."""
    args = dict(
        root=str(root),
        cache_dir=str(cache),
        num_points=120,
        batch_size=2,
        num_workers=0,
        val_fraction=0.2,
        process_workers=0,
    )
    args.update(kw)
    dm = RadarDataModule(**args)
    dm.prepare_data()
    dm.setup("fit")
    return dm

"""Write a whole simulated dataset in the RadarScenes layout, through
:mod:`radar_pyg.io.radarscenes_writer` (the only code that writes dataset files)."""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from .._validate import check_bool, check_int, check_real
from .config import SimConfig
from .sequence import simulate_sequence


def split_categories(n: int, validation_fraction: float = 0.25) -> list[str]:
    """Official-split category of each of ``n`` sequences: every ``1/fraction``-th one is
    "validation" (interleaved, so both splits see every part of the seed's draws), at
    least one when ``n >= 2`` and ``fraction > 0``; the rest "train"."""
    validation_fraction = check_real(validation_fraction, "validation_fraction", 0.0, 1.0, high_open=True)
    cats = [
        "validation" if math.floor((i + 1) * validation_fraction) > math.floor(i * validation_fraction) else "train"
        for i in range(n)
    ]
    if n >= 2 and validation_fraction > 0 and "validation" not in cats:
        cats[-1] = "validation"
    return cats


def _one(args) -> tuple[str, int]:
    root, name, category, seed, index, duration, cfg = args
    from ..io.radarscenes_writer import write_sequence

    res = simulate_sequence(seed, index, duration, cfg)
    write_sequence(root, name, category, res.radar_data, res.odometry)
    return name, int(res.radar_data.size)


def simulate_radarscenes(
    out: str | os.PathLike,
    sequences: int = 4,
    duration: float = 30.0,
    seed: int = 0,
    validation_fraction: float = 0.25,
    workers: int = 1,
    config: SimConfig | None = None,
    progress: bool = True,
    overwrite: bool = False,
    categories: list[str] | None = None,
) -> Path:
    """Simulate ``sequences`` drives of ``duration`` s each and write them under ``out``.

    Writes ``out/data/sequences.json`` (train and validation categories, see
    :func:`split_categories`), ``out/data/sensors.json`` (the configured mountings) and per
    sequence ``sequence_<i>/scenes.json``, ``radar_data.h5`` and an empty ``camera/``.
    Sequence ``i`` (1-based name) is drawn from seed ``(seed, i - 1)``, so the bytes do not
    depend on ``workers`` (processes used in parallel). Shows a tqdm bar when ``progress``.
    A folder whose ``data/`` is not empty (e.g. a real dataset) is refused unless
    ``overwrite``. ``categories``: the category of each sequence, in order (``"train"`` /
    ``"validation"``), instead of :func:`split_categories` (``validation_fraction`` is
    then not used). Returns ``out``.
    """
    from ..io.radarscenes_writer import write_sensors_json, write_sequences_json

    sequences = check_int(sequences, "sequences", minimum=1)
    duration = check_real(duration, "duration", 0, low_open=True, unit="s")
    seed = check_int(seed, "seed", minimum=0)
    workers = check_int(workers, "workers", minimum=1)
    check_bool(progress, "progress")
    check_bool(overwrite, "overwrite")
    cfg = SimConfig() if config is None else config
    if len(cfg.mountings) != 4:
        raise ValueError(
            f"config.mountings: {len(cfg.mountings)} sensors, RadarScenes has 4; give 4 (x, y, yaw) mountings"
        )
    root = Path(out)
    if not overwrite and (root / "data").is_dir() and any((root / "data").iterdir()):
        raise ValueError(
            f"out: {root / 'data'} is not empty (an existing dataset?); "
            "choose an empty folder or pass overwrite=True (--overwrite)"
        )
    root.mkdir(parents=True, exist_ok=True)
    if categories is None:
        cats = split_categories(sequences, validation_fraction)
    else:
        cats = list(categories)
        if len(cats) != sequences or any(c not in ("train", "validation") for c in cats):
            raise ValueError(f"categories: need {sequences} entries, each 'train' or 'validation'; got {cats!r}")
    names = [f"sequence_{i + 1}" for i in range(sequences)]
    jobs = [(str(root), names[i], cats[i], seed, i, float(duration), cfg) for i in range(sequences)]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=sequences, desc="simulating", unit="seq")
    try:
        if workers == 1 or sequences == 1:
            for job in jobs:
                _one(job)
                if bar is not None:
                    bar.update(1)
        else:
            with ProcessPoolExecutor(max_workers=min(workers, sequences), mp_context=get_context("spawn")) as ex:
                for _ in ex.map(_one, jobs):
                    if bar is not None:
                        bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    write_sequences_json(root, dict(zip(names, cats)))
    write_sensors_json(root, {i + 1: {"x": m[0], "y": m[1], "yaw": m[2]} for i, m in enumerate(cfg.mountings)})
    return root


def official_scene_names(
    n: int, version: str = "v1.0-mini", validation_fraction: float = 0.25, categories: list[str] | None = None
) -> list[str]:
    """Names for ``n`` simulated scenes from the devkit's official split lists
    (``nuscenes.utils.splits``), so that ``create_splits_scenes`` puts them where it puts
    real scenes: the scenes whose :func:`split_categories` entry (or ``categories`` entry,
    ``"train"`` / ``"validation"``, when given) is "validation" take the next name of
    ``mini_val`` (version ``v1.0-mini``) or ``val`` (any other version), the others the
    next of ``mini_train`` or ``train``. ``ValueError`` when a list runs out (v1.0-mini
    has 8 + 2 scenes)."""
    from nuscenes.utils import splits

    n = check_int(n, "scenes", minimum=1)
    if categories is None:
        categories = split_categories(n, validation_fraction)
    elif len(categories) != n or any(c not in ("train", "validation") for c in categories):
        raise ValueError(f"categories: need {n} entries, each 'train' or 'validation'; got {list(categories)!r}")
    mini = version == "v1.0-mini"
    lists = {
        "train": splits.mini_train if mini else splits.train,
        "validation": splits.mini_val if mini else splits.val,
    }
    used = {"train": 0, "validation": 0}
    out = []
    for cat in categories:
        if used[cat] >= len(lists[cat]):
            raise ValueError(
                f"scenes: {n} scenes need more than the {len(lists[cat])} official '{cat}' names of {version}; "
                "write fewer scenes or a larger version (--version v1.0-trainval)"
            )
        out.append(lists[cat][used[cat]])
        used[cat] += 1
    return out


def _one_nuscenes(args):
    from .nuscenes import simulate_nuscenes_scene

    seed, index, duration, cfg = args
    return simulate_nuscenes_scene(seed, index, duration, cfg)


def simulate_nuscenes(
    out: str | os.PathLike,
    scenes: int = 4,
    seed: int = 0,
    duration: float = 20.0,
    version: str = "v1.0-mini",
    validation_fraction: float = 0.25,
    workers: int = 1,
    config: SimConfig | None = None,
    progress: bool = True,
    overwrite: bool = False,
    categories: list[str] | None = None,
) -> Path:
    """Simulate ``scenes`` drives of ``duration`` s and write them as the nuScenes dataroot
    ``out`` (:mod:`radar_pyg.sim.nuscenes`, :func:`radar_pyg.io.nuscenes_writer.write_nuscenes`).

    Scene ``i`` is drawn from seed ``(seed, i)`` whatever ``workers``; its name is the
    ``i``-th of :func:`official_scene_names`. A dataroot whose ``<version>/`` folder is not
    empty is refused unless ``overwrite``. ``categories``: the split of each scene, in order
    (``"train"`` / ``"validation"``), instead of :func:`split_categories`. Returns ``out``.
    """
    from ..io.nuscenes_writer import write_nuscenes

    scenes = check_int(scenes, "scenes", minimum=1)
    duration = check_real(duration, "duration", 1.0, unit="s")
    seed = check_int(seed, "seed", minimum=0)
    workers = check_int(workers, "workers", minimum=1)
    check_bool(progress, "progress")
    check_bool(overwrite, "overwrite")
    names = official_scene_names(scenes, version, validation_fraction, categories)
    root = Path(out)
    if not overwrite and (root / version).is_dir() and any((root / version).iterdir()):
        raise ValueError(
            f"out: {root / version} is not empty (an existing dataroot?); "
            "choose an empty folder or pass overwrite=True (--overwrite)"
        )
    jobs = [(seed, i, float(duration), config) for i in range(scenes)]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=scenes, desc="simulating", unit="scene")
    records = []
    try:
        if workers == 1 or scenes == 1:
            it = map(_one_nuscenes, jobs)
        else:
            ex = ProcessPoolExecutor(max_workers=min(workers, scenes), mp_context=get_context("spawn"))
            it = ex.map(_one_nuscenes, jobs)
        for rec in it:
            records.append(rec)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        if workers > 1 and scenes > 1:
            ex.shutdown()
    root.mkdir(parents=True, exist_ok=True)
    return write_nuscenes(root, list(zip(names, records)), version=version, salt=f"radar_pyg-sim-{seed}")

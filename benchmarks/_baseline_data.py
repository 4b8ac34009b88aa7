"""Where the difficulty baselines' data come from and where their predictions go.

:class:`Source` reads the sequences and 500 ms windows of a RadarScenes root or a nuScenes
dataroot (the format told from the files) through the project's readers;
:func:`split_windows` yields every window of a category (each detection once), the order
of ``difficulty.load_split``; :func:`write_baseline_predictions` writes each baseline's
class per test detection as a run's ``predictions.csv`` (``radar_pyg.reports``), so the
tools that read a model's predictions (``benchmarks/per_object.py``) read a baseline's too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _operating_point import SHORT_NAMES

from radar_pyg.classes import NUSCENES_THESIS, RADARSCENES_BENCHMARK
from radar_pyg.io.radarscenes import RadarScenesRoot, iter_windows


class Source:
    """The sequences, windows and classes of a RadarScenes root or a nuScenes dataroot."""

    def __init__(self, root: Path):
        from radar_pyg.data.sources import NUSCENES, detect_source, static_class

        src = detect_source(root, "sim-default")
        self.root, self.nuscenes = Path(root), None
        if src.format == NUSCENES:
            from radar_pyg.io.nuscenes import NuScenesRoot

            self.nuscenes = NuScenesRoot(src.root, src.version)
        self.mapping = NUSCENES_THESIS if self.nuscenes is not None else RADARSCENES_BENCHMARK
        self.class_names, self.static = list(self.mapping.names), static_class(self.mapping)
        self.short_names = [n.lower()[:7] for n in self.class_names] if self.nuscenes else list(SHORT_NAMES)

    def sequences(self, category: str) -> list[str]:
        if self.nuscenes is None:
            return RadarScenesRoot(self.root).sequences(category)
        return self.nuscenes.scenes({"train": "train", "validation": "val"}[category])

    def windows(self, name: str):
        if self.nuscenes is None:
            return iter_windows(self.root, name, window_ms=500)
        from radar_pyg.io import nuscenes

        return nuscenes.iter_windows(self.nuscenes, name, window_ms=500, mapping=self.mapping)


def open_source(root) -> Source:
    return root if isinstance(root, Source) else Source(root)


def split_windows(root: Path, category: str):
    """Every 500 ms window (non-overlapping: each detection once) of the sequences of ``category``."""
    src = open_source(root)
    for name in src.sequences(category):
        yield from src.windows(name)


def split_names(root: Path, category: str, exclude=(), only=None) -> list[str]:
    """The sequences of ``category`` in ``RadarScenesRoot`` order, without ``exclude``, or
    only those in ``only``; an ``only`` / ``exclude`` name not in the category is an error."""
    names = open_source(root).sequences(category)
    for given in (exclude, only or ()):
        missing = [n for n in given if n not in names]
        if missing:
            raise ValueError(f"{root}: sequence '{missing[0]}' is not a '{category}' sequence; check --val-sequences")
    return [n for n in names if n not in set(exclude) and (only is None or n in set(only))]


def split_ids(windows) -> dict[str, np.ndarray]:
    """Per detection of ``windows`` (:func:`split_windows`, the order of ``difficulty.load_split``): ``sequence``,
    ``window``, ``det_index``, ``uuid``, ``x``, ``y`` and ``true`` (class): the columns of a
    predictions.csv but ``pred``."""
    cols = {k: [] for k in ("sequence", "window", "det_index", "uuid", "x", "y", "true")}
    for w in windows:
        n = len(w.fields["x"])
        cols["sequence"].append(np.full(n, w.sequence, dtype=object)), cols["window"].append(np.full(n, w.index))
        cols["det_index"].append(np.arange(n)), cols["uuid"].append(np.asarray(w.fields["uuid"], dtype=object))
        cols["x"].append(w.fields["x"]), cols["y"].append(w.fields["y"]), cols["true"].append(w.fields["class_id"])
    return {k: np.concatenate(v) for k, v in cols.items()}


def write_baseline_predictions(out: Path, root, res: dict) -> None:
    """``out/point.csv`` and ``out/neighbourhood.csv`` from ``res[key].pop("predictions")``
    (:func:`radar_pyg.reports.write_predictions_csv`, each file written whole or not at all)."""
    from radar_pyg._atomic import atomic_path
    from radar_pyg.reports import write_predictions_csv

    ids = split_ids(split_windows(root, "validation"))
    out.mkdir(parents=True, exist_ok=True)
    for key in ("point", "neighbourhood"):
        with atomic_path(out / f"{key}.csv") as tmp:
            write_predictions_csv(tmp, {**ids, "pred": res[key].pop("predictions")}, res["class_names"])

"""NuScenesWindows: the windows of a nuScenes dataroot, processed once into the keyed cache
of :class:`~radar_pyg.data.dataset.RadarScenesWindows` (same layout, atomicity, parallel
workers, ``meta.json`` class counts and moments; every method of that class works).

``NuScenesWindows(root, version="v1.0-mini", scenes=None, split=None, window_ms=500,
mapping="nuscenes_thesis", filters="default", box_scale=1.2, reference_channel="RADAR_FRONT",
pre_transform=None, transform=None, cache_dir=None, num_workers=None, force_reload=False)``:
one ``Data`` per sample with radar (:mod:`radar_pyg.io.nuscenes`, then ``window_to_data``,
plus ``vx_comp``/``vy_comp``), scenes in table order (``scenes``: names; ``split``: an
official split, :func:`radar_pyg.io.nuscenes_root.official_splits`).

The devkit database is loaded once, in the constructor; each scene to process becomes a
plain-data :func:`~radar_pyg.io.nuscenes.scene_plan`, so worker processes never load the
tables. Cache folder ``<cache_dir>/<dataroot name>-<version>-<params key>/<scene>-<raw key>``:
the params key hashes the resolved dataroot, version, window, mapping, filter states, box
scale, reference channel, ``repr`` and code of ``pre_transform`` and the cache format; the
*raw key* of a scene hashes size and mtime of the 13 tables (a pcd file replaced in place
without any table change is not noticed: pass ``force_reload=True``).

:class:`NuScenesOptions`: the reader's options as one typed init argument of
:class:`~radar_pyg.data.RadarDataModule` (YAML ``data.init_args.nuscenes``, validated by
jsonargparse and at construction); :func:`reader_kwargs` turns them into the keyword
arguments of ``NuScenesWindows``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Literal, Optional, Sequence

import numpy as np
from torch_geometric.data import Data, Dataset

import radar_pyg
from radar_pyg._validate import check_int, check_real
from radar_pyg.classes import ClassMapping, get_mapping
from radar_pyg.data.cache import (
    CACHE_FORMAT_VERSION,
    code_hashes,
    mapping_key,
    params_hash,
    stable_repr,
)
from radar_pyg.data.dataset import RadarScenesWindows


@dataclass(frozen=True)
class NuScenesOptions:
    """Options of the nuScenes reader (:mod:`radar_pyg.io.nuscenes`) a data module passes on.

    Args:
        filters: the devkit's radar point filters to start from: ``"default"``
            (``RadarPointCloud.default_filters()``: invalid_state 0, dyn_prop 0-6,
            ambig_state 3) or ``"none"`` (``disable_filters()``: every point);
            :func:`radar_pyg.io.nuscenes.filter_states`.
        invalid_states, dynprop_states, ambig_states: the values of that pcd field a point
            must have to be kept, replacing the list of ``filters`` (``None``: keep it); e.g.
            ``dynprop_states: [0, 2, 6]`` keeps the moving points only.
        box_scale: growth of the boxes' w, l, h for the labels (the devkit's ``wlh_factor``;
            radar points scatter around an object's outline).
        reference_channel: the radar whose key frame times and places a window.

    ``window_ms`` (the window length T) and ``mapping`` are the data module's own arguments.
    """

    filters: Literal["default", "none"] = "default"
    invalid_states: Optional[tuple[int, ...]] = None
    dynprop_states: Optional[tuple[int, ...]] = None
    ambig_states: Optional[tuple[int, ...]] = None
    box_scale: float = 1.2
    reference_channel: str = "RADAR_FRONT"

    def __post_init__(self) -> None:
        from radar_pyg.io.nuscenes_writer import NUSCENES_RADAR_CHANNELS

        where = "data.init_args.nuscenes"
        if self.filters not in ("default", "none"):
            raise ValueError(f"{where}.filters: {self.filters!r}; use 'default' or 'none'")
        for name in ("invalid_states", "dynprop_states", "ambig_states"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, (str, bytes)) or not all(_is_int(x) for x in v)):
                raise ValueError(f"{where}.{name}: {v!r}; give a list of integer field values or null")
            if v is not None:
                object.__setattr__(self, name, tuple(int(x) for x in v))  # frozen: a shared default stays intact
        check_real(self.box_scale, f"{where}.box_scale", 0, low_open=True)
        if self.reference_channel not in NUSCENES_RADAR_CHANNELS:
            raise ValueError(
                f"{where}.reference_channel: {self.reference_channel!r}; choose one of {list(NUSCENES_RADAR_CHANNELS)}"
            )

    def states(self) -> dict[str, list[int]]:
        """The three kept-value lists (what ``filters`` of the reader takes as a dict)."""
        from radar_pyg.io.nuscenes import filter_states

        base = filter_states(self.filters)
        names = ("invalid_states", "dynprop_states", "ambig_states")
        return {n: list(b if getattr(self, n) is None else getattr(self, n)) for n, b in zip(names, base)}


NUSCENES_DEFAULTS = NuScenesOptions()
"""The reader's defaults (frozen: safe as a shared default argument)."""


def _is_int(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def reader_kwargs(fmt: str, options: NuScenesOptions, stride_ms: float | None) -> dict:
    """The reader options of a data module for format ``fmt`` as ``NuScenesWindows`` keyword
    arguments (``{}`` for RadarScenes); one-line errors for what does not apply to ``fmt``."""
    if fmt != "nuscenes":
        if options != NUSCENES_DEFAULTS:
            raise ValueError(
                "nuscenes: reader options for a nuScenes dataroot, but the data is RadarScenes; leave it null"
            )
        return {}
    if stride_ms is not None:
        raise ValueError("stride_ms: nuScenes has one window per key frame; leave stride_ms null")
    return {"filters": options.states(), "box_scale": options.box_scale, "reference_channel": options.reference_channel}


def tables_key(table_root: Path) -> str:
    """Hash of size and mtime (ns) of the 13 tables of a version folder."""
    from radar_pyg.io.nuscenes_writer import TABLES

    stats = []
    for t in TABLES:
        st = (table_root / f"{t}.json").stat()
        stats.append([t, st.st_size, st.st_mtime_ns])
    return params_hash(stats)


class NuScenesWindows(RadarScenesWindows):
    """The windows of a nuScenes dataroot as a cached PyG dataset (see the module docstring).

    Attributes as :class:`RadarScenesWindows` (``sequence_names`` are scene names), plus
    ``nuscenes`` (the :class:`~radar_pyg.io.nuscenes.NuScenesRoot`).
    """

    def __init__(
        self,
        root: str | os.PathLike,
        version: str = "v1.0-mini",
        scenes: Sequence[str] | None = None,
        split: str | None = None,
        window_ms: float = 500,
        mapping: str | ClassMapping = "nuscenes_thesis",
        filters="default",
        box_scale: float = 1.2,
        reference_channel: str = "RADAR_FRONT",
        pre_transform: Callable[[Data], Data] | None = None,
        transform: Callable[[Data], Data] | None = None,
        cache_dir: str | os.PathLike | None = None,
        num_workers: int | None = None,
        force_reload: bool = False,
        log: bool = True,
    ) -> None:
        from radar_pyg.io.nuscenes import NuScenesRoot, class_lut, filter_states

        Dataset.__init__(self, None, transform=transform, pre_transform=pre_transform, log=log)
        self.window_ms = check_real(window_ms, "window_ms", 0, low_open=True, unit="ms")
        self.stride_ms, self.odometry = None, "nuscenes"
        self.box_scale = check_real(box_scale, "box_scale", 0, low_open=True)
        num_workers = check_int(num_workers, "num_workers", minimum=0, allow_none=True)
        self.nuscenes = NuScenesRoot(root, version)
        self.raw_root = self.nuscenes.dataroot
        self.root = str(self.raw_root)
        available = self.nuscenes.scenes(split)
        names = available if scenes is None else list(dict.fromkeys(scenes))
        unknown = [s for s in names if s not in set(available)]
        if unknown:
            raise ValueError(
                f"scenes: {unknown[:5]} not in {self.nuscenes.table_root / 'scene.json'}"
                + (f" (split {split})" if split else "")
                + "; pass names listed there"
            )
        self.sequence_names: list[str] = names
        self.mapping = get_mapping(mapping) if isinstance(mapping, str) else mapping
        self.reference_channel = reference_channel
        self._lut, self._states = class_lut(self.nuscenes, self.mapping), filter_states(filters)
        self.num_workers = min(4, os.cpu_count() or 1) if num_workers is None else num_workers
        self.params = {
            "format": CACHE_FORMAT_VERSION,
            "reader": "nuscenes",
            "radar_pyg": radar_pyg.__version__,
            "root": str(self.raw_root),
            "version": version,
            "window_ms": self.window_ms,
            "mapping": mapping_key(self.mapping),
            "filters": [list(s) for s in self._states],
            "box_scale": self.box_scale,
            "reference_channel": reference_channel,
            "pre_transform": stable_repr(pre_transform),
            "pre_transform_code": code_hashes(pre_transform),
        }
        self._open_keyed_cache(cache_dir, f"{self.raw_root.name}-{version}", force_reload)

    _UNIT = "scene"

    def _raw_keys(self) -> dict[str, str]:
        """Every scene's windows come from the version folder's tables: one key for all."""
        return dict.fromkeys(self.sequence_names, tables_key(self.nuscenes.table_root))

    def _job(self, name: str, raw: str, final: Path) -> dict:
        from radar_pyg.io.nuscenes import scene_plan

        return {
            "format": "nuscenes",
            "sequence": name,
            "raw": raw,
            "final_dir": str(final),
            "plan": scene_plan(self.nuscenes, name, self.window_ms, self.reference_channel),
            "states": self._states,
            "lut": self._lut,
            "box_scale": self.box_scale,
            "mapping": self.mapping,
            "pre_transform": self.pre_transform,
        }

    def drive_windows(self, scene: str):
        """The windows of a whole scene, one per key frame, made anew from the tables with
        this dataset's parameters (what processing cached; nuScenes has no scan-by-scan
        window: a window's sweeps are labelled by the boxes of its key frames). The tables
        are read here; the windows are made as they are asked for."""
        from radar_pyg.io.nuscenes import iter_plan_windows, scene_plan

        self._metas_of([scene])  # a one-line error for a scene not in this dataset
        plan = scene_plan(self.nuscenes, scene, self.window_ms, self.reference_channel)
        where = str(self.nuscenes.table_root / "sample.json")
        return iter_plan_windows(plan, self._states, self._lut, self.box_scale, where=where)

    @property
    def raw_dir(self) -> str:
        return str(self.nuscenes.table_root)

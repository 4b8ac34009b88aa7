"""Datasets, cache, class weights and the LightningDataModule of radar_pyg.

Public API (``from radar_pyg.data import ...``):

* :class:`RadarScenesWindows` (:mod:`~radar_pyg.data.dataset`): the cached PyG dataset of
  the windows of a RadarScenes root;
* :class:`RadarDataModule` (:mod:`~radar_pyg.data.datamodule`): splits, transforms and
  loaders for Lightning (YAML ``class_path: radar_pyg.data.RadarDataModule``), of a
  RadarScenes root or a nuScenes dataroot (:mod:`~radar_pyg.data.sources` tells which;
  :mod:`~radar_pyg.data.nuscenes_dataset` holds ``NuScenesWindows``);
* :func:`class_weights` (thesis Eq. 5.1) and :func:`class_counts`
  (:mod:`~radar_pyg.data.class_weights`);
* :func:`builtin_root`, :func:`resolve_root` and :data:`BUILTIN`
  (:mod:`~radar_pyg.data.builtin`): the built-in simulated datasets (RadarScenes
  format, and the nuScenes dataroots ``sim-nuscenes-*``).

``RadarScenesWindows`` and ``RadarDataModule`` are imported on first access (they pull in
torch_geometric and Lightning, which ``radar_pyg.data.builtin`` users need not pay for).
``class_weights`` and ``class_counts`` are imported eagerly: the function ``class_weights``
shares its name with its submodule, and a lazy name would be shadowed by the submodule
as soon as anything imported it. ``radar_pyg.data.class_weights`` is therefore the
function; ``from radar_pyg.data.class_weights import ...`` still reaches the module.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from radar_pyg.data.builtin import BUILTIN, builtin_root, resolve_root
from radar_pyg.data.class_weights import class_counts, class_weights

if TYPE_CHECKING:
    from radar_pyg.data.datamodule import RadarDataModule
    from radar_pyg.data.dataset import RadarScenesWindows

_LAZY = {"RadarScenesWindows": "radar_pyg.data.dataset", "RadarDataModule": "radar_pyg.data.datamodule"}

__all__ = [
    "RadarScenesWindows",
    "RadarDataModule",
    "class_weights",
    "class_counts",
    "builtin_root",
    "resolve_root",
    "BUILTIN",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module 'radar_pyg.data' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

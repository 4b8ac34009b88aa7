"""A nuScenes dataroot, opened through the official devkit, and its official scene splits.

:class:`NuScenesRoot` checks what ``NuScenes(version, dataroot)`` needs before calling it
(the devkit reports a missing folder or table with a bare ``AssertionError`` or
``FileNotFoundError``): the dataroot, the version folder (any name: v1.0-mini,
v1.0-trainval, v1.0-test, ...), the 13 tables as JSON lists, and every map mask file. Any
other failure of the devkit's loading (an inconsistent token) becomes a one-line
:class:`~radar_pyg.io.errors.DatasetFormatError` naming the version folder.

Splits (:data:`OFFICIAL_SPLITS`): ``nuscenes.utils.splits.create_splits_scenes()``; for
v1.0-mini "train" is ``mini_train`` and "val" ``mini_val``, for v1.0-test "test" is
``test``, for any other version "train"/"val" are ``train``/``val``. A scene in no list of
its version is in no split (``scenes()`` without a split still lists it).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from radar_pyg.io.errors import DatasetFormatError
from radar_pyg.io.nuscenes_writer import NUSCENES_RADAR_CHANNELS, TABLES


def official_splits(version: str) -> dict[str, list[str]]:
    """``{"train": [...], "val": [...]}`` (``{"test": [...]}`` for v1.0-test) of the devkit."""
    from nuscenes.utils.splits import create_splits_scenes

    s = create_splits_scenes()
    if version == "v1.0-mini":
        return {"train": list(s["mini_train"]), "val": list(s["mini_val"])}
    if version == "v1.0-test":
        return {"test": list(s["test"])}
    return {"train": list(s["train"]), "val": list(s["val"])}


def _fail(path, problem: str, fix: str):
    raise DatasetFormatError(path, problem, fix)


def check_layout(dataroot: Path, version: str) -> None:
    """Raise a one-line :class:`DatasetFormatError` for what ``NuScenes()`` would trip on."""
    if not dataroot.is_dir():
        _fail(dataroot, "nuScenes dataroot not found", "pass the folder that holds v1.0-*/, samples/ and sweeps/")
    table_root = dataroot / version
    if not table_root.is_dir():
        found = sorted(p.name for p in dataroot.iterdir() if p.is_dir() and (p / "scene.json").is_file())
        hint = f"found version folders {found}: pass version=" + repr(found[0]) if found else "none found"
        _fail(table_root, f"no version folder '{version}' ({hint})", "point dataroot at the folder holding it")
    for t in TABLES:
        path = table_root / f"{t}.json"
        if not path.is_file():
            _fail(path, f"missing table '{t}' (the devkit loads all 13)", "re-extract the metadata archive")
    maps = table_root / "map.json"
    try:
        records = json.loads(maps.read_text())
    except (OSError, ValueError) as err:
        _fail(maps, f"not a JSON table ({err})", "re-extract the metadata archive")
    if not isinstance(records, list) or not records:
        _fail(maps, "the map table is empty or not a list", "re-extract the metadata archive")
    for rec in records:
        png = dataroot / str(rec.get("filename", ""))
        if not png.is_file():
            _fail(png, "map mask missing (the devkit opens every map record's file)", "restore the maps/ folder")


class NuScenesRoot:
    """A nuScenes dataroot of ``version`` loaded by the devkit (``self.nusc``, quiet).

    ``scenes(split)``: scene names in table order (``split`` None: all; else a key of
    :func:`official_splits`); ``split_of(name)``; ``channels`` present among the radars.
    """

    def __init__(self, dataroot: str | os.PathLike, version: str = "v1.0-mini"):
        if not isinstance(version, str) or not version or "/" in version:
            raise ValueError(f"version: {version!r} is not a folder name; use e.g. 'v1.0-mini'")
        self.dataroot = Path(dataroot).expanduser().resolve()
        self.version = version
        self.table_root = self.dataroot / version
        check_layout(self.dataroot, version)
        from nuscenes.nuscenes import NuScenes

        for t in TABLES:  # a readable JSON list each: name the table, not the devkit's line
            path = self.table_root / f"{t}.json"
            try:
                ok = isinstance(json.loads(path.read_bytes()), list)
            except ValueError as err:
                _fail(path, f"not valid JSON ({err})", "re-extract the metadata archive")
            if not ok:
                _fail(path, "the table is not a JSON list of records", "re-extract the metadata archive")
        try:
            self.nusc = NuScenes(version=version, dataroot=str(self.dataroot), verbose=False)
        except Exception as err:  # the devkit asserts and indexes: any failure is a bad table
            _fail(
                self.table_root,
                f"the devkit cannot load the tables ({type(err).__name__}: {str(err)[:120]})",
                "the tables are inconsistent; re-extract the metadata archive",
            )
        self.splits = official_splits(version)
        self._scene = {s["name"]: s for s in self.nusc.scene}

    def label_names(self) -> list[str]:
        """The ``label_id`` vocabulary: the 23 categories, ``"none"``, then (sorted) any other
        category an instance uses (a mapping must then cover it)."""
        if not hasattr(self, "_labels"):
            from radar_pyg.classes import NUSCENES_CATEGORIES, NUSCENES_NONE

            base = [*NUSCENES_CATEGORIES, NUSCENES_NONE]
            used = sorted({self.nusc.get("category", i["category_token"])["name"] for i in self.nusc.instance})
            self._labels = base + [c for c in used if c not in base]
        return self._labels

    def scenes(self, split: str | None = None) -> list[str]:
        names = list(self._scene)
        if split is None:
            return names
        if split not in self.splits:
            raise ValueError(f"split: {split!r} is not a split of {self.version}; choose one of {sorted(self.splits)}")
        wanted = set(self.splits[split])
        return [n for n in names if n in wanted]

    def split_of(self, name: str) -> str | None:
        for split, names in self.splits.items():
            if name in names:
                return split
        return None

    def scene(self, name: str) -> dict:
        try:
            return self._scene[name]
        except KeyError:
            raise ValueError(
                f"scene: {name!r} is not in {self.table_root / 'scene.json'}; pass one of {list(self._scene)[:5]}..."
            ) from None

    def window_poses(self, scene: str, reference_channel: str = "RADAR_FRONT") -> dict[int, tuple[float, float, float]]:
        """``{k: (x, y, yaw)}``: the global ego pose of the reference radar ``sample_data`` of
        sample ``k`` of ``scene`` (``reference_channel``, else the first radar channel the
        sample has, as :func:`radar_pyg.io.nuscenes.scene_plan` chooses), i.e. the pose whose
        ego frame is window ``k``'s car frame: translation ``x, y`` and
        ``yaw = atan2(2 (w z + x y), 1 - 2 (y^2 + z^2))`` of the rotation quaternion
        ``(w, x, y, z)`` (the heading of the rotation's x axis in the ground plane). Samples
        without radar are left out. The nuScenes counterpart of
        :func:`radar_pyg.io.radarscenes.window_poses` (the cluster follower's ego motion)."""
        nusc, out = self.nusc, {}
        token, k = self.scene(scene)["first_sample_token"], 0
        while token:
            sample = nusc.get("sample", token)
            channels = [c for c in NUSCENES_RADAR_CHANNELS if c in sample["data"]]
            if channels:
                ref = nusc.get(
                    "sample_data", sample["data"][reference_channel if reference_channel in channels else channels[0]]
                )
                pose = nusc.get("ego_pose", ref["ego_pose_token"])
                w, x, y, z = (float(v) for v in pose["rotation"])
                yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
                out[k] = (float(pose["translation"][0]), float(pose["translation"][1]), yaw)
            token, k = sample["next"], k + 1
        return out

    def __repr__(self) -> str:
        return f"NuScenesRoot({str(self.dataroot)!r}, version={self.version!r}, {len(self._scene)} scenes)"

"""Write a nuScenes dataroot of radar sweeps and boxes (formats.md, "nuScenes radar").

Used by the simulator (:mod:`radar_pyg.sim.nuscenes`) and by test fixtures; what it writes
is loaded by the official devkit (``NuScenes(version, dataroot)``,
``RadarPointCloud.from_file_multisweep``, ``get_sample_data``, ``points_in_box``) and by
:mod:`radar_pyg.io.nuscenes`. Layout written::

    <root>/<version>/{category,attribute,visibility,instance,sensor,calibrated_sensor,
                      ego_pose,log,scene,sample,sample_data,sample_annotation,map}.json
    <root>/samples/<CHANNEL>/<log>__<CHANNEL>__<timestamp>.pcd     radar key frames
    <root>/sweeps/<CHANNEL>/<log>__<CHANNEL>__<timestamp>.pcd      the other sweeps
    <root>/maps/<map token>.png                                     one blank 8 x 8 mask

Contract of the tables (the devkit's schema): one log, five calibrated sensors and one
scene per :class:`SceneRecord`; one sample per key time (``prev``/``next`` chained, ``""``
at the ends); per channel, the sweep nearest to a sample's time is that sample's key frame
(``is_key_frame``, under ``samples/``), every other sweep points to the following sample
(the last sample after the last key frame); sweeps of a channel are chained by
``prev``/``next``; one ego pose per sweep (``translation (x, y, 0)``, yaw quaternion
``w, x, y, z``); one instance per box key, its annotations chained in sample order; box
``size`` is ``(w, l, h)``. ``num_lidar_pts``/``num_radar_pts`` are 0 (not computed).
Tokens are 32 hex digits of an MD5 of (``salt``, table, key): the same input gives the same
bytes. Every file is written atomically (:mod:`radar_pyg._atomic`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Hashable, Sequence

import numpy as np

from radar_pyg._atomic import atomic_write_bytes
from radar_pyg.classes import NUSCENES_CATEGORIES
from radar_pyg.io.nuscenes_pcd import write_radar_pcd

NUSCENES_RADAR_CHANNELS = (
    "RADAR_FRONT",
    "RADAR_FRONT_LEFT",
    "RADAR_FRONT_RIGHT",
    "RADAR_BACK_LEFT",
    "RADAR_BACK_RIGHT",
)
"""The five radar channels; ``sensor_id`` of a window is the position here plus one."""

NUSCENES_ATTRIBUTES = (
    "vehicle.moving",
    "vehicle.stopped",
    "vehicle.parked",
    "cycle.with_rider",
    "cycle.without_rider",
    "pedestrian.sitting_lying_down",
    "pedestrian.standing",
    "pedestrian.moving",
)
"""The 8 nuScenes attributes."""

VISIBILITY_LEVELS = (("1", "v0-40"), ("2", "v40-60"), ("3", "v60-80"), ("4", "v80-100"))
"""The 4 visibility records (token, level); written boxes are fully visible ("4")."""

TABLES = (
    "category",
    "attribute",
    "visibility",
    "instance",
    "sensor",
    "calibrated_sensor",
    "ego_pose",
    "log",
    "scene",
    "sample",
    "sample_data",
    "sample_annotation",
    "map",
)
"""The 13 tables ``NuScenes(...)`` loads (every one must exist)."""


@dataclass
class Sweep:
    """One sweep of one radar: ``channel``, ``timestamp`` (µs), the ego pose at that time
    (``x, y`` m and ``yaw`` rad in the global frame) and the pcd records (``PCD_DTYPE``)."""

    channel: str
    timestamp: int
    ego: tuple[float, float, float]
    points: np.ndarray


@dataclass
class SceneBox:
    """One annotation box: ``instance`` (a key, the same for one object over the key
    frames), nuScenes ``category`` and ``attribute`` (``""``: none), centre ``translation``
    (x, y, z, global frame), ``size`` (w, l, h) and ``yaw`` (rad, about z)."""

    instance: Hashable
    category: str
    attribute: str
    translation: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float


@dataclass
class SceneRecord:
    """Everything of one scene: sweeps (any order), the sample (key frame) times (µs,
    increasing), the boxes of each sample, the radar mountings ``{channel: (x, y, z, yaw)}``
    (ego frame) and a description; ``truth`` (optional, not written): per sweep, the source
    object of each point."""

    sweeps: list[Sweep]
    key_times: list[int]
    boxes: list[list[SceneBox]]
    mountings: dict[str, tuple[float, float, float, float]]
    description: str = ""
    truth: list[np.ndarray] | None = field(default=None, repr=False)


def yaw_quaternion(yaw: float) -> list[float]:
    """The rotation about z by ``yaw`` as a quaternion ``[w, x, y, z]``."""
    return [math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)]


def blank_png(size: int = 8) -> bytes:
    """A valid ``size x size`` 8-bit grey PNG, all zero (the map mask the devkit requires)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    raw = b"".join(b"\x00" + bytes(size) for _ in range(size))
    ihdr = struct.pack(">IIBBBBB", size, size, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")


class _Tokens:
    def __init__(self, salt: str):
        self.salt = salt

    def __call__(self, table: str, *key) -> str:
        return hashlib.md5(repr((self.salt, table, key)).encode()).hexdigest()


def _chain(records: list[dict]) -> None:
    for a, b in zip(records, records[1:]):
        a["next"], b["prev"] = b["token"], a["token"]


def _write_scene(root: Path, name: str, scene: SceneRecord, tok: _Tokens, tables: dict[str, list]) -> None:
    log_token = tok("log", name)
    logfile = f"sim-{name}"
    tables["log"].append(
        {
            "token": log_token,
            "logfile": logfile,
            "vehicle": "radar_pyg-sim",
            "date_captured": "2019-01-01",
            "location": "singapore-onenorth",
        }
    )
    cs = {}
    for ch in NUSCENES_RADAR_CHANNELS:
        x, y, z, yaw = scene.mountings[ch]
        cs[ch] = tok("calibrated_sensor", name, ch)
        tables["calibrated_sensor"].append(
            {
                "token": cs[ch],
                "sensor_token": tok("sensor", ch),
                "translation": [x, y, z],
                "rotation": yaw_quaternion(yaw),
                "camera_intrinsic": [],
            }
        )
    keys = list(scene.key_times)
    if not keys or any(b <= a for a, b in zip(keys, keys[1:])):
        raise ValueError(f"scene {name}: key_times must be a non-empty increasing list of µs timestamps")
    samples = [
        {
            "token": tok("sample", name, i),
            "timestamp": int(t),
            "prev": "",
            "next": "",
            "scene_token": tok("scene", name),
        }
        for i, t in enumerate(keys)
    ]
    _chain(samples)
    tables["sample"].extend(samples)
    for ch in NUSCENES_RADAR_CHANNELS:
        sweeps = sorted((s for s in scene.sweeps if s.channel == ch), key=lambda s: s.timestamp)
        if not sweeps:
            raise ValueError(f"scene {name}: no sweep of {ch}; every radar needs sweeps")
        ts = np.array([s.timestamp for s in sweeps], dtype=np.int64)
        key_of = {}
        for i, t in enumerate(keys):
            key_of[int(np.argmin(np.abs(ts - t)))] = i
        key_pos = sorted(key_of)
        records = []
        for j, s in enumerate(sweeps):
            is_key = j in key_of
            if is_key:
                sample_i = key_of[j]
            else:  # the following sample: the first whose key frame comes after this sweep
                later = [key_of[p] for p in key_pos if p > j]
                sample_i = later[0] if later else len(keys) - 1
            folder = "samples" if is_key else "sweeps"
            filename = f"{folder}/{ch}/{logfile}__{ch}__{s.timestamp}.pcd"
            write_radar_pcd(root / filename, s.points)
            sd = tok("sample_data", name, ch, j)
            tables["ego_pose"].append(
                {
                    "token": sd,
                    "timestamp": int(s.timestamp),
                    "rotation": yaw_quaternion(s.ego[2]),
                    "translation": [s.ego[0], s.ego[1], 0.0],
                }
            )
            records.append(
                {
                    "token": sd,
                    "sample_token": samples[sample_i]["token"],
                    "ego_pose_token": sd,
                    "calibrated_sensor_token": cs[ch],
                    "timestamp": int(s.timestamp),
                    "fileformat": "pcd",
                    "is_key_frame": is_key,
                    "height": 0,
                    "width": 0,
                    "filename": filename,
                    "prev": "",
                    "next": "",
                }
            )
        _chain(records)
        tables["sample_data"].extend(records)
    if len(scene.boxes) != len(keys):
        raise ValueError(
            f"scene {name}: {len(scene.boxes)} box lists for {len(keys)} key frames; give one per key frame"
        )
    by_instance: dict[Hashable, list[dict]] = {}
    categories: dict[Hashable, str] = {}
    for i, boxes in enumerate(scene.boxes):
        for b in boxes:
            if b.category not in NUSCENES_CATEGORIES:
                raise ValueError(f"scene {name}: box category {b.category!r} is not a nuScenes category")
            ann = {
                "token": tok("sample_annotation", name, b.instance, i),
                "sample_token": samples[i]["token"],
                "instance_token": tok("instance", name, b.instance),
                "visibility_token": "4",
                "attribute_tokens": [tok("attribute", b.attribute)] if b.attribute else [],
                "translation": [float(v) for v in b.translation],
                "size": [float(v) for v in b.size],
                "rotation": yaw_quaternion(b.yaw),
                "prev": "",
                "next": "",
                "num_lidar_pts": 0,
                "num_radar_pts": 0,
            }
            by_instance.setdefault(b.instance, []).append(ann)
            categories[b.instance] = b.category
    for key, anns in by_instance.items():
        _chain(anns)
        tables["sample_annotation"].extend(anns)
        tables["instance"].append(
            {
                "token": tok("instance", name, key),
                "category_token": tok("category", categories[key]),
                "nbr_annotations": len(anns),
                "first_annotation_token": anns[0]["token"],
                "last_annotation_token": anns[-1]["token"],
            }
        )
    tables["scene"].append(
        {
            "token": tok("scene", name),
            "log_token": log_token,
            "nbr_samples": len(samples),
            "first_sample_token": samples[0]["token"],
            "last_sample_token": samples[-1]["token"],
            "name": name,
            "description": scene.description,
        }
    )


def write_nuscenes(
    root: str | os.PathLike,
    scenes: Sequence[tuple[str, SceneRecord]],
    version: str = "v1.0-mini",
    salt: str = "radar_pyg",
) -> Path:
    """Write ``scenes`` (``(name, SceneRecord)`` pairs) as the dataroot ``root`` of ``version``.

    Tables, pcd files and the map mask as in the module doc. Returns ``root``.
    """
    if not isinstance(version, str) or not version or "/" in version:
        raise ValueError(f"version: {version!r} is not a folder name; use e.g. 'v1.0-mini'")
    names = [n for n, _ in scenes]
    if len(set(names)) != len(names) or not names:
        raise ValueError("scenes: need at least one scene and distinct scene names")
    root = Path(root)
    tok = _Tokens(salt)
    tables: dict[str, list] = {t: [] for t in TABLES}
    tables["category"] = [
        {"token": tok("category", c), "name": c, "description": f"nuScenes category {c}"} for c in NUSCENES_CATEGORIES
    ]
    tables["attribute"] = [
        {"token": tok("attribute", a), "name": a, "description": f"nuScenes attribute {a}"} for a in NUSCENES_ATTRIBUTES
    ]
    tables["visibility"] = [{"token": t, "level": lv, "description": f"visibility {lv}"} for t, lv in VISIBILITY_LEVELS]
    tables["sensor"] = [
        {"token": tok("sensor", ch), "channel": ch, "modality": "radar"} for ch in NUSCENES_RADAR_CHANNELS
    ]
    for name, scene in scenes:
        _write_scene(root, name, scene, tok, tables)
    map_token = tok("map", "semantic_prior")
    tables["map"] = [
        {
            "token": map_token,
            "log_tokens": [log["token"] for log in tables["log"]],
            "category": "semantic_prior",
            "filename": f"maps/{map_token}.png",
        }
    ]
    atomic_write_bytes(root / "maps" / f"{map_token}.png", blank_png())
    for t in TABLES:
        atomic_write_bytes(root / version / f"{t}.json", (json.dumps(tables[t], indent=0) + "\n").encode())
    return root

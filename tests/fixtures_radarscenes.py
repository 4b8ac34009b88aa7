"""Small hand-made RadarScenes sequences for tests (import: ``from fixtures_radarscenes import ...``).

The ego drives an arc (constant speed ``speed`` m/s and yaw rate ``yaw_rate`` rad/s); the
four default sensors scan in turn every ``scan_period_us`` µs. Every scan sees the same
static points (fixed sequence coordinates, label STATIC), one walking pedestrian
(label PEDESTRIAN, track ``"ped-1"``), and on every third scan one ANIMAL and one OTHER
detection. Car coordinates, sensor range/azimuth and radial velocities are computed from
the exact ego pose; the odometry holds one row at every scan timestamp plus one row half
way between scans, so "odometry at or before the scan" is the exact pose.
"""

from __future__ import annotations

import uuid as uuidlib
from pathlib import Path

import numpy as np

from radar_pyg.classes import RadarScenesLabel as L
from radar_pyg.io.radarscenes_writer import (
    DEFAULT_MOUNTINGS,
    ODOMETRY_DTYPE,
    RADAR_DTYPE,
    write_sensors_json,
    write_sequence,
    write_sequences_json,
)

STATIC_POINTS = np.array([[130.0, -40.0], [140.0, -30.0], [125.0, -20.0], [150.0, -45.0], [110.0, -60.0]])
"""Sequence coordinates (m) of the static reflectors of the fixture."""


def ego_pose(
    t_s: np.ndarray, speed: float = 10.0, yaw_rate: float = 0.5, x0: float = 100.0, y0: float = -50.0, yaw0: float = 0.3
):
    """Ego pose (x_seq, y_seq, yaw_seq) at time ``t_s`` (s from the sequence start) on an arc:
    yaw = yaw0 + w t, x = x0 + v/w (sin yaw - sin yaw0), y = y0 - v/w (cos yaw - cos yaw0)."""
    t_s = np.asarray(t_s, dtype=np.float64)
    yaw = yaw0 + yaw_rate * t_s
    if yaw_rate == 0:
        return x0 + speed * t_s * np.cos(yaw0), y0 + speed * t_s * np.sin(yaw0), yaw
    r = speed / yaw_rate
    return x0 + r * (np.sin(yaw) - np.sin(yaw0)), y0 - r * (np.cos(yaw) - np.cos(yaw0)), yaw


def seq_to_car(x_seq, y_seq, x_ego, y_ego, yaw_ego):
    """Sequence -> car frame of pose (x_ego, y_ego, yaw_ego): R(-yaw) (p - p_ego)."""
    c, s = np.cos(yaw_ego), np.sin(yaw_ego)
    dx, dy = np.asarray(x_seq) - x_ego, np.asarray(y_seq) - y_ego
    return c * dx + s * dy, -s * dx + c * dy


def make_sequence(
    n_scans: int = 40,
    scan_period_us: int = 20_000,
    t0_us: int = 1_000_000,
    speed: float = 10.0,
    yaw_rate: float = 0.5,
    seed: int = 0,
    with_dropped_labels: bool = True,
):
    """Build ``(radar_data, odometry)`` structured arrays (RADAR_DTYPE, ODOMETRY_DTYPE)."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(n_scans):
        t_us = t0_us + k * scan_period_us
        t_s = (t_us - t0_us) * 1e-6
        sensor = k % 4 + 1
        xe, ye, yawe = ego_pose(t_s, speed, yaw_rate)
        pts = [(px, py, L.STATIC, b"", 0.0, 0.0) for px, py in STATIC_POINTS]
        ped_v = np.array([1.2, 0.6])
        ped = np.array([135.0, -35.0]) + ped_v * t_s
        pts.append((ped[0], ped[1], L.PEDESTRIAN, b"ped-1", *ped_v))
        if with_dropped_labels and k % 3 == 0:
            pts.append((128.0, -25.0, L.ANIMAL, b"animal-1", 0.0, 0.0))
            pts.append((145.0, -50.0, L.OTHER, b"other-1", 0.0, 0.0))
        m = DEFAULT_MOUNTINGS[sensor]
        c, s = np.cos(yawe), np.sin(yawe)
        v_sensor = np.array([speed - yaw_rate * m["y"], yaw_rate * m["x"]])  # car frame
        for px, py, label, track, vx, vy in pts:
            xc, yc = seq_to_car(px, py, xe, ye, yawe)
            dx, dy = xc - m["x"], yc - m["y"]
            rng_sc = np.hypot(dx, dy)
            u = np.array([dx, dy]) / rng_sc
            v_obj = np.array([c * vx + s * vy, -s * vx + c * vy])  # object velocity, car frame
            vr_comp = float(v_obj @ u)
            rows.append(
                (
                    t_us,
                    sensor,
                    rng_sc,
                    np.arctan2(dy, dx) - m["yaw"],
                    rng.normal(0.0, 5.0),
                    vr_comp - float(v_sensor @ u),
                    vr_comp,
                    xc,
                    yc,
                    px,
                    py,
                    str(uuidlib.UUID(bytes=rng.bytes(16))).encode(),
                    track,
                    int(label),
                )
            )
    radar = np.array(rows, dtype=RADAR_DTYPE)
    odo_t = np.sort(
        np.concatenate(
            [
                t0_us + np.arange(n_scans) * scan_period_us,
                t0_us + np.arange(n_scans) * scan_period_us + scan_period_us // 2,
            ]
        )
    )
    xe, ye, yawe = ego_pose((odo_t - t0_us) * 1e-6, speed, yaw_rate)
    odo = np.zeros(len(odo_t), dtype=ODOMETRY_DTYPE)
    odo["timestamp"], odo["x_seq"], odo["y_seq"], odo["yaw_seq"] = odo_t, xe, ye, yawe
    odo["vx"], odo["yaw_rate"] = speed, yaw_rate
    return radar, odo


def write_fixture_dataset(root: str | Path, categories: dict[str, str] | None = None, **kwargs) -> Path:
    """Write a dataset of :func:`make_sequence` sequences (seed = position) under ``root``;
    default ``{"sequence_1": "train", "sequence_2": "validation"}``. Returns ``root``."""
    categories = categories or {"sequence_1": "train", "sequence_2": "validation"}
    for i, (name, cat) in enumerate(categories.items()):
        radar, odo = make_sequence(seed=i, **kwargs)
        write_sequence(root, name, cat, radar, odo)
    write_sequences_json(root, categories)
    write_sensors_json(root)
    return Path(root)


def drop_scans(radar: np.ndarray, t_from_us: int, t_to_us: int) -> np.ndarray:
    """``radar`` without the scans with ``t_from_us <= timestamp < t_to_us`` (makes a gap)."""
    t = radar["timestamp"].astype(np.int64)
    return radar[(t < t_from_us) | (t >= t_to_us)]


def rewrite_h5(path: str | Path, datasets: dict[str, np.ndarray]) -> Path:
    """Overwrite ``path`` with exactly ``datasets`` (name -> array), for malformed-file tests."""
    import h5py

    with h5py.File(path, "w") as f:
        for name, arr in datasets.items():
            f.create_dataset(name, data=arr)
    return Path(path)


def drop_fields(arr: np.ndarray, *names: str) -> np.ndarray:
    """A copy of structured ``arr`` without the fields ``names``."""
    keep = [n for n in arr.dtype.names if n not in names]
    out = np.empty(arr.shape, dtype=[(n, arr.dtype[n]) for n in keep])
    for n in keep:
        out[n] = arr[n]
    return out


def write_root(root: Path, categories: dict[str, str], relabelled=()) -> Path:
    """A RadarScenes folder of the sequences of ``categories`` (name -> "train" / "validation",
    60 scans each, ``make_sequence(seed=i)``), in whose ``relabelled`` the pedestrian is a CAR."""
    for i, (name, category) in enumerate(categories.items()):
        radar, odo = make_sequence(n_scans=60, seed=i)
        if name in relabelled:
            radar["label_id"][radar["label_id"] == L.PEDESTRIAN] = L.CAR
        write_sequence(root, name, category, radar, odo)
    write_sequences_json(root, categories)
    write_sensors_json(root)
    return root

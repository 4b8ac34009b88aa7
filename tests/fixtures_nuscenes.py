"""A tiny hand-made nuScenes dataroot whose every window value is known in closed form.

The ego drives along +x at 10 m/s (yaw 0) from x = 0 at t = 0; every radar sweeps at
t = 0.0, 0.1, ..., 1.0 s (RADAR_FRONT holds points, the other four write empty sweeps);
samples (key frames) at t = 0.5 and 1.0 s. RADAR_FRONT (3.4, 0, 0.5, yaw 0) sees

* a static reflector at global (30, 2): pcd ``vx = -10`` (ego motion), ``vx_comp = 0``;
* a car driving along y = -3 at +5 m/s, centre (12 + 5 t, -3), annotated at both key
  frames (box w 2, l 4, h 1.6), one detection at its centre: ``vx = -5``, ``vx_comp = 5``;

and a pedestrian box at (50, 20) holds no point. In the window of sample 1 (t_ref = 1.0,
ego at x = 10, sweeps t in (0.5, 1.0]) the reflector lies at (20, 2) five times (time
-0.4 .. 0), the car's detections at (2 + 5 t, -3), labelled vehicle.car.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from radar_pyg.io.nuscenes_pcd import PCD_DTYPE
from radar_pyg.io.nuscenes_writer import NUSCENES_RADAR_CHANNELS, SceneBox, SceneRecord, Sweep, write_nuscenes

T0 = 1_600_000_000_000_000
FRONT = (3.4, 0.0, 0.5, 0.0)
MOUNTINGS = {
    "RADAR_FRONT": FRONT,
    "RADAR_FRONT_LEFT": (2.4, 0.8, 0.8, 1.57),
    "RADAR_FRONT_RIGHT": (2.4, -0.8, 0.8, -1.57),
    "RADAR_BACK_LEFT": (-0.5, 0.6, 0.5, 3.0),
    "RADAR_BACK_RIGHT": (-0.5, -0.6, 0.5, -3.0),
}
SCENE = "scene-0061"  # the first official mini_train name


def _front_points(t: float) -> np.ndarray:
    p = np.zeros(2, dtype=PCD_DTYPE)
    ego_x = 10.0 * t
    sx = ego_x + FRONT[0]
    p["x"] = [30.0 - sx, 12.0 + 5.0 * t - sx]
    p["y"] = [2.0, -3.0]
    p["vx"] = [-10.0, -5.0]
    p["vx_comp"] = [0.0, 5.0]
    p["dyn_prop"] = [1, 0]
    p["ambig_state"] = 3
    p["rcs"] = [10.0, 5.0]
    p["id"] = [0, 1]
    return p


def handmade_scene() -> SceneRecord:
    sweeps = []
    for k in range(11):
        t = 0.1 * k
        ts = T0 + 100_000 * k
        for ch in NUSCENES_RADAR_CHANNELS:
            pts = _front_points(t) if ch == "RADAR_FRONT" else np.zeros(0, dtype=PCD_DTYPE)
            sweeps.append(Sweep(ch, ts, (10.0 * t, 0.0, 0.0), pts))
    boxes = []
    for t in (0.5, 1.0):
        boxes.append(
            [
                SceneBox("car", "vehicle.car", "vehicle.moving", (12.0 + 5.0 * t, -3.0, 0.8), (2.0, 4.0, 1.6), 0.0),
                SceneBox(
                    "ped", "human.pedestrian.adult", "pedestrian.standing", (50.0, 20.0, 0.9), (0.6, 0.6, 1.8), 0.0
                ),
            ]
        )
    return SceneRecord(sweeps, [T0 + 500_000, T0 + 1_000_000], boxes, MOUNTINGS, "hand-made")


def write_handmade(root: Path) -> Path:
    """Write the hand-made dataroot (version v1.0-mini) under ``root``; returns it."""
    return write_nuscenes(root, [(SCENE, handmade_scene())], version="v1.0-mini", salt="handmade")

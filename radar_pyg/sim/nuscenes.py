"""The simulator's drives as nuScenes scenes: five ARS 408 radars, sweeps, key frames, boxes.

The physics is the simulator's (:func:`radar_pyg.sim.sequence.simulate_drive`, docs/simulator.md);
only the sensor set and its resolution differ (:func:`nuscenes_config`):

* five radars at approximately the nuScenes calibration (:data:`NUSCENES_MOUNTINGS`, x
  forward, y left, from the rear-axle centre, z up; yaw in rad), each sweeping at
  ~13 Hz (cycle 72-82 ms, unsynchronised);
* the ARS 408 near-range beam: +-60 deg, 0.2-70 m (the far beam, +-9 deg to 250 m, is
  not modelled);
* the ARS 408's coarser cells (azimuth 3.2 deg, range 0.4 m) and its cluster list, at most
  :data:`MAX_POINTS` per sweep (the strongest kept): far fewer points than RadarScenes, as
  the thesis notes (its windows hold up to 625 points against RadarScenes' 3072).

Per point the 18 pcd fields (:mod:`radar_pyg.io.nuscenes_pcd`) in the sensor frame:
``(x, y, z) = (r cos az, r sin az, 0)``; ``(vx, vy) = vr (cos az, sin az)`` and
``(vx_comp, vy_comp) = vr_compensated (cos az, sin az)`` (the ARS 408 measures the radial
velocity only); ``dyn_prop`` from ``vr_compensated`` (``|v| < 0.4`` m/s: 1 stationary, 10 %
of them 3 stationary candidate; else 0 moving away or 2 oncoming; 2 % 7 stopped);
``rcs`` on the 0.5 dBsm grid; ``invalid_state`` 1 (invalid, low RCS) for 30 % of the points
below -5 dBsm, 4 (valid, low RCS) for the rest of them, else 0; ``ambig_state`` 3 (unambiguous)
for 96 %, else 1, 2 or 4; ``pdh0`` 1; the rms codes from range. With the devkit's default
filters (invalid 0, dyn_prop 0-6, ambig 3) about a quarter of the points are dropped, as in
real nuScenes.

Boxes (the nuScenes annotation of every key frame, 2 Hz): every moving road user whose
centre is within :data:`ANNOTATION_RANGE` of the ego, each member of a pedestrian group on
its own, and every parked vehicle (nuScenes annotates parked cars, ``vehicle.parked``), with
the category of :data:`CATEGORY_OF_LABEL`, the box's size ``(w, l, h)`` (height from
:data:`BOX_HEIGHT`), centre at half its height above the ground (z = 0) and its yaw.
"""

from __future__ import annotations

import math

import numpy as np

from radar_pyg.io.nuscenes_pcd import PCD_DTYPE
from radar_pyg.io.nuscenes_writer import NUSCENES_RADAR_CHANNELS, SceneBox, SceneRecord, Sweep

from .config import LARGE_VEHICLE_BODY, SimConfig
from .sequence import simulate_drive

NUSCENES_MOUNTINGS: dict[str, tuple[float, float, float, float]] = {
    "RADAR_FRONT": (3.412, 0.0, 0.50, 0.0),
    "RADAR_FRONT_LEFT": (2.422, 0.800, 0.78, 1.542),
    "RADAR_FRONT_RIGHT": (2.422, -0.800, 0.77, -1.588),
    "RADAR_BACK_LEFT": (-0.562, 0.628, 0.53, 3.044),
    "RADAR_BACK_RIGHT": (-0.562, -0.618, 0.53, -3.074),
}
"""x, y, z (m) and yaw (rad) of each radar in the ego frame, approximately nuScenes'."""

MAX_POINTS = 125
"""Most points of one sweep (the largest nuScenes radar sweeps hold 125)."""

ANNOTATION_RANGE = 70.0
"""m: road users whose centre is this close to the ego at a key frame get a box."""

KEYFRAME_PERIOD_US = 500_000
"""Key frames (samples) every 0.5 s (2 Hz), the first 0.5 s after the drive starts."""

CATEGORY_OF_LABEL: dict[int, str] = {
    0: "vehicle.car",
    1: "vehicle.car",  # vans
    2: "vehicle.truck",
    3: "vehicle.bus.rigid",
    5: "vehicle.bicycle",
    6: "vehicle.motorcycle",
    7: "human.pedestrian.adult",
    8: "human.pedestrian.adult",  # one box per member of a group
    9: "animal",
    10: "movable_object.pushable_pullable",
}
"""nuScenes category of each simulated road user (by its RadarScenes label id)."""

BOX_HEIGHT: dict[int, float] = {0: 1.6, 1: 2.0, 2: 3.2, 3: 3.3, 5: 1.7, 6: 1.5, 7: 1.75, 8: 1.75, 9: 0.7, 10: 1.1}
"""m, box height of each simulated road user (by its RadarScenes label id)."""


def nuscenes_config(**overrides) -> SimConfig:
    """The simulator's parameters for the nuScenes sensor set (see the module doc)."""
    mountings = tuple((x, y, yaw) for x, y, _, yaw in NUSCENES_MOUNTINGS.values())
    base = dict(
        mountings=mountings,
        fov=math.radians(60.0),
        max_range=70.0,
        min_range=0.2,
        cycle_min=0.072,
        cycle_max=0.082,
        cell_min_spacing=0.40,
        cell_angle=math.radians(3.2),
        snr_ref_range=45.0,
        clutter_rate=2.0,
    )
    base.update(overrides)
    return SimConfig().with_overrides(**base)


def _attribute(label: int, speed: float) -> str:
    if label in (7, 8):
        return "pedestrian.moving" if speed > 0.3 else "pedestrian.standing"
    if label in (5, 6):
        return "cycle.with_rider" if speed > 2.5 or label == 6 else "cycle.without_rider"
    if label in (9, 10):
        return ""
    return "vehicle.moving" if speed > 0.5 else "vehicle.stopped"


def _yaw_box(key, label, x, y, yaw, length, width, attribute) -> SceneBox:
    h = BOX_HEIGHT[label]
    return SceneBox(
        instance=key,
        category=CATEGORY_OF_LABEL[label],
        attribute=attribute,
        translation=(float(x), float(y), 0.5 * h),
        size=(float(width), float(length), h),
        yaw=float(yaw),
    )


def _boxes(drive, tau: float, ego_xy: tuple[float, float]) -> list[SceneBox]:
    """The annotation boxes at time ``tau`` (s from the drive's start)."""
    out: list[SceneBox] = []
    a = drive.actors
    if len(a):
        x, y, h, vx, vy, _, act = (v[:, 0] for v in a.state(np.array([tau])))
        speed = np.hypot(vx, vy)
        for i in np.nonzero(act & (np.hypot(x - ego_xy[0], y - ego_xy[1]) < ANNOTATION_RANGE))[0]:
            lab = int(a.label_id[i])
            if lab not in CATEGORY_OF_LABEL:
                continue
            attr = _attribute(lab, float(speed[i]))
            if a.is_box[i]:
                out.append(_yaw_box(("actor", int(i)), lab, x[i], y[i], h[i], a.length[i], a.width[i], attr))
                continue
            c, s = math.cos(h[i]), math.sin(h[i])
            for j in range(int(a.n_members[i])):
                ox, oy = a.members[i, j]
                mx, my = x[i] + c * ox - s * oy, y[i] + s * ox + c * oy
                out.append(_yaw_box(("actor", int(i), j), lab, mx, my, h[i], a.length[i], a.width[i], attr))
    for j, (px, py, ph, ln, wd, mat) in enumerate(drive.world.parked):
        if math.hypot(px - ego_xy[0], py - ego_xy[1]) < ANNOTATION_RANGE:
            lab = 1 if int(mat) == LARGE_VEHICLE_BODY else 0
            out.append(_yaw_box(("parked", j), lab, px, py, ph, ln, wd, "vehicle.parked"))
    return out


def _sweep_points(rng: np.random.Generator, data: dict, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pcd records of one sweep (rows of the drive's detections) and their track index."""
    if rows.size > MAX_POINTS:
        rows = rows[np.argsort(-data["rcs"][rows], kind="stable")[:MAX_POINTS]]
    rows = np.sort(rows)
    n = rows.size
    r, az = data["range_sc"][rows], data["azimuth_sc"][rows]
    vr, vrc = data["vr"][rows], data["vr_compensated"][rows]
    c, s = np.cos(az), np.sin(az)
    p = np.zeros(n, dtype=PCD_DTYPE)
    p["x"], p["y"] = r * c, r * s
    p["id"] = np.arange(n)
    p["rcs"] = np.round(data["rcs"][rows] * 2.0) / 2.0
    p["vx"], p["vy"], p["vx_comp"], p["vy_comp"] = vr * c, vr * s, vrc * c, vrc * s
    u = rng.random((4, n))
    moving = np.abs(vrc) >= 0.4
    dyn = np.where(moving, np.where(vrc > 0, 0, 2), np.where(u[0] < 0.1, 3, 1))
    p["dyn_prop"] = np.where(u[1] < 0.02, 7, dyn)
    low = p["rcs"] < -5.0
    p["invalid_state"] = np.where(low, np.where(u[2] < 0.3, 1, 4), 0)
    p["ambig_state"] = np.where(u[3] < 0.96, 3, rng.choice([1, 2, 4], n))
    p["is_quality_valid"] = 1
    p["pdh0"] = 1
    p["x_rms"] = p["y_rms"] = np.clip(3 + r / 10.0, 0, 31).astype(np.int64)
    p["vx_rms"] = p["vy_rms"] = 3
    return p, data["track"][rows]


def simulate_nuscenes_scene(seed: int, index: int, duration: float = 20.0, cfg: SimConfig | None = None) -> SceneRecord:
    """Simulate drive ``index`` of a dataset with ``seed`` as one nuScenes scene (unnamed).

    ``duration`` s of sweeps of the five radars (:data:`NUSCENES_MOUNTINGS`), key frames
    every 0.5 s from 0.5 s on (the radar key frame of a channel is its sweep nearest to the
    sample's time), the boxes of every key frame. ``cfg``: default :func:`nuscenes_config`.
    The same arguments give the same scene. ``SceneRecord.truth`` holds, per sweep, the
    index of the road user each point came from (-1: static, ghost or clutter), for tests.
    """
    cfg = nuscenes_config() if cfg is None else cfg
    if len(cfg.mountings) != len(NUSCENES_RADAR_CHANNELS):
        raise ValueError(
            f"cfg.mountings: {len(cfg.mountings)} sensors; nuScenes has 5, build cfg with nuscenes_config()"
        )
    d = simulate_drive(seed, index, duration, cfg, fill_empty_scans=False)
    rng, data = d.rng, d.data
    k = data["k"].astype(np.int64)
    order = np.argsort(k, kind="stable")
    bounds = np.searchsorted(k[order], np.arange(d.tau.size + 1))
    ex, ey, eyaw, _, _ = d.ego.at(d.tau)
    sweeps, truth = [], []
    for i in range(d.tau.size):
        points, track = _sweep_points(rng, data, order[bounds[i] : bounds[i + 1]])
        ch = NUSCENES_RADAR_CHANNELS[int(d.sensor[i])]
        ts = d.t0_us + int(round(d.tau[i] * 1e6))
        sweeps.append(Sweep(ch, ts, (float(ex[i]), float(ey[i]), float(eyaw[i])), points))
        truth.append(track)
    n_keys = int((duration * 1e6 - 50_000) // KEYFRAME_PERIOD_US)
    key_times = [d.t0_us + KEYFRAME_PERIOD_US * (j + 1) for j in range(n_keys)]
    boxes = []
    for t in key_times:
        tau = (t - d.t0_us) * 1e-6
        x0, y0, _, _, _ = d.ego.at(np.array([tau]))
        boxes.append(_boxes(d, tau, (float(x0[0]), float(y0[0]))))
    mountings = {ch: NUSCENES_MOUNTINGS[ch] for ch in NUSCENES_RADAR_CHANNELS}
    return SceneRecord(
        sweeps=sweeps,
        key_times=key_times,
        boxes=boxes,
        mountings=mountings,
        description=f"simulated {d.scenario} drive (radar_pyg simulator, seed {seed}, drive {index})",
        truth=truth,
    )

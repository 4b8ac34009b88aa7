"""Simulate one sequence: scenario, road, ego drive, world, traffic, then every scan.

:func:`simulate_sequence` returns the ``radar_data`` and ``odometry`` structured arrays
in the RadarScenes field order. Everything is drawn from one generator seeded by
``(seed, sequence index)``, so a sequence does not depend on the others (they can be
generated in parallel) and the same seed gives the same arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .actors import spawn_traffic
from .config import SimConfig
from .multipath import clutter, ghosts
from .road import build_road, drive_ego
from .scan import STATIC_LABEL, chunk_pairs, scan_schedule, sensor_poses
from .sensor import cells, detect, measure, radial_velocity, visible_pieces, zbuffer
from .world import build_world, draw_scenario

RADAR_FIELDS = (
    "timestamp",
    "sensor_id",
    "range_sc",
    "azimuth_sc",
    "rcs",
    "vr",
    "vr_compensated",
    "x_cc",
    "y_cc",
    "x_seq",
    "y_seq",
    "uuid",
    "track_id",
    "label_id",
)


def _radar_dtype() -> np.dtype:
    from ..io.radarscenes_writer import RADAR_DTYPE

    return RADAR_DTYPE


def _odometry_dtype() -> np.dtype:
    from ..io.radarscenes_writer import ODOMETRY_DTYPE

    return ODOMETRY_DTYPE


def random_uuids(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` version-4 UUID strings (``S36``) drawn from ``rng`` (deterministic)."""
    b = np.frombuffer(rng.bytes(16 * n), dtype=np.uint8).reshape(n, 16).copy()
    b[:, 6] = (b[:, 6] & 0x0F) | 0x40
    b[:, 8] = (b[:, 8] & 0x3F) | 0x80
    hx = np.frombuffer(b.tobytes().hex().encode("ascii"), dtype=np.uint8).reshape(n, 32)
    out = np.full((n, 36), ord("-"), dtype=np.uint8)
    out[:, 0:8], out[:, 9:13], out[:, 14:18], out[:, 19:23], out[:, 24:36] = (
        hx[:, 0:8],
        hx[:, 8:12],
        hx[:, 12:16],
        hx[:, 16:20],
        hx[:, 20:32],
    )
    return out.view("S36").reshape(n)


@dataclass
class SequenceResult:
    """One simulated sequence: the two arrays to write and a short description."""

    radar_data: np.ndarray
    odometry: np.ndarray
    scenario: str
    n_actors: int


def sequence_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of sequence ``index`` of a dataset with ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


@dataclass
class Drive:
    """One simulated drive before it is written in a format: everything a writer needs.

    ``ego``, ``world``, ``actors``: the scene; ``track_ids``: one uuid (``S36``) per actor;
    ``tau`` (s from the start) and ``sensor`` (index into ``cfg.mountings``): the scan
    schedule; ``t0_us``: the timestamp (µs) of time 0; ``data``: per-detection arrays
    (``k`` scan index, ``range_sc``, ``azimuth_sc``, ``rcs``, ``vr``, ``vr_compensated``,
    ``x_cc``, ``y_cc``, ``x_seq``, ``y_seq``, ``label`` RadarScenes label, ``track`` actor
    index or -1), in generation order; ``rng``: the generator, to be drawn on further by the
    writer of one format only (RadarScenes: the detection order and uuids).
    """

    rng: np.random.Generator
    scenario: str
    ego: object
    world: object
    actors: object
    track_ids: np.ndarray
    tau: np.ndarray
    sensor: np.ndarray
    t0_us: int
    data: dict


def simulate_drive(
    seed: int,
    index: int,
    duration: float,
    cfg: SimConfig | None = None,
    progress: Callable[[float], None] | None = None,
    fill_empty_scans: bool = True,
) -> Drive:
    """Simulate the drive ``index`` of a dataset with ``seed`` for ``duration`` seconds.

    ``progress(seconds)`` is called after each chunk of simulated time. With
    ``fill_empty_scans`` a scan without any detection gets one false alarm at half range
    on boresight with zero Doppler (RadarScenes keys a scan by its detections' timestamp,
    so it must hold one); nuScenes writes an empty sweep instead.
    """
    cfg = SimConfig() if cfg is None else cfg
    if not duration > 0:
        raise ValueError(f"duration: {duration!r} must be a positive number of seconds")
    rng = sequence_rng(seed, index)
    sc = draw_scenario(rng, cfg)
    road = build_road(rng, 150.0 + cfg.ego_speed_max * duration + 350.0, sc.curviness)
    lane_i = int(rng.integers(sc.lanes))
    ego_d = -(lane_i + 0.5) * sc.lane_width
    ego = drive_ego(rng, road.offset(ego_d), 150.0, duration, cfg)
    world = build_world(rng, road, sc, cfg)
    actors = spawn_traffic(rng, road, world, sc, ego, ego_d, duration, cfg)
    track_ids = random_uuids(rng, len(actors))
    tau, sensor = scan_schedule(rng, duration, cfg)
    t0_us = 1_550_000_000_000_000 + int(rng.integers(0, 10**14))
    cols: dict[str, list] = {
        f: []
        for f in (
            "k",
            "range_sc",
            "azimuth_sc",
            "rcs",
            "vr",
            "vr_compensated",
            "x_cc",
            "y_cc",
            "x_seq",
            "y_seq",
            "label",
            "track",
        )
    }
    edges = np.arange(0.0, duration + cfg.chunk_seconds, cfg.chunk_seconds)
    bounds = np.searchsorted(tau, edges)
    for c in range(len(edges) - 1):
        lo, hi = int(bounds[c]), int(bounds[c + 1])
        if hi > lo:
            _simulate_chunk(rng, ego, world, actors, tau[lo:hi], sensor[lo:hi], lo, cfg, cols)
        if progress is not None:
            progress(float(min(edges[c + 1], duration) - edges[c]))
    data = {f: np.concatenate(v) if v else np.zeros(0) for f, v in cols.items()}
    missing = np.setdiff1d(np.arange(tau.size), data["k"])
    if fill_empty_scans and missing.size:
        pose = sensor_poses(ego, tau[missing], sensor[missing], cfg)
        m = missing.size
        vr = -pose["svx"] * np.cos(pose["syaw"]) - pose["svy"] * np.sin(pose["syaw"])
        f = measure(
            rng,
            np.arange(m),
            np.full(m, 0.5 * cfg.max_range),
            np.zeros(m),
            np.full(m, cfg.clutter_rcs_mean),
            vr,
            pose,
            cfg,
        )
        f["k"] = missing
        f["label"], f["track"] = np.full(m, STATIC_LABEL), np.full(m, -1)
        data = {key: np.concatenate([data[key], f[key]]) for key in data}
    return Drive(rng, sc.env, ego, world, actors, track_ids, tau, sensor, t0_us, data)


def simulate_sequence(
    seed: int,
    index: int,
    duration: float,
    cfg: SimConfig | None = None,
    progress: Callable[[float], None] | None = None,
) -> SequenceResult:
    """Simulate sequence ``index`` of a dataset with ``seed`` for ``duration`` seconds
    (:func:`simulate_drive`), as RadarScenes arrays.

    ``progress(seconds)`` is called after each chunk of simulated time.
    """
    cfg = SimConfig() if cfg is None else cfg
    d = simulate_drive(seed, index, duration, cfg, progress)
    rng, data, tau, sensor, t0_us, ego = d.rng, d.data, d.tau, d.sensor, d.t0_us, d.ego
    n = data["k"].size
    order = np.argsort(data["k"] + 0.5 * rng.random(n), kind="stable")  # scan order, shuffled inside a scan
    radar = np.zeros(n, dtype=_radar_dtype())
    k = data["k"][order].astype(np.int64)
    radar["timestamp"] = (t0_us + np.round(tau[k] * 1e6).astype(np.int64)).astype(np.uint64)
    radar["sensor_id"] = sensor[k] + 1
    for f in ("range_sc", "azimuth_sc", "rcs", "vr", "vr_compensated", "x_cc", "y_cc", "x_seq", "y_seq"):
        radar[f] = data[f][order]
    radar["uuid"] = random_uuids(rng, n)
    tr = data["track"][order].astype(np.int64)
    ids = np.full(n, b"", dtype="S36")
    ids[tr >= 0] = d.track_ids[tr[tr >= 0]]
    radar["track_id"] = ids
    radar["label_id"] = data["label"][order]
    odo = np.zeros(ego.t.size, dtype=_odometry_dtype())
    odo["timestamp"] = (t0_us + np.round(ego.t * 1e6).astype(np.int64)).astype(np.uint64)
    for f, v in ego.odometry_table().items():
        odo[f] = v
    return SequenceResult(radar, odo, d.scenario, len(d.actors))


def _simulate_chunk(rng, ego, world, actors, tau, sensor, k_offset: int, cfg: SimConfig, cols: dict) -> None:
    """All detections of the scans ``tau`` (one chunk), appended to ``cols``."""
    K = tau.size
    pose = sensor_poses(ego, tau, sensor, cfg)
    pr, bodies = chunk_pairs(world, actors, pose, tau, cfg)
    parts = []
    if pr:
        vp = visible_pieces(pr, pose, cfg)
        zbuf = zbuffer(vp, K, cfg)
        cl = cells(rng, vp, pose, cfg)
        det = detect(rng, cl, vp, zbuf, cfg)
        cl = {key: val[det] for key, val in cl.items()}
        cl.update(radial_velocity(rng, cl, vp, bodies, pose, cfg))
        dyn = vp["dyn"][cl["pair"]]
        mv = dyn >= 0
        label, track = np.full(dyn.size, STATIC_LABEL), np.full(dyn.size, -1)
        if mv.any():
            label[mv], track[mv] = bodies["label"][dyn[mv]], bodies["track"][dyn[mv]]
        parts.append((cl, label, track))
        src = np.nonzero(mv)[0]
        gh = ghosts(rng, cl, src, vp, pose, cfg)
        m = gh["k"].size
        parts.append((gh, np.full(m, STATIC_LABEL), np.full(m, -1)))
    cu = clutter(rng, K, pose, cfg)
    m = cu["k"].size
    parts.append((cu, np.full(m, STATIC_LABEL), np.full(m, -1)))
    for d, label, track in parts:
        if d["k"].size == 0:
            continue
        f = measure(rng, d["k"], d["r"], d["az"], d["rcs"], d["vr"], pose, cfg)
        cols["k"].append(d["k"] + k_offset)
        for key in ("range_sc", "azimuth_sc", "rcs", "vr", "vr_compensated", "x_cc", "y_cc", "x_seq", "y_seq"):
            cols[key].append(f[key])
        cols["label"].append(label)
        cols["track"].append(track)

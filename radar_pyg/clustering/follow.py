"""Following clusters through consecutive windows (Schumann et al. [94]'s LSTM input).

Schumann et al. feed an LSTM the feature vectors of one object over eight consecutive
frames (thesis Sec. 5.8.2: "when fed with eight-frame sequences"). Here an object is a
DBSCAN cluster and its past is found **without** ground-truth track ids (they would leak at
test time): the clusters of window k-1 are matched to those of window k by nearest
centroid after ego-motion compensation, i.e. after moving window k-1's centroids from its
car frame into window k's:

    p_seq = R(yaw_{k-1}) p + t_{k-1},    p' = R(yaw_k)^T (p_seq - t_k)

with ``(t, yaw)`` the sequence-frame pose of each window's reference scan
(RadarScenes: :func:`radar_pyg.io.radarscenes.window_poses`, from the odometry; nuScenes:
:meth:`radar_pyg.io.nuscenes_root.NuScenesRoot.window_poses`, the global ego pose of each key
frame's reference radar sweep, whose ego frame is the window's car frame). The matching is one-to-one and minimises
the summed centroid distance (:func:`scipy.optimize.linear_sum_assignment`), pairs farther
than ``gate`` (default 2 m: a car at 14 km/h moves 2 m in a 500 ms window; inferred, the
paper's tracker is not described in the thesis) are not matched. A cluster with no match
starts a new track; windows that are not consecutive (an empty window was skipped) break
every track.

:func:`sequences_of_split` gives, per cluster of a split, its feature vector and those of
its track's ``history - 1`` predecessors, oldest first, front-padded: ``[K, T, F + 1]``, the
last channel 1 on real steps, 0 on padding.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["car_to_car", "match_clusters", "sequences_of_split", "track_sequences"]


def car_to_car(points: np.ndarray, pose_from: tuple, pose_to: tuple) -> np.ndarray:
    """``points [P, 2]`` in the car frame of ``pose_from = (x, y, yaw)`` -> the car frame of ``pose_to``."""
    from radar_pyg.io.odometry import sequence_to_car

    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    c, s = math.cos(pose_from[2]), math.sin(pose_from[2])
    x_seq = pose_from[0] + c * points[:, 0] - s * points[:, 1]
    y_seq = pose_from[1] + s * points[:, 0] + c * points[:, 1]
    x, y = sequence_to_car(x_seq, y_seq, *map(float, pose_to))
    return np.stack([x, y], axis=1)


def match_clusters(previous: np.ndarray, current: np.ndarray, gate: float = 2.0) -> np.ndarray:
    """For each current centroid ``[K, 2]`` the index of its previous centroid ``[P, 2]``
    (same frame), or -1: one-to-one, least summed distance, only pairs closer than ``gate``."""
    from scipy.optimize import linear_sum_assignment

    previous, current = np.asarray(previous, float).reshape(-1, 2), np.asarray(current, float).reshape(-1, 2)
    match = np.full(len(current), -1, dtype=np.int64)
    if len(previous) == 0 or len(current) == 0:
        return match
    d = np.sqrt(((current[:, None, :] - previous[None, :, :]) ** 2).sum(-1))
    cost = np.where(d < gate, d, 1e6)
    rows, cols = linear_sum_assignment(cost)
    ok = d[rows, cols] < gate
    match[rows[ok]] = cols[ok]
    return match


def track_sequences(windows, poses: dict, history: int, gate: float = 2.0) -> list[np.ndarray]:
    """Per window (of one sequence, in time order), per cluster: the window indices into
    ``windows`` and cluster ids of its track's last ``history`` steps, ``[K, history, 2]``,
    oldest first, ``-1`` padding. ``poses[w.window]``: the window's reference pose."""
    out, prev, prev_steps = [], None, None
    for i, w in enumerate(windows):
        k = w.num_clusters
        steps = np.full((k, history, 2), -1, dtype=np.int64)
        steps[:, -1, 0], steps[:, -1, 1] = i, np.arange(k)
        linked = prev is not None and w.window == prev.window + 1 and w.window in poses and prev.window in poses
        if linked and k and prev.num_clusters:
            moved = car_to_car(prev.centroid, poses[prev.window], poses[w.window])
            match = match_clusters(moved, w.centroid, gate)
            has = match >= 0
            steps[has, :-1] = prev_steps[match[has], 1:]
        out.append(steps)
        prev, prev_steps = w, steps
    return out


def sequences_of_split(dm, split, history: int, gate: float = 2.0) -> np.ndarray:
    """``[K, history, F + 1]``: each cluster's feature vectors along its followed track (module
    docstring) for a :class:`~radar_pyg.clustering.ClusterSplit` of data module ``dm``."""
    f = split.features.shape[1]
    out = np.zeros((split.num_clusters, history, f + 1))
    by_sequence: dict[str, list[int]] = {}
    for i, w in enumerate(split.windows):
        by_sequence.setdefault(w.sequence, []).append(i)
    for name, idx in by_sequence.items():
        poses = _window_poses(dm, name)
        windows = [split.windows[i] for i in idx]
        for j, steps in zip(idx, track_sequences(windows, poses, history, gate)):
            sl = split.window_slice(j)
            present = steps[..., 0] >= 0
            gi = np.where(present, np.asarray(idx)[np.maximum(steps[..., 0], 0)], 0)
            rows = split.cluster_offsets[gi] + np.maximum(steps[..., 1], 0)
            block = np.where(present[..., None], split.features[rows], 0.0)
            out[sl, :, :f] = block
            out[sl, :, f] = present
    return out


def _window_poses(dm, name: str) -> dict[int, tuple[float, float, float]]:
    """The reference pose of every window of sequence (scene) ``name`` of data module ``dm``."""
    ds = dm.dataset
    if dm.source.format == "nuscenes":
        return ds.nuscenes.window_poses(name, ds.reference_channel)
    from radar_pyg.io.radarscenes import window_poses

    return window_poses(ds.raw_root, name, dm.window_ms, dm.stride_ms, dm.odometry)

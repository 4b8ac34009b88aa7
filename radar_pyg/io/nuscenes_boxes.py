"""Annotation boxes of nuScenes as arrays: the devkit's box interpolation and
``points_in_box``, vectorised over boxes and points (tests compare both with the devkit).

* :func:`boxes_at`: the boxes of one sweep, as ``NuScenes.get_boxes(sd_token)`` gives them:
  a key frame (or a sweep whose sample has no previous sample) takes its sample's
  annotations; any other sweep interpolates every annotation whose instance is also
  annotated in the previous sample, at ``a = (t - t0) / (t1 - t0)`` (``t`` clamped to
  ``[t0, t1]``, the two samples' times): the centre linearly, the rotation by quaternion
  slerp (pyquaternion's, shortest arc, linear when the quaternions nearly agree); the
  others keep their own box.
* :func:`label_points`: for points ``p`` (global frame), a box (centre ``c``, rotation ``R``,
  size ``w, l, h``) holds ``p`` when ``q = R^T (p - c)`` has ``|q_x| <= f l / 2`` and
  ``|q_y| <= f w / 2`` (and ``|q_z| <= f h / 2`` unless ``ignore_z``): the devkit's
  ``points_in_box(box, p, wlh_factor=f)``. Radar has no elevation (the pcd's z is 0, the
  sensor's mounting plane) and its points scatter around an object's outline, so the
  reader ignores z and grows the boxes (:data:`radar_pyg.io.nuscenes.DEFAULT_BOX_SCALE`), as
  published radar work on nuScenes does. A point in several boxes takes the one whose
  centre is nearest (bird's-eye distance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class BoxSet:
    """Boxes as arrays: ``centre [B, 3]``, ``wlh [B, 3]``, ``quat [B, 4]`` (w, x, y, z),
    ``label [B]`` (label id), ``instance [B]`` (index into the scene's instance tokens)."""

    centre: np.ndarray
    wlh: np.ndarray
    quat: np.ndarray
    label: np.ndarray
    instance: np.ndarray

    def __len__(self) -> int:
        return int(self.label.size)

    @staticmethod
    def empty() -> "BoxSet":
        return BoxSet(
            np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 4)), np.zeros(0, np.int64), np.zeros(0, np.int64)
        )


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``[..., 3, 3]`` of quaternions ``[..., 4]`` (w, x, y, z; normalised first)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
    return R


def slerp(q0: np.ndarray, q1: np.ndarray, amount: float) -> np.ndarray:
    """pyquaternion's ``Quaternion.slerp(q0, q1, amount)`` for rows of quaternions ``[B, 4]``."""
    q0 = q0 / np.linalg.norm(q0, axis=1, keepdims=True)
    q1 = q1 / np.linalg.norm(q1, axis=1, keepdims=True)
    a = min(max(float(amount), 0.0), 1.0)
    dot = np.sum(q0 * q1, axis=1)
    q0 = np.where((dot < 0)[:, None], -q0, q0)
    dot = np.abs(dot)
    lin = q0 + a * (q1 - q0)
    lin = lin / np.linalg.norm(lin, axis=1, keepdims=True)
    theta0 = np.arccos(np.clip(dot, -1.0, 1.0))
    sin0 = np.where(dot > 0.9995, 1.0, np.sin(theta0))
    s1 = np.sin(theta0 * a) / sin0
    s0 = np.cos(theta0 * a) - dot * s1
    sph = s0[:, None] * q0 + s1[:, None] * q1
    return np.where((dot > 0.9995)[:, None], lin, sph)


def boxes_at(
    curr: BoxSet, prev: BoxSet | None, t0: int | None, t1: int, t: int, key_frame: bool, prev_row: np.ndarray | None
) -> BoxSet:
    """The boxes of a sweep at time ``t`` (see the module doc). ``prev_row[i]``: the row of
    ``prev`` with the instance of ``curr``'s row ``i`` (-1: none)."""
    if key_frame or prev is None or t0 is None or len(curr) == 0 or t1 == t0:
        return curr
    tc = max(t0, min(t1, t))
    a = (tc - t0) / (t1 - t0)
    m = prev_row >= 0
    if not m.any():
        return curr
    centre, quat = curr.centre.copy(), curr.quat.copy()
    p = prev_row[m]
    centre[m] = prev.centre[p] + a * (curr.centre[m] - prev.centre[p])
    quat[m] = slerp(prev.quat[p], curr.quat[m], a)
    return BoxSet(centre, curr.wlh, quat, curr.label, curr.instance)


def label_points(points: np.ndarray, boxes: BoxSet, scale: float, ignore_z: bool) -> np.ndarray:
    """Index of the box holding each point (``[N, 3]``, global frame), -1 for none."""
    n = points.shape[0]
    out = np.full(n, -1, dtype=np.int64)
    if n == 0 or len(boxes) == 0:
        return out
    d = points[None, :, :] - boxes.centre[:, None, :]  # [B, N, 3]
    q = d @ quat_to_matrix(boxes.quat)  # rows R^T d
    half = 0.5 * scale * boxes.wlh[:, [1, 0, 2]]  # (l, w, h) / 2 along the box's x, y, z
    inside = (np.abs(q[..., 0]) <= half[:, None, 0]) & (np.abs(q[..., 1]) <= half[:, None, 1])
    if not ignore_z:
        inside &= np.abs(q[..., 2]) <= half[:, None, 2]
    hit = inside.any(axis=0)
    if hit.any():
        dist = np.where(inside, np.hypot(d[..., 0], d[..., 1]), np.inf)
        out[hit] = np.argmin(dist[:, hit], axis=0)
    return out

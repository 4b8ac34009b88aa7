"""Scores that count every original detection of a window exactly once.

FixedPoints (thesis Sec. 5.1) brings every window to N points by repeating detections
(``score_mask`` False on the repeats) or dropping them (``dropped_pos`` / ``dropped_y`` /
``dropped_det_index``). :func:`every_detection_once` turns the model's per-point logits
into one prediction per **original** detection:

- a kept detection is scored once, at its ``score_mask`` point;
- a dropped detection gets the prediction of its nearest kept point (Euclidean, in
  ``pos``) of the same window (:func:`radar_pyg.neighbors.knn`, ``k=1``, batch-aware).

The result is checked: no detection twice, and as many as ``sum(num_detections)``.
:func:`average_draws` averages the class distributions of several selections of the same
windows (``eval_draws``, :mod:`radar_pyg.data.draws`).
:func:`point_metrics` builds the torchmetrics used on validation and test for every model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import torch
from torch import Tensor
from torchmetrics import MetricCollection
from torchmetrics.classification import (
    MulticlassAccuracy,
    MulticlassConfusionMatrix,
    MulticlassF1Score,
    MulticlassPrecision,
    MulticlassRecall,
)

from radar_pyg import neighbors


@dataclass
class DetectionPredictions:
    """One row per original detection of the batch, sorted by (window, det_index).

    ``window`` is the window's position in the batch (0..B-1), ``det_index`` the
    detection's index in its window (0..M_b-1, un-offset), ``target`` is None when the
    batch has no labels; ``speed`` is each detection's own value of the node attribute
    asked for (``speed_field`` of :func:`every_detection_once`), else None.
    """

    window: Tensor
    det_index: Tensor
    probs: Tensor
    pred: Tensor
    target: Tensor | None
    speed: Tensor | None = None

    def __len__(self) -> int:
        return int(self.pred.numel())


def _local_index(batch, key: str, value: Tensor, owner: Tensor) -> Tensor:
    """Undo PyG's batching offset of an ``*index*`` attribute (``Batch._inc_dict``)."""
    inc = getattr(batch, "_inc_dict", None)
    if not inc or inc.get(key) is None:
        return value
    offset = torch.as_tensor(inc[key], device=value.device).long()
    return value - offset[owner] if value.numel() else value


def every_detection_once(batch, logits: Tensor, speed_field: str | None = None) -> DetectionPredictions:
    """Per-point logits ``[N, C]`` -> one prediction per original detection.

    Reads ``batch.score_mask`` (absent: every point counts), ``batch.det_index``
    (absent: ``arange``), ``batch.dropped_pos`` / ``dropped_y`` / ``dropped_det_index`` and
    ``dropped_pos_batch`` (from ``follow_batch=["dropped_pos"]``), ``batch.num_detections``;
    with ``speed_field`` also that node attribute and its ``dropped_<speed_field>``
    (:class:`~radar_pyg.transforms.FixedPoints` keeps its proxy field's values of the dropped
    detections), as each detection's own ``speed``.
    Raises ``ValueError`` if a detection would be scored twice or the count differs from
    ``sum(num_detections)``.
    """
    n = logits.size(0)
    device = logits.device
    point_batch = getattr(batch, "batch", None)
    if point_batch is None:
        point_batch = torch.zeros(n, dtype=torch.long, device=device)
    mask = getattr(batch, "score_mask", None)
    mask = torch.ones(n, dtype=torch.bool, device=device) if mask is None else mask.bool()
    det_index = getattr(batch, "det_index", None)
    if det_index is None:
        det_index = torch.arange(n, device=device) - _window_start(point_batch)
    else:
        det_index = _local_index(batch, "det_index", det_index, point_batch)
    y = getattr(batch, "y", None)
    probs = logits.detach().float().softmax(dim=-1)
    speeds = None
    if speed_field is not None:
        speeds = [_node_speed(batch, speed_field, n)[mask]]

    window = [point_batch[mask]]
    dets = [det_index[mask]]
    prob_rows = [probs[mask]]
    targets = [y[mask]] if y is not None else None

    dropped_pos = getattr(batch, "dropped_pos", None)
    if dropped_pos is not None and dropped_pos.size(0) > 0:
        dropped_batch = getattr(batch, "dropped_pos_batch", None)
        if dropped_batch is None:
            if n and int(point_batch.max()) > 0:
                raise ValueError(
                    "scoring: batch has dropped_pos but no dropped_pos_batch; collate with follow_batch=['dropped_pos']"
                )
            dropped_batch = torch.zeros(dropped_pos.size(0), dtype=torch.long, device=device)
        kept = mask.nonzero().squeeze(1)
        nearest = _nearest_kept(batch.pos[kept], point_batch[kept], dropped_pos, dropped_batch)
        src = kept[nearest]
        window.append(dropped_batch)
        dropped_det = getattr(batch, "dropped_det_index", None)
        if dropped_det is None:
            raise ValueError("scoring: batch has dropped_pos but no dropped_det_index")
        dets.append(_local_index(batch, "dropped_det_index", dropped_det, dropped_batch))
        prob_rows.append(probs[src])
        if targets is not None:
            dropped_y = getattr(batch, "dropped_y", None)
            if dropped_y is None:
                raise ValueError("scoring: batch has y and dropped_pos but no dropped_y")
            targets.append(dropped_y)
        if speeds is not None:
            speeds.append(_node_speed(batch, "dropped_" + speed_field, dropped_pos.size(0)))

    window_t, det_t = torch.cat(window), torch.cat(dets)
    probs_t = torch.cat(prob_rows)
    target_t = torch.cat(targets) if targets is not None else None
    order = torch.argsort(window_t * (int(det_t.max()) + 1 if det_t.numel() else 1) + det_t)
    out = DetectionPredictions(
        window=window_t[order],
        det_index=det_t[order],
        probs=probs_t[order],
        pred=probs_t[order].argmax(dim=-1),
        target=target_t[order] if target_t is not None else None,
        speed=torch.cat(speeds)[order] if speeds is not None else None,
    )
    _check_every_detection_once(batch, out, point_batch)
    return out


def _node_speed(batch, key: str, size: int) -> Tensor:
    value = getattr(batch, key, None)
    if not isinstance(value, Tensor) or value.dim() == 0 or value.size(0) != size:
        raise ValueError(
            f"scoring: the batch needs '{key}' [{size}] for the STATIC threshold by speed band; "
            "select points with FixedPoints(proxy_field=...) of that field, or leave static_speed_bands unset"
        )
    return value.reshape(size, -1)[:, 0].float()


def average_draws(draws: Sequence[DetectionPredictions]) -> DetectionPredictions:
    r"""One prediction per detection from the :class:`DetectionPredictions` of K draws of the
    same windows (:mod:`radar_pyg.data.draws`): :math:`\bar p_i = \frac1K \sum_d p_i^{(d)}`,
    ``pred`` its argmax. Raises ``ValueError`` unless every draw scores the same detections
    (window, det_index and target row by row)."""
    if not draws:
        raise ValueError("scoring: no draw to average")
    first = draws[0]
    for d, other in enumerate(draws[1:], start=1):
        same = (
            len(other) == len(first)
            and torch.equal(other.window, first.window)
            and torch.equal(other.det_index, first.det_index)
            and ((other.target is None and first.target is None) or torch.equal(other.target, first.target))
        )
        if not same:
            raise ValueError(
                f"scoring: draw {d} scores other detections than draw 0; draws must select from the same windows"
            )
    if len(draws) == 1:
        return first
    probs = torch.stack([p.probs for p in draws]).mean(dim=0)
    return DetectionPredictions(first.window, first.det_index, probs, probs.argmax(dim=-1), first.target, first.speed)


def _window_start(point_batch: Tensor) -> Tensor:
    """Index of each point's window's first point (points of a window are contiguous)."""
    if point_batch.numel() == 0:
        return point_batch
    counts = torch.bincount(point_batch)
    starts = torch.cumsum(counts, 0) - counts
    return starts[point_batch]


def _nearest_kept(kept_pos: Tensor, kept_batch: Tensor, query_pos: Tensor, query_batch: Tensor):
    """Index (into the kept points) of the nearest kept point of the same window."""
    assign = neighbors.knn(kept_pos, query_pos, 1, kept_batch, query_batch)
    nearest = torch.full((query_pos.size(0),), -1, dtype=torch.long, device=query_pos.device)
    nearest[assign[0]] = assign[1]
    if bool((nearest < 0).any()):
        missing = sorted(set(query_batch[nearest < 0].tolist()))
        raise ValueError(
            f"scoring: windows {missing} have dropped detections but no kept point to "
            "predict them from; FixedPoints must keep at least one point per window"
        )
    return nearest


def _check_every_detection_once(batch, out: DetectionPredictions, point_batch: Tensor) -> None:
    key = torch.stack([out.window, out.det_index])
    if key.size(1) > 1 and bool((key[:, 1:] == key[:, :-1]).all(0).any()):
        raise ValueError(
            "scoring: a detection is scored twice (duplicate det_index with score_mask True); "
            "score_mask must be True on exactly one occurrence of each detection"
        )
    num = getattr(batch, "num_detections", None)
    if num is None:
        return
    num = torch.as_tensor(num).reshape(-1)
    expected = int(num.sum())
    if len(out) != expected:
        raise ValueError(
            f"scoring: {len(out)} detections scored but the windows have {expected} "
            "(sum of num_detections); check score_mask and the dropped_* attributes"
        )
    if len(out) and bool((out.det_index >= num.to(out.window.device)[out.window]).any()):
        raise ValueError("scoring: a det_index is >= its window's num_detections")


METRIC_NAMES = ("f1_macro", "precision_macro", "recall_macro", "accuracy", "f1_per_class", "confusion_matrix")


def point_metrics(num_classes: int) -> MetricCollection:
    """The metrics of thesis Sec. 5.5, on per-detection predictions.

    - ``f1_macro`` — Eq. 5.6, :math:`\\frac1C\\sum_c F_{1,c}` with
      :math:`F_1 = 2PR/(P+R)` (Eq. 5.4) and P, R of Eq. 5.5 (the headline score);
    - ``precision_macro``, ``recall_macro`` — macro averages of Eq. 5.5;
    - ``accuracy`` — micro accuracy (fraction of detections right);
    - ``f1_per_class`` — ``[C]``; ``confusion_matrix`` — ``[C, C]``, rows = true class.

    A class absent from both the targets and the predictions of the whole epoch is left
    out of the macro means (torchmetrics' behaviour, as scikit-learn's); its per-class F1
    reads 0. A class that is present but never predicted right counts F1 = 0.
    """
    c = int(num_classes)
    return MetricCollection(
        {
            "f1_macro": MulticlassF1Score(c, average="macro"),
            "precision_macro": MulticlassPrecision(c, average="macro"),
            "recall_macro": MulticlassRecall(c, average="macro"),
            "accuracy": MulticlassAccuracy(c, average="micro"),
            "f1_per_class": MulticlassF1Score(c, average=None),
            "confusion_matrix": MulticlassConfusionMatrix(c),
        },
        compute_groups=False,
    )


__all__ = ["DetectionPredictions", "METRIC_NAMES", "average_draws", "every_detection_once", "point_metrics"]

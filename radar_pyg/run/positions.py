"""Car-frame (x, y) of every original detection of the windows a test or predict run saw.

``predictions.csv`` and ``bev.png`` place each scored detection where it was measured:
kept detections at their point's ``pos``, the ones FixedPoints dropped at ``dropped_pos``.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np


def window_detection_positions(window) -> np.ndarray:
    """(x, y) ``[M, 2]`` of every original detection of one window ``Data``.

    Kept detections take ``pos`` at their ``score_mask`` point (``det_index``), dropped
    ones ``dropped_pos`` (``dropped_det_index``); M = ``num_detections``. Detections with
    no position (should not happen) are NaN.
    """
    pos = window.pos.detach().cpu().numpy()
    n = pos.shape[0]
    mask = getattr(window, "score_mask", None)
    mask = np.ones(n, dtype=bool) if mask is None else mask.detach().cpu().numpy().astype(bool)
    det = getattr(window, "det_index", None)
    det = np.arange(n) if det is None else det.detach().cpu().numpy()
    m = int(getattr(window, "num_detections", n) or n)
    out = np.full((m, 2), np.nan, dtype=np.float64)
    out[det[mask]] = pos[mask, :2]
    dropped = getattr(window, "dropped_pos", None)
    if dropped is not None and dropped.numel():
        out[window.dropped_det_index.detach().cpu().numpy()] = dropped.detach().cpu().numpy()[:, :2]
    return out


def batch_windows(batch) -> list:
    """The windows of a PyG ``Batch`` (``get_example`` undoes the index offsets), or ``[batch]``.
    A list of draws (``eval_draws``, :mod:`radar_pyg.data.draws`): the windows of the first;
    every draw holds the position of every detection, kept or dropped."""
    if isinstance(batch, list) and batch:
        batch = batch[0]
    if hasattr(batch, "num_graphs") and hasattr(batch, "get_example"):
        return [batch.get_example(i) for i in range(batch.num_graphs)]
    return [batch]


class DetectionPositions:
    """``positions[(sequence, window)] -> [M, 2]``, filled batch by batch with :meth:`add_batch`.

    :meth:`columns` turns per-detection predictions (``sequence``, ``window``,
    ``det_index``, ``y_pred`` and optionally ``uuid``, ``y_true``, ``confidence``) into the
    columns of ``predictions.csv``, with ``x`` / ``y`` looked up here.
    """

    def __init__(self) -> None:
        self.positions: dict[tuple[str, int], np.ndarray] = {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(windows={len(self.positions)}, detections={self.num_detections})"

    @property
    def num_detections(self) -> int:
        """Detections of every window added so far."""
        return int(sum(len(v) for v in self.positions.values()))

    def clear(self) -> None:
        self.positions = {}

    def add_batch(self, batch) -> None:
        """Record the detection positions of every window of ``batch``."""
        for window in batch_windows(batch):
            key = (str(getattr(window, "sequence", "")), int(getattr(window, "window", -1)))
            self.positions[key] = window_detection_positions(window)

    def lookup(self, sequence, window, det_index) -> tuple[np.ndarray, np.ndarray]:
        """x, y arrays for per-detection ``sequence``/``window``/``det_index`` columns (NaN if unknown)."""
        xy = np.full((len(det_index), 2), np.nan)
        for i, (s, w, d) in enumerate(zip(sequence, window, det_index)):
            found = self.positions.get((str(s), int(w)))
            if found is not None and 0 <= int(d) < len(found):
                xy[i] = found[int(d)]
        return xy[:, 0], xy[:, 1]

    def columns(self, preds: Mapping[str, Any]) -> dict:
        """The ``predictions.csv`` columns of ``preds`` (see the class docstring)."""
        x, y = self.lookup(preds["sequence"], preds["window"], preds["det_index"])
        rows = {
            "sequence": preds["sequence"],
            "window": preds["window"],
            "det_index": preds["det_index"],
            "x": x,
            "y": y,
            "pred": preds["y_pred"],
        }
        for src, dst in (("uuid", "uuid"), ("y_true", "true"), ("confidence", "confidence")):
            if src in preds:
                rows[dst] = preds[src]
        return rows

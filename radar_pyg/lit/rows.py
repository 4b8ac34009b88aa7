"""Per-detection rows of the evaluation batches: what ``PointClassifier`` keeps of a test or
predict batch (identifiers, predictions) and their concatenation over batches."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import Tensor

from radar_pyg.lit.metrics import DetectionPredictions


def _per_window(value, num_windows: int) -> list:
    """A per-window batch attribute (tensor [B], list, or a scalar of one Data) as a list."""
    if value is None:
        return [None] * num_windows
    if isinstance(value, Tensor):
        value = value.reshape(-1).tolist()
    elif not isinstance(value, (list, tuple)):
        value = [value]
    if len(value) != num_windows:
        raise ValueError(f"batch attribute has {len(value)} entries for {num_windows} windows")
    return list(value)


def detection_rows(batch, scored: DetectionPredictions, num_windows: int) -> dict[str, Any]:
    """Per-detection identifiers and predictions of one batch of ``num_windows`` windows (CPU):
    ``sequence``, ``window``, ``det_index``, ``y_pred``, ``confidence`` (probability of
    ``y_pred``), ``uuid`` when the batch has it, ``y_true`` when labelled."""
    w = scored.window.cpu()
    det = scored.det_index.cpu()
    sequences = _per_window(getattr(batch, "sequence", None), num_windows)
    windows = _per_window(getattr(batch, "window", None), num_windows)
    wl = w.tolist()
    rows: dict[str, Any] = {
        "sequence": [sequences[i] for i in wl],
        "window": torch.tensor([-1 if windows[i] is None else int(windows[i]) for i in wl]),
        "det_index": det,
        "y_pred": scored.pred.cpu(),
        "confidence": scored.probs.max(dim=-1).values.cpu(),
    }
    uuid = getattr(batch, "uuid", None)
    if uuid is not None:
        per_window = uuid if num_windows > 1 or (uuid and isinstance(uuid[0], list)) else [uuid]
        rows["uuid"] = [per_window[i][d] for i, d in zip(wl, det.tolist())]
    if scored.target is not None:
        rows["y_true"] = scored.target.cpu()
    return rows


def gather_rows(rows: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """The rows of several batches as one numpy array per key (strings for list columns)."""
    if not rows:
        return {}
    out = {}
    for key in rows[0]:
        parts = [r[key] for r in rows]
        if isinstance(parts[0], Tensor):
            out[key] = torch.cat(parts).numpy()
        else:
            out[key] = np.asarray([v for p in parts for v in p], dtype=str)
    return out


__all__ = ["detection_rows", "gather_rows"]

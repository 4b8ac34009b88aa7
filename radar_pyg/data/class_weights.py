r"""Class weights for the weighted cross entropy (thesis Eq. 5.1, used in Eq. 5.5).

.. math:: w_i = \frac{1}{\log(1.2 + h'_i)}, \qquad h'_i = \frac{h_i}{\lVert h \rVert_1}

with :math:`h` the histogram of class labels of the training data. The thesis writes
:math:`h'_i = h_i / \lVert h_i \rVert` without naming the norm; the heuristic is that of
Dai et al. (ScanComplete, the thesis's [48]), which uses the *normalised histogram
frequencies*, so the L1 norm: :math:`h'` is the class frequency, :math:`\sum_i h'_i = 1`.
(With L2 no class reaches frequency 1 and the weights would depend on the number of
classes in a less interpretable way.) ``log`` is the natural logarithm.

Since :math:`h'_i \in [0, 1]`, every weight lies in :math:`[1/\log 2.2, 1/\log 1.2]
\approx [1.268, 5.485]`: rare classes get at most ~4.3 times the weight of a class that
fills the whole data set.

**Classes with zero count**: the formula is finite there, :math:`w_i = 1/\log 1.2
\approx 5.485`, the largest weight, and that is what is returned by default (such a class
never appears in the training targets, so its weight changes no training loss; it
matters only if the same weights score a split where it does occur). Pass
``zero_count_weight`` to set another value (e.g. 0.0 to ignore the class).
"""

from __future__ import annotations

from typing import Any, Iterable, Optional

import numpy as np
import torch
from torch import Tensor

from radar_pyg._validate import check_int, check_real

__all__ = ["class_weights", "balanced_class_weights", "class_counts", "WEIGHTINGS", "weights_by_name"]

WEIGHTINGS = ("eq5.1", "balanced", "sqrt_balanced", "none")
"""Names of the class weightings of :func:`weights_by_name` (``RadarDataModule(class_weighting=...)``)."""


def class_weights(counts: Any, c: float = 1.2, zero_count_weight: Optional[float] = None) -> Tensor:
    """``w_i = 1 / log(c + h_i / sum(h))`` (Eq. 5.1, c = 1.2), as a float32 tensor [C].

    ``counts``: per-class label counts (sequence, numpy array or tensor; e.g. from
    :func:`class_counts`). ``zero_count_weight``: weight of classes with count 0
    (default: the formula's own value ``1 / log(c)``).
    """
    h = torch.as_tensor(np.asarray(counts if not isinstance(counts, Tensor) else counts.cpu()), dtype=torch.float64)
    if h.dim() != 1 or h.numel() == 0:
        raise ValueError(
            f"class_weights: counts must be a non-empty 1-D list of per-class counts, got shape {tuple(h.shape)}"
        )
    if not bool(torch.isfinite(h).all()) or bool((h < 0).any()):
        raise ValueError(f"class_weights: counts must be finite and >= 0, got {h.tolist()}")
    if float(h.sum()) <= 0:
        raise ValueError("class_weights: all counts are 0; compute them on a non-empty training split")
    c = check_real(c, "c", 1, low_open=True, owner="class_weights")  # log(c + h') > 0
    freq = h / h.sum()
    w = 1.0 / torch.log(c + freq)
    zero_count_weight = check_real(zero_count_weight, "zero_count_weight", allow_none=True, owner="class_weights")
    if zero_count_weight is not None:
        w = torch.where(h == 0, torch.full_like(w, float(zero_count_weight)), w)
    return w.to(torch.float32)


def balanced_class_weights(counts: Any) -> Tensor:
    r"""``w_i = n / (C * h_i)`` (scikit-learn's ``class_weight="balanced"``), float32 [C].

    Every class then carries the same total weight :math:`n / C` in a weighted mean over
    the labels counted, so a weighted loss is the mean of the per-class mean losses. This
    is how the difficulty baselines of ``benchmarks/difficulty.py`` are trained. Contrast
    with Eq. 5.1 (:func:`class_weights`), which saturates for rare classes: every class
    below ~1 % frequency gets nearly the same weight :math:`1/\log 1.2`. Classes with
    zero count get weight 0 (they never occur in the training targets).
    """
    h = torch.as_tensor(np.asarray(counts if not isinstance(counts, Tensor) else counts.cpu()), dtype=torch.float64)
    if h.dim() != 1 or h.numel() == 0 or not bool(torch.isfinite(h).all()) or bool((h < 0).any()):
        raise ValueError(f"balanced_class_weights: counts must be a 1-D list of finite counts >= 0, got {h.tolist()}")
    if float(h.sum()) <= 0:
        raise ValueError("balanced_class_weights: all counts are 0; compute them on a non-empty training split")
    w = torch.where(h > 0, h.sum() / (h.numel() * h.clamp(min=1)), torch.zeros_like(h))
    return w.to(torch.float32)


def weights_by_name(name: str, counts: Any) -> Tensor | None:
    """The class weights ``name`` of :data:`WEIGHTINGS` from training label ``counts``:
    ``"eq5.1"`` (:func:`class_weights`), ``"balanced"`` (:func:`balanced_class_weights`),
    ``"sqrt_balanced"`` (its square root, ``w_i = sqrt(n / (C h_i))``: inverse square-root
    frequency, between Eq. 5.1's ~4x and balanced's ~400x spread on radar data), ``"none"``
    (all ones)."""
    if name not in WEIGHTINGS:
        raise ValueError(f"class_weighting: {name!r} must be one of {WEIGHTINGS}")
    if name == "eq5.1":
        return class_weights(counts)
    if name == "balanced":
        return balanced_class_weights(counts)
    if name == "sqrt_balanced":
        return balanced_class_weights(counts).sqrt()
    return torch.ones(len(counts), dtype=torch.float32)


def _labels_of(item: Any) -> Tensor:
    direct = isinstance(item, (Tensor, np.ndarray, list, tuple, int, np.integer))
    y = item if direct else getattr(item, "y", None)
    if y is None:
        raise ValueError(
            f"class_counts: {type(item).__name__} has no labels 'y' (produced by radar_pyg.io.window.window_to_data)"
        )
    return torch.as_tensor(np.asarray(y.cpu() if isinstance(y, Tensor) else y)).view(-1)


def class_counts(labels: Iterable[Any], num_classes: int, ignore_index: int = -1) -> Tensor:
    """Histogram ``h`` [num_classes] (int64) of class labels over an iterable.

    Each item is a label tensor / array / list, or an object with ``y`` (a ``Data``: all
    its nodes are counted, i.e. what the loss sees, repeats of FixedPoints included; pass
    ``data.y[data.score_mask]`` items to count every detection once). Labels equal to
    ``ignore_index`` are skipped; any other label outside ``0..num_classes-1`` raises.
    """
    if isinstance(labels, (Tensor, np.ndarray)):
        labels = [labels]
    num_classes = check_int(num_classes, "num_classes", minimum=1, owner="class_counts")
    ignore_index = check_int(ignore_index, "ignore_index", owner="class_counts")
    h = torch.zeros(num_classes, dtype=torch.int64)
    for item in labels:
        y = _labels_of(item)
        if y.numel() == 0:
            continue
        if y.is_floating_point() and not bool((y == y.round()).all()):
            raise ValueError("class_counts: labels must be integers")
        y = y.long()
        y = y[y != ignore_index]
        bad = (y < 0) | (y >= num_classes)
        if bool(bad.any()):
            raise ValueError(
                f"class_counts: label(s) {sorted(set(y[bad].tolist()))[:5]} outside 0..{num_classes - 1} "
                f"(ignore_index={ignore_index}); check num_classes or the class mapping"
            )
        h += torch.bincount(y, minlength=num_classes)
    return h

r"""The operating point of the STATIC decision, chosen on the validation split.

A classifier trained with class weights (Eq. 5.1, or balanced ones) settles the trade-off
between missing road users and calling static detections road users by its weights, not
by the metric. With F1-macro as the score, one number decides most of that trade-off: how
sure the model must be of STATIC. The decision rule, for per-detection class probabilities
:math:`p` and a threshold :math:`t`:

.. math::
    \hat y = \begin{cases} s & p_s \ge t \\ \arg\max_{c \ne s} p_c & \text{otherwise}\end{cases}

(:func:`static_decision`; ``t=None`` is the plain argmax). :func:`choose_static_threshold`
picks t from :data:`STATIC_GRID` by F1-macro on labelled detections (the validation split);
the same rule and grid choose the difficulty baselines' operating point in
``benchmarks/difficulty.py`` (which sweeps t <= 0.5 only: its class-balanced classifiers
only ever call too many movers), so model and baselines are compared on equal terms.

**By Doppler speed** (not in the thesis; docs/learning.md, "The logit-adjusted loss and one
STATIC threshold per Doppler band"): with band edges :math:`0 < e_1 < \dots < e_k` (m/s) each detection falls in band
:math:`b(i)` of its own :math:`|v_i|` (``[0, e_1)``, ..., ``[e_k, \infty)``) and the rule
above applies with that band's threshold :math:`t_{b(i)}`
(:func:`banded_static_decision`). :func:`choose_banded_thresholds` starts from the single t
of :func:`choose_static_threshold` in every band and raises F1-macro by coordinate ascent,
one band's t at a time over the same grid. Label-free at test: the band is read from the
detection's own measurement.

F1-macro here is computed from the confusion matrix exactly as torchmetrics'
``MulticlassF1Score(average="macro")`` computes it (classes absent from both targets and
predictions are left out of the mean), checked by ``tests/test_operating_point.py``.
"""

from __future__ import annotations

from typing import Optional, Sequence

import torch
from torch import Tensor

STATIC_GRID: tuple[Optional[float], ...] = (
    None,
    1e-5,
    2e-5,
    5e-5,
    1e-4,
    2e-4,
    5e-4,
    0.001,
    0.002,
    0.005,
    0.01,
    0.02,
    0.05,
    0.1,
    0.2,
    0.3,
    0.5,
    0.7,
    0.8,
    0.9,
    0.95,
    0.98,
    0.99,
)
"""Candidate thresholds t (``None``: argmax), from "STATIC when at all likely" to "STATIC only
when nearly certain". The entries below 0.005 (since 2026-12-25) are for models whose
probabilities are not calibrated to the training prior, e.g. ``loss="logit_adjusted"``,
whose STATIC probability is the prior-free one (docs/learning.md, "The logit-adjusted loss and
one STATIC threshold per Doppler band")."""


def static_decision(probs: Tensor, static: int, t: Optional[float]) -> Tensor:
    """Per-row class: ``static`` when ``probs[:, static] >= t``, else the most likely other
    class; ``t=None``: ``probs.argmax(1)``."""
    if t is None:
        return probs.argmax(dim=1)
    others = probs.clone()
    others[:, static] = -1.0
    return torch.where(probs[:, static] >= t, torch.full_like(others[:, 0], static, dtype=torch.long), others.argmax(1))


def confusion(pred: Tensor, target: Tensor, num_classes: int) -> Tensor:
    """The ``[C, C]`` confusion matrix (rows: true class)."""
    return torch.bincount(target.long() * num_classes + pred.long(), minlength=num_classes**2).view(
        num_classes, num_classes
    )


def macro_f1(pred: Tensor, target: Tensor, num_classes: int) -> float:
    """F1-macro over the classes present in ``target`` or ``pred`` (torchmetrics' rule)."""
    return macro_f1_of_confusion(confusion(pred, target, num_classes))


def macro_f1_of_confusion(cm: Tensor) -> float:
    """F1-macro of a confusion matrix, over the classes present in its rows or columns."""
    tp = cm.diag().double()
    support, predicted = cm.sum(1).double(), cm.sum(0).double()
    denom = support + predicted
    present = denom > 0
    f1 = torch.where(present, 2 * tp / denom.clamp(min=1), torch.zeros_like(tp))
    return float(f1[present].mean()) if bool(present.any()) else 0.0


def choose_static_threshold(
    probs: Tensor, target: Tensor, static: int, grid: Sequence[Optional[float]] = STATIC_GRID
) -> tuple[Optional[float], list[tuple[Optional[float], float]]]:
    """The t of ``grid`` with the best F1-macro of :func:`static_decision` on
    ``(probs, target)`` (ties: the earlier entry), and every ``(t, F1-macro)``."""
    if probs.dim() != 2 or target.shape != probs.shape[:1]:
        raise ValueError(f"operating point: probs {tuple(probs.shape)} and target {tuple(target.shape)} do not match")
    if not 0 <= static < probs.size(1):
        raise ValueError(f"operating point: static class {static} is not one of the {probs.size(1)} classes")
    table = [(t, macro_f1(static_decision(probs, static, t), target, probs.size(1))) for t in grid]
    best = max(range(len(table)), key=lambda i: (table[i][1], -i))
    return table[best][0], table


def speed_band(speed: Tensor, edges: Sequence[float]) -> Tensor:
    """Band of each ``|speed|``: b with ``edges[b-1] <= |speed| < edges[b]`` (0 below
    ``edges[0]``, ``len(edges)`` from ``edges[-1]`` on)."""
    check_band_edges(edges)
    return torch.bucketize(speed.abs().float(), torch.tensor(list(edges), dtype=torch.float32), right=True)


def check_band_edges(edges: Sequence[float]) -> None:
    """Raise a one-line ``ValueError`` unless ``edges`` are increasing, positive and finite."""
    values = list(edges)
    ok = len(values) > 0 and all(float(e) > 0 and float(e) < float("inf") for e in values)
    if not ok or any(b <= a for a, b in zip(values, values[1:])):
        raise ValueError(f"static_speed_bands={values}: give increasing positive speeds in m/s, e.g. [0.2, 0.5, 1, 2]")


def banded_static_decision(probs: Tensor, static: int, thresholds: Sequence[Optional[float]], band: Tensor) -> Tensor:
    """:func:`static_decision` with threshold ``thresholds[band[i]]`` on row i."""
    pred = torch.empty(probs.size(0), dtype=torch.long, device=probs.device)
    for b, t in enumerate(thresholds):
        rows = band == b
        if bool(rows.any()):
            pred[rows] = static_decision(probs[rows], static, t)
    return pred


def decide(
    probs: Tensor,
    static: int,
    t: Optional[float] | Sequence[Optional[float]],
    speed: Optional[Tensor] = None,
    edges: Optional[Sequence[float]] = None,
) -> Tensor:
    """The class per row at operating point ``t``: argmax (None), :func:`static_decision`
    (one number) or, for a list of ``len(edges) + 1`` thresholds, :func:`banded_static_decision`
    on the bands of ``speed``."""
    if not isinstance(t, (list, tuple)):
        return static_decision(probs, static, t)
    if edges is None or len(t) != len(edges) + 1 or speed is None:
        raise ValueError(
            f"operating point: {len(t)} STATIC thresholds by speed band; "
            f"set model.static_speed_bands to their {len(t) - 1} band edges"
        )
    return banded_static_decision(probs, static, t, speed_band(speed, edges))


def choose_banded_thresholds(
    probs: Tensor,
    target: Tensor,
    static: int,
    band: Tensor,
    num_bands: int,
    grid: Sequence[Optional[float]] = STATIC_GRID,
    rounds: int = 3,
) -> tuple[list[Optional[float]], float]:
    """One t of ``grid`` per band, chosen by F1-macro of :func:`banded_static_decision` on
    ``(probs, target)``: from :func:`choose_static_threshold`'s single t in every band,
    ``rounds`` passes of coordinate ascent over the bands (a change must raise F1-macro;
    ties keep the current t). Returns the thresholds and their F1-macro."""
    if band.shape != target.shape:
        raise ValueError(f"operating point: band {tuple(band.shape)} and target {tuple(target.shape)} do not match")
    c = probs.size(1)
    # per band and grid entry: the confusion of that band's rows at that t (the sum over bands is the whole)
    cm = torch.zeros(num_bands, len(grid), c, c, dtype=torch.long)
    for j, t in enumerate(grid):
        pred = static_decision(probs, static, t)
        for b in range(num_bands):
            rows = band == b
            cm[b, j] = confusion(pred[rows], target[rows], c).cpu()
    idx, best = ascend_bands(
        lambda idx: macro_f1_of_confusion(sum(cm[b, j] for b, j in enumerate(idx))), cm.shape[:2], rounds
    )
    return [grid[j] for j in idx], best


def ascend_bands(f1, shape: tuple[int, int], rounds: int = 3) -> tuple[list[int], float]:
    """Coordinate ascent of ``f1(indices)`` (one grid index per band; ``shape`` = (bands, grid
    entries)): from the best common index (ties: the earlier entry, as
    :func:`choose_static_threshold`), ``rounds`` passes over the bands, a change kept only if
    it raises ``f1``. Returns the indices and their ``f1``."""
    num_bands, size = int(shape[0]), int(shape[1])
    single = max(range(size), key=lambda j: (f1([j] * num_bands), -j))
    idx = [single] * num_bands
    best = f1(idx)
    for _ in range(rounds):
        changed = False
        for b in range(num_bands):
            for j in range(size):
                trial = idx[:b] + [j] + idx[b + 1 :]
                value = f1(trial)
                if value > best + 1e-12:
                    best, idx, changed = value, trial, True
        if not changed:
            break
    return idx, best


__all__ = [
    "STATIC_GRID",
    "ascend_bands",
    "banded_static_decision",
    "choose_banded_thresholds",
    "choose_static_threshold",
    "confusion",
    "decide",
    "macro_f1",
    "macro_f1_of_confusion",
    "speed_band",
    "static_decision",
]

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
when nearly certain"."""


def static_decision(probs: Tensor, static: int, t: Optional[float]) -> Tensor:
    """Per-row class: ``static`` when ``probs[:, static] >= t``, else the most likely other
    class; ``t=None``: ``probs.argmax(1)``."""
    if t is None:
        return probs.argmax(dim=1)
    others = probs.clone()
    others[:, static] = -1.0
    return torch.where(probs[:, static] >= t, torch.full_like(others[:, 0], static, dtype=torch.long), others.argmax(1))


def macro_f1(pred: Tensor, target: Tensor, num_classes: int) -> float:
    """F1-macro over the classes present in ``target`` or ``pred`` (torchmetrics' rule)."""
    cm = torch.bincount(target.long() * num_classes + pred.long(), minlength=num_classes**2).view(
        num_classes, num_classes
    )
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


__all__ = ["STATIC_GRID", "choose_static_threshold", "macro_f1", "static_decision"]

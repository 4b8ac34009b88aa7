"""Repeat-factor sampling of training windows by their rarest class (Gupta et al., LVIS, 2019).

A window that holds a rare class is drawn more often, so its rare objects give more
gradient per epoch than class weights of the loss alone give them (the loss weights scale a
detection's error; they do not show the model more rare objects). For class ``c`` let

.. math::
    f_c = \\frac{|\\{w : c \\in w\\}|}{W}, \\qquad r_c = \\max\\big(1, \\sqrt{t / f_c}\\big),
    \\qquad r_w = \\max_{c \\in w} r_c

(``f_c``: share of the ``W`` training windows with at least one detection of class ``c``;
``t``: the threshold below which a class is repeated; a window without any labelled
detection has ``r_w = 1``). The training loader draws windows with probability
proportional to ``r_w`` (``torch.utils.data.WeightedRandomSampler``, with replacement,
``W`` draws an epoch), where LVIS repeats each image ``r_w`` times in expectation.
"""

from __future__ import annotations

import math
from typing import Iterable

import torch
from torch import Tensor


def class_presence(labels: Iterable[Tensor], num_classes: int, ignore_index: int = -1) -> Tensor:
    """``[W, C]`` bool: whether window ``w`` (its label tensor) has a detection of class ``c``;
    ``ignore_index`` labels are skipped, any other label outside ``0..C-1`` is a ``ValueError``."""
    rows = []
    for w, y in enumerate(labels):
        y = torch.as_tensor(y).view(-1).long()
        y = y[y != ignore_index]
        if y.numel() and (int(y.min()) < 0 or int(y.max()) >= num_classes):
            raise ValueError(f"class_presence: window {w} has a label outside 0..{num_classes - 1}")
        row = torch.zeros(num_classes, dtype=torch.bool)
        row[y] = True
        rows.append(row)
    return torch.stack(rows) if rows else torch.zeros(0, num_classes, dtype=torch.bool)


def repeat_factors(presence: Tensor, threshold: float) -> Tensor:
    """``r_w`` of the module docstring for a ``[W, C]`` bool ``presence`` and threshold ``t``
    (> 0); a float tensor of ``W`` factors >= 1."""
    if not threshold > 0 or not math.isfinite(threshold):
        raise ValueError(f"repeat_factors: threshold={threshold} must be a finite number > 0")
    presence = presence.bool()
    share = presence.float().mean(dim=0)  # f_c
    per_class = torch.where(share > 0, (threshold / share.clamp_min(1e-12)).sqrt(), torch.ones_like(share))
    per_class = per_class.clamp_min(1.0)  # r_c
    factors = torch.where(presence, per_class.expand_as(presence), torch.ones_like(presence, dtype=torch.float))
    return factors.max(dim=1).values if presence.size(1) else torch.ones(presence.size(0))

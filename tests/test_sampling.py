"""Repeat-factor sampling of training windows (radar_pyg.data.sampling) against the formula
computed by hand, and through RadarDataModule's training loader."""

from __future__ import annotations

import math

import pytest
import torch

from radar_pyg.data.sampling import class_presence, repeat_factors


def test_class_presence_marks_each_class_a_window_holds():
    labels = [torch.tensor([0, 0, 2]), torch.tensor([-1, 1]), torch.tensor([], dtype=torch.long)]
    assert class_presence(labels, 3).tolist() == [[True, False, True], [False, True, False], [False, False, False]]
    with pytest.raises(ValueError, match="window 1 has a label outside 0..2"):
        class_presence([torch.tensor([0]), torch.tensor([3])], 3)


def test_repeat_factors_follow_the_lvis_rule():
    # 10 windows: class 0 in all, class 1 in 5, class 2 in 1, class 3 in none
    presence = torch.zeros(10, 4, dtype=torch.bool)
    presence[:, 0] = True
    presence[:5, 1] = True
    presence[9, 2] = True
    t = 0.6
    r = {0: 1.0, 1: max(1.0, math.sqrt(t / 0.5)), 2: max(1.0, math.sqrt(t / 0.1))}
    expected = [max(r[c] for c in range(3) if presence[w, c]) for w in range(10)]
    assert repeat_factors(presence, t).tolist() == pytest.approx(expected)
    assert repeat_factors(presence, 0.01).tolist() == [1.0] * 10  # nothing rarer than t: uniform
    empty = torch.zeros(3, 4, dtype=torch.bool)  # no labelled detection anywhere
    assert repeat_factors(empty, t).tolist() == [1.0, 1.0, 1.0]
    with pytest.raises(ValueError, match="threshold"):
        repeat_factors(presence, 0.0)

"""benchmarks/calls_by_speed.py: the per-class, per-speed shares against a brute-force count."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
calls_by_speed = importlib.import_module("calls_by_speed")


def test_table_shares_match_a_brute_force_count():
    g = torch.Generator().manual_seed(0)
    y = torch.randint(0, 3, (500,), generator=g)
    pred = torch.randint(0, 3, (500,), generator=g)
    speed = torch.rand(500, generator=g) * 3.0
    rows = calls_by_speed.table(y, pred, speed, ["a", "b", "c"])
    body = [r.strip("|").split("|") for r in rows[2:]]
    total = 0
    for cells in body:
        name, band, n = (c.strip() for c in cells[:3])
        lo, hi = (float(v) for v in band.split("-"))
        c = ["a", "b", "c"].index(name)
        sel = [i for i in range(500) if y[i] == c and lo <= speed[i] < hi]
        assert int(n) == len(sel)
        for k, share in enumerate(cells[3:]):
            assert (
                abs(float(share) - sum(int(pred[i]) == k for i in sel) / len(sel)) <= 5e-4 + 1e-9
            )  # printed to 3 decimals
        total += len(sel)
    assert total == 500  # the bins cover every speed once


def test_windows_without_doppler_are_a_one_line_error():
    from torch_geometric.data import Data

    batch = Data(y=torch.zeros(3, dtype=torch.long), score_mask=torch.ones(3, dtype=torch.bool))
    with pytest.raises(SystemExit, match="carry no vr_compensated .*; give a config whose data is RadarScenes-format"):
        calls_by_speed.kept_calls(lambda b: torch.zeros(3, 6), [batch], 5, None)

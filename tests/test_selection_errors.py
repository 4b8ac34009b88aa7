"""benchmarks/selection_errors.py: every test detection falls in one cell (kept / dropped x moving / slow)."""

from __future__ import annotations

import csv
import importlib
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
selection_errors = importlib.import_module("selection_errors")


def test_cells_split_each_true_class_by_selection_and_speed(tmp_path):
    rows = [  # window w0: detections 0-3; det 0, 1 kept; det 0, 2 moving
        ("s", 0, 0, "Pedestrian", "Pedestrian"),
        ("s", 0, 1, "Pedestrian", "None"),
        ("s", 0, 2, "Pedestrian", "Pedestrian Group"),
        ("s", 0, 3, "Pedestrian", "None"),
        ("s", 0, 4, "None", "None"),
    ]
    path = tmp_path / "predictions.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["sequence", "window", "det_index", "true", "pred"])
        w.writerows(rows)
    windows = {("s", 0): ({0, 1, 4}, {0: 1.0, 1: 0.1, 2: 0.5, 3: 0.0, 4: 0.0})}
    out = selection_errors.cells(path, windows, {"Pedestrian"})
    assert set(out) == {"Pedestrian"}
    ped = out["Pedestrian"]
    assert ped["kept/moving"] == {"detections": 1, "predicted": {"Pedestrian": 1.0}}
    assert ped["kept/slow"] == {"detections": 1, "predicted": {"None": 1.0}}
    assert ped["dropped/moving"] == {"detections": 1, "predicted": {"Pedestrian Group": 1.0}}
    assert ped["dropped/slow"] == {"detections": 1, "predicted": {"None": 1.0}}
    assert sum(c["detections"] for c in selection_errors.cells(path, windows, None)["None"].values()) == 1

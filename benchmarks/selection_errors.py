"""Where a run's test errors lie: kept or dropped by the evaluation point selection, moving or not.

For the test predictions of a run folder (``predictions.csv``, every test detection once) and
the same config's test windows (the data module's evaluation transform, so the same
``num_points`` and ``FixedPoints`` selection as the run), each detection is put in one of
four cells: **kept** (one of the ``num_points`` points the model saw) or **dropped** (scored
by its nearest kept point), and **moving** (``|vr_compensated| >=`` the selection's own
``proxy_threshold``, 0.2 m/s by default: the label-free rule of ``FixedPoints(mode="proxy")``)
or **slow**. Per true class and cell:
the number of detections and the share of each predicted class (the row of the confusion
matrix restricted to the cell), so one sees, e.g., whether a class's errors come from points
the selection dropped (a selection problem) or from points the model saw (a model problem).

    python benchmarks/selection_errors.py --config experiments/radar_dgcnn.yaml --run RUN [--classes Pedestrian,...]

``RUN`` is the run folder (it holds ``predictions.csv``); give the config and overrides the
run was trained with (e.g. ``--data experiments/data/nuscenes.yaml``). Prints one JSON object.
With ``eval_draws`` > 1 the cells are those of the first selection (draw 0), while the
predictions are the mean over every draw: a detection dropped there was kept in other draws.
"""

from __future__ import annotations

import argparse
import csv
import json
from collections import Counter
from pathlib import Path

from radar_pyg.run.cli import RadarCLI
from radar_pyg.transforms import FixedPoints


def window_cells(datamodule) -> dict[tuple[str, int], tuple[set, dict]]:
    """(sequence, window) -> (det_index of the kept points, det_index -> |vr_compensated|)."""
    ds = datamodule.subsets["test"]
    out = {}
    for i, idx in enumerate(ds.indices()):
        seen, raw = ds[i], ds.get(idx)  # the transformed window the model saw; the cached one
        key = (str(seen.sequence), int(seen.window))
        if (str(raw.sequence), int(raw.window)) != key:
            raise RuntimeError(f"test window {i}: the cached window is {raw.sequence}/{raw.window}, not {key}")
        kept = set(seen.det_index[seen.score_mask].tolist())
        speed = dict(zip(raw.det_index.tolist(), raw.vr_compensated.abs().tolist()))
        out[key] = (kept, speed)
    return out


def moving_threshold(datamodule) -> float:
    """The ``proxy_threshold`` (m/s) of the evaluation transform's ``FixedPoints``."""
    return next(t.proxy_threshold for t in datamodule.eval_transform.transforms if isinstance(t, FixedPoints))


def cells(predictions: Path, windows: dict, classes: set | None, moving: float = 0.2) -> dict:
    counts: Counter = Counter()
    with open(predictions, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for row in rows:
        if classes and row["true"] not in classes:
            continue
        key = (row["sequence"], int(row["window"]))
        if key not in windows:
            raise SystemExit(f"{predictions}: window {key} is not a test window of this config; give the run's config")
        kept, speed = windows[key]
        det = int(row["det_index"])
        cell = ("kept" if det in kept else "dropped") + ("/moving" if speed.get(det, 0.0) >= moving else "/slow")
        counts[(row["true"], cell, row["pred"])] += 1
    table: dict = {}
    for (true, cell, pred), n in counts.items():
        table.setdefault(true, {}).setdefault(cell, Counter())[pred] += n
    return {
        true: {
            cell: {
                "detections": sum(c.values()),
                "predicted": {p: round(k / sum(c.values()), 3) for p, k in c.most_common()},
            }
            for cell, c in sorted(by_cell.items())
        }
        for true, by_cell in sorted(table.items())
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", required=True)
    p.add_argument("--run", required=True, help="run folder holding predictions.csv")
    p.add_argument("--classes", default=None, help="comma-separated true classes (default: all)")
    args, rest = p.parse_known_args()
    predictions = Path(args.run) / "predictions.csv"
    if not predictions.is_file():
        raise SystemExit(
            f"{predictions}: no such file; give the run folder of a finished fit (it writes predictions.csv)"
        )
    cli = RadarCLI(args=["--config", args.config, *rest, "--data.init_args.eval_draws", "1"], run=False)
    dm = cli.datamodule
    dm.prepare_data()
    dm.setup("test")
    classes = set(args.classes.split(",")) if args.classes else None
    moving = moving_threshold(dm)
    out = {"run": str(args.run), "moving_threshold_mps": moving, "num_points": dm.num_points}
    out["by_true_class"] = cells(predictions, window_cells(dm), classes, moving)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()

"""What the point selection alone allows: a perfect classifier of the kept points.

    python benchmarks/selection_ceiling.py --config experiments/radar_dgcnn.yaml \\
        --points 1024,2048,3072 [--split test] [CLI overrides ...]

FixedPoints (thesis Sec. 5.1) keeps N points of a window; every dropped detection is then
scored with the prediction of its nearest kept point (:func:`radar_pyg.lit.metrics.every_detection_once`).
So even a model that classifies every *kept* point correctly can lose the dropped ones:
a slow pedestrian dropped by the label-free ``proxy`` rule takes the class of the static
point next to it. This script measures that ceiling, on the windows and with the
selection of the configured data module: the "logits" are the one-hot true labels of the
kept points, the scoring is the project's own (every original detection exactly once).

Prints one JSON object per N: F1-macro of the perfect kept-point classifier, per-class
recall, and the share of each class's detections that the selection keeps.
"""

from __future__ import annotations

import argparse
import json
import warnings

import numpy as np
import torch
from sklearn.metrics import f1_score, recall_score


def _ceiling(dm, split: str) -> dict:
    from radar_pyg.lit.metrics import every_detection_once

    loader = {"test": dm.test_dataloader, "val": dm.val_dataloader}[split]()
    c = dm.num_classes
    preds, targets, kept_y = [], [], []
    for batch in loader:
        onehot = torch.nn.functional.one_hot(batch.y.long(), c).float() * 10.0
        scored = every_detection_once(batch, onehot)
        preds.append(scored.pred.numpy())
        targets.append(scored.target.numpy())
        kept_y.append(batch.y[batch.score_mask.bool()].numpy())
    pred, target, kept = np.concatenate(preds), np.concatenate(targets), np.concatenate(kept_y)
    labels = list(range(c))
    total = np.bincount(target, minlength=c)
    return {
        "f1_macro": float(f1_score(target, pred, labels=labels, average="macro", zero_division=0)),
        "recall": dict(
            zip(dm.class_names, np.round(recall_score(target, pred, labels=labels, average=None, zero_division=0), 4))
        ),
        "kept_share": dict(zip(dm.class_names, np.round(np.bincount(kept, minlength=c) / np.maximum(total, 1), 4))),
        "detections": int(target.size),
    }


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", default="1024,2048,3072", help="comma-separated N of FixedPoints")
    parser.add_argument("--split", default="test", choices=("test", "val"))
    known, overrides = parser.parse_known_args(argv)
    from radar_pyg.run import RadarCLI

    warnings.filterwarnings("ignore", message="LightningCLI's args parameter is intended")
    out = []
    for n in [int(v) for v in known.points.split(",")]:
        args = [*overrides, "--data.init_args.num_points", str(n), "--data.init_args.eval_draws", "1"]
        cli = RadarCLI(args=[*args, "--trainer.logger", "false"], run=False)  # one selection
        dm = cli.datamodule
        dm.prepare_data()
        dm.setup("test" if known.split == "test" else "fit")
        row = {
            "num_points": n,
            "selection": dm.hparams.eval_selection,
            "split": known.split,
            **_ceiling(dm, known.split),
        }
        row["recall"] = {k: float(v) for k, v in row["recall"].items()}
        row["kept_share"] = {k: float(v) for k, v in row["kept_share"].items()}
        print(json.dumps(row), flush=True)
        out.append(row)
    return out


if __name__ == "__main__":
    main()

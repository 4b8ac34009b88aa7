"""The difficulty baselines of benchmarks/difficulty.py, given only what the model sees of a window.

The model classifies the ``--points`` points that the label-free selection keeps
(:class:`radar_pyg.transforms.FixedPoints`, ``mode="proxy"``: detections with
``|vr_compensated| < 0.2`` m/s dropped first, seeded per window), and every dropped detection
takes the class of its nearest kept point. Here the baselines get the same view: the
neighbourhood statistics of a kept point are computed over the kept points only, and every
dropped detection gets the features (per point and neighbourhood) of its nearest kept point
(x, y). Windows of at most ``--points`` detections are as in difficulty.py. Every other option
is difficulty.py's, e.g.

    python benchmarks/difficulty_model_view.py --points 1024 --builtin sim-default --static-threshold

So the gap between the model and the baselines splits into what the selection takes from the
baselines and what remains (docs/learning.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch_geometric.data import Data

sys.path.insert(0, str(Path(__file__).resolve().parent))
import difficulty  # noqa: E402

from radar_pyg.transforms import FixedPoints  # noqa: E402


class ModelView:
    """``window_features`` of difficulty.py on the kept points of :class:`FixedPoints` (proxy);
    a dropped detection's rows are those of its nearest kept point. The n-th window seen is
    FixedPoints' window ``n`` (its seeded draw)."""

    def __init__(self, num_points: int, seed: int = 0, features=difficulty.window_features):
        self.select = FixedPoints(num_points, mode="proxy", seed=seed)
        self.num_points, self.features, self.count = num_points, features, 0

    def kept(self, fields: dict) -> np.ndarray:
        """Indices of the detections FixedPoints keeps (sorted)."""
        n = fields["x"].size
        pos = torch.from_numpy(np.stack([fields["x"], fields["y"], np.zeros(n)], 1)).float()
        data = Data(pos=pos, vr_compensated=torch.from_numpy(np.asarray(fields["vr_compensated"])).float())
        data.window, self.count = self.count, self.count + 1
        out = self.select(data)
        return np.unique(out.det_index.numpy())

    def __call__(self, fields: dict, radius: float) -> tuple[np.ndarray, np.ndarray]:
        n = fields["x"].size
        if n <= self.num_points:
            return self.features(fields, radius)
        kept = self.kept(fields)
        sub = {k: v[kept] for k, v in fields.items() if isinstance(v, np.ndarray) and v.shape[:1] == (n,)}
        point, neigh = self.features(sub, radius)
        xy = np.stack([fields["x"], fields["y"]], 1)
        _, nearest = cKDTree(xy[kept]).query(xy)
        return point[nearest], neigh[nearest]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], add_help=False)
    ap.add_argument("--points", type=int, default=1024, help="points the selection keeps (the model's num_points)")
    args, rest = ap.parse_known_args(argv)
    if args.points < 1:
        raise SystemExit(f"difficulty_model_view: --points {args.points} must be a positive number of points")
    difficulty.window_features = ModelView(args.points)
    return difficulty.main(rest)


if __name__ == "__main__":
    sys.exit(main())

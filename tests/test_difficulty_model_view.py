"""benchmarks/difficulty_model_view.py: the baselines' features restricted to FixedPoints' kept points."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
difficulty = importlib.import_module("difficulty")
model_view = importlib.import_module("difficulty_model_view")


def _window(n: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    vr = rng.normal(0.0, 0.1, n)
    vr[:6] = rng.uniform(1.0, 3.0, 6)  # six movers: kept first by the proxy rule
    return {
        "x": rng.uniform(0, 6, n),
        "y": rng.uniform(0, 6, n),
        "rcs": rng.normal(0, 5, n),
        "vr_compensated": vr,
        "class_id": np.where(np.arange(n) < 6, 1, 5),
    }


def test_kept_points_see_only_kept_neighbours_and_dropped_ones_copy_the_nearest():
    w = _window(40)
    view = model_view.ModelView(12, seed=3)
    kept = view.kept(w)
    assert kept.size == 12 and set(range(6)) <= set(kept.tolist())  # every mover kept
    view.count = 0  # the same draw again for the call below
    point, neigh = view(w, 1.5)
    sub = {k: v[kept] for k, v in w.items()}
    p_ref, n_ref = difficulty.window_features(sub, 1.5)
    np.testing.assert_allclose(point[kept], p_ref)
    np.testing.assert_allclose(neigh[kept], n_ref)
    for i in sorted(set(range(40)) - set(kept.tolist())):  # brute-force nearest kept point
        d = np.hypot(w["x"][kept] - w["x"][i], w["y"][kept] - w["y"][i])
        np.testing.assert_allclose(neigh[i], n_ref[int(np.argmin(d))])
        np.testing.assert_allclose(point[i], p_ref[int(np.argmin(d))])
    full_p, full_n = difficulty.window_features(w, 1.5)
    assert not np.allclose(neigh[kept], full_n[kept])  # the dropped neighbours are not counted


def test_small_windows_are_as_in_difficulty():
    w = _window(10)
    point, neigh = model_view.ModelView(12)(w, 1.5)
    p_ref, n_ref = difficulty.window_features(w, 1.5)
    np.testing.assert_array_equal(point, p_ref)
    np.testing.assert_array_equal(neigh, n_ref)


def test_points_below_one_is_a_one_line_error():
    with pytest.raises(SystemExit, match=r"--points 0 must be a positive number of points"):
        model_view.main(["--points", "0", "--builtin", "sim-default"])

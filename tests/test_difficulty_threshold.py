"""The STATIC operating point of benchmarks/difficulty.py (benchmarks/_operating_point.py) on
constructed probabilities."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
difficulty = importlib.import_module("difficulty")
operating_point = importlib.import_module("_operating_point")

CLASSES = np.array([0, 1, 5])  # car, pedestrian, STATIC


def _case():
    """20 static rows with P(static) 0.25 (argmax: car), 5 car and 5 pedestrian rows with
    P(static) 0.15: only t = 0.2 of the grid gets every row right (0.3 and above misses
    the statics, 0.1 and below takes the movers for static)."""
    static = np.tile([0.375, 0.375, 0.25], (20, 1))
    car = np.tile([0.8, 0.05, 0.15], (5, 1))
    ped = np.tile([0.05, 0.8, 0.15], (5, 1))
    return np.vstack([static, car, ped]), np.array([5] * 20 + [0] * 5 + [1] * 5)


def test_static_decision():
    proba, _ = _case()
    assert operating_point.static_decision(proba, CLASSES, None)[:3].tolist() == [0, 0, 0]  # argmax, first max
    assert operating_point.static_decision(proba, CLASSES, 0.2).tolist() == [5] * 20 + [0] * 5 + [1] * 5
    assert operating_point.static_decision(proba, CLASSES, 0.1).tolist() == [5] * 30
    assert operating_point.static_decision(proba, CLASSES, 0.3)[20:].tolist() == [0] * 5 + [1] * 5
    # below t, STATIC is never chosen, even where it is the most likely class
    assert operating_point.static_decision(np.array([[0.35, 0.2, 0.45]]), CLASSES, 0.5).tolist() == [0]


def test_choose_static_threshold_finds_the_right_t():
    proba, y = _case()
    t, table = operating_point.choose_static_threshold(proba, CLASSES, y)
    assert t == 0.2
    assert [r["t"] for r in table] == list(operating_point.STATIC_GRID)
    f1 = {r["t"]: r["f1_macro"] for r in table}
    assert f1[0.2] == pytest.approx(1.0)
    assert max(v for k, v in f1.items() if k != 0.2) < 1.0


def test_choose_static_threshold_keeps_argmax_when_calibrated():
    """Argmax is right on every row and so is t = 0.5: the tie goes to the earlier grid entry."""
    proba = np.array([[0.1, 0.1, 0.8]] * 10 + [[0.6, 0.05, 0.35]] * 3 + [[0.05, 0.6, 0.35]] * 3)
    y = np.array([5] * 10 + [0] * 3 + [1] * 3)
    t, table = operating_point.choose_static_threshold(proba, CLASSES, y)
    assert t is None
    assert table[0]["f1_macro"] == pytest.approx(1.0)


def test_holdout_sequences():
    held = difficulty.holdout_sequences(12, seed=0)
    assert held.size == 3 and np.all(np.diff(held) > 0) and held.max() < 12
    assert difficulty.holdout_sequences(12, seed=0).tolist() == held.tolist()  # seeded
    assert difficulty.holdout_sequences(4, seed=1).size == 2  # at least 2
    assert difficulty.holdout_sequences(3, seed=1).size == 2  # at most all but one
    with pytest.raises(ValueError, match="at least 3"):
        difficulty.holdout_sequences(2, seed=0)


def test_neighbour_columns_select_and_reject():
    assert difficulty.neighbour_columns("count,extent") == [0, 6]
    assert difficulty.neighbour_columns(difficulty.NEIGHBOUR_FEATURES) == list(range(7))
    with pytest.raises(ValueError, match="'mean' not known|\\['mean'\\] not known"):
        difficulty.neighbour_columns("count,mean")
    with pytest.raises(ValueError, match="none given"):
        difficulty.neighbour_columns([])


def test_neighbourhood_baseline_sees_only_the_chosen_statistics(simulated_dataset, monkeypatch):
    root = simulated_dataset(4, 3.0, 0)
    seen = []
    fit = difficulty.fit_classifier
    monkeypatch.setattr(difficulty, "fit_classifier", lambda x, *a, **k: seen.append(x.shape[1]) or fit(x, *a, **k))
    res = difficulty.run(root, neighbour_features=("count", "extent"), max_train_per_class=500)
    assert res["neighbour_features"] == ["count", "extent"]
    assert seen == [len(difficulty.POINT_FEATURES), len(difficulty.POINT_FEATURES) + 2]
    assert 0.0 <= res["neighbourhood"]["f1_macro"] <= 1.0


@pytest.mark.parametrize("seed", range(3))
def test_banded_thresholds_are_the_models_rule(seed):
    """The baselines' thresholds by speed band (numpy, scikit-learn's F1) against the models'
    (radar_pyg.lit.operating_point, torch), on probabilities where every class is a target."""
    import torch

    from radar_pyg.lit.operating_point import choose_banded_thresholds

    rng = np.random.default_rng(seed)
    proba = rng.dirichlet(np.ones(6), size=600)
    y = np.r_[np.arange(6), rng.integers(0, 6, 594)]
    speed = rng.exponential(1.0, 600)
    edges = [0.2, 0.5, 1.0, 2.0]
    band = operating_point.speed_bands(speed, edges)
    assert band.tolist() == [sum(v >= e for e in edges) for v in speed]
    t, f1 = operating_point.choose_banded_thresholds(proba, np.arange(6), y, band, 5)
    grid = operating_point.STATIC_GRID
    t_torch, f1_torch = choose_banded_thresholds(
        torch.tensor(proba), torch.tensor(y), 5, torch.tensor(band), 5, grid=grid
    )
    assert t == t_torch and f1 == pytest.approx(f1_torch)
    pred = operating_point.banded_static_decision(proba, np.arange(6), t, band)
    assert operating_point.score(y, pred)[0] == pytest.approx(f1)


def test_difficulty_bands_choose_on_the_validation_drives_and_predict_with_them(simulated_dataset, tmp_path, capsys):
    import json

    from radar_pyg.reports import read_predictions_csv

    root = simulated_dataset(4, 3.0, 0)
    val = difficulty.split_names(difficulty.open_source(root), "train")[0]
    out, js = tmp_path / "pred", tmp_path / "res.json"
    args = ["--root", str(root), "--static-threshold", "--val-sequences", val, "--static-speed-bands", "0.5,2"]
    assert difficulty.main(args + ["--predictions", str(out), "--json", str(js)]) == 0
    assert "STATIC thresholds by |vr_compensated| band, edges [0.5, 2.0] m/s" in capsys.readouterr().out
    res = json.loads(js.read_text())
    for key in ("point", "neighbourhood"):
        op = res[key]["static_operating_point"]
        bands = op["bands"]
        assert len(bands["chosen_t"]) == 3 and bands["edges"] == [0.5, 2.0]
        assert bands["val_f1_macro"] >= max(r["f1_macro"] for r in op["selection"]) - 1e-12
        p = read_predictions_csv(out / f"{key}.csv")  # the predictions are the banded ones
        labels = list(range(6))
        f1 = operating_point.score(p["true_id"], p["pred_id"], labels)[0]
        assert f1 == pytest.approx(bands["chosen"]["f1_macro"])
    for extra, message in (
        (["--static-speed-bands", "2,0.5"], "give increasing positive speeds"),
        (["--static-speed-bands", "fast"], "give increasing positive speeds"),
    ):
        with pytest.raises(SystemExit):
            difficulty.main(["--root", str(root), "--static-threshold", "--val-sequences", val] + extra)
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert message in err
    with pytest.raises(SystemExit):
        difficulty.main(["--root", str(root), "--static-speed-bands", "0.5"])
    assert "needs --static-threshold" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        difficulty.main(["--root", str(root), "--static-threshold", "--static-speed-bands", "0.5"])
    assert "give --val-sequences or --builtin" in capsys.readouterr().err

"""The STATIC operating point: decision rule, F1-macro against torchmetrics, the choice of t,
and PointClassifier(operating_point="val") through the CLI (t chosen on val, stored in the
checkpoint, applied at test)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from torchmetrics.classification import MulticlassF1Score

from fixtures_cli import fit, read_csv
from radar_pyg.data.class_weights import balanced_class_weights, weights_by_name
from radar_pyg.lit.operating_point import STATIC_GRID, choose_static_threshold, macro_f1, static_decision

pytestmark = pytest.mark.filterwarnings("ignore:LightningCLI's args parameter is intended")


def test_static_decision_is_a_threshold_on_p_static():
    probs = torch.tensor([[0.6, 0.1, 0.3], [0.2, 0.7, 0.1], [0.5, 0.0, 0.5], [0.05, 0.05, 0.9]])
    assert static_decision(probs, 2, None).tolist() == [0, 1, 0, 2]  # argmax (ties: the first)
    assert static_decision(probs, 2, 0.3).tolist() == [2, 1, 2, 2]  # STATIC when p_s >= 0.3
    assert static_decision(probs, 2, 0.95).tolist() == [0, 1, 0, 0]  # else the best other class
    assert static_decision(probs, 0, 0.55).tolist() == [0, 1, 2, 2]


@pytest.mark.parametrize("seed", range(4))
def test_macro_f1_is_torchmetrics_f1_macro(seed):
    g = torch.Generator().manual_seed(seed)
    c = 6
    target = torch.randint(0, c - 1, (500,), generator=g)  # class 5 absent from the targets
    pred = torch.randint(0, c - seed % 2, (500,), generator=g)  # ... and from pred on odd seeds
    expected = float(MulticlassF1Score(c, average="macro")(pred, target))
    assert macro_f1(pred, target, c) == pytest.approx(expected, abs=1e-6)


def test_the_threshold_with_the_best_f1_macro_is_chosen():
    # 40 static detections with p_static 0.75-0.95, 10 movers with p_static 0.5-0.65:
    # argmax calls the movers static too; only t = 0.7 of the grid separates the two.
    p_static = torch.cat([torch.linspace(0.75, 0.95, 40), torch.linspace(0.5, 0.65, 10)])
    probs = torch.stack([1 - p_static, p_static], 1)
    target = torch.cat([torch.ones(40), torch.zeros(10)]).long()
    t, table = choose_static_threshold(probs, target, static=1)
    assert [row[0] for row in table] == list(STATIC_GRID)
    best = max(f for _, f in table)
    assert dict(table)[t] == best and best == pytest.approx(1.0)
    assert t == 0.7 and dict(table)[None] < 0.6
    with pytest.raises(ValueError, match="static class 3"):
        choose_static_threshold(probs, target, static=3)


def test_class_weightings():
    counts = [10, 30, 0, 60]
    w = balanced_class_weights(counts)
    assert w.tolist() == pytest.approx([100 / 40, 100 / 120, 0.0, 100 / 240])
    # every present class carries the same total weight
    assert [w[i].item() * n for i, n in enumerate(counts) if n] == pytest.approx([25.0] * 3)
    assert weights_by_name("none", counts).tolist() == [1.0] * 4
    import math

    assert weights_by_name("sqrt_balanced", counts).tolist() == pytest.approx(
        [math.sqrt(100 / 40), math.sqrt(100 / 120), 0.0, math.sqrt(100 / 240)]
    )
    with pytest.raises(ValueError, match="class_weighting: 'inverse'"):
        weights_by_name("inverse", counts)


def test_fit_chooses_t_on_val_and_test_applies_the_checkpoints_t(tiny, cli_env):
    torch.set_num_threads(1)
    cli = fit(
        tiny,
        "oppoint",
        "--trainer.max_epochs",
        "2",
        "--model.operating_point",
        "val",
        "--data.init_args.class_weighting",
        "balanced",
    )
    rows = read_csv(Path(cli.run_dir) / "metrics.csv")
    val = [r for r in rows if r.get("val/static_threshold")]
    assert len(val) == 2
    for r in val:  # val/f1_macro is scored at the chosen t, so never below argmax
        assert float(r["val/f1_macro"]) >= float(r["val/f1_macro_argmax"]) - 1e-6
    ckpt = torch.load(cli.results["checkpoint"], map_location="cpu", weights_only=False)
    best = max(val, key=lambda r: float(r["val/f1_macro"]))
    stored = ckpt["static_threshold"]
    assert (-1.0 if stored is None else stored) == pytest.approx(float(best["val/static_threshold"]))
    logged = cli.results["logged_metrics"]
    assert ("test/static_threshold" in logged) == (stored is not None)
    weights = cli.model.hparams.class_weights
    assert weights == pytest.approx(cli.datamodule.class_weights.tolist())
    present = [w for w in weights[:-1] if w > 0]  # balanced: absent classes 0, STATIC the least
    assert present and weights[-1] < min(present)


def test_fit_can_test_the_last_checkpoint(tiny, cli_env):
    torch.set_num_threads(1)
    cli = fit(tiny, "lastckpt", "--trainer.max_epochs", "2", "--run.test_checkpoint", "last")
    assert Path(cli.results["checkpoint"]).name == "last.ckpt"
    assert cli.results["checkpoint_val_f1_macro"] is None
    rows = read_csv(Path(cli.run_dir) / "metrics.csv")
    assert float([r for r in rows if r.get("test/f1_macro")][-1]["test/f1_macro"]) == pytest.approx(
        cli.results["test"]["f1_macro"]
    )


def test_the_sanity_check_chooses_no_operating_point(tiny, cli_env):
    torch.set_num_threads(1)
    cli = fit(
        tiny,
        "oppoint_sanity",
        "--trainer.max_epochs",
        "1",
        "--trainer.check_val_every_n_epoch",
        "2",  # no validation epoch: only Lightning's sanity check sees val batches
        "--model.operating_point",
        "val",
        "--run.test_checkpoint",
        "last",
    )
    ckpt = torch.load(cli.results["checkpoint"], map_location="cpu", weights_only=False)
    assert ckpt["static_threshold"] is None and "test/static_threshold" not in cli.results["logged_metrics"]


def test_unknown_operating_point_and_test_checkpoint_are_one_line_errors(tiny, cli_env):
    from radar_pyg.lit import PointClassifier

    with pytest.raises(ValueError, match="operating_point='best' must be one of"):
        PointClassifier(torch.nn.Linear(2, 6), 6, operating_point="best")
    with pytest.raises(SystemExit):
        fit(tiny, "badckpt", "--run.test_checkpoint", "first")

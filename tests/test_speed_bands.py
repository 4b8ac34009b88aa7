"""The STATIC threshold per Doppler band: bands, the decision, its choice on validation, each
detection's own speed through FixedPoints and scoring, and the CLI (chosen at fit, stored in
the checkpoint, applied at test)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
import torch
from torch_geometric.data import Batch, Data

from fixtures_cli import fit, read_csv
from radar_pyg.lit import PointClassifier, every_detection_once
from radar_pyg.lit.operating_point import (
    banded_static_decision,
    choose_banded_thresholds,
    choose_static_threshold,
    decide,
    macro_f1,
    speed_band,
    static_decision,
)
from radar_pyg.transforms import FixedPoints

pytestmark = pytest.mark.filterwarnings("ignore:LightningCLI's args parameter is intended")


def test_speed_bands_are_half_open_intervals_of_the_absolute_speed():
    speed = torch.tensor([0.0, 0.19, -0.2, 0.5, 1.99, -2.0, 7.0])
    edges = [0.2, 0.5, 2.0]
    expected = [sum(abs(v) >= e for e in edges) for v in speed.tolist()]  # a loop over the edges
    assert speed_band(speed, edges).tolist() == expected == [0, 0, 1, 2, 2, 3, 3]
    for bad in ([], [0.5, 0.2], [0.0, 1.0], [1.0, float("inf")], [0.5, 0.5]):
        with pytest.raises(ValueError, match="increasing positive speeds"):
            speed_band(speed, bad)


def test_banded_decision_applies_each_bands_threshold_to_its_rows():
    g = torch.Generator().manual_seed(0)
    probs = torch.rand(200, 4, generator=g).softmax(1)
    band = torch.randint(0, 3, (200,), generator=g)
    t = [0.1, None, 0.4]
    pred = banded_static_decision(probs, 3, t, band)
    for i in range(200):  # row by row against the single-threshold rule
        assert pred[i] == static_decision(probs[i : i + 1], 3, t[int(band[i])])[0]
    speed = torch.tensor([0.1, 1.0, 3.0]).repeat_interleave(torch.bincount(band, minlength=3))
    order = torch.argsort(band, stable=True)
    assert torch.equal(decide(probs[order], 3, t, speed, [0.5, 2.0]), pred[order])
    assert torch.equal(decide(probs, 3, 0.2), static_decision(probs, 3, 0.2))
    with pytest.raises(ValueError, match="static_speed_bands to their 2 band edges"):
        decide(probs, 3, t, speed, None)


def two_band_problem():
    """Slow band: static p_s 0.3-0.5, slow movers p_s 0.1-0.25 (t = 0.3 separates them); fast
    band: static p_s 0.85-0.95, fast movers p_s 0.6-0.75 (t = 0.8). No single t does both."""
    ps = torch.cat(
        [torch.linspace(0.3, 0.5, 30), torch.linspace(0.1, 0.25, 10), torch.linspace(0.85, 0.95, 30)]
        + [torch.linspace(0.6, 0.75, 10)]
    )
    probs = torch.stack([1 - ps, ps], 1)
    target = torch.cat([torch.ones(30), torch.zeros(10), torch.ones(30), torch.zeros(10)]).long()
    band = torch.cat([torch.zeros(40), torch.ones(40)]).long()
    return probs, target, band


def test_banded_thresholds_find_what_one_threshold_cannot():
    probs, target, band = two_band_problem()
    single, table = choose_static_threshold(probs, target, 1)
    t, f1 = choose_banded_thresholds(probs, target, 1, band, 2)
    assert t == [0.3, 0.8] and f1 == pytest.approx(1.0) and max(f for _, f in table) < 0.95
    assert f1 == pytest.approx(macro_f1(banded_static_decision(probs, 1, t, band), target, 2))
    # against every pair of the grid: the ascent reaches the best pair here
    grid = [None, 0.05, 0.2, 0.3, 0.5, 0.8, 0.9]
    best = max(
        macro_f1(banded_static_decision(probs, 1, list(pair), band), target, 2)
        for pair in itertools.product(grid, repeat=2)
    )
    assert choose_banded_thresholds(probs, target, 1, band, 2, grid=grid)[1] == pytest.approx(best)
    # one band holding everything: the single threshold
    assert choose_banded_thresholds(probs, target, 1, torch.zeros_like(band), 2)[0] == [single, single]


@pytest.mark.parametrize("seed", range(3))
def test_banded_thresholds_never_score_below_the_single_one(seed):
    g = torch.Generator().manual_seed(seed)
    probs = torch.rand(400, 5, generator=g).softmax(1)
    target = torch.randint(0, 5, (400,), generator=g)
    band = torch.randint(0, 4, (400,), generator=g)
    single, table = choose_static_threshold(probs, target, 4)
    t, f1 = choose_banded_thresholds(probs, target, 4, band, 4)
    assert f1 >= dict(table)[single] - 1e-12
    assert f1 == pytest.approx(macro_f1(banded_static_decision(probs, 4, t, band), target, 5))


def test_each_detection_keeps_its_own_speed_through_fixed_points_and_scoring():
    windows = []
    for s in range(3):
        g = torch.Generator().manual_seed(s)
        m = 40 + 10 * s
        vr = torch.randn(m, generator=g)
        data = Data(
            pos=torch.rand(m, 3, generator=g) * 10,
            y=torch.randint(0, 3, (m,), generator=g),
            vr_compensated=vr,
            own=vr.clone(),  # the oracle, not touched by anything below but FixedPoints' indexing
            sequence=f"s{s}",
            window=s,
        )
        windows.append(FixedPoints(32, mode="proxy", static_class=2, seed=s)(data))
    assert windows[0].dropped_vr_compensated.numel() == 8 and windows[0].vr_compensated.numel() == 32
    batch = Batch.from_data_list(windows, follow_batch=["dropped_pos"])
    scored = every_detection_once(batch, torch.zeros(batch.num_nodes, 3), speed_field="vr_compensated")
    assert len(scored) == 40 + 50 + 60
    for w, data in enumerate(windows):
        own = torch.zeros(data.num_detections)
        own[data.det_index] = data.own
        own[data.dropped_det_index] = data.dropped_vr_compensated
        rows = scored.window == w
        assert torch.equal(scored.speed[rows], own[scored.det_index[rows]])
    del batch.dropped_vr_compensated
    with pytest.raises(ValueError, match="needs 'dropped_vr_compensated'"):
        every_detection_once(batch, torch.zeros(batch.num_nodes, 3), speed_field="vr_compensated")


def test_bands_need_the_validation_operating_point():
    with pytest.raises(ValueError, match="static_speed_bands needs operating_point='val'"):
        PointClassifier(torch.nn.Linear(2, 6), 6, static_speed_bands=[0.5, 2.0])
    with pytest.raises(ValueError, match="increasing positive speeds"):
        PointClassifier(torch.nn.Linear(2, 6), 6, operating_point="val", static_speed_bands=[2.0, 0.5])


def test_fit_chooses_one_threshold_per_band_and_test_applies_them(tiny, cli_env):
    torch.set_num_threads(1)
    args = ["--trainer.max_epochs", "2", "--model.operating_point", "val"]
    args += ["--model.static_speed_bands", "[0.5,2.0]", "--data.init_args.class_weighting", "balanced"]
    cli = fit(tiny, "bands", *args)
    rows = read_csv(Path(cli.run_dir) / "metrics.csv")
    val = [r for r in rows if r.get("val/static_threshold/band0")]
    assert len(val) == 2
    for r in val:  # scored at the bands' thresholds, which start from the single t: never below it
        assert float(r["val/f1_macro"]) >= float(r["val/f1_macro_argmax"]) - 1e-6
    ckpt = torch.load(cli.results["checkpoint"], map_location="cpu", weights_only=False)
    stored = ckpt["static_threshold"]
    assert isinstance(stored, list) and len(stored) == 3
    logged = cli.results["logged_metrics"]
    for b, t in enumerate(stored):
        assert logged[f"test/static_threshold/band{b}"] == pytest.approx(-1.0 if t is None else t)
    # a model without the band edges cannot apply the stored thresholds: a one-line error
    module = PointClassifier(torch.nn.Linear(2, 6), 6, operating_point="val")
    module.on_load_checkpoint({"static_threshold": stored})
    scored = every_detection_once(Data(pos=torch.zeros(2, 3)), torch.zeros(2, 6))
    with pytest.raises(ValueError, match="set model.static_speed_bands"):
        module._decide(scored)

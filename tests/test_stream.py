"""radar_pyg.stream: a whole drive labelled as a stream, each detection once, equal to the batch
predict path on the same windows; its exports (CSV, parquet, the official RadarScenes predictions
JSON) and animation; one-line errors for bad input; the latency replay.

Data: the built-in ``sim-tiny`` (2 drives x 4 s, sequence_2 in category "validation"),
generated into this module's folder; a DGCNN of 8-wide layers trained for one step, 100 ms
windows of 64 points (so FixedPoints drops most detections of a window and their labels
come from their nearest kept point). nuScenes: ``sim-nuscenes-tiny`` with a randomly
initialised model.
"""

from __future__ import annotations

import csv
import json
from enum import Enum
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
import yaml
from lightning import Trainer
from torch_geometric.data import Batch
from torch_geometric.loader import DataLoader

from radar_pyg.classes import IGNORE, get_mapping
from radar_pyg.data.builtin import builtin_root
from radar_pyg.data.processing import window_data
from radar_pyg.io.radarscenes import iter_scan_windows, iter_windows
from radar_pyg.lit.metrics import every_detection_once
from radar_pyg.run import RadarCLI, main
from radar_pyg.run.writers import PredictionsWriter
from radar_pyg.stream import LatencyReport, StreamPredictor, replay
from radar_pyg.stream.cli import main as stream_main
from radar_pyg.stream.export import parquet_available, radar_scenes_predictions

pytestmark = pytest.mark.filterwarnings("ignore:LightningCLI's args parameter is intended")

SEQUENCE, WINDOW_MS, MAPPING = "sequence_2", 100.0, "radarscenes_benchmark"


def read_csv(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """sim-tiny, a config of tiny everything, and a checkpoint trained for one step."""
    base = tmp_path_factory.mktemp("stream")
    root = builtin_root("sim-tiny", cache_dir=base / "sim", progress=False)
    config = {
        "trainer": {"max_epochs": 1, "limit_train_batches": 1, "enable_progress_bar": False, "logger": False},
        "model": {
            "model": {
                "class_path": "radar_pyg.nn.DGCNN",
                "init_args": {"k": 4, "conv_channels": [8, 8], "head_channels": [16]},
            },
            "optimizer": {"class_path": "torch.optim.Adam", "init_args": {"lr": 0.01}},
        },
        "data": {
            "class_path": "radar_pyg.data.RadarDataModule",
            "init_args": {
                "root": str(root),
                "cache_dir": str(base / "cache"),
                "mapping": MAPPING,
                "num_points": 64,
                "window_ms": WINDOW_MS,
                "num_workers": 0,
                "process_workers": 0,
                "val_fraction": 0.0,
                "batch_size": 2,
            },
        },
        "run": {"root": str(base / "runs"), "test_after_fit": False, "threads": 1},
    }
    path = base / "tiny.yaml"
    path.write_text(yaml.safe_dump(config))
    threads = torch.get_num_threads()
    try:
        main("fit", ["--config", str(path), "--run.name", "tiny"])
        (ckpt,) = (base / "runs" / "tiny").glob("*/checkpoints/last.ckpt")
        out = base / "out"
        doc = stream_main(
            ["--config", str(path), "--run.name", "tiny", "--ckpt_path", "last", "--sequence", SEQUENCE]
            + ["--out", str(out), "--frame_ms", "1000"]
        )
    finally:
        torch.set_num_threads(threads)
    return {"base": base, "root": root, "config": str(path), "ckpt": str(ckpt), "out": out, "doc": doc}


def raw_detections(root: Path, sequence: str) -> dict[str, tuple[int, int]]:
    """uuid -> (timestamp, class) of every detection of the raw file the mapping keeps (h5py)."""
    with h5py.File(root / "data" / sequence / "radar_data.h5", "r") as f:
        r = f["radar_data"][()]
    classes = get_mapping(MAPPING).map(r["label_id"])
    keep = classes != IGNORE
    return {
        u.decode(): (int(t), int(c))
        for u, t, c in zip(r["uuid"][keep], r["timestamp"][keep].astype(np.int64), classes[keep])
    }


# ---------------------------------------------------------------------- the windows
def test_scan_windows_hold_the_last_T_ms_and_agree_with_the_grid_windows(tiny):
    root, t_us = tiny["root"], int(WINDOW_MS * 1000)
    raw = raw_detections(root, SEQUENCE)
    by_time: dict[int, set] = {}
    for u, (t, _) in raw.items():
        by_time.setdefault(t, set()).add(u)
    times = sorted(by_time)
    windows = list(iter_scan_windows(root, SEQUENCE, WINDOW_MS, mapping=MAPPING))
    assert [w.timestamp for w in windows] == times  # one per scan time (every scan has detections here)
    sliding = {w.timestamp: w for w in windows}
    for w in windows[::17]:  # brute force: every detection with t_ref - T < t <= t_ref
        want = {u for t in times if w.timestamp - t_us < t <= w.timestamp for u in by_time[t]}
        assert set(w.fields["uuid"]) == want
        newest = w.fields["time"] == 0
        assert set(w.fields["uuid"][newest]) == by_time[w.timestamp]
    grid = list(iter_windows(root, SEQUENCE, WINDOW_MS, mapping=MAPPING))
    for g in grid:  # a grid window is inside the sliding window of its last scan, at the same positions
        s = sliding[g.timestamp]
        where = {u: i for i, u in enumerate(s.fields["uuid"])}
        rows = np.array([where[u] for u in g.fields["uuid"]])
        for key in ("x", "y", "time", "class_id", "vr_compensated"):
            np.testing.assert_array_equal(s.fields[key][rows], g.fields[key])


def test_window_features_are_those_cached_for_training(tiny):
    """window_data + the data module's pre_transform on a grid window = the cached window."""
    dm = RadarCLI(args=["--config", tiny["config"]], run=False).datamodule
    dm.setup("predict")
    ds = dm.dataset
    first = ds.indices_of([SEQUENCE])[0]
    window = next(iter(iter_windows(tiny["root"], SEQUENCE, WINDOW_MS, mapping=MAPPING)))
    mine, cached = window_data(window, dm.pre_transform()), ds.get(first)
    assert sorted(mine.keys()) == sorted(cached.keys())
    for key in ("pos", "deg", "gft_rcs", "gft_vr_compensated", "y", "det_index"):
        torch.testing.assert_close(mine[key], cached[key], rtol=0, atol=0)
    assert mine.uuid == cached.uuid


# ---------------------------------------------------------------------- each detection once
def test_every_detection_of_the_drive_is_labelled_once_in_its_newest_scan(tiny):
    rows = read_csv(tiny["out"] / "stream_predictions.csv")
    raw = raw_detections(tiny["root"], SEQUENCE)
    uuids = [r["uuid"] for r in rows]
    assert len(uuids) == len(set(uuids)) == len(raw) == tiny["doc"]["detections_labelled"]
    assert set(uuids) == set(raw)
    windows = {int(w["window"]): int(w["timestamp"]) for w in read_csv(tiny["out"] / "stream_windows.csv")}
    for r in rows:
        t, c = raw[r["uuid"]]
        assert int(r["timestamp"]) == t == windows[int(r["window"])]  # labelled by the window of its own scan
        assert int(r["true_id"]) == c


def test_stream_labels_equal_the_batch_predict_path(tiny, tmp_path):
    """The same windows through Trainer.predict in batches of 4 (PointClassifier.predict_step,
    PredictionsWriter): every stream label and position is the batch path's for that window."""
    cli = RadarCLI(args=["--config", tiny["config"]], run=False)
    checkpoint = torch.load(tiny["ckpt"], map_location="cpu", weights_only=False)
    cli.model.load_state_dict(checkpoint["state_dict"])
    cli.model.on_load_checkpoint(checkpoint)
    dm = cli.datamodule
    dm.setup("predict")
    pre, tf = dm.pre_transform(), dm.eval_transform
    windows = [tf(window_data(w, pre)) for w in dm.dataset.drive_windows(SEQUENCE)]
    assert any(w.dropped_pos.size(0) for w in windows)  # the nearest-kept-point rule is exercised
    path = tmp_path / "predictions.csv"
    trainer = Trainer(
        accelerator="cpu", logger=False, enable_progress_bar=False, callbacks=[PredictionsWriter(str(path))]
    )
    trainer.predict(cli.model, dataloaders=DataLoader(windows, batch_size=4, follow_batch=["dropped_pos"]))
    batch = {(int(r["window"]), r["uuid"]): r for r in read_csv(path)}
    assert len(batch) == sum(int(w.num_detections) for w in windows)
    rows = read_csv(tiny["out"] / "stream_predictions.csv")
    for r in rows:
        b = batch[(int(r["window"]), r["uuid"])]
        assert r["pred_id"] == b["pred_id"]
        assert abs(float(r["x"]) - float(b["x"])) < 2e-3 and abs(float(r["y"]) - float(b["y"])) < 2e-3


def test_stream_with_eval_draws_labels_with_the_mean_of_the_draws(tiny):
    """eval_draws 3: each window's labels are the mean distribution over its three selections."""
    cli = RadarCLI(args=["--config", tiny["config"], "--data.init_args.eval_draws", "3"], run=False)
    checkpoint = torch.load(tiny["ckpt"], map_location="cpu", weights_only=False)
    cli.model.load_state_dict(checkpoint["state_dict"])
    cli.model.on_load_checkpoint(checkpoint)
    dm, module = cli.datamodule, cli.model.eval()
    dm.setup("predict")
    result = StreamPredictor(module, dm).predict_drive(lambda: dm.dataset.drive_windows(SEQUENCE), SEQUENCE, 6)
    pre, tfs = dm.pre_transform(), dm.eval_transforms
    expected, differ = {}, 0
    with torch.no_grad():
        for w in list(dm.dataset.drive_windows(SEQUENCE))[:6]:
            data = window_data(w, pre)
            draws = [Batch.from_data_list([tf(data.clone())], follow_batch=["dropped_pos"]) for tf in tfs]
            probs = [every_detection_once(b, module(b)).probs for b in draws]
            differ += not torch.allclose(probs[0], probs[1])
            mean = torch.stack(probs).mean(0)
            for u, p in zip(w.fields["uuid"], mean):
                expected.setdefault(str(u), p)  # a detection is labelled by the first window holding it
    assert differ > 0  # the draws select differently: the mean is not one draw's
    assert result.num_labelled > 0
    for u, p in zip(result.rows["uuid"], result.rows["probs"]):
        assert np.allclose(p, expected[str(u)].numpy(), atol=1e-5), u


def test_nuscenes_scene_labelled_once_by_its_first_key_frame_window(tmp_path, monkeypatch):
    from radar_pyg.data.datamodule import RadarDataModule
    from radar_pyg.lit import PointClassifier
    from radar_pyg.nn import DGCNN

    monkeypatch.setenv("RADAR_PYG_CACHE", str(tmp_path))
    builtin_root("sim-nuscenes-tiny", cache_dir=tmp_path, progress=False)
    dm = RadarDataModule(builtin="sim-nuscenes-tiny", num_points=64, num_workers=0, process_workers=0)
    dm.prepare_data()
    dm.setup("predict")
    torch.manual_seed(0)
    net = DGCNN(in_channels=dm.num_features, num_classes=dm.num_classes, k=4, conv_channels=[8], head_channels=[8])
    module = PointClassifier(net, dm.num_classes, dm.class_names)
    scene = dm.splits["test"][0]
    result = StreamPredictor(module, dm).predict_drive(lambda: dm.dataset.drive_windows(scene), scene)
    first: dict[str, int] = {}
    for w in dm.dataset.drive_windows(scene):
        for u in w.fields["uuid"]:
            first.setdefault(str(u), w.index)
    assert len(result.rows["uuid"]) == len(set(result.rows["uuid"])) == len(first)
    assert all(first[str(u)] == k for u, k in zip(result.rows["uuid"], result.rows["window"]))
    assert len(first) > result.windows["new"].max()  # more than one window labels detections
    with pytest.raises(ValueError, match="nuScenes categories"):
        radar_scenes_predictions(result.rows, dm.mapping)


# ---------------------------------------------------------------------- exports
def test_csv_columns_and_scores(tiny):
    names = list(get_mapping(MAPPING).names)
    with open(tiny["out"] / "stream_predictions.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert header == [
        *("uuid", "sequence", "window", "timestamp", "x", "y", "true_id", "true", "pred_id", "pred", "confidence"),
        *(f"score_{n}" for n in names),
    ]
    rows = read_csv(tiny["out"] / "stream_predictions.csv")
    scores = np.array([[float(r[f"score_{n}"]) for n in names] for r in rows])
    np.testing.assert_allclose(scores.sum(axis=1), 1.0, atol=5e-4)
    np.testing.assert_allclose([float(r["confidence"]) for r in rows], scores.max(axis=1), atol=1e-5)
    pred = np.array([int(r["pred_id"]) for r in rows])
    ties = np.sort(scores, axis=1)[:, -1] - np.sort(scores, axis=1)[:, -2] < 2e-5
    assert (pred == scores.argmax(axis=1))[~ties].all()  # argmax operating point (no static threshold)
    assert all(r["pred"] == names[int(r["pred_id"])] and r["sequence"] == SEQUENCE for r in rows)


@pytest.mark.skipif(not parquet_available(), reason="pyarrow is not installed")
def test_parquet_equals_the_csv(tiny):
    import pyarrow.parquet as pq

    table = pq.read_table(tiny["out"] / "stream_predictions.parquet").to_pydict()
    rows = read_csv(tiny["out"] / "stream_predictions.csv")
    assert table["uuid"] == [r["uuid"] for r in rows]
    assert table["pred_id"] == [int(r["pred_id"]) for r in rows]


def test_predictions_json_is_the_official_helpers_and_loads_as_its_viewer_loads_it(tiny, tmp_path):
    evaluation = pytest.importorskip("radar_scenes.evaluation")
    from radar_scenes.labels import Label
    from radar_scenes.sequence import Sequence

    mine = tiny["out"] / "radar_scenes_predictions.json"
    rows = read_csv(tiny["out"] / "stream_predictions.csv")
    mapping = get_mapping(MAPPING)
    classes = Enum("Classes", {n: i for i, n in enumerate(mapping.names)})
    translation = {Label(k): (None if v == IGNORE else classes(v)) for k, v in mapping.table.items()}
    official = tmp_path / "official.json"
    evaluation.per_point_predictions_to_json(
        {r["uuid"]: int(r["pred_id"]) for r in rows},
        str(official),
        translation,
        evaluation.PredictionFileSchemas.SemSeg,
    )
    assert mine.read_bytes() == official.read_bytes()
    # radar_scenes/viewer.py, load_predictions (1.0.4) and _append_predictions (SemSeg)
    data = json.loads(mine.read_text())
    assert "schema" in data and "predictions" in data
    assert evaluation.PredictionFileSchemas(data["schema"]) == evaluation.PredictionFileSchemas.SemSeg
    label_mapping = {int(k): v for k, v in data["label_mapping"].items()}
    names = {int(k): v for k, v in data["new_label_names"].items()}
    assert label_mapping[Label.CAR.value] == mapping.table[Label.CAR.value] and names[0] == mapping.names[0]
    helper = Sequence.from_json(str(tiny["root"] / "data" / SEQUENCE / "scenes.json"))
    stream = {r["uuid"]: int(r["pred_id"]) for r in rows}
    for scene in helper.scenes():  # as the viewer colours a scene: predictions.get(uuid, -1)
        radar = scene.radar_data
        kept = mapping.map(radar["label_id"]) != IGNORE
        looked_up = [data["predictions"].get(row["uuid"].decode(), -1) for row in radar[kept]]
        assert -1 not in looked_up and looked_up == [stream[row["uuid"].decode()] for row in radar[kept]]


def test_animation_has_one_frame_per_second_of_drive(tiny):
    from PIL import Image

    stamps = [int(w["timestamp"]) for w in read_csv(tiny["out"] / "stream_windows.csv")]
    expected, last = 0, None
    for t in stamps:
        if last is None or t - last >= 1_000_000:
            expected, last = expected + 1, t
    with Image.open(tiny["out"] / "drive.gif") as gif:
        assert gif.n_frames == expected >= 3


# ---------------------------------------------------------------------- bad input
def _error_line(capsys, argv) -> str:
    with pytest.raises(SystemExit) as exit_:
        stream_main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_bad_input_is_one_line_naming_it_and_the_fix(tiny, capsys, tmp_path):
    base = ["--config", tiny["config"], "--run.name", "tiny", "--out", str(tmp_path / "o")]
    err = _error_line(capsys, [*base, "--ckpt_path", tiny["ckpt"], "--sequence", "sequence_99"])
    assert "--sequence sequence_99" in err and "sequence_1, sequence_2" in err and "pass one of them" in err
    missing = str(tmp_path / "none.ckpt")
    err = _error_line(capsys, [*base, "--ckpt_path", missing, "--sequence", SEQUENCE])
    assert f"--ckpt_path {missing}: no such checkpoint file" in err
    err = _error_line(capsys, [*base, "--run.name", "never_trained", "--ckpt_path", "last", "--sequence", SEQUENCE])
    assert "no checkpoints/last.ckpt in any run of 'never_trained'" in err and "train first" in err
    junk = tmp_path / "junk.ckpt"
    junk.write_bytes(b"not a checkpoint")
    err = _error_line(capsys, [*base, "--ckpt_path", str(junk), "--sequence", SEQUENCE])
    assert "not a Lightning checkpoint" in err
    err = _error_line(capsys, [*base, "--ckpt_path", tiny["ckpt"]])
    assert "--sequence is required" in err
    assert not (tmp_path / "o").exists()  # nothing written


# ---------------------------------------------------------------------- latency
def test_replay_and_verdict_against_hand_computed_values():
    # windows complete at 0, 10, 20, 30 ms; processing 15, 5, 15, 5 ms
    delay = replay(np.array([0.0, 0.01, 0.02, 0.03]), np.array([0.015, 0.005, 0.015, 0.005]))
    np.testing.assert_allclose(delay, [0.015, 0.010, 0.015, 0.010])
    fast = LatencyReport.measure([0, 10_000, 20_000, 30_000], [0.015, 0.005, 0.015, 0.005])
    assert fast.keeps_up and fast.period_ms == pytest.approx(10.0) and fast.realtime_factor == pytest.approx(1.0)
    assert fast.within_period == pytest.approx(1 / 3) and fast.max_delay_ms == pytest.approx(15.0)
    slow = LatencyReport.measure([0, 10_000, 20_000, 30_000], [0.02] * 4)
    assert not slow.keeps_up and slow.final_delay_ms == pytest.approx(50.0)
    assert slow.verdict().startswith("does NOT keep up") and "every 10.0 ms" in slow.verdict()

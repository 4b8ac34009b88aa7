"""radar_pyg.run: run folder, fit -> test -> reports, predict, resume, seeds, DDP.

Tiny everything (``tests/fixtures_cli.py``): a hand-made 3-sequence RadarScenes fixture (6
windows each), 128 points per window, DGCNN with k=4 and 8-wide layers, 2-3 epochs, one
torch thread. Configuration errors: ``tests/test_cli_config.py``.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml
from lightning.pytorch import Callback

from fixtures_cli import REPO, expected_detections, fit, read_csv, tiny_datamodule
from radar_pyg.run import RadarCLI, main
from radar_pyg.run.positions import window_detection_positions
from radar_pyg.run.run_dir import RUN_DIR_ENV, latest_run

pytestmark = pytest.mark.filterwarnings("ignore:LightningCLI's args parameter is intended")


@pytest.fixture(autouse=True)
def _cli_env(cli_env):
    """One torch thread and no inherited run folder (tests/conftest.py)."""


def per_epoch(rows, key) -> list[tuple[int, float]]:
    return [(int(r["epoch"]), float(r[key])) for r in rows if r.get(key)]


@pytest.fixture(scope="module")
def fitted(tiny):
    torch.set_num_threads(1)
    return fit(tiny, "tiny")


# ----------------------------------------------------------------------------- fit -> test
def test_fit_writes_the_whole_run_folder(fitted, tiny):
    run = Path(fitted.run_dir)
    assert run.parent == tiny["runs"] / "tiny"
    for name in (
        "config.yaml",
        "hparams.yaml",
        "metrics.csv",
        "results.json",
        "predictions.csv",
        "confusion_matrix.png",
        "f1_per_epoch.png",
        "bev.png",
        "checkpoints/last.ckpt",
    ):
        assert (run / name).is_file(), name
    best = list((run / "checkpoints").glob("best-epoch*.ckpt"))
    assert len(best) == 1
    for png in run.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    results = json.loads((run / "results.json").read_text())
    assert results["checkpoint"] == str(best[0])
    n = expected_detections(tiny)
    assert results["num_detections"] == n == results["detections_in_test_windows"]
    assert set(results["test"]) == {"f1_macro", "precision_macro", "recall_macro", "accuracy"}
    assert results["test"]["f1_macro"] == pytest.approx(results["recomputed"]["f1_macro"], abs=1e-6)
    assert len(results["per_class_f1"]) == 6 and results["num_windows"] == 6
    rows = read_csv(run / "predictions.csv")
    assert len(rows) == n
    assert len({(r["sequence"], r["window"], r["det_index"]) for r in rows}) == n
    assert all(r["x"] and r["uuid"] for r in rows)
    metrics = read_csv(run / "metrics.csv")
    assert [e for e, _ in per_epoch(metrics, "val/f1_macro")] == [0, 1]
    assert per_epoch(metrics, "test/f1_macro")[0][1] == pytest.approx(results["test"]["f1_macro"])
    saved = yaml.safe_load((run / "config.yaml").read_text())
    assert saved["data"]["init_args"]["num_points"] == 128 and saved["trainer"]["max_epochs"] == 2
    assert fitted.model.model.in_channels == 8  # linked from data.num_features (F_e)


def test_test_validate_predict_with_ckpt_path(fitted, tiny, capsys):
    fit_results = fitted.results
    tested = RadarCLI(args=["test", "--config", tiny["config"], "--run.name", "tiny", "--ckpt_path", "best"])
    assert tested.run_dir != fitted.run_dir and tested.run_dir.endswith("-test")
    assert tested.results["checkpoint"] == fit_results["checkpoint"]
    assert tested.results["test"] == pytest.approx(fit_results["test"])
    assert tested.results["confusion_matrix"] == fit_results["confusion_matrix"]

    RadarCLI(args=["validate", "--config", tiny["config"], "--run.name", "tiny", "--ckpt_path", "last"])
    out = capsys.readouterr().out
    assert "validation: " in out and "val/f1_macro" in out and "last.ckpt" in out
    assert re.search(r"\nelapsed: \d+(\.\d)? s\n$", out)  # the run's last line: its wall time

    predicted = RadarCLI(
        args=["predict", "--config", tiny["config"], "--run.name", "tiny", "--ckpt_path", fit_results["checkpoint"]]
    )
    rows = read_csv(Path(predicted.run_dir) / "predictions.csv")
    fit_rows = read_csv(Path(fitted.run_dir) / "predictions.csv")
    assert [(r["sequence"], r["det_index"], r["pred"]) for r in rows] == [
        (r["sequence"], r["det_index"], r["pred"]) for r in fit_rows
    ]
    assert all(0.0 < float(r["confidence"]) <= 1.0 for r in rows)


def expected_positions(tiny) -> dict:
    """(sequence, window, det_index) -> (x, y) of every detection of the prediction windows."""
    dm = tiny_datamodule(tiny)
    dm.setup("predict")
    out = {}
    for batch in dm.predict_dataloader():
        for i in range(batch.num_graphs):
            window = batch.get_example(i)
            for d, xy in enumerate(window_detection_positions(window)):
                out[(str(window.sequence), str(int(window.window)), str(d))] = tuple(xy)
    return out


def test_predict_writes_every_detection_at_its_window_position(fitted, tiny):
    """Defect: predict wrote x / y as NaN (positions were collected in the test loop only)."""
    predicted = main(
        "predict", ["--config", tiny["config"], "--run.name", "tiny", "--ckpt_path", fitted.results["checkpoint"]]
    )
    rows = read_csv(Path(predicted.run_dir) / "predictions.csv")
    expected = expected_positions(tiny)
    assert len(rows) == len(expected) == expected_detections(tiny)
    for r in rows:
        x, y = float(r["x"]), float(r["y"])
        assert math.isfinite(x) and math.isfinite(y), r
        want = expected[(r["sequence"], r["window"], r["det_index"])]
        assert (x, y) == pytest.approx(want, abs=6e-4), r  # the CSV holds 3 decimals


def test_fit_and_predict_with_eval_draws_score_every_detection_once(tiny):
    """eval_draws 3: the whole run (test reports, predictions.csv, predict) counts each detection once."""
    draws = ("--data.init_args.eval_draws", "3", "--trainer.max_epochs", "1")
    run = fit(tiny, "tiny_draws", *draws)
    n = expected_detections(tiny)
    assert run.results["num_detections"] == n == run.results["detections_in_test_windows"]
    rows = read_csv(Path(run.run_dir) / "predictions.csv")
    assert len({(r["sequence"], r["window"], r["det_index"]) for r in rows}) == len(rows) == n
    predicted = main(
        "predict", ["--config", tiny["config"], "--run.name", "tiny_draws", *draws[:2], "--ckpt_path", "last"]
    )
    again = read_csv(Path(predicted.run_dir) / "predictions.csv")
    expected = expected_positions(tiny)
    assert [(r["sequence"], r["det_index"], r["pred"]) for r in again] == [
        (r["sequence"], r["det_index"], r["pred"]) for r in rows
    ]
    for r in again:  # every detection at its own position, whichever draw kept it
        assert (float(r["x"]), float(r["y"])) == pytest.approx(
            expected[(r["sequence"], r["window"], r["det_index"])], abs=6e-4
        )


# ----------------------------------------------------------------------------- reliability
class InterruptAt(Callback):
    """Raise KeyboardInterrupt (Ctrl+C) before batch ``batch`` of epoch ``epoch``."""

    def __init__(self, epoch: int, batch: int):
        self.epoch, self.batch = epoch, batch

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        if trainer.current_epoch == self.epoch and batch_idx == self.batch:
            raise KeyboardInterrupt


def test_ckpt_path_last_resumes_an_interrupted_run(tiny):
    three = ["--trainer.max_epochs", "3"]
    try:
        with pytest.raises(SystemExit):  # Lightning: graceful shutdown, then exit 1
            fit(tiny, "resume", *three, trainer_defaults={"callbacks": [InterruptAt(epoch=1, batch=1)]})
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)  # Lightning ignores SIGINT after
    first = latest_run(str(tiny["runs"]), "resume")
    assert first is not None and not (Path(first) / "results.json").exists()
    interrupted = read_csv(Path(first) / "metrics.csv")
    assert any(r.get("train/loss_step") and r["epoch"] == "1" for r in interrupted)  # partial epoch 1

    resumed = fit(tiny, "resume", *three, "--ckpt_path", "last")
    assert resumed.run_dir == first
    metrics = read_csv(Path(first) / "metrics.csv")
    assert [e for e, _ in per_epoch(metrics, "val/f1_macro")] == [0, 1, 2]
    assert [e for e, _ in per_epoch(metrics, "train/loss_epoch")] == [0, 1, 2]
    steps = [int(r["step"]) for r in metrics if r.get("train/loss_step")]
    assert steps == list(range(9))  # 3 batches x 3 epochs, each once: nothing lost, nothing doubled
    last = torch.load(Path(first) / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
    assert last["epoch"] == 2 and last["global_step"] == 9
    assert json.loads((Path(first) / "results.json").read_text())["num_detections"] == expected_detections(tiny)


def test_same_seed_same_metrics(tiny):
    one = ["--trainer.max_epochs", "1"]
    a, b = fit(tiny, "seed", *one), fit(tiny, "seed", *one)
    assert a.run_dir != b.run_dir
    rows_a, rows_b = (read_csv(Path(c.run_dir) / "metrics.csv") for c in (a, b))
    for key in ("train/loss_step", "val/loss", "val/f1_macro", "test/f1_macro"):
        assert per_epoch(rows_a, key) == per_epoch(rows_b, key), key
    assert a.results["confusion_matrix"] == b.results["confusion_matrix"]
    c = fit(tiny, "seed", *one, "--seed_everything", "1", "--run.test_after_fit", "false")
    assert per_epoch(read_csv(Path(c.run_dir) / "metrics.csv"), "train/loss_step") != per_epoch(
        rows_a, "train/loss_step"
    )


@pytest.mark.parametrize("draws", [1, 3])
def test_python_m_fit_ddp_two_cpu_processes_scores_every_detection_once(tiny, draws):
    """Two DDP processes on the CPU: every test detection once in results / predictions, with
    one evaluation selection and with several (their mean per detection, on one process each)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    env.pop(RUN_DIR_ENV, None)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "radar_pyg.fit",
            "--config",
            tiny["config"],
            "--run.name",
            f"ddp{draws}",
            "--data.init_args.eval_draws",
            str(draws),
            "--trainer.accelerator",
            "cpu",
            "--trainer.devices",
            "2",
            "--trainer.strategy",
            "ddp",
            "--trainer.max_epochs",
            "1",
        ],
        cwd=tiny["base"],
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = list((tiny["runs"] / f"ddp{draws}").iterdir())
    assert len(runs) == 1  # the worker process used the launcher's run folder
    assert proc.stdout.count(f"run folder: {runs[0]}") >= 2  # named at the start and at the end
    assert proc.stdout.count("elapsed: ") == 1 and proc.stdout.rstrip().splitlines()[-1].startswith("elapsed: ")
    results = json.loads((runs[0] / "results.json").read_text())
    n = expected_detections(tiny)
    assert results["num_detections"] == n
    rows = read_csv(runs[0] / "predictions.csv")
    assert len({(r["sequence"], r["window"], r["det_index"]) for r in rows}) == len(rows) == n


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
def test_accelerator_auto_picks_the_gpu(tiny):
    cli = fit(tiny, "gpu", "--trainer.accelerator", "auto", "--trainer.max_epochs", "1")
    assert cli.trainer.strategy.root_device.type == "cuda"
    assert cli.results["num_detections"] == expected_detections(tiny)


def test_tensorboard_logger_when_tensorboard_is_installed(tiny):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    cli = fit(tiny, "tb", "--trainer.max_epochs", "1")
    events = list((Path(cli.run_dir) / "tensorboard").glob("events.out.tfevents.*"))
    assert events, "no TensorBoard event file in the run folder"
    tags = set()
    for path in events:
        acc = EventAccumulator(str(path))
        acc.Reload()
        tags |= set(acc.Tags()["scalars"])
    assert {"train/loss_epoch", "val/f1_macro", "val/loss"} <= tags

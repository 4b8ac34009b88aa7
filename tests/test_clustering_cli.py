"""python -m radar_pyg.cluster on the built-in sim-tiny data: each classifier fits and predicts,
the run folder holds the point-wise run's kinds of files, every test detection is scored once."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml

from radar_pyg.clustering.cli import main

REPO = Path(__file__).resolve().parents[1]
ROWS = sorted((REPO / "experiments" / "clustering").glob("*.yaml"))
TINY = ["--data.init_args.builtin", "sim-tiny", "--data.init_args.process_workers", "0", "--run.threads", "1"]


@pytest.fixture(scope="module")
def sim_tiny(tmp_path_factory):
    """One cache for the module (sim-tiny made once); returns the runs folder."""
    base = tmp_path_factory.mktemp("cluster")
    mp = pytest.MonkeyPatch()
    mp.setenv("RADAR_PYG_CACHE", str(base / "cache"))
    yield base / "runs"
    mp.undo()


def gradient_free(path: Path) -> bool:
    return "classifier" in yaml.safe_load(path.read_text()) or "zhao_table5_1" in path.stem


@pytest.mark.parametrize(
    "row", ["zhao_svm_linear_fv1", "zhao_svm_poly_fv1", "schumann_rf_fv2", "schumann_lstm_fv2", "zhao_table5_1"]
)  # zhao_table5_1 = the RBF kernel
def test_each_classifier_fits_predicts_and_writes_the_run_folder(sim_tiny, row):
    extra = ["--classifier.init_args.max_epochs", "3"] if "lstm" in row else []
    doc = main(["--config", str(REPO / "experiments" / "clustering" / f"{row}.yaml"), *TINY, *extra,
                "--run.root", str(sim_tiny)])  # fmt: skip
    run = Path(doc["run_dir"])
    for name in ("results.json", "predictions.csv", "confusion_matrix.png", "bev.png", "config.yaml", "model.pkl"):
        assert (run / name).is_file(), name
    saved = json.loads((run / "results.json").read_text())
    assert saved["experiment"] == row and saved["per_cluster"]["count"] == saved["num_clusters"] > 0
    with open(run / "predictions.csv") as fh:
        rows = list(csv.DictReader(fh))
    keys = {(r["sequence"], r["window"], r["det_index"]) for r in rows}
    assert len(rows) == len(keys) == saved["num_detections"] == saved["detections_in_test_windows"]
    unclustered = [r for r in rows if r["cluster"] == "-1"]
    assert unclustered and all(r["pred"] == "None" for r in unclustered)  # static / None in radarscenes_thesis
    assert 0.0 <= saved["test"]["f1_macro"] <= 1.0 and 0.0 <= saved["per_cluster"]["f1_macro"] <= 1.0


def test_a_bad_option_is_one_error_line(sim_tiny, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--config", str(REPO / "experiments" / "clustering" / "zhao_svm_rbf_fv1.yaml"), "--feature", "fv3"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "feature" in err[0]


@pytest.mark.parametrize("path", [p for p in ROWS if gradient_free(p)], ids=lambda p: p.stem)
def test_print_config_of_every_gradient_free_row(path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--config", str(path), "--print_config"])
    assert exit_.value.code == 0
    config = yaml.safe_load(capsys.readouterr().out)
    assert config["run"]["name"] == path.stem
    assert config["data"]["class_path"] == "radar_pyg.data.RadarDataModule"
    assert config["clustering"]["init_args"]["eps"] == 1.5 and config["feature"] in ("fv1", "fv2", "mean_fe")


def test_the_follower_links_clusters_of_nuscenes_windows_by_their_ego_poses(sim_tiny, monkeypatch):
    """The LSTM's input on nuScenes: tracks followed through consecutive key frames with each
    window's reference ego pose (NuScenesRoot.window_poses), as on RadarScenes with odometry;
    without the ego motion (every pose the same) far fewer clusters find their predecessor."""
    from radar_pyg.clustering import cluster_split, follow, sequences_of_split
    from radar_pyg.data import RadarDataModule
    from radar_pyg.transforms import ClusterDetections

    dm = RadarDataModule(builtin="sim-nuscenes-tiny", process_workers=0, num_workers=0)
    dm.prepare_data()
    dm.setup("fit")
    split = cluster_split(dm.dataset, dm.splits["train"], ClusterDetections(eps=1.5), "fv2", dm.num_classes)
    steps = sequences_of_split(dm, split, history=3)
    assert steps.shape == (split.num_clusters, 3, split.features.shape[1] + 1)
    linked = (steps[:, :, -1].sum(axis=1) >= 2).mean()  # share with a real (not padded) predecessor
    assert (steps[:, -1, -1] == 1).all()  # the cluster itself is always the last step
    poses = follow._window_poses
    monkeypatch.setattr(follow, "_window_poses", lambda dm, name: {k: (0.0, 0.0, 0.0) for k in poses(dm, name)})
    still = (sequences_of_split(dm, split, history=3)[:, :, -1].sum(axis=1) >= 2).mean()
    assert linked > 2 * still and linked > 0.2

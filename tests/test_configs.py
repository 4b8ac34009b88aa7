"""experiments/: every method file resolves, the pieces it names are shared and swappable.

The configs are composed (docs/experiments.md): a method file names data / trainer /
optimiser / schedule / feature pieces, read relative to the file that names them.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from radar_pyg.run import RadarCLI
from radar_pyg.transforms import FEATURE_PRESETS

pytestmark = pytest.mark.filterwarnings("ignore:LightningCLI's args parameter is intended")

REPO = Path(__file__).resolve().parents[1]
EXPERIMENTS = sorted(
    [
        *(REPO / "experiments").glob("*.yaml"),
        *(REPO / "experiments" / "thesis").glob("*.yaml"),
        *(REPO / "experiments" / "nuscenes").glob("*.yaml"),  # a method file's variant for nuScenes
        *(REPO / "experiments" / "clustering").glob("gcn_*.yaml"),  # the other clustering rows: test_clustering_cli.py
    ]
)
"""The method files run by ``radar_pyg.fit``; experiments/{data,trainer,optim,features,dbscan}/ hold the pieces
they name."""
METHOD_MODELS = {
    "schumann_pointnet2": "radar_pyg.nn.PointNet2",
    "radar_pointgnn": "radar_pyg.nn.RadarPointGNN",
    "radar_pointngcnn": "radar_pyg.nn.PointNGCNN",
    "pointngcnn": "radar_pyg.nn.PointNGCNN",
    "radgt": "radar_pyg.nn.RadGT",
    "radgt_no_gfsm": "radar_pyg.nn.RadGT",
    "radgt_no_tsm": "radar_pyg.nn.RadGT",
    "gcn_fv1": "radar_pyg.clustering.gcn.ClusterGCN",
    "gcn_fv2": "radar_pyg.clustering.gcn.ClusterGCN",
    "gcn_mean_fe": "radar_pyg.clustering.gcn.ClusterGCN",
}
"""The model class of a method file (by its stem, without ``_radarscenes``), where not DGCNN."""


@pytest.mark.parametrize("path", EXPERIMENTS, ids=lambda p: str(p.relative_to(REPO)))
def test_print_config_of_every_experiment(path, capsys):
    with pytest.raises(SystemExit) as exit_:
        RadarCLI(args=["fit", "--config", str(path), "--print_config"])
    assert exit_.value.code == 0
    config = yaml.safe_load(capsys.readouterr().out)
    assert config["model"]["model"]["class_path"] == METHOD_MODELS.get(
        path.stem.split("_radarscenes")[0], "radar_pyg.nn.DGCNN"
    )
    data = config["data"]["init_args"]
    windows = data["windows"]["init_args"] if "windows" in data else data  # clustering: the wrapped window data
    assert windows["features"] in FEATURE_PRESETS
    assert config["checkpoint"]["monitor"] == "val/f1_macro" and config["checkpoint"]["mode"] == "max"
    assert config["trainer"]["accelerator"] == "auto"
    assert config["run"]["name"] == path.stem


@pytest.mark.parametrize("path", EXPERIMENTS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_experiment_builds_its_model_and_data(path, radarscenes_dataset):
    """The classes are instantiated (in_channels / num_classes linked from the data module; the
    thesis configs on a small fixture RadarScenes root) and the model maps a small batch to
    ``[N, num_classes]`` logits."""
    import importlib

    import torch
    from torch_geometric.data import Batch, Data

    from radar_pyg.transforms import RadiusGraph

    root = ["--data.init_args.root", str(radarscenes_dataset())] if path.parent.name == "thesis" else []
    cli = RadarCLI(args=["--config", str(path), *root, "--trainer.logger", "false"], run=False)
    module, name = METHOD_MODELS.get(path.stem.split("_radarscenes")[0], "radar_pyg.nn.DGCNN").rsplit(".", 1)
    model = cli.model.model
    assert isinstance(model, getattr(importlib.import_module(module), name))
    assert model.in_channels == cli.datamodule.num_features and model.num_classes == cli.datamodule.num_classes
    g = torch.Generator().manual_seed(0)
    windows = []
    for n in (40, 25):
        pos = torch.cat([torch.rand(n, 2, generator=g) * 6, torch.zeros(n, 1)], 1)
        windows.append(RadiusGraph()(Data(x=torch.randn(n, model.in_channels, generator=g), pos=pos)))
    with torch.no_grad():
        assert model.eval()(Batch.from_data_list(windows)).shape == (65, model.num_classes)


def print_config(*args, cwd) -> dict:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        [sys.executable, "-m", "radar_pyg.fit", *args, "--print_config"],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return yaml.safe_load(proc.stdout)


def test_composed_configs_read_their_pieces_relative_to_the_file(tmp_path):
    """Run from another folder: the pieces named in a method file resolve beside that file."""
    radar = print_config("--config", str(REPO / "experiments" / "radar_dgcnn.yaml"), cwd=tmp_path)
    dgcnn = print_config("--config", str(REPO / "experiments" / "dgcnn.yaml"), cwd=tmp_path)
    data = yaml.safe_load((REPO / "experiments" / "data" / "sim_default.yaml").read_text())["init_args"]
    assert {k: radar["data"]["init_args"][k] for k in data} == data  # the data piece, whole
    trainer = yaml.safe_load((REPO / "experiments" / "trainer" / "quick_cpu.yaml").read_text())
    assert {k: radar["trainer"][k] for k in trainer} == trainer
    assert radar["model"]["optimizer"]["init_args"]["lr"] == 1e-3
    assert (radar["data"]["init_args"]["features"], dgcnn["data"]["init_args"]["features"]) == ("thesis", "raw")
    assert radar["model"]["model"]["init_args"]["offset_norm"] is True  # F_e: offsets at their own scale
    assert dgcnn["model"]["model"]["init_args"]["offset_norm"] is False  # raw features: plain Eq. 5.7
    for config in (radar, dgcnn):  # the methods differ in what they say only; the shared rest is the same
        config["data"]["init_args"].pop("features")
        config["model"]["model"]["init_args"].pop("first_graph")
        config["model"]["model"]["init_args"].pop("offset_norm")
        config.pop("run")
    assert radar == dgcnn
    # a piece swapped on the command line replaces the one the file names
    swapped = print_config(
        "--config",
        str(REPO / "experiments" / "dgcnn.yaml"),
        "--data",
        str(REPO / "experiments" / "data" / "radarscenes.yaml"),
        "--trainer",
        str(REPO / "experiments" / "trainer" / "thesis.yaml"),
        cwd=tmp_path,
    )
    thesis = print_config("--config", str(REPO / "experiments" / "thesis" / "dgcnn_radarscenes.yaml"), cwd=tmp_path)
    assert swapped["data"] == thesis["data"] and swapped["trainer"] == thesis["trainer"]
    assert thesis["model"]["model"]["init_args"]["offset_norm"] is False  # the thesis protocol: plain Eq. 5.7


def test_the_nuscenes_variant_is_the_method_file_with_its_measured_changes(tmp_path):
    """experiments/nuscenes/radar_dgcnn.yaml composes the method file and the nuScenes data piece
    and changes offset_norm, the loss and the Doppler bands back to what the nuScenes rows were
    measured with: the same config as the README's command with those overrides."""
    variant = print_config("--config", str(REPO / "experiments" / "nuscenes" / "radar_dgcnn.yaml"), cwd=tmp_path)
    by_hand = print_config(
        "--config",
        str(REPO / "experiments" / "radar_dgcnn.yaml"),
        "--data",
        str(REPO / "experiments" / "data" / "nuscenes.yaml"),
        "--model.model.init_args.offset_norm",
        "false",
        "--model.loss",
        "weighted_ce",
        "--model.static_speed_bands",
        "null",
        cwd=tmp_path,
    )
    assert variant == by_hand
    assert variant["data"]["init_args"]["builtin"] == "sim-nuscenes-default"
    assert variant["model"]["model"]["init_args"]["offset_norm"] is False
    assert variant["model"]["loss"] == "weighted_ce" and variant["model"]["static_speed_bands"] is None
    method = print_config("--config", str(REPO / "experiments" / "radar_dgcnn.yaml"), cwd=tmp_path)
    assert method["model"]["loss"] == "logit_adjusted" and method["model"]["static_speed_bands"] == [0.2, 0.5, 1.0, 2.0]
    assert variant["model"]["operating_point"] == "val" and variant["model"]["optimizer"]["init_args"]["lr"] == 1e-3


def test_schedule_of_the_main_job_follows_max_epochs():
    """experiments/radar_dgcnn.yaml: the cosine runs over trainer.max_epochs (24, or as overridden)."""
    for extra, epochs in (([], 24), (["--trainer.max_epochs", "3"], 3)):
        cli = RadarCLI(
            args=["--config", str(REPO / "experiments" / "radar_dgcnn.yaml"), *extra, "--trainer.logger", "false"],
            run=False,
        )
        cli.model.trainer = cli.trainer
        scheduler = cli.model.configure_optimizers()["lr_scheduler"]["scheduler"]
        assert scheduler.T_max == cli.trainer.max_epochs == epochs

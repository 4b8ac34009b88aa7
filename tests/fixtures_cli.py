"""The tiny run of the CLI tests (``tests/test_cli.py``, ``tests/test_cli_config.py``;
import: ``from fixtures_cli import ...``).

:func:`write_tiny` writes a hand-made 3-sequence RadarScenes fixture (6 windows each) and a
config of tiny everything: 128 points per window, DGCNN with k=4 and 8-wide layers, 2
epochs. :func:`fit` runs ``fit`` of :func:`radar_pyg.run.main` on it.
"""

from __future__ import annotations

import csv
from pathlib import Path

import yaml

from fixtures_radarscenes import write_fixture_dataset
from radar_pyg.run import RadarCLI, main

REPO = Path(__file__).resolve().parents[1]


def tiny_config(root: Path, cache: Path, **model_args) -> dict:
    """The config of tiny everything on the RadarScenes ``root`` (no ``run`` group): 128 points
    per window, DGCNN with k=4 and 8-wide layers (``model_args`` on top, e.g.
    ``first_graph="knn"``), Adam, 2 epochs."""
    return {
        "trainer": {
            "max_epochs": 2,
            "enable_progress_bar": False,
            "enable_model_summary": False,
            "log_every_n_steps": 1,
        },
        "model": {
            "model": {
                "class_path": "radar_pyg.nn.DGCNN",
                "init_args": {"k": 4, "conv_channels": [8, 8], "head_channels": [16], **model_args},
            },
            "optimizer": {"class_path": "torch.optim.Adam", "init_args": {"lr": 0.01}},
        },
        "data": {
            "class_path": "radar_pyg.data.datamodule.RadarDataModule",
            "init_args": {
                "root": str(root),
                "cache_dir": str(cache),
                "num_points": 128,
                "num_workers": 0,
                "val_fraction": 0.5,
                "batch_size": 2,
            },
        },
    }


BENCH_SEQUENCES = [f"sequence_{i}" for i in range(1, 5)]


def write_bench_experiments(base: Path, methods: dict[str, dict], **trainer) -> tuple[Path, Path]:
    """The benchmark tests' dataset (4 sequences of 3 s, sequence_4 the official test) and an
    experiments folder of tiny configs, ``methods``: name -> model args (e.g.
    ``{"dgcnn": {"first_graph": "knn"}}``), ``trainer`` on top of each; returns ``(root, experiments)``."""
    cats = {name: ("validation" if name == "sequence_4" else "train") for name in BENCH_SEQUENCES}
    root = write_fixture_dataset(base / "data", cats, n_scans=150)
    experiments = base / "experiments"
    experiments.mkdir()
    for name, model_args in methods.items():
        config = tiny_config(root, base / "cache", **model_args)
        config["trainer"].update(trainer)
        (experiments / f"{name}.yaml").write_text(yaml.safe_dump(config))
    return root, experiments


def write_tiny(base: Path) -> dict:
    """Fixture dataset, its cache, and a tiny config file under ``base``; returns a dict of paths."""
    root = write_fixture_dataset(
        base / "data", {"sequence_1": "train", "sequence_2": "train", "sequence_3": "validation"}, n_scans=150
    )
    config = {**tiny_config(root, base / "cache"), "run": {"root": str(base / "runs")}}
    path = base / "tiny.yaml"
    path.write_text(yaml.safe_dump(config))
    return {"base": base, "root": root, "config": str(path), "runs": base / "runs"}


def fit(tiny, name, *extra, **cli_kwargs) -> RadarCLI:
    return main("fit", ["--config", tiny["config"], "--run.name", name, *extra], **cli_kwargs)


def tiny_datamodule(tiny):
    """The tiny config's data module (same data, cache and sampling as the CLI runs)."""
    from radar_pyg.data.datamodule import RadarDataModule

    return RadarDataModule(
        root=str(tiny["root"]),
        cache_dir=str(tiny["base"] / "cache"),
        num_points=128,
        num_workers=0,
        val_fraction=0.5,
        batch_size=2,
    )


def expected_detections(tiny) -> int:
    """Detections of the test windows, counted from the data module itself."""
    dm = tiny_datamodule(tiny)
    dm.setup("test")
    return sum(int(b.num_detections.sum()) for b in dm.test_dataloader())


def read_csv(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))

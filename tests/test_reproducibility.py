"""Same seed, same machine, same test F1: the quick-profile recipe end to end on the built-in
sim-tiny data (simulated into a temporary cache, processed, trained, tested twice)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from fixtures_cli import fit

pytestmark = pytest.mark.filterwarnings("ignore:LightningCLI's args parameter is intended")


def test_same_seed_same_test_f1_on_sim_tiny(tiny, cli_env, monkeypatch, tmp_path):
    monkeypatch.setenv("RADAR_PYG_CACHE", str(tmp_path / "cache"))
    args = [
        "--data.init_args.root",
        "null",
        "--data.init_args.builtin",
        "sim-tiny",
        "--data.init_args.cache_dir",
        "null",
        "--data.init_args.augment",
        "false",
        "--trainer.max_epochs",
        "2",
        "--trainer.limit_train_batches",
        "3",
        "--run.test_checkpoint",
        "last",
        "--model.model.init_args.offset_norm",  # as the main job: the scale set on the first batch
        "true",
    ]
    torch.set_num_threads(1)
    a, b = fit(tiny, "repro", *args), fit(tiny, "repro", *args)
    assert a.run_dir != b.run_dir
    assert a.datamodule.dataset.raw_root.name.startswith("sim-tiny-")
    assert a.results["num_detections"] == b.results["num_detections"] > 0
    assert a.results["test"] == b.results["test"]  # every score, to the last bit
    assert a.results["confusion_matrix"] == b.results["confusion_matrix"]
    scale = [
        torch.load(Path(r.run_dir) / "checkpoints" / "last.ckpt", weights_only=False)["state_dict"] for r in (a, b)
    ]
    key = "model.convs.0.offset_scale"
    assert torch.equal(scale[0][key], scale[1][key]) and not torch.equal(scale[0][key], torch.ones_like(scale[0][key]))
    c = fit(tiny, "repro", *args, "--seed_everything", "1")
    assert c.results["confusion_matrix"] != a.results["confusion_matrix"]  # the seed matters

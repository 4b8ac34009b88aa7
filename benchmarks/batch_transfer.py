"""What moving a batch to the device costs: Lightning's default against ``move_batch``.

    python benchmarks/batch_transfer.py --config experiments/radar_dgcnn.yaml [--batches 10] [--fits 3] [overrides]

Builds the data module and the model as ``python -m radar_pyg.fit`` does (``RadarCLI``), then
times on the configured training batches (CPU, 2 threads unless ``--run.threads``):

* ``default_ms_per_batch``: Lightning's ``move_data_to_device(batch, cpu)``, the default
  ``transfer_batch_to_device`` (PyG's ``Batch.to`` walking every attribute, list elements
  included);
* ``move_batch_ms_per_batch``: :func:`radar_pyg.data.transfer.move_batch` (the tensors only);
* ``fit_ms_per_step``: one-epoch fits of ``limit_train_batches`` steps (no validation, no
  logger, no progress bar) with each hook, alternated ``--fits`` times in one process so that
  a machine whose speed drifts affects both alike (the figure includes each fit's set-up).

Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings

import torch


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, default=10, help="training batches timed for the transfer alone")
    parser.add_argument("--fits", type=int, default=3, help="one-epoch fits of each hook, alternated")
    known, overrides = parser.parse_known_args(argv)
    import lightning
    from lightning import LightningDataModule
    from lightning.fabric.utilities.apply_func import move_data_to_device

    from radar_pyg.data import RadarDataModule
    from radar_pyg.data.transfer import move_batch
    from radar_pyg.run import RadarCLI

    warnings.filterwarnings("ignore", message="LightningCLI's args parameter is intended")
    cli = RadarCLI(args=[*overrides, "--trainer.logger", "false"], run=False)
    dm, module, trainer = cli.datamodule, cli.model, cli.trainer
    dm.prepare_data()
    dm.setup("fit")
    train_set = dm.subsets["train"]
    if dm.in_memory:  # the epochs after the first: every training window already held
        for i in range(len(train_set)):
            train_set[i]
    batches = []
    for batch in dm.train_dataloader():
        batches.append(batch)
        if len(batches) >= known.batches:
            break
    cpu = torch.device("cpu")

    def per_batch_ms(move) -> float:
        start = time.perf_counter()
        for batch in batches:
            move(batch, cpu)
        return round((time.perf_counter() - start) / len(batches) * 1000, 2)

    default_ms, ours_ms = per_batch_ms(move_data_to_device), per_batch_ms(move_batch)
    ours_hook = RadarDataModule.transfer_batch_to_device
    steps = trainer.limit_train_batches if isinstance(trainer.limit_train_batches, int) else 60
    fits: dict[str, list[float]] = {"default": [], "move_batch": []}
    try:
        for _ in range(max(0, known.fits)):
            for name in ("move_batch", "default"):
                RadarDataModule.transfer_batch_to_device = (
                    ours_hook if name == "move_batch" else LightningDataModule.transfer_batch_to_device
                )
                fit = lightning.Trainer(
                    accelerator="cpu",
                    max_epochs=1,
                    limit_train_batches=steps,
                    limit_val_batches=0,
                    num_sanity_val_steps=0,
                    logger=False,
                    enable_checkpointing=False,
                    enable_progress_bar=False,
                    enable_model_summary=False,
                )
                start = time.perf_counter()
                fit.fit(module, dm)
                fits[name].append(round((time.perf_counter() - start) / steps * 1000, 1))
    finally:
        RadarDataModule.transfer_batch_to_device = ours_hook
    first = batches[0]
    result = {
        "machine": f"{platform.machine()} {os.cpu_count()} cpus, torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads, load {os.getloadavg()[0]:.1f}",
        "batch_size": dm.batch_size,
        "points_per_batch": int(first.num_nodes),
        "list_items_per_batch": sum(len(v) for v in first.uuid) if hasattr(first, "uuid") else 0,
        "default_ms_per_batch": default_ms,
        "move_batch_ms_per_batch": ours_ms,
        "fit_steps": steps,
        "fit_ms_per_step": fits,
    }
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main(sys.argv[1:])

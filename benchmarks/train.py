"""Training and evaluation cost of an experiment config on this machine.

    python benchmarks/train.py --config experiments/radar_dgcnn.yaml [--steps 6] [--bf16] [--profile ROWS] \\
        [CLI overrides ...]

Builds the data module and the model exactly as ``python -m radar_pyg.fit`` does (the same
``RadarCLI``, so every ``--data.*`` / ``--model.*`` / ``--run.threads`` override works),
processes the data if needed, then times on the configured data:

* ``load_s_per_window``: one training window through its transforms (no model);
* ``train_s_per_step``: forward + backward + optimiser step of one training batch
  (batches loaded beforehand);
* ``loop_s_per_step``: the same step with its batch drawn from the configured training
  loader (``num_workers`` as configured: loading in worker processes or in this one), i.e.
  what a training epoch costs per batch (with ``data.init_args.in_memory`` the training
  windows are read once first, so it is the cost of the epochs after the first);
* ``eval_s_per_step``: forward (no grad) of one test batch;

and estimates the fit's run time from the trainer's ``max_epochs``,
``limit_train_batches`` and ``check_val_every_n_epoch``: ``epochs * train steps * loop_s +
validations * val steps * eval_s + test steps * eval_s``. Prints one JSON object. The first
step of each kind is a warm-up and not timed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

import torch


def _batches(loader, n):
    out = []
    for batch in loader:
        out.append(batch)
        if len(out) >= n:
            break
    return out


def _train_step(module, optimizer, batch, autocast: bool = False) -> None:
    """Forward, loss, backward and optimiser step of one batch, as the fit does (``autocast``:
    forward and loss under CPU autocast to bfloat16, as ``--trainer.precision bf16-mixed``)."""
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
        loss = module._loss(module(batch), batch)
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=6, help="timed steps of each kind (after one warm-up)")
    parser.add_argument(
        "--bf16", action="store_true", help="training steps under CPU autocast to bfloat16 (bf16-mixed)"
    )
    parser.add_argument(
        "--profile",
        type=int,
        default=0,
        metavar="ROWS",
        help="also profile the timed training steps (torch.profiler, CPU) and print the ROWS operators "
        "with the most self CPU time, by input shape, to stderr",
    )
    known, overrides = parser.parse_known_args(argv)
    import warnings

    from radar_pyg.run import RadarCLI

    warnings.filterwarnings("ignore", message="LightningCLI's args parameter is intended")
    cli = RadarCLI(args=[*overrides, "--trainer.logger", "false"], run=False)
    dm, module, trainer = cli.datamodule, cli.model, cli.trainer
    t0 = time.perf_counter()
    dm.prepare_data()
    dm.setup("fit")
    prepare_s = time.perf_counter() - t0
    steps = max(1, known.steps)
    train_set, test_set = dm.subsets["train"], dm.subsets["test"]

    t0 = time.perf_counter()
    for i in range(min(steps * dm.batch_size, len(train_set))):
        train_set[i]
    load_s = (time.perf_counter() - t0) / min(steps * dm.batch_size, len(train_set))

    module.hparams.class_weights = [float(w) for w in dm.class_weights]  # as setup() does under a Trainer
    module.trainer = trainer  # configure_optimizers reads trainer.max_epochs (the cosine's length)
    optimizer = module.configure_optimizers()
    optimizer = optimizer["optimizer"] if isinstance(optimizer, dict) else optimizer
    module.train()
    train_batches = _batches(dm.train_dataloader(), steps + 1)
    times = []
    for i, batch in enumerate(train_batches):
        start = time.perf_counter()
        _train_step(module, optimizer, batch, known.bf16)
        if i:
            times.append(time.perf_counter() - start)
    train_s = sum(times) / len(times) if times else math.nan
    if known.profile > 0:  # the same steps again under the profiler (its overhead is not in train_s)
        from torch.profiler import ProfilerActivity, profile

        with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
            for batch in train_batches[1:]:
                _train_step(module, optimizer, batch, known.bf16)
        table = prof.key_averages(group_by_input_shape=True).table(
            sort_by="self_cpu_time_total", row_limit=known.profile, max_name_column_width=28, max_shapes_column_width=60
        )
        print(f"{len(train_batches) - 1} training steps under torch.profiler:\n{table}", file=sys.stderr)

    if dm.in_memory:  # the epochs after the first: every training window already held
        for i in range(len(train_set)):
            train_set[i]
    loader_iter, loop_times = iter(dm.train_dataloader()), []
    start = time.perf_counter()
    for i in range(steps + 1):
        batch = next(loader_iter, None)
        if batch is None:
            break
        _train_step(module, optimizer, batch, known.bf16)
        if i:
            loop_times.append(time.perf_counter() - start)
        start = time.perf_counter()
    loop_s = sum(loop_times) / len(loop_times) if loop_times else math.nan
    del loader_iter  # stops its workers

    module.eval()
    eval_times = []
    with torch.no_grad():
        for i, batch in enumerate(_batches(dm.test_dataloader(), steps + 1)):
            start = time.perf_counter()
            for draw in batch if isinstance(batch, list) else [batch]:  # eval_draws: one pass each
                module(draw)
            if i:
                eval_times.append(time.perf_counter() - start)
    eval_s = sum(eval_times) / len(eval_times) if eval_times else math.nan

    n_train = math.ceil(len(train_set) / dm.batch_size)
    limit = trainer.limit_train_batches
    if isinstance(limit, float):
        n_train = int(n_train * limit)
    elif isinstance(limit, int):
        n_train = min(n_train, limit)
    n_val = math.ceil(len(dm.subsets["val"]) / dm.batch_size)
    n_test = math.ceil(len(test_set) / dm.batch_size)
    epochs = trainer.max_epochs
    every = trainer.check_val_every_n_epoch or 1
    validations = epochs // every if epochs else 0
    result = {
        "machine": f"{platform.machine()} {os.cpu_count()} cpus, torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads, load {os.getloadavg()[0]:.1f}",
        "bf16": known.bf16,
        "num_points": dm.num_points,
        "train_num_points": dm.train_num_points,
        "num_workers": dm.num_workers,
        "in_memory": dm.in_memory,
        "batch_size": dm.batch_size,
        "features": dm.num_features,
        "windows": {k: len(v) for k, v in dm.subsets.items()},
        "prepare_s": round(prepare_s, 2),
        "load_s_per_window": round(load_s, 4),
        "train_s_per_step": round(train_s, 3),
        "loop_s_per_step": round(loop_s, 3),
        "eval_s_per_step": round(eval_s, 3),
        "epochs": epochs,
        "train_steps_per_epoch": n_train,
        "val_steps": n_val,
        "test_steps": n_test,
        "validations": validations,
        "estimated_fit_s": round(epochs * n_train * loop_s + (validations * n_val + n_test) * eval_s, 1),
    }
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main(sys.argv[1:])

"""Table 5.2's measured columns: parameters, size and time per batch of 4 windows, on this machine.

:func:`measure` rebuilds a finished run's model and data module from its ``config.yaml``
(:class:`radar_pyg.run.RadarCLI` without a run), loads the checkpoint its results.json names,
takes the first batch of ``batch_windows`` (4, the thesis's batch) test windows of the data
module's own test loader (features exactly as at test time; of its first selection when the
config asks for several ``eval_draws``, which cost one such pass each) and times ``model(batch)`` in
eval mode under ``torch.inference_mode``, on the GPU when there is one (synchronised
around each pass), else on the CPU: ``warmup`` passes, then the median of ``repeats``
passes, wall (``time.perf_counter``) and process CPU time (``time.process_time``; on a shared
CPU it estimates the time with the cores to itself). The size (MB, 10^6 bytes) is that of
the network's serialised ``state_dict`` (``torch.save``): the thesis's "total file size
containing all variable values"; parameters are ``sum(p.numel())`` of the network.

:func:`complexity_of_methods` measures each method once, on its first finished run (lowest
fold, then seed), and keeps the result in ``<out>/complexity/<method>.json`` (measured
again when that run changes). A run that cannot be rebuilt this way (another entry point's
model) is left out of Table 5.2 with a warning.
"""

from __future__ import annotations

import io
import json
import statistics
import tempfile
import time
from pathlib import Path

import yaml

from radar_pyg.benchmark.collect import Benchmark
from radar_pyg.benchmark.quiet import quiet_lightning


def measure(
    run_dir: str | Path,
    checkpoint: str,
    batch_windows: int = 4,
    repeats: int = 10,
    warmup: int = 2,
    threads: int = 1,
    device: str | None = None,
) -> dict:
    """The complexity document of one run (module docstring)."""
    import warnings

    import torch
    from lightning.pytorch.plugins.io import TorchCheckpointIO

    from radar_pyg.run import RadarCLI

    warnings.filterwarnings("ignore", message="LightningCLI's args parameter is intended")
    config = yaml.safe_load((Path(run_dir) / "config.yaml").read_text())
    for key in ("ckpt_path", "weights_only"):  # Trainer.fit options; the model is built without a run
        config.pop(key, None)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "config.yaml"
        path.write_text(yaml.safe_dump(config))
        cli = RadarCLI(args=["--config", str(path), "--run.threads", str(threads)], run=False)
    state = TorchCheckpointIO().load_checkpoint(checkpoint, map_location="cpu")
    model = cli.model
    model.load_state_dict(state["state_dict"])
    model.on_load_checkpoint(state)
    datamodule = cli.datamodule
    datamodule.batch_size = batch_windows
    datamodule.setup("test")
    device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
    batch = next(iter(datamodule.test_dataloader()))
    batch = (batch[0] if isinstance(batch, list) else batch).to(device)
    model.eval().to(device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    wall, cpu = [], []
    with torch.inference_mode():
        for i in range(warmup + repeats):
            sync()
            w0, c0 = time.perf_counter(), time.process_time()
            model(batch)
            sync()
            if i >= warmup:
                wall.append(1000 * (time.perf_counter() - w0))
                cpu.append(1000 * (time.process_time() - c0))
    buffer = io.BytesIO()
    torch.save(model.model.state_dict(), buffer)
    return {
        "run_dir": str(run_dir),
        "checkpoint": str(checkpoint),
        "parameters": int(sum(p.numel() for p in model.model.parameters())),
        "size_mb": buffer.getbuffer().nbytes / 1e6,
        "time_ms": statistics.median(wall),
        "cpu_ms": statistics.median(cpu),
        "windows": int(batch.num_graphs),
        "points": int(batch.num_nodes),
        "repeats": repeats,
        "warmup": warmup,
        "threads": torch.get_num_threads(),
        "device": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
    }


def complexity_of_methods(bench: Benchmark, threads: int | None = None) -> dict[str, dict]:
    """Method -> :func:`measure` document, for each method with a finished checkpointed run (module docstring)."""
    folder = bench.out / "complexity"
    threads = threads or int(bench.manifest.get("threads_per_job", 1))
    out = {}
    for method in bench.methods:
        runs = [r for r in bench.runs_of(method) if str(r.doc.get("checkpoint", "")).endswith(".ckpt")]
        if not runs:
            continue
        run = min(runs, key=lambda r: (-1 if r.fold is None else r.fold, r.seed))
        path = folder / f"{method}.json"
        if path.is_file():
            known = json.loads(path.read_text())
            if known.get("run_dir") == str(run.run_dir) and known.get("checkpoint") == run.doc["checkpoint"]:
                out[method] = known
                continue
        try:
            with quiet_lightning():
                doc = measure(run.run_dir, run.doc["checkpoint"], threads=threads)
        except Exception as err:  # a model or data module measure() cannot rebuild: no Table 5.2 row
            print(f"warning: Table 5.2: {method}: not measured ({type(err).__name__}: {err})", flush=True)
            continue
        folder.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=2) + "\n")
        out[method] = doc
    return out

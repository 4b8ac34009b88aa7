"""``StreamPredictor``: label a whole drive window by window, each detection once, timing every window.

Per window of the drive (the data set's :meth:`drive_windows`: RadarScenes' sliding
windows, one per scan time; nuScenes' key-frame windows), in arrival order, exactly what
the data module computes for a test window:

1. the reader's window (ego-motion compensated into the car frame of its newest scan);
2. :func:`radar_pyg.data.processing.window_data` with the data module's ``pre_transform``:
   the graph features (radius graph, exact degree, GFT) on the **full** window, as cached
   for training;
3. the data module's ``eval_transforms``: FixedPoints to ``num_points`` (seeded per
   sequence and window, label-free by default), the radius graph of the kept points, the
   features standardised by the train split's statistics; one such selection per
   ``eval_draws`` (:mod:`radar_pyg.data.draws`);
4. :meth:`PointClassifier.predict_step` on a batch of this one window (a list of one batch
   per draw): one prediction per original detection (a dropped one takes its nearest kept
   point's; over several draws the mean distribution), the checkpoint's operating point
   applied.

Only the detections that no earlier window held are labelled by a window (by ``uuid``):
in RadarScenes' sliding windows those of its newest scan, so every detection of the drive
is labelled exactly once, when its window is complete, from the last ``T`` ms of context.
The wall time of steps 1-4 and of picking the new detections is the window's latency
(:class:`~radar_pyg.stream.latency.LatencyReport`); reading the drive's files before the
first window is not part of it (``open_s``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Iterable, Optional

import numpy as np
import torch
from torch_geometric.data import Batch

from radar_pyg.data.draws import apply_draws
from radar_pyg.data.processing import window_data
from radar_pyg.stream.latency import LatencyReport

STAGES = ("build_ms", "graph_ms", "select_ms", "model_ms")
"""Per-window stage times: reader window, full-window graph features, FixedPoints + features, model."""


@dataclass
class StreamResult:
    """What :meth:`StreamPredictor.predict_drive` returns.

    ``rows``: one entry per labelled detection, in labelling order: ``uuid``, ``sequence``,
    ``window``, ``timestamp`` (µs, the detection's), ``x``, ``y`` (m, car frame of the window
    that labelled it), ``true`` (class index, -1 unlabelled), ``pred``, ``confidence``,
    ``probs`` ``[M, C]``. ``windows``: one entry per processed window: ``window``,
    ``timestamp`` (µs), ``detections``, ``new`` (labelled by it), :data:`STAGES`, ``latency_ms`` (wall)
    and ``cpu_ms`` (the process's CPU time over the same span). ``latency`` / ``cpu_latency``:
    the :class:`LatencyReport` of the wall / CPU times (on a shared machine the CPU time of a
    single-threaded run estimates its wall time with a core to itself). ``frames``: the
    bird's-eye frames kept (``x``, ``y``, ``true``, ``pred`` of every detection of the
    window, ``window``, ``timestamp``).
    """

    sequence: str
    class_names: list[str]
    rows: dict[str, np.ndarray]
    windows: dict[str, np.ndarray]
    latency: LatencyReport
    cpu_latency: LatencyReport
    open_s: float
    frames: list[dict] = field(default_factory=list)

    @property
    def num_labelled(self) -> int:
        return int(len(self.rows["uuid"]))


class StreamPredictor:
    """Labels drives with a trained :class:`~radar_pyg.lit.PointClassifier` and the transforms
    of the :class:`~radar_pyg.data.RadarDataModule` it was trained with (module docstring).

    Args:
        module: the trained module (weights and operating point loaded).
        datamodule: the data module of its config, set up (so ``eval_transforms`` carry the
            train split's feature statistics).
        device: where the model runs (``None``: the module's device).
    """

    def __init__(self, module, datamodule, device: Optional[str | torch.device] = None) -> None:
        if getattr(datamodule, "feature_mean", None) is None and getattr(datamodule, "standardize", False):
            raise ValueError("StreamPredictor: call datamodule.setup() first (the train split's feature statistics)")
        self.device = torch.device(device) if device is not None else next(module.parameters()).device
        self.module = module.to(self.device).eval()
        self.pre_transform = datamodule.pre_transform()
        self.eval_transforms = datamodule.eval_transforms
        self.class_names = list(datamodule.class_names)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(model={type(self.module.model).__name__}, device={self.device}, "
            f"pre_transform={self.pre_transform!r}, eval_transforms={self.eval_transforms!r})"
        )

    def _sync(self) -> None:
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)

    def predict_drive(
        self,
        open_windows: Callable[[], Iterable],
        sequence: str,
        max_windows: Optional[int] = None,
        frame_ms: Optional[float] = None,
        progress: Optional[Callable[[int, float], None]] = None,
    ) -> StreamResult:
        """Label the drive whose windows ``open_windows()`` yields (module docstring).

        ``max_windows``: stop after that many windows (a prefix of the drive); ``frame_ms``:
        keep a bird's-eye frame every that many ms of drive time (``None``: none);
        ``progress(windows_done, mean_latency_s)`` is called every 50 windows.
        """
        start = time.perf_counter()
        windows = iter(open_windows())
        open_s = time.perf_counter() - start
        labelled: dict[str, int] = {}  # uuid -> predicted class, of every detection labelled so far
        rows: dict[str, list] = {k: [] for k in ("uuid", "window", "timestamp", "x", "y", "true", "pred", "probs")}
        per_window: dict[str, list] = {k: [] for k in ("window", "timestamp", "detections", "new", *STAGES)}
        latency: list[float] = []
        cpu: list[float] = []  # process CPU time of the same span: what the window costs with the CPU to itself
        frames: list[dict] = []
        last_frame: Optional[int] = None
        with torch.inference_mode():
            while max_windows is None or len(latency) < max_windows:
                t0, c0 = time.perf_counter(), time.process_time()
                window = next(windows, None)
                if window is None:
                    break
                t1 = time.perf_counter()
                data = window_data(window, self.pre_transform)
                if data is None:
                    continue
                t2 = time.perf_counter()
                batch = [
                    Batch.from_data_list([draw], follow_batch=["dropped_pos"])
                    for draw in apply_draws(data, self.eval_transforms)
                ]
                batch = [b.to(self.device) for b in batch] if len(batch) > 1 else batch[0].to(self.device)
                self._sync()
                t3 = time.perf_counter()
                out = self.module.predict_step(batch, len(latency))
                det = out["det_index"].numpy()
                uuids = window.fields["uuid"][det]
                new = np.fromiter((u not in labelled for u in uuids), dtype=bool, count=len(uuids))
                self._sync()
                t4, c4 = time.perf_counter(), time.process_time()
                self._check_once(uuids, sequence, window.index)
                pred = out["y_pred"].numpy()
                labelled.update(zip(uuids[new].tolist(), pred[new].tolist()))
                f = window.fields
                rows["uuid"].append(uuids[new])
                rows["window"].append(np.full(int(new.sum()), int(window.index), dtype=np.int64))
                rows["timestamp"].append(window.timestamp + np.round(f["time"][det][new] * 1e6).astype(np.int64))
                rows["x"].append(f["x"][det][new])
                rows["y"].append(f["y"][det][new])
                rows["true"].append(f["class_id"][det][new])
                rows["pred"].append(pred[new])
                rows["probs"].append(out["probs"].float().numpy()[new])
                for key, value in zip(
                    ("window", "timestamp", "detections", "new", *STAGES),
                    (window.index, window.timestamp, len(det), int(new.sum()), t1 - t0, t2 - t1, t3 - t2, t4 - t3),
                ):
                    per_window[key].append(value * 1e3 if key in STAGES else value)
                latency.append(t4 - t0)
                cpu.append(c4 - c0)
                if frame_ms is not None and (last_frame is None or window.timestamp - last_frame >= frame_ms * 1e3):
                    last_frame = window.timestamp
                    frames.append(_frame(window, det, labelled))
                if progress is not None and len(latency) % 50 == 0:
                    progress(len(latency), float(np.mean(latency)))
        if not latency:
            raise ValueError(f"sequence {sequence}: no window with detections to label")
        return StreamResult(
            sequence=sequence,
            class_names=self.class_names,
            rows=_columns(rows, sequence, len(self.class_names)),
            windows={k: np.asarray(v) for k, v in per_window.items()}
            | {"latency_ms": 1e3 * np.asarray(latency, dtype=np.float64), "cpu_ms": 1e3 * np.asarray(cpu)},
            latency=LatencyReport.measure(per_window["timestamp"], latency),
            cpu_latency=LatencyReport.measure(per_window["timestamp"], cpu),
            open_s=open_s,
            frames=frames,
        )

    @staticmethod
    def _check_once(uuids: np.ndarray, sequence: str, index: int) -> None:
        if len(np.unique(uuids)) != len(uuids):
            raise ValueError(
                f"sequence {sequence} window {index}: a uuid occurs twice in one window, so its detections "
                "cannot each be labelled once; fix the uuids of the data"
            )


def _frame(window, det: np.ndarray, labelled: dict[str, int]) -> dict:
    """Every detection of ``window`` with its stream label (this window's or the earlier one's
    that labelled it), for the bird's-eye animation."""
    f = window.fields
    return {
        "window": int(window.index),
        "timestamp": int(window.timestamp),
        "x": f["x"][det],
        "y": f["y"][det],
        "true": f["class_id"][det],
        "pred": np.array([labelled[u] for u in f["uuid"][det].tolist()], dtype=np.int64),
    }


def _columns(rows: dict[str, list], sequence: str, num_classes: int) -> dict[str, np.ndarray]:
    out = {k: np.concatenate(v) if v else np.zeros(0) for k, v in rows.items()}
    if not rows["probs"]:
        out["probs"] = np.zeros((0, num_classes), dtype=np.float32)
    out["sequence"] = np.full(len(out["uuid"]), sequence)
    out["confidence"] = out["probs"].max(axis=1) if len(out["probs"]) else np.zeros(0, dtype=np.float32)
    return out

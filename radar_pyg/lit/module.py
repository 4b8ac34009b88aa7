"""``PointClassifier``: the LightningModule shared by every point-wise model.

Training: the model's logits on the points of a batch, the loss of :mod:`radar_pyg.lit.losses`.
Validation and test: scores on every original detection exactly once
(:func:`radar_pyg.lit.metrics.every_detection_once`), torchmetrics of thesis Sec. 5.5. An
evaluation batch may be a list of K batches, K selections of the same windows (the data
module's ``eval_draws``): each detection is then scored once, with the mean of its K class
distributions (:meth:`PointClassifier.score`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from lightning import LightningModule
from lightning.pytorch.cli import LRSchedulerCallable, OptimizerCallable
from torch import Tensor, nn
from torchmetrics import SumMetric

from radar_pyg.lit.losses import LOSSES, PointLoss
from radar_pyg.lit.metrics import DetectionPredictions, average_draws, every_detection_once, point_metrics
from radar_pyg.lit.operating_point import choose_static_threshold, static_decision
from radar_pyg.lit.schedules import fill_schedule_length

LOSS_POINTS = ("all", "unique")
OPERATING_POINTS = ("argmax", "val")


def thesis_sgd(params) -> torch.optim.Optimizer:
    """SGD with lr = 1e-4 and momentum = 0.9 (thesis Algorithm 1, Sec. 5.6.6.1)."""
    return torch.optim.SGD(params, lr=1e-4, momentum=0.9)


def _per_window(value, num_windows: int) -> list:
    """A per-window batch attribute (tensor [B], list, or a scalar of one Data) as a list."""
    if value is None:
        return [None] * num_windows
    if isinstance(value, Tensor):
        value = value.reshape(-1).tolist()
    elif not isinstance(value, (list, tuple)):
        value = [value]
    if len(value) != num_windows:
        raise ValueError(f"batch attribute has {len(value)} entries for {num_windows} windows")
    return list(value)


class PointClassifier(LightningModule):
    """Point-wise classification of radar windows with any ``Batch -> logits [N, C]`` model.

    Args:
        model: the network (YAML: ``class_path`` / ``init_args``), e.g. :class:`radar_pyg.nn.DGCNN`.
        num_classes: C, the number of benchmark classes (must equal the model's logit width).
        class_names: C names, used in the per-class metric keys (``val/f1/<name>``).
        loss: ``"weighted_ce"`` (Eq. 5.5), ``"focal"`` (Lin et al., class weights as alpha
            when known) or ``"ce"`` (unweighted).
        focal_gamma: gamma of the focal loss.
        class_weights: C weights (Eq. 5.1, :math:`w_c = 1/\\log(1.2 + h'_c)`). ``None``: the
            datamodule's ``class_weights`` attribute is read at ``setup`` (and saved to the
            hyper-parameters, so a checkpoint keeps it).
        loss_points: ``"all"`` (default, the thesis's behaviour): the loss is the mean over
            every point of the batch, so a detection that FixedPoints repeated counts once
            per copy (an oversampling of sparse windows); ``"unique"``: only ``score_mask``
            points, one per kept detection. The *scores* never count repeats either way.
        optimizer: ``params -> Optimizer`` (LightningCLI ``OptimizerCallable``); default SGD
            lr = 1e-4, momentum = 0.9 as in the thesis.
        lr_scheduler: ``optimizer -> scheduler`` or ``None``; monitored on ``val/loss``. A
            scheduler whose ``T_max`` is ``None`` (:class:`radar_pyg.lit.schedules.CosineAnnealingLR`)
            gets the trainer's ``max_epochs``.
        operating_point: ``"argmax"`` (the most likely class) or ``"val"``: at the end of every
            validation epoch the STATIC threshold t of
            :func:`radar_pyg.lit.operating_point.static_decision` is chosen on the whole
            validation split (:func:`~radar_pyg.lit.operating_point.choose_static_threshold`),
            ``val/f1_macro`` and the other val metrics are those at that t (so the checkpoint
            is chosen at its own operating point; ``val/f1_macro_argmax`` and
            ``val/static_threshold``, -1 for argmax, are logged besides), and the checkpoint
            stores t (key ``"static_threshold"``), which test and predict then apply. Under
            multi-device runs each process chooses t on its own share of the validation windows.
        static_class: class index of STATIC for ``operating_point="val"``; ``None``: the
            datamodule's ``static_class`` at ``setup``, else the last class.

    Logged: ``train/loss``, ``val/loss``; ``{val,test}/f1_macro`` (headline, Eq. 5.6),
    ``/precision_macro``, ``/recall_macro``, ``/accuracy`` (micro), ``/f1/<class>``,
    ``/num_detections`` (detections scored, checked against ``sum(num_detections)``).

    After ``trainer.test``: ``test_metrics`` (dict of floats), ``test_f1_per_class`` ``[C]``,
    ``test_confusion_matrix`` ``[C, C]`` (rows = true class), and ``test_predictions``, a
    dict of numpy arrays, one row per original detection: ``sequence``, ``window``,
    ``det_index``, ``uuid`` (when the data has it), ``y_true``, ``y_pred``, ``confidence``
    (softmax probability of ``y_pred``). ``val_confusion_matrix`` / ``val_f1_per_class``
    hold the last validation epoch's. Under multi-device runs the predictions are those of
    this process only (the metrics are synchronised by torchmetrics).
    """

    def __init__(
        self,
        model: nn.Module,
        num_classes: int,
        class_names: list[str] | None = None,
        loss: str = "weighted_ce",
        focal_gamma: float = 2.0,
        class_weights: list[float] | None = None,
        loss_points: str = "all",
        optimizer: OptimizerCallable = thesis_sgd,
        lr_scheduler: LRSchedulerCallable | None = None,
        operating_point: str = "argmax",
        static_class: int | None = None,
    ):
        super().__init__()
        if operating_point not in OPERATING_POINTS:
            raise ValueError(f"PointClassifier: operating_point={operating_point!r} must be one of {OPERATING_POINTS}")
        if loss not in LOSSES:
            raise ValueError(f"PointClassifier: loss={loss!r} must be one of {LOSSES}")
        if loss_points not in LOSS_POINTS:
            raise ValueError(f"PointClassifier: loss_points={loss_points!r} must be one of {LOSS_POINTS}")
        if int(num_classes) < 2:
            raise ValueError(f"PointClassifier: num_classes={num_classes} must be >= 2")
        if class_names is not None and len(class_names) != num_classes:
            raise ValueError(f"PointClassifier: {len(class_names)} class_names for num_classes={num_classes}")
        if class_weights is not None and len(class_weights) != num_classes:
            raise ValueError(f"PointClassifier: {len(class_weights)} class_weights for num_classes={num_classes}")
        self.save_hyperparameters(ignore=["model", "optimizer", "lr_scheduler"])
        self.model = model
        self.num_classes = int(num_classes)
        self.class_names = list(class_names) if class_names else [str(c) for c in range(num_classes)]
        self.optimizer_factory = optimizer
        self.lr_scheduler_factory = lr_scheduler
        self.loss_fn: PointLoss | None = None
        if class_weights is not None or loss == "ce":
            self._build_loss(class_weights)
        self.val_metrics = point_metrics(self.num_classes)
        self.test_metrics_collection = point_metrics(self.num_classes)
        self.val_count, self.test_count = SumMetric(), SumMetric()
        self.test_predictions: dict[str, np.ndarray] = {}
        self._test_rows: list[dict[str, Any]] = []
        self.test_metrics: dict[str, float] = {}
        self.test_confusion_matrix = self.test_f1_per_class = None
        self.val_confusion_matrix = self.val_f1_per_class = None
        self.static_threshold: float | None = None  # t of the operating point; None: argmax
        self._val_rows: list[tuple[Tensor, Tensor]] = []

    # ------------------------------------------------------------------ loss / setup
    def _build_loss(self, weights) -> None:
        w = None if weights is None else torch.as_tensor(list(weights), dtype=torch.float32)
        if w is not None and (w.numel() != self.num_classes or not bool(torch.isfinite(w).all())):
            raise ValueError(f"PointClassifier: class weights {w.tolist()} must be {self.num_classes} finite numbers")
        self.loss_fn = PointLoss(self.hparams.loss, weight=w, gamma=self.hparams.focal_gamma)

    def _static_class(self) -> int:
        if self.hparams.static_class is not None:
            return int(self.hparams.static_class)
        return self.num_classes - 1

    def setup(self, stage: str) -> None:
        trainer = self._trainer
        datamodule = getattr(trainer, "datamodule", None) if trainer is not None else None
        if self.hparams.static_class is None and getattr(datamodule, "static_class", None) is not None:
            self.hparams.static_class = int(datamodule.static_class)
        if self.loss_fn is not None or stage == "predict":  # predict computes no loss: no class weights needed
            return
        weights = None
        if datamodule is not None:
            weights = getattr(datamodule, "class_weights", None)
            weights = weights() if callable(weights) else weights
        if weights is not None:
            weights = [float(w) for w in torch.as_tensor(weights).reshape(-1).tolist()]
            self.hparams.class_weights = weights
        self._build_loss(weights)

    def _loss(self, logits: Tensor, batch) -> Tensor:
        if self.loss_fn is None:  # steps called without a Trainer (or before setup)
            self._build_loss(self.hparams.class_weights)
        y = batch.y
        if self.hparams.loss_points == "unique" and getattr(batch, "score_mask", None) is not None:
            keep = batch.score_mask.bool()
            logits, y = logits[keep], y[keep]
        return self.loss_fn(logits, y)

    # ------------------------------------------------------------------ steps
    def forward(self, batch) -> Tensor:
        logits = self.model(batch)
        if logits.dim() != 2 or logits.size(1) != self.num_classes:
            raise ValueError(
                f"PointClassifier: model returned logits {tuple(logits.shape)}, expected "
                f"[N, {self.num_classes}]; set the model's num_classes to {self.num_classes}"
            )
        return logits

    @staticmethod
    def _num_windows(batch) -> int:
        return int(getattr(batch, "num_graphs", 1) or 1)

    def training_step(self, batch, batch_idx: int) -> Tensor:
        loss = self._loss(self(batch), batch)
        self.log("train/loss", loss, on_step=True, on_epoch=True, prog_bar=True, batch_size=self._num_windows(batch))
        return loss

    @staticmethod
    def _draws(batch) -> list:
        """An evaluation batch as its list of draws (one batch: a list of one)."""
        return list(batch) if isinstance(batch, (list, tuple)) else [batch]

    def score(self, batch) -> DetectionPredictions:
        """Every original detection of an evaluation ``batch`` once
        (:func:`~radar_pyg.lit.metrics.every_detection_once`); for a list of draws, the mean
        of their class distributions (:func:`~radar_pyg.lit.metrics.average_draws`). ``pred``
        is the argmax; the steps apply the operating point."""
        return average_draws([every_detection_once(b, self(b)) for b in self._draws(batch)])

    def _eval_step(self, batch, stage: str) -> DetectionPredictions:
        draws = self._draws(batch)
        logits = [self(b) for b in draws]
        self.log(
            f"{stage}/loss",
            torch.stack([self._loss(out, b) for out, b in zip(logits, draws)]).mean(),
            on_epoch=True,
            sync_dist=True,
            batch_size=self._num_windows(draws[0]),
        )  # mean over all processes under DDP (and over the draws)
        scored = average_draws([every_detection_once(b, out) for out, b in zip(logits, draws)])
        if scored.target is None:
            raise ValueError(f"PointClassifier: {stage} batch has no labels y to score")
        if stage == "val" and self.hparams.operating_point == "val":  # scored at the epoch's end
            self._val_rows.append((scored.probs.cpu(), scored.target.cpu()))
            self.val_count.update(float(len(scored)))
            return scored
        scored.pred = static_decision(scored.probs, self._static_class(), self.static_threshold)
        metrics = self.val_metrics if stage == "val" else self.test_metrics_collection
        metrics.update(scored.pred, scored.target)
        (self.val_count if stage == "val" else self.test_count).update(float(len(scored)))
        return scored

    def validation_step(self, batch, batch_idx: int) -> None:
        self._eval_step(batch, "val")

    def test_step(self, batch, batch_idx: int) -> None:
        scored = self._eval_step(batch, "test")
        self._test_rows.append(self._rows(self._draws(batch)[0], scored))

    def predict_step(self, batch, batch_idx: int, dataloader_idx: int = 0) -> dict[str, Any]:
        """Per original detection (every one once): ``sequence``, ``window``, ``det_index``,
        ``uuid`` (lists / tensors of length M), ``y_pred``, ``probs [M, C]``, ``y_true`` if
        labelled; for a list of draws, their mean distribution (:meth:`score`)."""
        scored = self.score(batch)
        scored.pred = static_decision(scored.probs, self._static_class(), self.static_threshold)
        rows = self._rows(self._draws(batch)[0], scored)
        rows["probs"] = scored.probs.cpu()
        return rows

    def _rows(self, batch, scored: DetectionPredictions) -> dict[str, Any]:
        """Per-detection identifiers and predictions of one batch (CPU)."""
        b = self._num_windows(batch)
        w = scored.window.cpu()
        det = scored.det_index.cpu()
        sequences = _per_window(getattr(batch, "sequence", None), b)
        windows = _per_window(getattr(batch, "window", None), b)
        wl = w.tolist()
        rows: dict[str, Any] = {
            "sequence": [sequences[i] for i in wl],
            "window": torch.tensor([-1 if windows[i] is None else int(windows[i]) for i in wl]),
            "det_index": det,
            "y_pred": scored.pred.cpu(),
            "confidence": scored.probs.max(dim=-1).values.cpu(),
        }
        uuid = getattr(batch, "uuid", None)
        if uuid is not None:
            per_window = uuid if b > 1 or (uuid and isinstance(uuid[0], list)) else [uuid]
            rows["uuid"] = [per_window[i][d] for i, d in zip(wl, det.tolist())]
        if scored.target is not None:
            rows["y_true"] = scored.target.cpu()
        return rows

    # ------------------------------------------------------------------ epoch ends
    def _log_metrics(self, stage: str) -> dict[str, Any]:
        metrics = self.val_metrics if stage == "val" else self.test_metrics_collection
        count = self.val_count if stage == "val" else self.test_count
        values = metrics.compute()
        scalars = {f"{stage}/{k}": float(v) for k, v in values.items() if k not in ("f1_per_class", "confusion_matrix")}
        for name, f1 in zip(self.class_names, values["f1_per_class"].tolist()):
            scalars[f"{stage}/f1/{name}"] = float(f1)
        scalars[f"{stage}/num_detections"] = float(count.compute())
        self.log_dict(scalars)
        metrics.reset()
        count.reset()
        values = {k: v.detach().cpu() for k, v in values.items()}
        values["scalars"] = scalars
        return values

    def on_validation_epoch_start(self) -> None:
        self._val_rows = []

    def _choose_operating_point(self, choose: bool = True) -> None:
        """Choose t on this epoch's validation detections (``choose``) and score them at t."""
        if not self._val_rows:
            return
        probs = torch.cat([p for p, _ in self._val_rows])
        target = torch.cat([t for _, t in self._val_rows])
        self._val_rows = []
        static = self._static_class()
        if choose:
            self.static_threshold, table = choose_static_threshold(probs, target, static)
            self.log("val/f1_macro_argmax", float(table[0][1]))
            self.log("val/static_threshold", -1.0 if self.static_threshold is None else float(self.static_threshold))
        device = self.val_metrics["f1_macro"].device
        self.val_metrics.update(static_decision(probs, static, self.static_threshold).to(device), target.to(device))

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint["static_threshold"] = self.static_threshold

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        self.static_threshold = checkpoint.get("static_threshold")

    def on_validation_epoch_end(self) -> None:
        if self.hparams.operating_point == "val":
            # the few batches of Lightning's sanity check score at the current t, choose nothing
            self._choose_operating_point(choose=not (self._trainer is not None and self.trainer.sanity_checking))
        values = self._log_metrics("val")
        self.val_confusion_matrix = values["confusion_matrix"]
        self.val_f1_per_class = values["f1_per_class"]

    def on_test_epoch_start(self) -> None:
        self._test_rows = []
        self.test_predictions = {}

    def on_test_epoch_end(self) -> None:
        values = self._log_metrics("test")
        self.test_confusion_matrix = values["confusion_matrix"]
        self.test_f1_per_class = values["f1_per_class"]
        self.test_metrics = {k.split("/", 1)[1]: v for k, v in values["scalars"].items()}
        if self.static_threshold is not None:
            self.test_metrics["static_threshold"] = float(self.static_threshold)
        self.test_predictions = self._gather_rows(self._test_rows)
        scored = len(self.test_predictions.get("y_pred", []))
        if scored != int(self.test_confusion_matrix.sum()) and self.trainer.world_size == 1:
            raise RuntimeError(
                f"PointClassifier: {scored} predictions collected but {int(self.test_confusion_matrix.sum())} scored"
            )
        self._test_rows = []

    @staticmethod
    def _gather_rows(rows: list[dict[str, Any]]) -> dict[str, np.ndarray]:
        if not rows:
            return {}
        out = {}
        for key in rows[0]:
            parts = [r[key] for r in rows]
            if isinstance(parts[0], Tensor):
                out[key] = torch.cat(parts).numpy()
            else:
                out[key] = np.asarray([v for p in parts for v in p], dtype=str)
        return out

    # ------------------------------------------------------------------ optimiser
    def configure_optimizers(self):
        optimizer = self.optimizer_factory(self.parameters())
        if self.lr_scheduler_factory is None:
            return optimizer
        scheduler = self.lr_scheduler_factory(optimizer)
        fill_schedule_length(scheduler, self.trainer.max_epochs)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "monitor": "val/loss"}}


__all__ = ["LOSS_POINTS", "OPERATING_POINTS", "PointClassifier", "thesis_sgd"]

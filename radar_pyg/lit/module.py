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
from radar_pyg.lit.operating_point import (
    check_band_edges,
    choose_banded_thresholds,
    choose_static_threshold,
    decide,
    speed_band,
)
from radar_pyg.lit.rows import detection_rows, gather_rows
from radar_pyg.lit.schedules import fill_schedule_length

LOSS_POINTS = ("all", "unique")
OPERATING_POINTS = ("argmax", "val")


def thesis_sgd(params) -> torch.optim.Optimizer:
    """SGD with lr = 1e-4 and momentum = 0.9 (thesis Algorithm 1, Sec. 5.6.6.1)."""
    return torch.optim.SGD(params, lr=1e-4, momentum=0.9)


class PointClassifier(LightningModule):
    """Point-wise classification of radar windows with any ``Batch -> logits [N, C]`` model.

    Args:
        model: the network (YAML: ``class_path`` / ``init_args``), e.g. :class:`radar_pyg.nn.DGCNN`.
        num_classes: C, the number of benchmark classes (must equal the model's logit width).
        class_names: C names, used in the per-class metric keys (``val/f1/<name>``).
        loss: ``"weighted_ce"`` (Eq. 5.5), ``"focal"`` (Lin et al., class weights as alpha
            when known), ``"ce"`` (unweighted) or ``"logit_adjusted"`` (unweighted, the class
            priors added to the logits in the loss only).
        focal_gamma: gamma of the focal loss.
        logit_tau: tau of ``loss="logit_adjusted"`` (Menon et al. 2021: cross-entropy of
            :math:`z + \\tau \\log \\pi`, the logits z themselves evaluated), not in the thesis.
        class_prior: C class priors (or counts) for ``loss="logit_adjusted"``. ``None``: the
            datamodule's ``class_counts`` (every training detection's label) at ``setup``,
            saved to the hyper-parameters like ``class_weights``.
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
        static_speed_bands: with ``operating_point="val"``, band edges in m/s (e.g.
            ``[0.2, 0.5, 1, 2]``): one STATIC threshold per band of each detection's own
            ``|speed_field|``, chosen together on the validation split
            (:func:`~radar_pyg.lit.operating_point.choose_banded_thresholds`; logged as
            ``val/static_threshold/band<b>``, stored in the checkpoint as a list). Not in the thesis.
        speed_field: the node attribute the bands read (its dropped detections' values from
            FixedPoints' ``dropped_<field>``).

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
        logit_tau: float = 1.0,
        class_prior: list[float] | None = None,
        optimizer: OptimizerCallable = thesis_sgd,
        lr_scheduler: LRSchedulerCallable | None = None,
        operating_point: str = "argmax",
        static_class: int | None = None,
        static_speed_bands: list[float] | None = None,
        speed_field: str = "vr_compensated",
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
        if static_speed_bands is not None:
            if operating_point != "val":
                raise ValueError("PointClassifier: static_speed_bands needs operating_point='val'")
            check_band_edges(static_speed_bands)
        if class_prior is not None and len(class_prior) != num_classes:
            raise ValueError(f"PointClassifier: {len(class_prior)} class_prior entries for num_classes={num_classes}")
        if not float(logit_tau) >= 0:
            raise ValueError(f"PointClassifier: logit_tau={logit_tau} must be >= 0")
        self.save_hyperparameters(ignore=["model", "optimizer", "lr_scheduler"])
        self.model = model
        self.num_classes = int(num_classes)
        self.class_names = list(class_names) if class_names else [str(c) for c in range(num_classes)]
        self.optimizer_factory = optimizer
        self.lr_scheduler_factory = lr_scheduler
        self.loss_fn: PointLoss | None = None
        ready = {"ce": True, "logit_adjusted": class_prior is not None}.get(loss, class_weights is not None)
        if ready:  # else at setup, from the datamodule's class_weights / class_counts
            self._build_loss(class_weights)
        self.val_metrics = point_metrics(self.num_classes)
        self.test_metrics_collection = point_metrics(self.num_classes)
        self.val_count, self.test_count = SumMetric(), SumMetric()
        self.test_predictions: dict[str, np.ndarray] = {}
        self._test_rows: list[dict[str, Any]] = []
        self.test_metrics: dict[str, float] = {}
        self.test_confusion_matrix = self.test_f1_per_class = None
        self.val_confusion_matrix = self.val_f1_per_class = None
        self.static_threshold: float | list | None = None  # t of the operating point (per band); None: argmax
        self._val_rows: list[tuple[Tensor, Tensor, Tensor | None]] = []  # probs, target, speed

    # ------------------------------------------------------------------ loss / setup
    def _build_loss(self, weights) -> None:
        w = None if weights is None else torch.as_tensor(list(weights), dtype=torch.float32)
        if w is not None and (w.numel() != self.num_classes or not bool(torch.isfinite(w).all())):
            raise ValueError(f"PointClassifier: class weights {w.tolist()} must be {self.num_classes} finite numbers")
        prior = self.hparams.get("class_prior")
        if prior is not None:
            prior = torch.as_tensor(list(prior), dtype=torch.float32)
            if prior.numel() != self.num_classes or not bool(torch.isfinite(prior).all()) or bool((prior < 0).any()):
                raise ValueError(
                    f"PointClassifier: class_prior {prior.tolist()} must be {self.num_classes} numbers >= 0"
                )
        self.loss_fn = PointLoss(
            self.hparams.loss,
            weight=w,
            gamma=self.hparams.focal_gamma,
            prior=prior,
            tau=float(self.hparams.get("logit_tau", 1.0)),
        )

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
        if self.hparams.loss == "logit_adjusted" and self.hparams.get("class_prior") is None and datamodule is not None:
            counts = getattr(datamodule, "class_counts", None)
            if counts is not None:
                self.hparams.class_prior = [float(c) for c in torch.as_tensor(counts).reshape(-1).tolist()]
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
        return average_draws([every_detection_once(b, self(b), self._speed_field()) for b in self._draws(batch)])

    def _speed_field(self) -> str | None:
        return self.hparams.speed_field if self.hparams.get("static_speed_bands") is not None else None

    def _decide(self, scored: DetectionPredictions) -> Tensor:
        """The operating point's class per detection (:func:`~radar_pyg.lit.operating_point.decide`)."""
        edges = self.hparams.get("static_speed_bands")
        return decide(scored.probs, self._static_class(), self.static_threshold, scored.speed, edges)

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
        scored = average_draws([every_detection_once(b, out, self._speed_field()) for out, b in zip(logits, draws)])
        if scored.target is None:
            raise ValueError(f"PointClassifier: {stage} batch has no labels y to score")
        if stage == "val" and self.hparams.operating_point == "val":  # scored at the epoch's end
            speed = None if scored.speed is None else scored.speed.cpu()
            self._val_rows.append((scored.probs.cpu(), scored.target.cpu(), speed))
            self.val_count.update(float(len(scored)))
            return scored
        scored.pred = self._decide(scored)
        metrics = self.val_metrics if stage == "val" else self.test_metrics_collection
        metrics.update(scored.pred, scored.target)
        (self.val_count if stage == "val" else self.test_count).update(float(len(scored)))
        return scored

    def validation_step(self, batch, batch_idx: int) -> None:
        self._eval_step(batch, "val")

    def test_step(self, batch, batch_idx: int) -> None:
        scored = self._eval_step(batch, "test")
        self._test_rows.append(detection_rows(self._draws(batch)[0], scored, self._num_windows(self._draws(batch)[0])))

    def predict_step(self, batch, batch_idx: int, dataloader_idx: int = 0) -> dict[str, Any]:
        """Per original detection (every one once): ``sequence``, ``window``, ``det_index``,
        ``uuid`` (lists / tensors of length M), ``y_pred``, ``probs [M, C]``, ``y_true`` if
        labelled; for a list of draws, their mean distribution (:meth:`score`)."""
        scored = self.score(batch)
        scored.pred = self._decide(scored)
        rows = detection_rows(self._draws(batch)[0], scored, self._num_windows(self._draws(batch)[0]))
        rows["probs"] = scored.probs.cpu()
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
        probs = torch.cat([p for p, _, _ in self._val_rows])
        target = torch.cat([t for _, t, _ in self._val_rows])
        speed = None if self._val_rows[0][2] is None else torch.cat([v for _, _, v in self._val_rows])
        self._val_rows = []
        static = self._static_class()
        edges = self.hparams.get("static_speed_bands")
        if choose:
            t, table = choose_static_threshold(probs, target, static)
            self.log("val/f1_macro_argmax", float(table[0][1]))
            self.log("val/static_threshold", -1.0 if t is None else float(t))
            if edges is not None:
                t, _ = choose_banded_thresholds(probs, target, static, speed_band(speed, edges), len(edges) + 1)
                for b, tb in enumerate(t):
                    self.log(f"val/static_threshold/band{b}", -1.0 if tb is None else float(tb))
            self.static_threshold = t
        device = self.val_metrics["f1_macro"].device
        scored = DetectionPredictions(target, target, probs, probs.argmax(1), target, speed)
        self.val_metrics.update(self._decide(scored).to(device), target.to(device))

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
        if isinstance(self.static_threshold, (list, tuple)):
            for b, t in enumerate(self.static_threshold):
                self.test_metrics[f"static_threshold/band{b}"] = -1.0 if t is None else float(t)
        elif self.static_threshold is not None:
            self.test_metrics["static_threshold"] = float(self.static_threshold)
        self.test_predictions = gather_rows(self._test_rows)
        scored = len(self.test_predictions.get("y_pred", []))
        if scored != int(self.test_confusion_matrix.sum()) and self.trainer.world_size == 1:
            raise RuntimeError(
                f"PointClassifier: {scored} predictions collected but {int(self.test_confusion_matrix.sum())} scored"
            )
        self._test_rows = []

    # ------------------------------------------------------------------ optimiser
    def configure_optimizers(self):
        optimizer = self.optimizer_factory(self.parameters())
        if self.lr_scheduler_factory is None:
            return optimizer
        scheduler = self.lr_scheduler_factory(optimizer)
        fill_schedule_length(scheduler, self.trainer.max_epochs)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "monitor": "val/loss"}}


__all__ = ["LOSS_POINTS", "OPERATING_POINTS", "PointClassifier", "thesis_sgd"]

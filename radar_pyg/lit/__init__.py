"""Lightning layer: :class:`PointClassifier`, the losses and the every-detection-once metrics.

- :mod:`radar_pyg.lit.module` — :class:`PointClassifier` (any ``Batch -> logits`` model).
- :mod:`radar_pyg.lit.losses` — class-weighted cross-entropy (Eq. 5.5), focal loss,
  logit-adjusted cross-entropy (Menon et al. 2021).
- :mod:`radar_pyg.lit.schedules` — :class:`CosineAnnealingLR` whose ``T_max`` follows ``max_epochs``.
- :mod:`radar_pyg.lit.metrics` — :func:`every_detection_once`, :func:`point_metrics`
  (macro F1 of Eq. 5.6, macro precision / recall, accuracy, per-class F1, confusion matrix).
"""

from radar_pyg.lit.losses import PointLoss, focal_loss, logit_adjusted_cross_entropy, weighted_cross_entropy
from radar_pyg.lit.metrics import DetectionPredictions, every_detection_once, point_metrics
from radar_pyg.lit.module import PointClassifier, thesis_sgd
from radar_pyg.lit.schedules import CosineAnnealingLR

__all__ = [
    "CosineAnnealingLR",
    "DetectionPredictions",
    "PointClassifier",
    "PointLoss",
    "every_detection_once",
    "focal_loss",
    "logit_adjusted_cross_entropy",
    "point_metrics",
    "thesis_sgd",
    "weighted_cross_entropy",
]

r"""Several label-free point selections of each evaluation window (``eval_draws``).

A window with more detections M than the model's ``num_points`` N is seen through one
FixedPoints selection; the dropped detections take the class of their nearest kept point
(:func:`radar_pyg.lit.metrics.every_detection_once`). With ``eval_draws = K`` each val /
test / predict window is given K times, each with its own seeded label-free selection
(draw 0 is the selection of ``eval_draws = 1``, so K = 1 is the plain evaluation bit for
bit), and :class:`~radar_pyg.lit.module.PointClassifier` scores every original detection
once with the mean of its K class distributions:

.. math::
    \bar p_i = \frac{1}{K} \sum_{d=1}^{K} p_i^{(d)},

:math:`p_i^{(d)}` the softmax of detection i in draw d (its own, or its nearest kept
point's when draw d dropped it); the decision (argmax or the STATIC threshold) is taken on
:math:`\bar p_i`. A test-time average over several views of the input, as the "voting" of
PointNet++'s evaluation averages over rotated copies (Qi et al. 2017); it is not in the
thesis (one selection, Sec. 5.1). docs/learning.md, "Several draws of each evaluation
window", measures it.

:class:`EvalDraws` is the dataset: item i is the list of the K transformed copies of window
i, which PyG's ``DataLoader`` collates into a list of K batches (draw d of every window of
the batch in batch d).
"""

from __future__ import annotations

import copy
from typing import Callable, Sequence

from torch.utils.data import Dataset

from radar_pyg.transforms.augment import mix_seed

__all__ = ["EvalDraws", "apply_draws", "draw_seed"]


def draw_seed(seed: int, draw: int) -> int:
    """The FixedPoints seed of evaluation draw ``draw``: ``seed`` itself for draw 0 (the
    selection of one draw), a stable mix of ``(seed, draw)`` for the others."""
    return int(seed) if draw == 0 else mix_seed("eval_draw", int(seed), int(draw))


def apply_draws(window, transforms: Sequence[Callable]) -> list:
    """``[transforms[0](window), ..., transforms[K-1](window)]``, each draw given a shallow
    copy (``copy.copy``) of the one window read.

    Contract: a transform may set or delete attributes of its input, but not write into its
    tensors in place, the contract of PyG's ``BaseTransform`` (whose ``__call__`` itself
    transforms ``copy.copy(data)``), which FixedPoints, RadiusGraph and AssembleFeatures keep
    (``tests/test_eval_draws.py`` checks the window is unchanged). A deep copy
    (``Data.clone()``) for each draw, as before, was most of the selection's time
    (docs/benchmarks.md, "Streaming a drive")."""
    return [tf(copy.copy(window)) for tf in transforms]


class EvalDraws(Dataset):
    """The windows of ``windows`` (read without a transform), each given as
    ``[transforms[0](w), ..., transforms[K-1](w)]``: K >= 2 transformed copies.

    Args:
        windows: a view of the windows (e.g. ``RadarScenesWindows.subset(..., transform=None)``);
            each is read once per item.
        transforms: the K evaluation transforms (their FixedPoints seeded by
            :func:`draw_seed`).
    """

    def __init__(self, windows, transforms: Sequence[Callable]) -> None:
        if len(transforms) < 2:
            raise ValueError(f"EvalDraws: needs at least 2 transforms (one is the plain view), got {len(transforms)}")
        if getattr(windows, "transform", None) is not None:
            raise ValueError("EvalDraws: give the windows without a transform; the draws apply their own")
        self.windows = windows
        self.transforms = list(transforms)

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, index: int) -> list:
        return apply_draws(self.windows[index], self.transforms)

    @property
    def num_draws(self) -> int:
        return len(self.transforms)

    def __repr__(self) -> str:
        return f"{self.__class__.__name__}({len(self)} windows, {self.num_draws} draws)"

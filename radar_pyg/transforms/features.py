"""Assembly of the node feature matrix ``x`` from named node attributes (thesis Eq. 5.4)."""

from __future__ import annotations

import math
from typing import Iterable, Optional, Sequence, Union

import torch
from torch import Tensor
from torch_geometric.data import Data
from torch_geometric.transforms import BaseTransform

from radar_pyg.transforms._names import check_name

__all__ = ["AssembleFeatures", "FEATURE_PRESETS", "feature_statistics"]

FEATURE_PRESETS: dict[str, tuple[str, ...]] = {
    # F_e = (c_i, sigma_i, v_i, deg(p_i), GF[x](sigma_i), GF[x](v_i)) in R^8, Eq. 5.4
    "thesis": ("pos_x", "pos_y", "pos_z", "rcs", "v", "deg", "gft_rcs", "gft_v"),
    # the raw radar point: coordinates, RCS and velocity
    "raw": ("pos_x", "pos_y", "pos_z", "rcs", "v"),
    # Schumann et al. [47] (PointNet++): the ground-plane position, velocity and RCS
    "schumann": ("pos_x", "pos_y", "v", "rcs"),
    # Radar-PointGNN [56]: position, velocity, RCS, age of the detection in the window, and
    # the number of neighbours within the radius as its point-density proxy (thesis Sec. 5.6.2)
    "pointgnn": ("pos_x", "pos_y", "v", "rcs", "time", "deg"),
}
"""Named feature lists; ``"v"`` / ``"gft_v"`` stand for the configured velocity field."""

_POS_COLUMNS = {"pos_x": 0, "pos_y": 1, "pos_z": 2}
_READER_FIELDS = ("pos", "rcs", "vr", "vr_compensated", "time", "sensor_id", "label_id")


def _producer(attr: str) -> str:
    if attr in _READER_FIELDS:
        return "radar_pyg.io.window.window_to_data"
    if attr == "deg":
        return "radar_pyg.transforms.NodeDegree (after RadiusGraph)"
    if attr == "spread":
        return "radar_pyg.transforms.NeighbourhoodSpread (after RadiusGraph)"
    if attr.startswith("gft_"):
        return f"radar_pyg.transforms.GraphFourierFeatures with '{attr[4:]}' among its fields (after RadiusGraph)"
    return "an earlier transform"


class AssembleFeatures(BaseTransform):
    r"""Builds ``x [N, F]`` (float32) by stacking named node attributes as columns.

    Thesis Eq. 5.4, the ``"thesis"`` preset:

    .. math:: F_{e,i} = (x_i, y_i, z_i, \sigma_i, v_i, \deg(p_i),
              \mathcal{GF}[x](\sigma_i), \mathcal{GF}[x](v_i)) \in \mathbb{R}^8

    ``"raw"`` is ``(x, y, z, rcs, v)``. A feature name is one of

    - ``"pos_x"``, ``"pos_y"``, ``"pos_z"``: one column of ``pos``; ``"pos"``: all of it;
    - ``"v"``: the ``velocity`` attribute; ``"gft_v"``: ``"gft_" + velocity``;
    - any other node attribute: ``[N]`` gives one column, ``[N, k]`` gives k columns.

    **Which velocity is v.** The thesis says "the velocity measured by the sensor", which
    is ``vr`` literally. The default is ``velocity="vr_compensated"``: the radial
    velocity with the ego-motion removed, the feature of the RadarScenes benchmark
    (Schumann et al.), in which static points sit near 0 m/s and moving objects stand
    out; raw ``vr`` of a static point is ``-v_ego cos(azimuth)`` and only separable with
    the ego speed and the angle at hand. ``velocity="vr"`` gives the literal reading. The
    GFT feature follows: ``gft_vr_compensated`` (so ``GraphFourierFeatures`` must be given
    ``fields=("rcs", "vr_compensated")``) or ``gft_vr``.

    **Standardisation** (optional): ``x = (x - mean) / std`` per column, with ``mean`` and
    ``std`` (length F, std > 0) computed on the *training split only* (e.g. with
    :func:`feature_statistics`) and passed in, so validation and test use the training
    statistics. Without them ``x`` is raw.

    The source attributes are kept; an existing ``x`` is replaced. A missing attribute
    raises a ``ValueError`` naming it and the transform that produces it.
    """

    def __init__(
        self,
        features: Union[str, Sequence[str]] = "thesis",
        velocity: str = "vr_compensated",
        mean: Optional[Sequence[float]] = None,
        std: Optional[Sequence[float]] = None,
    ):
        if isinstance(features, str):
            if features not in FEATURE_PRESETS:
                raise ValueError(
                    f"AssembleFeatures: unknown preset {features!r}; use one of "
                    f"{sorted(FEATURE_PRESETS)} or a list of attribute names"
                )
            self.preset: Optional[str] = features
            names = FEATURE_PRESETS[features]
        else:
            self.preset = None
            names = tuple(features)
        if not names or not all(isinstance(n, str) and n for n in names):
            raise ValueError(f"AssembleFeatures: features must be a non-empty list of names, got {features!r}")
        self.velocity = check_name(velocity, "velocity", "AssembleFeatures")
        self.features = tuple(self._resolve(n) for n in names)
        self.mean = self._stat(mean, "mean")
        self.std = self._stat(std, "std")
        if (self.mean is None) != (self.std is None):
            raise ValueError("AssembleFeatures: pass both mean and std (training-split statistics) or neither")
        if self.std is not None:
            if self.mean.numel() != self.std.numel():
                raise ValueError(
                    f"AssembleFeatures: mean has {self.mean.numel()} values, std {self.std.numel()}; "
                    "give one per column of x"
                )
            if not bool((self.std > 0).all()):
                raise ValueError(f"AssembleFeatures: std must be > 0 in every column, got {self.std.tolist()}")

    def _resolve(self, name: str) -> str:
        if name == "v":
            return self.velocity
        if name == "gft_v":
            return f"gft_{self.velocity}"
        return name

    @staticmethod
    def _stat(values: Optional[Sequence[float]], what: str) -> Optional[Tensor]:
        if values is None:
            return None
        t = torch.as_tensor(values, dtype=torch.float32).view(-1)
        if not bool(torch.isfinite(t).all()):
            raise ValueError(f"AssembleFeatures: {what} has non-finite values: {t.tolist()}")
        return t

    @property
    def feature_names(self) -> list[str]:
        """Column names of ``x`` (``"pos"`` expanded; ``[N, k]`` attributes count once)."""
        out: list[str] = []
        for name in self.features:
            out.extend(("pos_x", "pos_y", "pos_z") if name == "pos" else (name,))
        return out

    def _column(self, data: Data, name: str, num_nodes: int) -> Tensor:
        attr, col = ("pos", _POS_COLUMNS[name]) if name in _POS_COLUMNS else (name, None)
        value = getattr(data, attr, None)
        if not isinstance(value, Tensor):
            raise ValueError(
                f"AssembleFeatures: feature '{name}' needs node attribute '{attr}', which the Data "
                f"lacks; it is produced by {_producer(attr)}, put that before AssembleFeatures"
            )
        if value.dim() == 0 or value.size(0) != num_nodes or value.dim() > 2:
            raise ValueError(
                f"AssembleFeatures: attribute '{attr}' has shape {tuple(value.shape)}, "
                f"expected [{num_nodes}] or [{num_nodes}, k] (one row per node)"
            )
        if col is not None:
            if value.dim() != 2 or value.size(1) <= col:
                raise ValueError(
                    f"AssembleFeatures: feature '{name}' needs pos [N, {col + 1}+], got {tuple(value.shape)}"
                )
            value = value[:, col]
        return (value.unsqueeze(1) if value.dim() == 1 else value).to(torch.float32)  # [N, k], N = 0 too

    def assemble(self, data: Data) -> Tensor:
        """The unstandardised ``x`` of ``data``."""
        num_nodes = data.num_nodes
        if num_nodes is None:
            raise ValueError(
                "AssembleFeatures: the Data has no nodes (no 'pos'); produced by radar_pyg.io.window.window_to_data"
            )
        return torch.cat([self._column(data, n, num_nodes) for n in self.features], dim=1)

    def forward(self, data: Data) -> Data:
        x = self.assemble(data)
        if self.mean is not None:
            if self.mean.numel() != x.size(1) or self.std.numel() != x.size(1):
                raise ValueError(
                    f"AssembleFeatures: mean/std have {self.mean.numel()}/{self.std.numel()} values, "
                    f"x has {x.size(1)} columns ({self.feature_names})"
                )
            x = (x - self.mean.to(x.device)) / self.std.to(x.device)
        data.x = x
        return data

    def __repr__(self) -> str:
        feats = repr(self.preset) if self.preset else list(self.features)
        mean = None if self.mean is None else self.mean.tolist()
        std = None if self.std is None else self.std.tolist()
        return f"{self.__class__.__name__}(features={feats}, velocity={self.velocity!r}, mean={mean}, std={std})"


def feature_statistics(
    data: Iterable[Data],
    features: Union[str, Sequence[str]] = "thesis",
    velocity: str = "vr_compensated",
    use_score_mask: bool = True,
) -> tuple[list[float], list[float]]:
    """Per-column mean and standard deviation of the assembled ``x`` over training windows.

    Pass only the training split. With ``use_score_mask`` (and a ``score_mask`` present)
    every detection counts once (repeats of FixedPoints excluded). The standard deviation
    is the population one; a constant column (e.g. ``pos_z`` = 0) gets std 1, so
    standardising leaves it at 0. Returns plain lists for ``AssembleFeatures(mean=, std=)``
    and YAML configs.
    """
    assembler = AssembleFeatures(features, velocity=velocity)
    total, total_sq, count = None, None, 0
    for d in data:
        x = assembler.assemble(d).double()
        mask = getattr(d, "score_mask", None)
        if use_score_mask and isinstance(mask, Tensor):
            x = x[mask.to(torch.bool)]
        s, sq = x.sum(0), (x * x).sum(0)
        total = s if total is None else total + s
        total_sq = sq if total_sq is None else total_sq + sq
        count += x.size(0)
    if not count:
        raise ValueError("feature_statistics: no nodes in the given data; pass the (non-empty) training split")
    mean = total / count
    var = (total_sq / count - mean * mean).clamp_min(0)
    std = var.sqrt()
    tol = 1e-6 * mean.abs().clamp_min(1.0)
    std = torch.where(std > tol, std, torch.ones_like(std))
    return [float(v) for v in mean], [float(v) if math.isfinite(v) else 1.0 for v in std.tolist()]

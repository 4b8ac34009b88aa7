"""Spatial spread of each node's graph neighbourhood (a context statistic beside deg(p_i))."""

from __future__ import annotations

import torch
from torch_geometric.data import Data
from torch_geometric.transforms import BaseTransform

from radar_pyg.transforms._names import check_name

__all__ = ["NeighbourhoodSpread"]


class NeighbourhoodSpread(BaseTransform):
    r"""Write the RMS distance of every node's closed neighbourhood from its centroid to
    ``data.<attr>`` (float [N]).

    For the closed neighbourhood :math:`\bar N(i) = \{i\} \cup \{j \mid (j, i) \in
    \mathcal{E}\}` of the existing graph (after ``RadiusGraph``: the points within ``r``),

    .. math:: c_i = \frac{1}{|\bar N(i)|} \sum_{j \in \bar N(i)} p_j, \qquad
              s_i = \sqrt{\frac{1}{|\bar N(i)|} \sum_{j \in \bar N(i)} \lVert p_j - c_i \rVert_2^2}

    (0 for an isolated point). It is the ``extent`` statistic of the neighbourhood baseline
    (b) of ``benchmarks/difficulty.py`` on the graph's radius, and not part of the thesis's
    F_e (Eq. 5.4): a feature for diagnosing what the max aggregation of EdgeConv (Eq. 5.7)
    does not build on its own (docs/learning.md). Unweighted; self-loops in ``edge_index``
    are ignored (i is counted once); the squared distances are taken from the centroid, not
    as a difference of moments, so no cancellation. Distances use every column of
    ``data.pos``. Works on any :class:`~torch_geometric.data.Data` and on a ``Batch`` (the
    graph never links windows).

    Args:
        attr: name of the output attribute.
    """

    def __init__(self, attr: str = "spread") -> None:
        self.attr = check_name(attr, "attr", "NeighbourhoodSpread")

    def forward(self, data: Data) -> Data:
        edge_index = getattr(data, "edge_index", None)
        if not isinstance(edge_index, torch.Tensor) or edge_index.dim() != 2 or edge_index.size(0) != 2:
            raise ValueError("NeighbourhoodSpread needs data.edge_index [2, E]; apply RadiusGraph first")
        pos = getattr(data, "pos", None)
        if not isinstance(pos, torch.Tensor) or pos.dim() != 2 or not pos.is_floating_point():
            raise ValueError("NeighbourhoodSpread needs data.pos as a float tensor [N, D]")
        src, dst = edge_index
        keep = src != dst
        src, dst = src[keep], dst[keep]
        n = pos.size(0)
        count = torch.ones(n, dtype=pos.dtype, device=pos.device).index_add_(
            0, dst, torch.ones_like(dst, dtype=pos.dtype)
        )
        centroid = pos.clone().index_add_(0, dst, pos.index_select(0, src)) / count.unsqueeze(1)
        own = (pos - centroid).pow(2).sum(1)
        others = (pos.index_select(0, src) - centroid.index_select(0, dst)).pow(2).sum(1)
        data[self.attr] = (own.index_add_(0, dst, others) / count).sqrt()
        return data

    def __repr__(self) -> str:
        return f"{self.__class__.__name__}(attr={self.attr!r})"

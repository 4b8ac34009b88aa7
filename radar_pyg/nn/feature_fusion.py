r"""The Feature Fusion Block of PointNGCNN (thesis Sec. 5.6.4.1, Figure 5.3, Eq. 5.8-5.11).

- :class:`LocalGraphs` — the neighbourhood graph of every point: the point and its PointSIFT
  neighbours (:func:`radar_pyg.neighbors.octant_table`), fully connected with the Gaussian
  weights of Eq. 5.3; its Laplacian, largest eigenvalue and Chebyshev matrices. Built once
  per forward from ``pos`` and shared by the blocks of a model.
- :class:`FeatureFusionBlock` — a Chebyshev filter (``torch_geometric.nn.ChebConv``) on every
  neighbourhood graph, ReLU, a shared MLP, max over the neighbourhood.

Two computations of one function: ``fused=False`` runs ``ChebConv`` on the disjoint union of
the N neighbourhood graphs (the plain PyG way); ``fused=True`` (default) multiplies the
``[N, S, S]`` Chebyshev matrices with per-point projections in one batched product, without
the union graph's per-edge messages. ``tests/test_pointngcnn.py`` checks that both agree, and
that the filter equals the dense spectral :math:`U\,g_\theta(\Lambda)\,U^\top u`.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.nn import ChebConv, global_max_pool

from radar_pyg.neighbors import octant_table
from radar_pyg.nn.blocks import shared_mlp

SLOTS = 9  # the centre (slot 0) and one neighbour per octant (slots 1..8)


class LocalGraphs:
    r"""The neighbourhood graph :math:`G_i` of every point i, as a padded table.

    Nodes of :math:`G_i`: ``table[i, 0] = i`` and its PointSIFT neighbours ``table[i, 1 + o]``,
    the nearest point of octant o within ``r`` (:func:`radar_pyg.neighbors.octant_table`;
    flat windows: 45-degree sectors), ``valid[i, s]`` marking the slots that hold one (empty
    octants hold the centre, never used). Edges: every pair of nodes, weighted as Eq. 5.3,

    .. math:: W^{(i)}_{ab} = \exp\!\big(-\lVert p_a - p_b\rVert^2 / (2\sigma^2)\big),\ a \ne b,

    Laplacian :math:`L_i = D_i - W^{(i)}` (thesis Sec. 3: the combinatorial Laplacian),
    :math:`\lambda_{\max,i}` its largest eigenvalue (``torch.linalg.eigvalsh``; 1 for a point
    without neighbours, whose :math:`L_i = 0`: any positive value gives :math:`\bar L_i = -I`),
    :math:`\bar L_i = 2L_i/\lambda_{\max,i} - I` (Eq. 5.10) and the Chebyshev matrices
    :math:`T_0 = I,\ T_1 = \bar L_i,\ T_k = 2\bar L_i T_{k-1} - T_{k-2}`, zero on empty slots.

    ``cheb [N, S, S K]``: ``cheb[i, a, b K + k] = T_k(\bar L_i)[a, b]``; ``cheb_row_sums [N, S, K]``
    its sums over b. Built without gradient
    (the graph is data, not a parameter). :meth:`union` gives the same graphs as one PyG graph.
    """

    def __init__(self, pos: Tensor, batch: Tensor, r: float, sigma: float, K: int, partition: str = "auto"):
        with torch.no_grad():
            pos = pos.detach() if pos.dtype == torch.float64 else pos.detach().float()
            n = pos.size(0)
            idx = octant_table(pos, r, batch, partition)[0]
            centre = torch.arange(n, device=pos.device)
            table = torch.cat([centre.unsqueeze(1), idx], 1)
            self.valid = table >= 0
            self.table = torch.where(self.valid, table, centre.unsqueeze(1))
            self.n, self.K, self.r, self.sigma = n, int(K), float(r), float(sigma)
            pts = pos[self.table]  # [N, S, D]
            d2 = (pts.unsqueeze(2) - pts.unsqueeze(1)).square().sum(-1)
            pair = self.valid.unsqueeze(2) & self.valid.unsqueeze(1)
            pair &= ~torch.eye(SLOTS, dtype=torch.bool, device=pos.device)
            self.weight = torch.where(pair, torch.exp(d2 * (-0.5 / self.sigma**2)), torch.zeros_like(d2))
            lap = torch.diag_embed(self.weight.sum(-1)) - self.weight
            lmax = torch.linalg.eigvalsh(lap)[:, -1] if n else lap.new_zeros(0)
            self.lambda_max = torch.where(lmax > 0, lmax, torch.ones_like(lmax))
            eye = torch.diag_embed(self.valid.to(pos.dtype))
            scaled = 2.0 * lap / self.lambda_max.view(-1, 1, 1) - eye
            terms = [eye, scaled]
            for _ in range(2, self.K):
                terms.append(2.0 * scaled @ terms[-1] - terms[-2])
            stacked = torch.stack(terms[: self.K], -1)  # [N, S, S, K]
            self.cheb = stacked.reshape(n, SLOTS, SLOTS * self.K)
            self.cheb_row_sums = stacked.sum(2)  # [N, S, K]: sum_b T_k[a, b]
            self.num_nodes = int(self.valid.sum())
            local = torch.cumsum(self.valid.reshape(-1), 0).view(n, SLOTS) - 1
            self.row = torch.where(self.valid, local, local[:, :1])  # row of a node in [M, C] lists
        self._union = None

    def union(self):
        """The N neighbourhood graphs as one PyG graph of M nodes: ``(member, owner, edge_index,
        edge_weight)``; node m is point ``member[m]`` in the graph of ``owner[m]``."""
        if self._union is None:
            owner = torch.arange(self.n, device=self.table.device).unsqueeze(1).expand_as(self.table)
            eye = torch.eye(SLOTS, dtype=torch.bool, device=self.table.device)
            pair = self.valid.unsqueeze(2) & self.valid.unsqueeze(1) & ~eye
            i, a, b = pair.nonzero(as_tuple=True)
            edge_index = torch.stack([self.row[i, a], self.row[i, b]])
            self._union = (self.table[self.valid], owner[self.valid], edge_index, self.weight[i, a, b])
        return self._union

    def __repr__(self) -> str:
        return f"{self.__class__.__name__}(points={self.n}, nodes={self.num_nodes}, r={self.r}, sigma={self.sigma})"


class FeatureFusionBlock(nn.Module):
    r"""Feature Fusion Block (thesis Figure 5.3): a neighbourhood graph filter, then a shared MLP.

    On the neighbourhood graph :math:`G_i` of every point (:class:`LocalGraphs`) the graph
    signal is, per node j, the features and the position relative to the centre (local
    coordinates, as PointSIFT groups its neighbours): :math:`u_j = [h_j \Vert p_j - p_i]`.
    The Chebyshev filter of Eq. 5.8-5.10,

    .. math:: u' = \sum_{k=0}^{K-1} T_k(\bar L_i)\, u\, \Theta_k + b, \qquad
              \bar L_i = 2L_i/\lambda_{\max} - I,

    is ``torch_geometric.nn.ChebConv(in + pos_dim, out, K, normalization=None)`` with the
    graph's ``lambda_max`` (its :math:`\Theta_k` matrices generalise Eq. 5.9's scalar
    :math:`\varphi_k` to channels, and absorb Eq. 5.11's :math:`\Omega`); then Eq. 5.11's ReLU,
    the shared MLP ``Linear -> BatchNorm -> ReLU`` of width ``out`` (Algorithm 2's
    "MLP(LS[k])") on every node, and the max over the nodes of :math:`G_i` gives point i's
    feature (the symmetric aggregation of EdgeConv and PointNet++; the thesis says the
    filtered neighbourhood is "combined to obtain the features of each center").

    ``fused=True``: since :math:`\Theta_k` is linear, :math:`u\Theta_k` is projected once per
    point (``[h, p] W_k``) and gathered; one ``bmm`` of ``LocalGraphs.cheb [N, S, S K]`` with
    the ``[N, S K, out]`` projections, less :math:`\sum_k (\sum_b T_k[a, b])\, p_i\Theta_k`
    (the centre's offset, from ``cheb_row_sums``), gives every :math:`u'` (no union graph, no
    per-edge messages). ``fused=False``: ``self.cheb`` on :meth:`LocalGraphs.union`. Same parameters.
    """

    def __init__(self, in_channels: int, out_channels: int, K: int = 3, pos_dim: int = 3):
        super().__init__()
        if int(in_channels) < 1 or int(out_channels) < 1:
            raise ValueError(f"FeatureFusionBlock: in_channels={in_channels}, out_channels={out_channels} must be >= 1")
        if int(K) < 1:
            raise ValueError(f"FeatureFusionBlock: K={K} must be >= 1 (the number of Chebyshev terms)")
        if int(pos_dim) not in (2, 3):
            raise ValueError(f"FeatureFusionBlock: pos_dim={pos_dim} must be 2 or 3, the columns of data.pos")
        self.in_channels, self.out_channels = int(in_channels), int(out_channels)
        self.K, self.pos_dim = int(K), int(pos_dim)
        self.cheb = ChebConv(self.in_channels + self.pos_dim, self.out_channels, self.K, normalization=None)
        self.mlp = shared_mlp([self.out_channels, self.out_channels])

    def filter(self, h: Tensor, pos: Tensor, graphs: LocalGraphs, fused: bool = True) -> Tensor:
        """The Chebyshev filter output :math:`u'` of every node, ``[M, out]`` (rows of ``union``)."""
        if graphs.K != self.K:
            raise ValueError(f"FeatureFusionBlock: LocalGraphs has K={graphs.K}, the block K={self.K}; build it with K")
        if not fused:
            member, owner, edge_index, edge_weight = graphs.union()
            u = torch.cat([h[member], pos[member] - pos[owner]], 1)
            return self.cheb(u, edge_index, edge_weight, batch=owner, lambda_max=graphs.lambda_max)
        weight = torch.stack([lin.weight for lin in self.cheb.lins], 0)  # [K, out, in + pos_dim]
        w_h = weight[:, :, : self.in_channels].reshape(-1, self.in_channels)  # [K out, in]
        w_p = weight[:, :, self.in_channels :].reshape(-1, self.pos_dim)
        at_pos = F.linear(pos, w_p)  # p_j Theta_k (positions), once per point
        proj = F.linear(h, w_h) + at_pos  # [N, K out]: [h_j, p_j] Theta_k
        gathered = proj.index_select(0, graphs.table.view(-1))  # [N S, K out]
        gathered = gathered.view(graphs.n, SLOTS * self.K, self.out_channels)  # (slot b, order k) rows
        # sum_{b,k} T_k[a, b] [h_j, p_j - p_i]_b Theta_k = sum_{b,k} T_k[a, b] [h_j, p_j]_b Theta_k
        #   - sum_k (sum_b T_k[a, b]) p_i Theta_k: the centre's offset once per point, not per node
        out = torch.bmm(graphs.cheb.to(h.dtype), gathered)  # [N, S, out]
        centre = at_pos.view(graphs.n, self.K, self.out_channels)
        out = torch.baddbmm(out, graphs.cheb_row_sums.to(h.dtype), centre, alpha=-1.0)
        out = out[graphs.valid]
        return out + self.cheb.bias if self.cheb.bias is not None else out

    def forward(self, h: Tensor, pos: Tensor, graphs: LocalGraphs, fused: bool = True) -> Tensor:
        """``h [N, in]``, ``pos [N, pos_dim]`` -> ``[N, out]``."""
        if h.dim() != 2 or h.size(1) != self.in_channels:
            raise ValueError(
                f"FeatureFusionBlock: input has shape {tuple(h.shape)}, expected [N, {self.in_channels}]; "
                "set in_channels to the feature width"
            )
        if pos.size(-1) != self.pos_dim:
            raise ValueError(f"FeatureFusionBlock: pos has {pos.size(-1)} columns, pos_dim={self.pos_dim}; set pos_dim")
        # mixed precision (autocast): the block in the weights' float32; in bfloat16 the fused filter's
        # [h_j, p_j] Theta - p_i Theta loses the local coordinates, and the shared MLP's BatchNorm
        # on batch statistics amplifies the rest (tests/test_mixed_precision.py)
        dtype = self.cheb.lins[0].weight.dtype
        with torch.autocast(h.device.type, enabled=False):
            h, pos = h.to(dtype), pos.to(dtype)
            nodes = self.mlp(torch.relu(self.filter(h, pos, graphs, fused)))
            if not fused:
                return global_max_pool(nodes, graphs.union()[1], size=graphs.n)
            rows = nodes.index_select(0, graphs.row.view(-1)).view(graphs.n, SLOTS, -1)
            return rows.amax(1)  # empty slots repeat the centre's row: the max is unchanged

    def extra_repr(self) -> str:
        return f"{self.in_channels}, {self.out_channels}, K={self.K}, pos_dim={self.pos_dim}"


def ffb_parameters(in_channels: int, out_channels: int, K: int = 3, pos_dim: int = 3) -> int:
    """Parameters of one :class:`FeatureFusionBlock`: ``K (in + pos_dim) out + out`` (ChebConv)
    ``+ out^2 + 2 out`` (shared MLP: Linear without bias, BatchNorm affine)."""
    return K * (in_channels + pos_dim) * out_channels + out_channels + out_channels**2 + 2 * out_channels


__all__ = ["FeatureFusionBlock", "LocalGraphs", "ffb_parameters", "SLOTS"]

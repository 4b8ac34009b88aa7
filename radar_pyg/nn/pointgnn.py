r"""Radar-PointGNN [56] for point-wise classification of radar windows.

Svenningsson, Fioranelli and Yarovoy, "Radar-PointGNN: Graph Based Object Recognition for
Unstructured Radar Point-cloud Data" (IEEE RadarConf 2021): Point-GNN (Shi and Rajkumar,
"Point-GNN: Graph Neural Network for 3D Object Detection in a Point Cloud", CVPR 2020) on a
radius graph of radar detections, with velocity, RCS, the age of the detection and a
point-density proxy besides the position (thesis Sec. 5.6.2), adapted here from object
detection to per-point classification (thesis Tables 5.1 - 5.3 score it so).
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import Tensor, nn
from torch.autograd.function import once_differentiable
from torch_geometric.nn import MessagePassing, PointNetConv
from torch_geometric.utils import add_self_loops, remove_self_loops

from radar_pyg.neighbors import radius_graph
from radar_pyg.nn._neighbourhood import _Neighbourhood

__all__ = ["RadarPointGNN", "PointGNNLayer", "plain_mlp"]


def plain_mlp(channels: Sequence[int], last_activation: bool = True) -> nn.Sequential:
    """``Linear -> ReLU`` per layer, no normalisation (Point-GNN's MLPs); with
    ``last_activation=False`` the last layer is a bare ``Linear``."""
    channels = [int(c) for c in channels]
    if len(channels) < 2 or min(channels) < 1:
        raise ValueError(f"plain_mlp: channels={channels} must list >= 2 positive widths (in, ..., out)")
    layers: list[nn.Module] = []
    for i, (c_in, c_out) in enumerate(zip(channels[:-1], channels[1:])):
        layers.append(nn.Linear(c_in, c_out))
        if last_activation or i < len(channels) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class _EdgeMaxLinear(torch.autograd.Function):
    r""":math:`m_i = \max_{j \in N(i)} W \,\mathrm{ReLU}(a_j + u_i) + b` per channel, in blocks of
    neighbour rows (``_Neighbourhood``); the argmax is kept, not the ``[E, H]`` edge values,
    which the backward pass recomputes. Gradients: :math:`\partial m_{ic}` reaches the edge
    :math:`j^*(i, c)` only: :math:`dW = \sum_{i,c} g_{ic}\, e_c h_{ij^*}^\top`,
    :math:`dh_{ij} = \sum_{c:\, j^*(i,c)=j} g_{ic} W_c`, masked by :math:`h_{ij} > 0`, summed
    into :math:`a_j` and :math:`u_i`."""

    @staticmethod
    def forward(ctx, a, u, weight, bias, nbr):
        n, c = a.size(0), weight.size(0)
        u_sorted = u.index_select(0, nbr.order)
        mx, slot = a.new_empty(n, c), torch.empty(n, c, dtype=torch.long, device=a.device)
        for s, e, w in nbr.blocks(max(a.size(1), c), a.element_size()):
            nb = nbr.table[s:e, :w]
            h = torch.relu_(a.index_select(0, nb.reshape(-1)).view(e - s, w, -1) + u_sorted[s:e].unsqueeze(1))
            torch.max(torch.matmul(h, weight.t()), dim=1, out=(mx[s:e], slot[s:e]))
        ctx.save_for_backward(a, u_sorted, weight, slot)
        ctx.nbr = nbr
        out = torch.empty_like(mx).index_copy_(0, nbr.order, mx)
        return out + bias

    @staticmethod
    @once_differentiable
    def backward(ctx, grad):
        a, u_sorted, weight, slot = ctx.saved_tensors
        nbr = ctx.nbr
        g_sorted = grad.index_select(0, nbr.order)
        grad_a, grad_u, grad_w = torch.zeros_like(a), torch.empty_like(u_sorted), torch.zeros_like(weight)
        for s, e, w in nbr.blocks(max(a.size(1), weight.size(0)), a.element_size()):
            nb = nbr.table[s:e, :w]
            h = torch.relu_(a.index_select(0, nb.reshape(-1)).view(e - s, w, -1) + u_sorted[s:e].unsqueeze(1))
            dz = h.new_zeros(e - s, w, weight.size(0)).scatter_(1, slot[s:e].unsqueeze(1), g_sorted[s:e].unsqueeze(1))
            dz, h = dz.view(-1, dz.size(2)), h.view(-1, h.size(2))
            grad_w.addmm_(dz.t(), h)
            dh = torch.mm(dz, weight).mul_(h > 0).view(e - s, w, -1)
            grad_u[s:e] = dh.sum(1)
            grad_a.index_add_(0, nb.reshape(-1), dh.view(-1, dh.size(2)))
        grad_u = torch.empty_like(grad_u).index_copy_(0, nbr.order, grad_u)
        return grad_a, grad_u, grad_w, grad.sum(0), None


class PointGNNLayer(MessagePassing):
    r"""One Point-GNN iteration with auto-registration (Shi and Rajkumar, Eq. 3 and 4):

    .. math::
        \Delta \mathbf{x}_i &= \mathrm{MLP}_h(\mathbf{s}_i) \\
        \mathbf{e}_{ij} &= \mathrm{MLP}_f([\mathbf{x}_j - \mathbf{x}_i + \Delta\mathbf{x}_i,\ \mathbf{s}_j]) \\
        \mathbf{s}'_i &= \mathrm{MLP}_g\big(\max_{j:(i,j)\in E} \mathbf{e}_{ij}\big) + \mathbf{s}_i

    on the graph ``edge_index`` (row 0 = neighbour j, row 1 = centre i) with one self loop per
    point added (Point-GNN's radius graph holds the point itself; a point alone still gets
    :math:`\mathrm{MLP}_f([\Delta \mathbf{x}_i, \mathbf{s}_i])`), max aggregation
    (``aggr="max"``). ``auto_registration=False``: :math:`\Delta \mathbf{x}_i = 0`. The same
    function as ``torch_geometric.nn.PointGNNConv`` (which evaluates :math:`\mathrm{MLP}_h` on
    every edge), checked by ``tests/test_pointgnn.py``. Point-GNN's MLPs (its released
    configuration): :math:`\mathrm{MLP}_h` (64, ``pos_dims``), :math:`\mathrm{MLP}_f` (300, 300)
    with ReLU after each layer, :math:`\mathrm{MLP}_g` (300, ``channels``) with a linear last
    layer, no normalisation. (Its code computes :math:`\mathbf{x}_j - (\mathbf{x}_i +
    \Delta\mathbf{x}_i)`, the paper's formula with :math:`\Delta` negated, which a learned
    :math:`\mathrm{MLP}_h` absorbs; this follows the paper.)

    **Computation** (the same function, cheaper): when :math:`\mathrm{MLP}_f` is ``Linear,
    ReLU, Linear, ReLU`` (the default), its first layer is split by linearity,
    :math:`W[\mathbf{x}_j - \mathbf{x}_i + \Delta\mathbf{x}_i, \mathbf{s}_j] + b = a_j + u_i`
    with :math:`a_j = W_x\mathbf{x}_j + W_s\mathbf{s}_j`, :math:`u_i = W_x(\Delta\mathbf{x}_i -
    \mathbf{x}_i) + b` (per point), and, ReLU being monotone,
    :math:`\max_j \mathrm{ReLU}(z_{ij}) = \mathrm{ReLU}(\max_j z_{ij})`, so the second layer and
    the max run in blocks of neighbour rows that never hold all ``[E, 300]`` edge values
    (:class:`_EdgeMaxLinear`). ``fused=False``, or any other :math:`\mathrm{MLP}_f`, runs the plain
    ``propagate`` (``message`` on every edge, PyG's max aggregation): the reference.
    """

    def __init__(
        self,
        channels: int,
        pos_dims: int = 2,
        edge_channels: Sequence[int] = (300, 300),
        offset_channels: Sequence[int] = (64,),
        auto_registration: bool = True,
        fused: bool = True,
    ):
        super().__init__(aggr="max")
        self.fused = bool(fused)
        self.channels, self.pos_dims = int(channels), int(pos_dims)
        self.auto_registration = bool(auto_registration)
        self.edge_channels = tuple(int(c) for c in edge_channels)
        self.mlp_h = plain_mlp((self.channels, *offset_channels, self.pos_dims), last_activation=False)
        self.mlp_f = plain_mlp((self.pos_dims + self.channels, *self.edge_channels))
        self.mlp_g = plain_mlp((self.edge_channels[-1], self.channels, self.channels), last_activation=False)

    def offsets(self, s: Tensor) -> Tensor:
        """:math:`\\Delta \\mathbf{x} = \\mathrm{MLP}_h(\\mathbf{s})` (zeros without auto-registration)."""
        return self.mlp_h(s) if self.auto_registration else s.new_zeros(s.size(0), self.pos_dims)

    def _fusable(self) -> bool:
        f = self.mlp_f
        if not self.fused:
            return False
        kinds = [type(m) for m in f] if isinstance(f, nn.Sequential) else []
        return kinds == [nn.Linear, nn.ReLU, nn.Linear, nn.ReLU]

    def forward(self, s: Tensor, pos: Tensor, edge_index: Tensor, nbr: _Neighbourhood | None = None) -> Tensor:
        """``s [N, channels]``, ``pos [N, pos_dims]`` -> ``s' [N, channels]``. ``nbr``: the graph as
        prepared by :meth:`neighbourhood` (the model prepares it once for its T iterations)."""
        if s.size(-1) != self.channels or pos.size(-1) != self.pos_dims:
            raise ValueError(
                f"PointGNNLayer: got states of width {s.size(-1)} and positions of {pos.size(-1)}; "
                f"set channels={s.size(-1)} and pos_dims={pos.size(-1)}"
            )
        delta = self.offsets(s)
        if self._fusable():
            lin1, lin2 = self.mlp_f[0], self.mlp_f[2]
            w_x, w_s = lin1.weight[:, : self.pos_dims], lin1.weight[:, self.pos_dims :]
            nbr = nbr if nbr is not None else self.neighbourhood(edge_index, s.size(0))
            dtype = lin1.weight.dtype  # mixed precision (autocast): in the weights' float32, since a_j + u_i
            with torch.autocast(s.device.type, enabled=False):  # cancels to W_x (x_j - x_i + dx_i)
                s_, pos_, delta_ = s.to(dtype), pos.to(dtype), delta.to(dtype)
                a = torch.addmm(torch.mm(s_, w_s.t()), pos_, w_x.t())  # W_x x_j + W_s s_j
                u = torch.addmm(lin1.bias, delta_ - pos_, w_x.t())  # W_x (dx_i - x_i) + b
                agg = torch.relu(_EdgeMaxLinear.apply(a, u, lin2.weight, lin2.bias, nbr))
        else:
            loops = add_self_loops(remove_self_loops(edge_index)[0], num_nodes=s.size(0))[0]
            agg = self.propagate(loops, s=s, pos=pos, delta=delta)
        return self.mlp_g(agg) + s

    @staticmethod
    def neighbourhood(edge_index: Tensor, num_nodes: int) -> _Neighbourhood:
        """The neighbour table of ``edge_index`` plus one self loop per point."""
        return _Neighbourhood.from_edges(edge_index, num_nodes)

    def message(self, s_j: Tensor, pos_j: Tensor, pos_i: Tensor, delta_i: Tensor) -> Tensor:
        return self.mlp_f(torch.cat([pos_j - pos_i + delta_i, s_j], dim=-1))

    def extra_repr(self) -> str:
        return (
            f"channels={self.channels}, pos_dims={self.pos_dims}, edge_channels={self.edge_channels}, "
            f"auto_registration={self.auto_registration}, aggr='max', fused={self.fused}"
        )

    __repr__ = nn.Module.__repr__  # MessagePassing's would hide extra_repr and the three MLPs


def _window_origins(pos: Tensor, batch: Tensor, num_windows: int) -> Tensor:
    """``pos`` minus the first point of its window: every formula here uses differences of
    positions only, so this changes no result, but keeps the split first layer of
    :class:`PointGNNLayer` (``W_x x_j - W_x x_i``) from cancelling large coordinates."""
    counts = torch.bincount(batch, minlength=num_windows)
    first = torch.cumsum(counts, 0) - counts
    return pos - pos.index_select(0, first.index_select(0, batch))


class RadarPointGNN(nn.Module):
    r"""Radar-PointGNN (Svenningsson et al.): Point-GNN on radar detections, per-point logits ``[N, C]``.

    1. **Vertex state** (Point-GNN's set pooling, every detection a vertex):
       :math:`\mathbf{s}^0_i = \mathrm{MLP}_{out}\big(\max_{j\in N_0(i)}
       \mathrm{MLP}_{pt}([\mathbf{f}_j,\ \mathbf{x}_j - \mathbf{x}_i])\big)`
       (``torch_geometric.nn.PointNetConv``), :math:`\mathbf{f}` = ``data.x``,
       :math:`N_0(i)` = the 1 m radius graph ``data.edge_index`` (thesis Eq. 5.2) and i itself;
       widths ``point_channels`` (32, 64, 128, 300) and ``state_channels`` (300, 300).
    2. **T = ``iterations``** (3) :class:`PointGNNLayer` iterations with auto-registration and
       max aggregation on the graph ``radius`` (``None``: ``data.edge_index``, else a radius
       graph of ``pos`` built with :func:`radar_pyg.neighbors.radius_graph`, at most
       ``max_neighbors`` nearest), each with its own weights.
    3. **Head**, per point: ``head_channels`` (64) with ReLU and a linear classifier to
       ``num_classes`` logits (Point-GNN's classification branch).

    Geometry: ``x`` = the first ``pos_dims`` columns of ``data.pos`` (metres; 2 = the ground
    plane); features: ``data.x``, the preset ``"pointgnn"`` = (x, y, v, rcs, time, deg).

    **Where it comes from.** Thesis (Sec. 5.6.2, Tables 5.1-5.3): Radar-PointGNN is Point-GNN
    on radar point clouds with velocity, RCS, the age of the measurement and a point-density
    proxy as features, scored point-wise like every method of the tables. Point-GNN (paper and
    released configuration ``car_auto_T3``): T = 3, auto-registration, max aggregation, the
    MLP widths above, a 1 m radius for the vertex-state pooling, no normalisation, the
    classification head (64). **Adapted from detection to classification** (inferred, the
    thesis gives no detail): no voxel down-sampling, so every detection is a vertex and is
    classified (radar windows hold a few thousand points, not 10^5); no box-regression
    branches, box encoding, NMS or L1 weight penalty, and the loss is PointClassifier's
    class-weighted cross-entropy over every point with STATIC / None as the background class;
    the GNN graph is the 1 m radius graph (Point-GNN: 4 m between 0.8 m voxels, far denser
    than a radar window); ``pos_dims=2`` (flat radar) makes the offsets 2-D; "time" (s
    before the window's last scan, <= 0) is the detection's age and the 1 m neighbour count
    ``deg`` the density proxy.

    Parameter count (defaults) = 1,392,674 + 32 * in_channels + 65 * num_classes, e.g.
    1,393,256 for ``in_channels=6, num_classes=6`` (checked by ``tests/test_pointgnn.py``).
    """

    def __init__(
        self,
        in_channels: int,
        num_classes: int,
        point_channels: Sequence[int] = (32, 64, 128, 300),
        state_channels: Sequence[int] = (300, 300),
        edge_channels: Sequence[int] = (300, 300),
        offset_channels: Sequence[int] = (64,),
        iterations: int = 3,
        head_channels: Sequence[int] = (64,),
        pos_dims: int = 2,
        radius: float | None = None,
        max_neighbors: int | None = None,
        auto_registration: bool = True,
        fused: bool = True,
    ):
        super().__init__()
        if int(in_channels) < 1 or int(num_classes) < 2:
            raise ValueError(
                f"RadarPointGNN: in_channels={in_channels} must be >= 1 and num_classes={num_classes} >= 2"
            )
        if int(iterations) < 0:
            raise ValueError(f"RadarPointGNN: iterations={iterations} must be >= 0 (T of Point-GNN)")
        if int(pos_dims) not in (2, 3):
            raise ValueError(f"RadarPointGNN: pos_dims={pos_dims} must be 2 (x, y) or 3 (x, y, z)")
        if radius is not None and not float(radius) > 0:
            raise ValueError(f"RadarPointGNN: radius={radius} must be > 0 metres, or None for data.edge_index")
        if not point_channels or not state_channels:
            raise ValueError("RadarPointGNN: point_channels and state_channels must list at least one width each")
        self.in_channels, self.num_classes = int(in_channels), int(num_classes)
        self.pos_dims, self.iterations = int(pos_dims), int(iterations)
        self.radius = None if radius is None else float(radius)
        self.max_neighbors = None if max_neighbors is None else int(max_neighbors)
        width = int(state_channels[-1])
        self.init = PointNetConv(
            local_nn=plain_mlp((self.in_channels + self.pos_dims, *point_channels)),
            global_nn=plain_mlp((int(point_channels[-1]), *state_channels)),
            add_self_loops=True,
        )
        self.layers = nn.ModuleList(
            PointGNNLayer(width, self.pos_dims, edge_channels, offset_channels, auto_registration, fused)
            for _ in range(self.iterations)
        )
        self.head_channels = tuple(int(c) for c in head_channels)
        self.head = plain_mlp((width, *self.head_channels)) if self.head_channels else nn.Identity()
        self.classifier = nn.Linear(self.head_channels[-1] if self.head_channels else width, self.num_classes)

    def forward(self, data) -> Tensor:
        """``data`` (a PyG ``Batch`` or ``Data``) -> per-point logits ``[N, num_classes]``."""
        x, pos = getattr(data, "x", None), getattr(data, "pos", None)
        if x is None:
            raise ValueError("RadarPointGNN: the batch has no x; add the AssembleFeatures transform to build data.x")
        if x.dim() != 2 or x.size(1) != self.in_channels:
            raise ValueError(
                f"RadarPointGNN: data.x has shape {tuple(x.shape)}, expected [N, {self.in_channels}]; "
                "set in_channels to the feature width"
            )
        if pos is None or pos.dim() != 2 or pos.size(0) != x.size(0) or pos.size(1) < self.pos_dims:
            raise ValueError(f"RadarPointGNN: data.pos must be [N, >= {self.pos_dims}] beside data.x; set pos_dims")
        edge_index = getattr(data, "edge_index", None)
        if edge_index is None:
            raise ValueError(
                "RadarPointGNN: the batch has no edge_index; the data module's RadiusGraph transform adds it"
            )
        batch = getattr(data, "batch", None)
        if batch is None:
            batch = torch.zeros(x.size(0), dtype=torch.long, device=x.device)
        num_windows = int(getattr(data, "num_graphs", 1) or 1)
        x = x.float()
        pos = _window_origins(pos[:, : self.pos_dims].to(x.dtype), batch, num_windows)
        s = self.init(x, pos, edge_index)
        if self.layers:
            graph = edge_index
            if self.radius is not None:
                graph = radius_graph(pos, self.radius, batch, max_num_neighbors=self.max_neighbors)
            nbr = PointGNNLayer.neighbourhood(graph, x.size(0))
            for layer in self.layers:
                s = layer(s, pos, graph, nbr)
        return self.classifier(self.head(s))

    def extra_repr(self) -> str:
        return (
            f"in_channels={self.in_channels}, num_classes={self.num_classes}, iterations={self.iterations}, "
            f"pos_dims={self.pos_dims}, radius={self.radius}, max_neighbors={self.max_neighbors}"
        )

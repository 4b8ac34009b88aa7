"""Building blocks shared by the point-wise models of :mod:`radar_pyg.nn`.

- :func:`shared_mlp` — a point-wise ("shared") MLP: ``Linear -> BatchNorm1d -> ReLU
  [-> Dropout]`` per layer, applied identically to every point (or edge).
- :class:`EdgeConvLayer` — one EdgeConv (thesis Eq. 5.7) on a given graph, or on a kNN
  graph recomputed in the layer's input feature space (the *dynamic* graph of DGCNN).

The EdgeConv is computed without a Linear on every edge (see :class:`EdgeConvLayer`);
its results equal ``torch_geometric.nn.EdgeConv`` with the same weights (checked by
``tests/test_models.py``). Its feature-space kNN is :func:`radar_pyg.neighbors.knn_table`;
the padded neighbour table it visits is :mod:`radar_pyg.nn._neighbourhood`.
"""

from __future__ import annotations

from typing import Optional, Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.nn import EdgeConv
from torch_geometric.utils import add_remaining_self_loops, scatter

from radar_pyg.neighbors import knn_table
from radar_pyg.nn._neighbourhood import _Neighbourhood


def shared_mlp(channels: Sequence[int], dropout: float = 0.0, last_activation: bool = True) -> nn.Sequential:
    """Point-wise MLP ``channels[0] -> channels[1] -> ... -> channels[-1]``.

    Every layer is ``Linear -> BatchNorm1d -> ReLU`` followed by ``Dropout(dropout)``
    when ``dropout > 0``; with ``last_activation=False`` the last layer is a bare
    ``Linear`` (a classifier). Acts on ``[*, channels[0]]`` rows independently.
    """
    channels = [int(c) for c in channels]
    if len(channels) < 2 or min(channels) < 1:
        raise ValueError(f"shared_mlp: channels={channels} must list >= 2 positive widths (in, ..., out)")
    layers: list[nn.Module] = []
    for i, (c_in, c_out) in enumerate(zip(channels[:-1], channels[1:])):
        is_last = i == len(channels) - 2
        if is_last and not last_activation:
            layers.append(nn.Linear(c_in, c_out))
            break
        layers.append(nn.Linear(c_in, c_out, bias=False))  # BatchNorm carries the bias
        layers += [nn.BatchNorm1d(c_out), nn.ReLU()]
        if dropout > 0:
            layers.append(nn.Dropout(dropout))
    return nn.Sequential(*layers)


class _EdgeMoments(torch.autograd.Function):
    r"""Mean and biased variance of :math:`e_{ij} = a_i + b_j` over the E edges, precomputed
    (values), with the exact gradients :math:`\partial\mu/\partial a_i = d_i/E`,
    :math:`\partial\mu/\partial b_j = c_j/E`,
    :math:`\partial\sigma^2/\partial a_i = \tfrac2E\sum_{j\in N(i)}(e_{ij}-\mu)`,
    :math:`\partial\sigma^2/\partial b_j = \tfrac2E\sum_{i:\,j\in N(i)}(e_{ij}-\mu)`
    (sums by sparse products with the adjacency)."""

    @staticmethod
    def forward(ctx, a, b, mean, var, nbr):
        ctx.nbr = nbr
        ctx.save_for_backward(a, b, mean)
        return mean.clone(), var.clone()

    @staticmethod
    def backward(ctx, g_mean, g_var):
        a, b, mean = ctx.saved_tensors
        nbr, e = ctx.nbr, float(ctx.nbr.num_edges)
        deg, cnt = (t.to(a.dtype).unsqueeze(1) for t in (nbr.deg, nbr.cnt))
        grad_a = grad_b = None
        if ctx.needs_input_grad[0]:
            dev_sum = deg * (a - mean) + nbr.matrix(False, b.dtype) @ b
            grad_a = (g_mean * deg + 2.0 * g_var * dev_sum) / e
        if ctx.needs_input_grad[1]:
            dev_sum = nbr.matrix(True, a.dtype) @ a + cnt * (b - mean)
            grad_b = (g_mean * cnt + 2.0 * g_var * dev_sum) / e
        return grad_a, grad_b, None, None, None


def _fused_edge_conv(
    x: Tensor, lin: nn.Linear, bn: nn.BatchNorm1d, nbr: _Neighbourhood, offset_scale: Optional[Tensor] = None
) -> Tensor:
    r"""``Linear -> BatchNorm1d -> ReLU`` on every edge message ``[x_i, D (x_j - x_i)]``
    (``D = diag(offset_scale)``, the identity when None), max over N(i), computed per point:
    see :class:`EdgeConvLayer`. Under mixed precision (autocast) it runs in the weights' dtype
    (float32): :math:`a_i + b_j` cancels to :math:`\phi p_i + \theta (p_j - p_i)`, whose offset
    term bfloat16's three digits of :math:`a_i` and :math:`b_j` would lose; the sparse products
    of the edge statistics have no bfloat16 kernel, and BatchNorm keeps its statistics in float32."""
    with torch.autocast(x.device.type, enabled=False):
        return _fused_edge_conv_impl(x.to(lin.weight.dtype), lin, bn, nbr, offset_scale)


def _fused_edge_conv_impl(
    x: Tensor, lin: nn.Linear, bn: nn.BatchNorm1d, nbr: _Neighbourhood, offset_scale: Optional[Tensor]
) -> Tensor:
    """The computation of :func:`_fused_edge_conv`, in the dtype of ``x`` and the weights."""
    c_in = x.size(1)
    w_phi, w_theta = lin.weight[:, :c_in], lin.weight[:, c_in:]
    if offset_scale is not None:  # theta D (p_j - p_i) = (theta D) (p_j - p_i)
        w_theta = w_theta * offset_scale
    a = F.linear(x, w_phi - w_theta, lin.bias)  # (phi - theta) x_i (+ bias)
    b = F.linear(x, w_theta)  # theta x_j
    gamma = bn.weight if bn.affine else torch.ones_like(b[0])
    beta = bn.bias if bn.affine else torch.zeros_like(b[0])
    sign = torch.where(gamma.detach() < 0, -1.0, 1.0).to(b.dtype)
    batch_stats = bn.training or bn.running_mean is None
    need_index = torch.is_grad_enabled() and b.requires_grad
    with torch.no_grad():
        a_, b_ = a.detach(), b.detach()
        mean = shift = None
        if batch_stats:
            e = nbr.num_edges
            if e < 2:
                raise ValueError("EdgeConvLayer: BatchNorm in training needs more than 1 edge")
            mean = (nbr.deg.to(a_.dtype) @ a_ + nbr.cnt.to(b_.dtype) @ b_) / e
            shift = (a_ - mean) * sign
        mx, arg, sq = nbr.neighbour_max(b_ * sign, shift, need_index)
    if batch_stats:
        mean, var = _EdgeMoments.apply(a, b, mean, sq / nbr.num_edges, nbr)
        if bn.training and bn.track_running_stats:
            with torch.no_grad():
                bn.num_batches_tracked.add_(1)
                m = bn.momentum if bn.momentum is not None else 1.0 / float(bn.num_batches_tracked)
                bn.running_mean.mul_(1 - m).add_(mean.detach(), alpha=m)
                bn.running_var.mul_(1 - m).add_(var.detach() * (e / (e - 1)), alpha=m)
    else:
        mean, var = bn.running_mean, bn.running_var
    chosen = b.gather(0, arg) if arg is not None else mx * sign  # b_{j*}: max of sign * b
    scale = gamma * torch.rsqrt(var + bn.eps)
    return torch.relu((a + chosen - mean) * scale + beta)


def _recheck_offset_scale(module: "EdgeConvLayer", _incompatible_keys) -> None:
    """Load-state-dict post hook (module level: picklable): read ``offset_scale_set`` again."""
    module._scale_checked = False


class EdgeConvLayer(nn.Module):
    r"""EdgeConv with the edge function of thesis Eq. 5.7 and max aggregation.

    .. math::
        \mathbf{p}'_i = \max_{j:(i,j)\in\mathcal{E}}
        \mathrm{ReLU}\big(\boldsymbol\theta\cdot(\mathbf{p}_j-\mathbf{p}_i)
        + \boldsymbol\phi\cdot\mathbf{p}_i\big)            \qquad (5.7)

    i.e. :math:`h_\Theta(\mathbf{p}_i, \mathbf{p}_j-\mathbf{p}_i)` with
    :math:`h_\Theta` = ``Linear(2F, F') -> BatchNorm -> ReLU`` (the linear map of the
    concatenation ``[p_i, p_j - p_i]`` *is* :math:`\phi p_i + \theta (p_j - p_i)`); the
    weights live in ``self.conv``, a :class:`torch_geometric.nn.EdgeConv` (``aggr="max"``).

    **Computation** (same results as ``self.conv``, BatchNorm statistics over all edges):
    :math:`e_{ij} = (\phi-\theta)p_i + \theta p_j = a_i + b_j`, so the two projections
    ``a, b [N, F']`` are computed once per point instead of a Linear on every edge. With
    :math:`s = \gamma/\sqrt{\sigma^2+\epsilon}` (per channel) BatchNorm-ReLU is monotone in
    :math:`e` (increasing where :math:`\gamma \ge 0`), hence
    :math:`\max_j \mathrm{ReLU}(s(e_{ij}-\mu)+\beta) = \mathrm{ReLU}(s(a_i + b_{j^*}-\mu)+\beta)`
    with :math:`j^* = \operatorname{arg\,max}_{j\in N(i)} \operatorname{sign}(\gamma)\,b_j`:
    only the per-edge max of ``b`` is needed. In training, :math:`\mu, \sigma^2` are the
    mean and biased variance of :math:`e_{ij}` over all edges (running statistics updated
    as ``BatchNorm1d`` does, unbiased); in eval, the running ones.

    The graph, per call:

    - ``graph="given"``: the ``edge_index`` passed in (e.g. the radius graph of the
      RadiusGraph transform, Eq. 5.2). Self loops are added, so a point with no
      neighbour within the radius still gets :math:`h(\mathbf{p}_i, 0)` instead of the
      empty-max value 0.
    - ``graph="knn"``: the ``k`` nearest neighbours of each point **in the input
      feature space of this layer** (the dynamic graph of DGCNN, recomputed at every
      forward), within its own window (``batch``); the point itself is one of its
      ``k`` neighbours, as in Wang et al. A window with fewer than ``k`` points
      gives each point all points of its window.
    - ``graph="knn_pos"``: the same kNN on ``pos`` instead of the features.

    The kNN is :func:`radar_pyg.neighbors.knn_table`: exact, dense per window, no
    torch-cluster needed.

    **Offset normalisation** (``offset_norm=True``): the edge function reads
    :math:`\theta\cdot D(\mathbf{p}_j-\mathbf{p}_i)`, :math:`D = \mathrm{diag}(1/r_c)`,
    :math:`r_c = \sqrt{\tfrac1{|E'|}\sum_{(i,j)\in E'} (p_{jc}-p_{ic})^2}` the RMS offset of
    column c over the edges :math:`E'` (no self loops) of the **first training batch** (a
    data-dependent initialisation; summed over the processes of a distributed run), then
    fixed (buffer ``offset_scale``, in checkpoints; 1 where :math:`r_c = 0`; all ones before
    it: plain Eq. 5.7). It is Eq. 5.7 with :math:`\theta' = \theta D`: the same function
    class, reparameterised (the offsets' share of the BatchNorm input and their Adam steps
    scale with :math:`1/r_c`). Why: on standardised features a 1 m radius graph's position
    offsets are far smaller than the positions (docs/learning.md, "Offsets at their own scale").
    """

    def __init__(self, in_channels: int, out_channels: int, graph: str = "knn", k: int = 20, offset_norm: bool = False):
        super().__init__()
        if graph not in ("given", "knn", "knn_pos"):
            raise ValueError(f"EdgeConvLayer: graph={graph!r} must be 'given', 'knn' or 'knn_pos'")
        if graph != "given" and int(k) < 1:
            raise ValueError(f"EdgeConvLayer: k={k} must be >= 1")
        if not isinstance(offset_norm, bool):
            raise ValueError(f"EdgeConvLayer: offset_norm={offset_norm!r} must be true or false")
        self.in_channels, self.out_channels = int(in_channels), int(out_channels)
        self.graph, self.k, self.offset_norm = graph, int(k), bool(offset_norm)
        self.conv = EdgeConv(shared_mlp([2 * self.in_channels, self.out_channels]), aggr="max")
        self._scale_checked = False  # offset_scale_set read once (a device sync), again after a load
        if self.offset_norm:
            self.register_buffer("offset_scale", torch.ones(self.in_channels))
            self.register_buffer("offset_scale_set", torch.zeros((), dtype=torch.bool))
            self.register_load_state_dict_post_hook(_recheck_offset_scale)

    @torch.no_grad()
    def _set_offset_scale(self, x: Tensor, nbr: _Neighbourhood) -> None:
        """``offset_scale = 1 / RMS(p_j - p_i)`` per column over the real edges (class docstring)."""
        src, tgt = nbr.edges()
        keep = src != tgt
        d = x.index_select(0, src[keep]) - x.index_select(0, tgt[keep])
        stats = torch.cat([d.double().square().sum(0), d.new_tensor([d.size(0)], dtype=torch.float64)])
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            torch.distributed.all_reduce(stats)
        rms = (stats[:-1] / stats[-1].clamp_min(1)).sqrt()
        scale = torch.where(rms > 1e-12, 1.0 / rms.clamp_min(1e-12), torch.ones_like(rms))
        self.offset_scale.copy_(scale.to(self.offset_scale.dtype))
        self.offset_scale_set.fill_(True)

    def _neighbourhood(self, x, batch, edge_index=None, pos=None, num_windows=None):
        if self.graph == "given":
            if edge_index is None:
                raise ValueError(
                    "EdgeConvLayer(graph='given'): the batch has no edge_index; "
                    "add the RadiusGraph transform or use first_graph='knn'"
                )
            return _Neighbourhood.from_edges(edge_index, x.size(0))
        space = x if self.graph == "knn" else pos
        if space is None:
            raise ValueError("EdgeConvLayer(graph='knn_pos'): the batch has no pos")
        return _Neighbourhood.from_knn(*knn_table(space, self.k, batch, num_windows))

    def build_graph(
        self, x: Tensor, batch: Tensor, edge_index: Tensor | None = None, pos: Tensor | None = None
    ) -> Tensor:
        """The ``[2, E]`` graph (row = source j, col = target i) this layer convolves on."""
        if self.graph == "given":
            if edge_index is None:
                self._neighbourhood(x, batch)  # raises the one-line error
            return add_remaining_self_loops(edge_index, num_nodes=x.size(0))[0]
        return torch.stack(self._neighbourhood(x, batch, pos=pos).edges())

    def forward(
        self,
        x: Tensor,
        batch: Tensor,
        edge_index: Tensor | None = None,
        pos: Tensor | None = None,
        num_windows: int | None = None,
    ) -> Tensor:
        """``x [N, in] -> [N, out]`` (``num_windows``: the batch size, if known)."""
        if x.size(-1) != self.in_channels:
            raise ValueError(
                f"EdgeConvLayer: input has {x.size(-1)} features, layer expects "
                f"{self.in_channels}; set in_channels to the width of data.x"
            )
        mlp = self.conv.nn
        nbr = self._neighbourhood(x, batch, edge_index, pos, num_windows)
        scale = None
        if self.offset_norm:
            if self.training and not self._scale_checked:
                if not bool(self.offset_scale_set):
                    self._set_offset_scale(x.detach(), nbr)
                self._scale_checked = True
            scale = self.offset_scale
        if (
            isinstance(mlp, nn.Sequential)
            and len(mlp) == 3
            and isinstance(mlp[0], nn.Linear)
            and isinstance(mlp[1], nn.BatchNorm1d)
            and isinstance(mlp[2], nn.ReLU)
        ):
            return _fused_edge_conv(x, mlp[0], mlp[1], nbr, scale)
        return self.reference(x, torch.stack(nbr.edges()))  # a replaced MLP: per-edge

    def reference(self, x: Tensor, edge_index: Tensor) -> Tensor:
        """The per-edge computation on ``edge_index`` (``[2, E]``, row 0 = j, row 1 = i, self loops
        as given): ``self.conv`` (PyG's EdgeConv) itself, or with ``offset_norm`` its MLP on
        ``[x_i, D (x_j - x_i)]`` max-aggregated per target (the current ``offset_scale``)."""
        if not self.offset_norm:
            return self.conv(x, edge_index)
        src, tgt = edge_index
        msg = self.conv.nn(torch.cat([x[tgt], (x[src] - x[tgt]) * self.offset_scale], dim=1))
        return scatter(msg, tgt, dim=0, dim_size=x.size(0), reduce="max")

    def extra_repr(self) -> str:
        norm = ", offset_norm=True" if self.offset_norm else ""
        return f"{self.in_channels}, {self.out_channels}, graph={self.graph!r}, k={self.k}{norm}"


__all__ = ["shared_mlp", "EdgeConvLayer"]

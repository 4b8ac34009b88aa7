"""RadGT: graph and Transformer-based radar point cloud segmentation (thesis Sec. 5.7, Figure 5.11).

The Feature Alignment Block (:class:`FeatureAlignmentBlock`), the Graph Feature Space Module
(three :class:`~radar_pyg.nn.feature_fusion.FeatureFusionBlock`), the Transformer module
(four :class:`~radar_pyg.nn.attention.OffsetAttention` blocks, MA-Pool) and the switches of the
ablation of thesis Table 5.4 (``gfsm``, ``tsm``).
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import Tensor, nn
from torch_geometric.nn import global_max_pool, global_mean_pool

from radar_pyg._neighbor_octants import PARTITIONS
from radar_pyg.nn.attention import ATTENTION_GRAPHS, OffsetAttention
from radar_pyg.nn.blocks import EdgeConvLayer, shared_mlp
from radar_pyg.nn.dgcnn import _equal_windows, classify, read_batch
from radar_pyg.nn.feature_fusion import FeatureFusionBlock, LocalGraphs


def _pool(values: Tensor, batch: Tensor, num_windows: int, n: int | None, how: str) -> Tensor:
    """Per-window max or mean ``[B, C]`` of ``values [N, C]`` (a view when the windows are equal)."""
    if n is not None:
        view = values.view(num_windows, n, -1)
        return view.amax(1) if how == "max" else view.mean(1)
    return (global_max_pool if how == "max" else global_mean_pool)(values, batch, size=num_windows)


def _edge_conv(layer: EdgeConvLayer, h: Tensor, batch: Tensor, num_windows: int, edge_index, pos, fused: bool):
    """``layer`` fused (its default) or per edge on its graph (:meth:`EdgeConvLayer.reference`: the plain
    ``torch_geometric.nn.EdgeConv``, with ``offset_norm`` its MLP on the scaled offsets)."""
    if fused:
        return layer(h, batch, edge_index=edge_index, pos=pos, num_windows=num_windows)
    return layer.reference(h, layer.build_graph(h.detach(), batch, edge_index, pos))


class FeatureAlignmentBlock(nn.Module):
    r"""Feature Alignment Block: the input features aligned by a per-window learned matrix.

    .. math:: x'_i = x_i A_{b(i)},\qquad A_b = I + \mathrm{FC}\big(\max_{i\in b}
              \mathrm{MLP}(\mathrm{EdgeConv}(x)_i)\big) \in \mathbb{R}^{F\times F}

    The thesis says only that the FAB "produces enhanced point cloud data and derives features
    from the graphs" RadGT first builds, and its first Feature Fusion Block takes 8 channels
    (Sec. 5.7.4.1: (8, 64)), the width of :math:`F_e`. The design chosen: the feature
    alignment network of PointNet (Qi et al. 2017, "joint alignment network": a matrix
    predicted per cloud and applied to every point's features) with the graph-based
    estimator of DGCNN's spatial transform (Wang et al. 2019: an EdgeConv before the shared
    MLP and the max pooling): an EdgeConv (Eq. 5.7) on the 1 m radius graph
    (``data.edge_index``) to 64, a shared MLP to 128, the max over the window, a
    fully connected 128 -> 64 -> F x F. It keeps the width F (so the GFSM's (8, 64) holds), it
    reads the graph, and it starts as the identity (the last layer zero, as PointNet and
    DGCNN initialise it), so the untrained block passes :math:`F_e` unchanged. The fully
    connected layers have no BatchNorm (one row per window: a batch of 1 window must train).
    PointNet's orthogonality regulariser is left out (the thesis names no extra loss).
    """

    def __init__(
        self,
        channels: int,
        edge_channels: int = 64,
        mlp_channels: int = 128,
        fc_channels: int = 64,
        offset_norm: bool = False,
    ):
        super().__init__()
        if int(channels) < 1:
            raise ValueError(f"FeatureAlignmentBlock: channels={channels} must be >= 1")
        self.channels, self.widths = int(channels), (int(edge_channels), int(mlp_channels), int(fc_channels))
        self.edge = EdgeConvLayer(self.channels, int(edge_channels), graph="given", offset_norm=offset_norm)
        self.mlp = shared_mlp([int(edge_channels), int(mlp_channels)])
        self.fc = nn.Sequential(nn.Linear(int(mlp_channels), int(fc_channels)), nn.ReLU())
        self.transform = nn.Linear(int(fc_channels), self.channels**2)
        nn.init.zeros_(self.transform.weight)
        nn.init.zeros_(self.transform.bias)

    def matrices(self, x, batch, num_windows, edge_index, n=None, fused=True) -> Tensor:
        """The alignment matrices :math:`A_b` ``[B, F, F]``."""
        h = self.mlp(_edge_conv(self.edge, x, batch, num_windows, edge_index, None, fused))
        delta = self.transform(self.fc(_pool(h, batch, num_windows, n, "max")))
        eye = torch.eye(self.channels, dtype=x.dtype, device=x.device)
        return eye + delta.view(-1, self.channels, self.channels).to(x.dtype)  # I + delta in x's dtype

    def forward(self, x, batch, num_windows, edge_index, n=None, fused=True) -> Tensor:
        """``x [N, F] -> x' [N, F]``."""
        if edge_index is None:
            raise ValueError("FeatureAlignmentBlock: the batch has no edge_index; add the RadiusGraph transform")
        a = self.matrices(x, batch, num_windows, edge_index, n, fused)
        # mixed precision (autocast): x A_b in the input's float32; in bfloat16 the product, ~x
        # while A_b ~ I, would round every feature to three digits (a standardised position of 5
        # to ~0.02, 0.4 m on sim-default), and the Feature Fusion Blocks' graph filters take
        # neighbour differences of them (L h = D h - W h over 1 m); tests/test_mixed_precision.py
        with torch.autocast(x.device.type, enabled=False):
            a = a.to(x.dtype)
            if n is not None:
                return torch.bmm(x.view(num_windows, n, -1), a).view_as(x)
            return torch.bmm(x.unsqueeze(1), a.index_select(0, batch)).squeeze(1)

    def extra_repr(self) -> str:
        edge, mlp, fc = self.widths
        return f"channels={self.channels}, edge_channels={edge}, mlp_channels={mlp}, fc_channels={fc}"


class RadGT(nn.Module):
    r"""RadGT (thesis Sec. 5.7.3, Figure 5.11) for per-point classification: ``Batch -> logits [N, C]``.

    With both modules on (``gfsm=True, tsm=True``):

    1. **FAB** (:class:`FeatureAlignmentBlock`): :math:`F_e` aligned per window.
    2. **GFSM**: three Feature Fusion Blocks of widths ``gfsm_channels`` = (64, 64, 128)
       (Sec. 5.7.4.1: (8, 64), (64, 64), (64, 128)) on the PointSIFT neighbourhoods, as in
       :class:`~radar_pyg.nn.pointngcnn.PointNGCNN`; :math:`F_g = [h^{(1)} \Vert h^{(2)} \Vert
       h^{(3)}]`, the module's concatenated output (256).
    3. **TSM**: :math:`F_{g'} = \mathrm{LBR}(F_g)` of width 128 ("derived from the concatenated
       output of the GFSM", Sec. 5.7.3.2; PCT's embedding before its attention), then four
       offset-attention blocks of width ``attention_channels`` = 128 (Sec. 5.7.4.1: (128, 128);
       Eq. 5.1-5.4), each fed the previous one's :math:`F_o`.
    4. :math:`z_i = [F_{o,1} \Vert \dots \Vert F_{o,4} \Vert F_g]_i`, and MA-Pool of the last
       block, :math:`g_b = [\max_{i\in b} F_{o,4,i} \Vert \mathrm{mean}_{i\in b} F_{o,4,i}]`
       (Sec. 5.7.3.2: "on the output of the last SA block"), copied to every point:
       :math:`[z_i \Vert g_{b(i)}]`.
    5. "Convolution and dropout layers": a shared MLP ``head_channels`` = (512, 256) with
       Dropout(0.5) (the head of RADAR-DGCNN, Sec. 5.6.6.1; the thesis gives no widths for
       RadGT), a per-point linear classifier.

    **The ablation of Table 5.4.** Row 1 is "RADAR-DGCNN as the baseline"; the other rows add
    "the modules alongside the baseline". Concretely:

    - ``gfsm=False`` replaces FAB + GFSM by RADAR-DGCNN's EdgeConv module (EdgeConv on the radius
      graph, then on dynamic kNN graphs, ``k``, widths ``dgcnn_channels`` = (128, 128, 64):
      :class:`~radar_pyg.nn.dgcnn.DGCNN`'s), whose concatenated output (320) is :math:`F_g`;
    - ``tsm=False`` removes the Transformer module, MA-Pool included: :math:`z_i = F_{g,i}` and
      the global descriptor is RADAR-DGCNN's, :math:`\max_{i\in b} F_{g,i}`;
    - so ``gfsm=False, tsm=False`` **is** RADAR-DGCNN: the modules and parameter names of
      ``DGCNN(in_channels, num_classes)``, whose state dict it loads and whose logits it
      gives (``tests/test_radgt.py``); ``gfsm=True, tsm=False`` is RADAR-PointNGCNN plus the
      FAB; ``gfsm=False, tsm=True`` is RADAR-DGCNN with the Transformer module.

    Parameters (``in_channels=8, num_classes=6``): 944,902 (FAB 22,016, GFSM 66,048, TSM
    198,400, head 658,438); ``gfsm=False`` 949,638, ``tsm=False`` 484,358, both off 513,670
    (= ``DGCNN(8, 6)``); ``tests/test_radgt.py`` derives each from the layer sizes.

    **Offset normalisation** (``offset_norm``, off by default): the EdgeConv on the radius
    graph (the FAB's, or with ``gfsm=False`` the first of RADAR-DGCNN's) reads its offsets at
    their own scale, as ``DGCNN(offset_norm=True)``
    (:class:`~radar_pyg.nn.blocks.EdgeConvLayer`); both switches off with ``offset_norm`` is
    ``DGCNN(offset_norm=True)``.

    **Attention graph** (``attention_graph``): ``"complete"`` (default, the thesis's global
    attention; dense ``[n, n]`` per window), ``"radius"`` (``data.edge_index`` + self-loops)
    or ``"knn"`` (``attention_k`` nearest in ``pos``): local attention for windows whose
    :math:`n^2` matrices do not fit.

    **Computation** (``fused``): True (default) runs the fused EdgeConv, the batched Chebyshev
    product of the FFBs and the dense per-window attention; False runs the same weights the
    plain PyG way (``torch_geometric.nn.EdgeConv``, ``ChebConv`` on the union of the
    neighbourhood graphs, the message passing over the complete graph's :math:`n^2` edges);
    the two agree (``tests/test_radgt.py``). Reads ``data.x``, ``data.pos``, ``data.batch``,
    ``data.edge_index``. The thesis implementation was TensorFlow 1.15 (Sec. 5.7.4.1).
    """

    def __init__(
        self,
        in_channels: int,
        num_classes: int,
        gfsm: bool = True,
        tsm: bool = True,
        gfsm_channels: Sequence[int] = (64, 64, 128),
        K: int = 3,
        radius: float = 1.0,
        sigma: float = 0.5,
        partition: str = "auto",
        pos_dim: int = 3,
        dgcnn_channels: Sequence[int] = (128, 128, 64),
        k: int = 20,
        attention_channels: int = 128,
        attention_blocks: int = 4,
        attention_graph: str = "complete",
        attention_k: int = 16,
        head_channels: Sequence[int] = (512, 256),
        dropout: float = 0.5,
        fused: bool = True,
        offset_norm: bool = False,
    ):
        super().__init__()
        if int(in_channels) < 1 or int(num_classes) < 2:
            raise ValueError(f"RadGT: in_channels={in_channels} must be >= 1 and num_classes={num_classes} >= 2")
        if not isinstance(gfsm, bool) or not isinstance(tsm, bool) or not isinstance(offset_norm, bool):
            raise ValueError(f"RadGT: gfsm={gfsm!r}, tsm={tsm!r} and offset_norm={offset_norm!r} must be true or false")
        if partition not in PARTITIONS:
            raise ValueError(f"RadGT: partition={partition!r} must be one of {PARTITIONS}")
        if attention_graph not in ATTENTION_GRAPHS:
            raise ValueError(f"RadGT: attention_graph={attention_graph!r} must be one of {ATTENTION_GRAPHS}")
        if int(attention_blocks) < 1 or int(attention_channels) < 1:
            raise ValueError(f"RadGT: attention_blocks={attention_blocks}, attention_channels must be >= 1")
        if len(gfsm_channels) < 1 or len(dgcnn_channels) < 1:
            raise ValueError("RadGT: gfsm_channels and dgcnn_channels must list at least one width each")
        if not 0.0 <= float(dropout) < 1.0:
            raise ValueError(f"RadGT: dropout={dropout} must be in [0, 1)")
        self.in_channels, self.num_classes = int(in_channels), int(num_classes)
        self.gfsm, self.tsm, self.fused, self.offset_norm = gfsm, tsm, bool(fused), bool(offset_norm)
        self.K, self.radius, self.sigma, self.partition, self.k = int(K), float(radius), float(sigma), partition, int(k)
        self.attention_graph, self.attention_k = attention_graph, int(attention_k)
        self.attention_channels, self.attention_blocks = int(attention_channels), int(attention_blocks)
        self.gfsm_channels = tuple(int(c) for c in gfsm_channels)
        self.dgcnn_channels = tuple(int(c) for c in dgcnn_channels)
        self.pos_dim, self.dropout = int(pos_dim), float(dropout)
        self.head_channels = tuple(int(c) for c in head_channels)
        if gfsm:
            self.fab = FeatureAlignmentBlock(self.in_channels, offset_norm=self.offset_norm)
            widths = (self.in_channels,) + tuple(int(c) for c in gfsm_channels)
            self.blocks = nn.ModuleList(
                FeatureFusionBlock(a, b, self.K, int(pos_dim)) for a, b in zip(widths[:-1], widths[1:])
            )
        else:  # RADAR-DGCNN's EdgeConv module, with DGCNN's attribute names
            widths = (self.in_channels,) + tuple(int(c) for c in dgcnn_channels)
            self.convs = nn.ModuleList(
                EdgeConvLayer(
                    a, b, graph="given" if i == 0 else "knn", k=self.k, offset_norm=self.offset_norm and i == 0
                )
                for i, (a, b) in enumerate(zip(widths[:-1], widths[1:]))
            )
        self.local_channels = sum(widths[1:])
        per_point, glob = self.local_channels, self.local_channels
        if tsm:
            self.embed = shared_mlp([self.local_channels, int(attention_channels)])
            self.attention = nn.ModuleList(
                OffsetAttention(int(attention_channels), graph=attention_graph, k=int(attention_k))
                for _ in range(int(attention_blocks))
            )
            per_point += int(attention_blocks) * int(attention_channels)
            glob = 2 * int(attention_channels)
        self.head: nn.Module = nn.Identity()
        if self.head_channels:
            self.head = shared_mlp((per_point + glob,) + self.head_channels, dropout=float(dropout))
        self.classifier = nn.Linear(self.head_channels[-1] if self.head_channels else per_point + glob, num_classes)

    def local_features(self, data, x: Tensor, batch: Tensor, num_windows: int, n: int | None) -> Tensor:
        r""":math:`F_g`: the GFSM's (FAB, then the FFBs) or RADAR-DGCNN's EdgeConvs' concatenated outputs."""
        edge_index, pos, features = getattr(data, "edge_index", None), getattr(data, "pos", None), []
        if self.gfsm:
            if pos is None:
                raise ValueError("RadGT: the batch has no pos; the Graph Feature Space Module needs data.pos")
            h = self.fab(x, batch, num_windows, edge_index, n, self.fused)
            graphs = LocalGraphs(pos, batch, self.radius, self.sigma, self.K, self.partition)
            for block in self.blocks:
                h = block(h, pos, graphs, fused=self.fused)
                features.append(h)
        else:
            if edge_index is None:
                raise ValueError("RadGT: the batch has no edge_index; add the RadiusGraph transform")
            h = x
            for conv in self.convs:
                h = _edge_conv(conv, h, batch, num_windows, edge_index, pos, self.fused)
                features.append(h)
        return torch.cat(features, dim=-1)

    def forward(self, data) -> Tensor:
        """``data`` (a PyG ``Batch`` or ``Data``) -> per-point logits ``[N, num_classes]``."""
        x, batch, num_windows = read_batch(data, self.in_channels, "RadGT")
        n = _equal_windows(batch, num_windows)
        f_g = self.local_features(data, x, batch, num_windows, n)
        if not self.tsm:
            return classify(self.head, self.classifier, f_g, _pool(f_g, batch, num_windows, n, "max"), batch, n)
        h, outputs, workspace = self.embed(f_g), [], {}  # workspace: the [n, n] matrices the blocks reuse
        edge_index, pos = getattr(data, "edge_index", None), getattr(data, "pos", None)
        for block in self.attention:
            h = block(h, batch, num_windows, edge_index, pos, n, dense=self.fused, workspace=workspace)
            outputs.append(h)
        glob = torch.cat([_pool(h, batch, num_windows, n, "max"), _pool(h, batch, num_windows, n, "mean")], 1)
        return classify(self.head, self.classifier, torch.cat(outputs + [f_g], 1), glob, batch, n)

    def extra_repr(self) -> str:
        local = (
            f"gfsm_channels={self.gfsm_channels}, K={self.K}, radius={self.radius}, sigma={self.sigma}, "
            f"partition={self.partition!r}, pos_dim={self.pos_dim}"
            if self.gfsm
            else f"dgcnn_channels={self.dgcnn_channels}, k={self.k}"
        )
        attention = (
            f"attention_channels={self.attention_channels}, attention_blocks={self.attention_blocks}, "
            f"attention_graph={self.attention_graph!r}, attention_k={self.attention_k}, "
            if self.tsm
            else ""
        )
        return (
            f"in_channels={self.in_channels}, num_classes={self.num_classes}, gfsm={self.gfsm}, tsm={self.tsm}, "
            f"{local}, {attention}head_channels={self.head_channels}, dropout={self.dropout}, fused={self.fused}"
            + (", offset_norm=True" if self.offset_norm else "")
        )


__all__ = ["FeatureAlignmentBlock", "RadGT"]

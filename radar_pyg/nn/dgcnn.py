"""DGCNN for point-wise classification (semantic segmentation) of radar windows.

Wang et al., "Dynamic Graph CNN for Learning on Point Clouds" (2019), segmentation branch,
as used in thesis Sec. 5.6.3 (Algorithm 1) with the sizes of Sec. 5.6.6.1.
"""

from __future__ import annotations

from typing import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.nn import global_max_pool

from radar_pyg.nn.blocks import EdgeConvLayer, shared_mlp

FIRST_GRAPHS = ("radius", "knn")


def _equal_windows(batch: Tensor, num_windows: int) -> int | None:
    """The common window size n if every window has n points (``batch`` sorted), else None."""
    if batch.numel() % num_windows:
        return None
    n = batch.numel() // num_windows
    counts = torch.bincount(batch, minlength=num_windows)
    return n if counts.numel() == num_windows and bool((counts == n).all()) else None


def _per_point(values: Tensor, batch: Tensor, n: int | None) -> Tensor:
    """``values[batch]`` (per-window rows copied to their points), a broadcast when equal."""
    if n is None:
        return values.index_select(0, batch)
    return values.unsqueeze(1).expand(-1, n, -1).reshape(-1, values.size(1))


def _linear_of_concat(lin: nn.Linear, local: Tensor, glob: Tensor, batch: Tensor, n: int | None) -> Tensor:
    r"""``lin([f_i || g_{b(i)}])`` as :math:`W_f f_i + (W_g g)_{b(i)}` (+ bias): the global
    part is multiplied once per window, not once per point, and ``[N, 2F]`` is never built."""
    w_local, w_glob = lin.weight[:, : local.size(1)], lin.weight[:, local.size(1) :]
    out = F.linear(local, w_local, lin.bias)
    if n is not None:  # broadcast add over the n points of each window
        return (out.view(-1, n, out.size(1)) + F.linear(glob, w_glob).unsqueeze(1)).view_as(out)
    return out + F.linear(glob, w_glob).index_select(0, batch)


def _run(modules, z: Tensor) -> Tensor:
    """Apply ``modules`` in turn; a training ``nn.Dropout(p)`` draws its keep mask as
    ``rand >= p`` (Bernoulli(1 - p), scaled by 1 / (1 - p), as nn.Dropout; faster on CPU)."""
    for mod in modules:
        if isinstance(mod, nn.Dropout) and mod.training and mod.p > 0:
            z = z * torch.rand_like(z).ge_(mod.p).mul_(1.0 / (1.0 - mod.p))
        else:
            z = mod(z)
    return z


def read_batch(data, in_channels: int, owner: str) -> tuple[Tensor, Tensor, int]:
    """``(x, batch, num_windows)`` of a PyG ``Batch`` / ``Data``, checked: ``x [N, in_channels]``
    (float32), ``batch`` (zeros when absent: one window), the number of windows B."""
    x = getattr(data, "x", None)
    if x is None:
        raise ValueError(f"{owner}: the batch has no x; add the AssembleFeatures transform to build data.x")
    if x.dim() != 2 or x.size(1) != in_channels:
        raise ValueError(
            f"{owner}: data.x has shape {tuple(x.shape)}, expected [N, {in_channels}]; "
            "set in_channels to the feature width"
        )
    batch = getattr(data, "batch", None)
    if batch is None:
        batch = torch.zeros(x.size(0), dtype=torch.long, device=x.device)
    return x.float(), batch, int(getattr(data, "num_graphs", 1) or 1)


def classify(head: nn.Module, classifier: nn.Linear, local: Tensor, glob: Tensor, batch: Tensor, n: int | None):
    r"""Per-point logits ``classifier(head([f_i || g_{b(i)}]))`` of local ``f [N, F]`` and global
    ``g [B, G]`` features; a ``shared_mlp`` head's first Linear as :func:`_linear_of_concat`
    (the global part once per window), its dropout by :func:`_run`; ``nn.Identity``: no head."""
    if isinstance(head, nn.Identity):
        return _linear_of_concat(classifier, local, glob, batch, n)
    if isinstance(head, nn.Sequential) and isinstance(head[0], nn.Linear):
        return classifier(_run(head[1:], _linear_of_concat(head[0], local, glob, batch, n)))
    return classifier(head(torch.cat([local, _per_point(glob, batch, n)], dim=-1)))


class DGCNN(nn.Module):
    r"""DGCNN (Wang et al.) for per-point classification: ``Batch -> logits [N, C]``.

    Architecture (thesis Algorithm 1, Sec. 5.6.6.1), for ``L = len(conv_channels)``:

    1. EdgeConv 1 on the **first graph**: ``first_graph="radius"`` uses the precomputed
       ``data.edge_index`` (the radius graph of Eq. 5.2 from the RadiusGraph transform,
       self loops added); ``first_graph="knn"`` uses the ``k`` nearest neighbours in
       ``data.pos`` (the spatial kNN graph of Wang et al.). With ``offset_norm=True`` its
       offsets :math:`\mathbf{p}_j-\mathbf{p}_i` enter Eq. 5.7 divided per column by their
       RMS over the first training batch's edges (:class:`~radar_pyg.nn.blocks.EdgeConvLayer`,
       "Offset normalisation": the same function class, reparameterised; off by default).
    2. EdgeConv 2..L on the **dynamic graph**: kNN (``k`` neighbours, the point itself
       included) recomputed at every forward in the feature space of the previous layer,
       within each window (``data.batch``).

       Every EdgeConv is Eq. 5.7,
       :math:`\mathbf{p}'_i = \max_{j:(i,j)\in\mathcal{E}} \mathrm{ReLU}(\theta\cdot
       (\mathbf{p}_j-\mathbf{p}_i) + \phi\cdot\mathbf{p}_i)`, i.e.
       :math:`h_\Theta(\mathbf{p}_i, \mathbf{p}_j-\mathbf{p}_i)` with a one-layer shared
       MLP (Linear, BatchNorm, ReLU) of width ``conv_channels[l]`` and max aggregation
       (:class:`radar_pyg.nn.blocks.EdgeConvLayer`).
    3. Local descriptor :math:`f_i = [\mathbf{p}^{(1)}_i \Vert \dots \Vert \mathbf{p}^{(L)}_i]`
       (skip connections of Wang et al.), global descriptor
       :math:`g_b = \max_{i\in b} f_i` (``global_max_pool`` over ``data.batch``) copied back
       to every point of window b: :math:`[f_i \Vert g_{b(i)}]`.
    4. Fully connected ``head_channels`` (Linear, BatchNorm, ReLU, Dropout(``dropout``)
       each) and a per-point linear classifier to ``num_classes`` logits.

    Defaults follow thesis Sec. 5.6.6.1: shared-MLP widths (128, 128, 64), global max
    pooling, fully connected (512, 256); ``k=20`` and ``dropout=0.5`` are Wang et al.'s
    values (the thesis gives neither). Unlike Wang et al., there is no extra 1024-wide
    embedding before the pooling (the thesis lists none); the global descriptor is the
    pooled concatenation of the EdgeConv outputs.

    **RADAR-DGCNN vs DGCNN**: the same class. They differ only in the per-point feature
    vector ``data.x`` assembled by the AssembleFeatures transform (the feature preset of
    the experiment config): the DGCNN baseline uses the raw radar features, RADAR-DGCNN
    the GSP feature vector :math:`F_e` of Eq. 5.4 (position, rcs, radial velocity,
    degree, GFT of rcs and of velocity). ``in_channels`` is the width of ``data.x``.

    Parameter count (default config) = 510,080 + 256 * in_channels + 257 * num_classes,
    e.g. 513,670 for ``in_channels=8, num_classes=6`` (weights, BatchNorm affine
    parameters and biases; the head's 640 -> 512 layer alone is 327,680; checked by
    ``tests/test_models.py``).

    The model never builds features: it reads ``data.x`` (``[N, in_channels]``),
    ``data.batch`` (absent: one window), ``data.edge_index`` (``first_graph="radius"``)
    or ``data.pos`` (``first_graph="knn"``).

    **Computation** (the same function, cheaper): the EdgeConvs as in
    :class:`~radar_pyg.nn.blocks.EdgeConvLayer` (no Linear on every edge); the first head
    layer on :math:`[f_i \Vert g_{b(i)}]` as :math:`W_f f_i + W_g g_{b(i)}`, the global part
    once per window; the head's dropout masks drawn as ``rand >= p`` (Bernoulli(1 - p),
    scaled by 1 / (1 - p), as ``nn.Dropout``). Speed: docs/benchmarks.md, "Training and
    inference (RADAR-DGCNN)".
    """

    def __init__(
        self,
        in_channels: int,
        num_classes: int,
        k: int = 20,
        conv_channels: Sequence[int] = (128, 128, 64),
        head_channels: Sequence[int] = (512, 256),
        dropout: float = 0.5,
        first_graph: str = "radius",
        offset_norm: bool = False,
    ):
        super().__init__()
        if first_graph not in FIRST_GRAPHS:
            raise ValueError(f"DGCNN: first_graph={first_graph!r} must be one of {FIRST_GRAPHS}")
        if int(in_channels) < 1 or int(num_classes) < 2:
            raise ValueError(f"DGCNN: in_channels={in_channels} must be >= 1 and num_classes={num_classes} >= 2")
        if len(conv_channels) < 1:
            raise ValueError("DGCNN: conv_channels must list at least one EdgeConv width")
        if not 0.0 <= float(dropout) < 1.0:
            raise ValueError(f"DGCNN: dropout={dropout} must be in [0, 1)")
        if not isinstance(offset_norm, bool):
            raise ValueError(f"DGCNN: offset_norm={offset_norm!r} must be true or false")
        self.in_channels, self.num_classes = int(in_channels), int(num_classes)
        self.k, self.first_graph, self.offset_norm = int(k), first_graph, bool(offset_norm)
        self.conv_channels = tuple(int(c) for c in conv_channels)
        self.head_channels = tuple(int(c) for c in head_channels)

        widths = (self.in_channels,) + self.conv_channels
        self.convs = nn.ModuleList()
        for layer, (c_in, c_out) in enumerate(zip(widths[:-1], widths[1:])):
            graph = ("given" if first_graph == "radius" else "knn_pos") if layer == 0 else "knn"
            norm = self.offset_norm and layer == 0
            self.convs.append(EdgeConvLayer(c_in, c_out, graph=graph, k=self.k, offset_norm=norm))
        local = sum(self.conv_channels)
        self.head: nn.Module = nn.Identity()  # head_channels=(): a bare classifier on [f || g]
        if self.head_channels:
            self.head = shared_mlp((2 * local,) + self.head_channels, dropout=float(dropout))
        last = self.head_channels[-1] if self.head_channels else 2 * local
        self.classifier = nn.Linear(last, self.num_classes)

    def forward(self, data) -> Tensor:
        """``data`` (a PyG ``Batch`` or ``Data``) -> per-point logits ``[N, num_classes]``."""
        x, batch, num_windows = read_batch(data, self.in_channels, "DGCNN")
        edge_index = getattr(data, "edge_index", None)
        pos = getattr(data, "pos", None)

        features = []
        h = x.float()
        for conv in self.convs:
            h = conv(h, batch, edge_index=edge_index, pos=pos, num_windows=num_windows)
            features.append(h)
        local = torch.cat(features, dim=-1)
        n = _equal_windows(batch, num_windows)
        if n is not None:  # g_b = max over window b [B, sum(conv_channels)]
            glob = local.view(num_windows, n, -1).amax(1)
        else:
            glob = global_max_pool(local, batch, size=num_windows)
        return classify(self.head, self.classifier, local, glob, batch, n)

    def extra_repr(self) -> str:
        return (
            f"in_channels={self.in_channels}, num_classes={self.num_classes}, k={self.k}, "
            f"first_graph={self.first_graph!r}" + (", offset_norm=True" if self.offset_norm else "")
        )


__all__ = ["DGCNN"]

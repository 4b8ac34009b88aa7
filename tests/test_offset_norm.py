"""EdgeConvLayer / DGCNN ``offset_norm``: Eq. 5.7 with theta' = theta D, D = diag(1 / RMS offset).

Oracle: torch_geometric.nn.EdgeConv with the same MLP whose offset weights are theta D, on the
radius graph with self loops; the RMS from a brute-force loop over the edges.
"""

from __future__ import annotations

import copy

import pytest
import torch
from torch import nn
from torch_geometric.data import Batch, Data
from torch_geometric.utils import add_remaining_self_loops

from radar_pyg.neighbors import radius_graph
from radar_pyg.nn import DGCNN, EdgeConvLayer, RadGT

F_IN = 4


def cloud(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Features whose columns have very different offset scales (col 0 ~ position / 20, col 3 zero)."""
    g = torch.Generator().manual_seed(seed)
    pos = torch.cat([torch.rand(n, 2, generator=g) * 5.0, torch.zeros(n, 1)], 1)
    x = torch.stack([pos[:, 0] / 20.0, torch.randn(n, generator=g), 3.0 * torch.randn(n, generator=g), torch.zeros(n)])
    return x.t().contiguous(), radius_graph(pos, r=1.0)


def brute_rms(x: torch.Tensor, edge_index: torch.Tensor) -> torch.Tensor:
    total, count = torch.zeros(x.size(1), dtype=torch.float64), 0
    for j, i in edge_index.t().tolist():
        if i != j:
            total += (x[j].double() - x[i].double()) ** 2
            count += 1
    return (total / count).sqrt()


def theta_scaled_reference(layer: EdgeConvLayer) -> nn.Module:
    """PyG's EdgeConv with the layer's MLP, its offset columns theta multiplied by D."""
    ref = copy.deepcopy(layer.conv)
    with torch.no_grad():
        ref.nn[0].weight[:, F_IN:] *= layer.offset_scale
    return ref


@pytest.mark.parametrize("seed", [0, 1])
def test_first_training_batch_sets_the_scale_and_the_output_is_pyg_edgeconv_with_theta_d(seed):
    x, edge_index = cloud(120, seed)
    torch.manual_seed(seed)
    layer = EdgeConvLayer(F_IN, 8, graph="given", offset_norm=True)
    batch = torch.zeros(x.size(0), dtype=torch.long)
    assert torch.equal(layer.offset_scale, torch.ones(F_IN)) and not bool(layer.offset_scale_set)
    start = copy.deepcopy(layer)  # BatchNorm running statistics before the forward
    xg = x.clone().requires_grad_(True)
    out = layer(xg, batch, edge_index=edge_index)

    rms = brute_rms(x, edge_index)
    expected = torch.where(rms > 0, 1.0 / rms.clamp_min(1e-30), torch.ones_like(rms)).float()
    assert torch.allclose(layer.offset_scale, expected, rtol=1e-5)
    assert layer.offset_scale[3] == 1.0  # a column with no offsets keeps scale 1
    assert layer.offset_scale[0] > 10 * layer.offset_scale[1]  # the small-offset column is scaled up

    start.offset_scale.copy_(layer.offset_scale)
    ref = theta_scaled_reference(start).train()
    x_ref = x.clone().requires_grad_(True)
    out_ref = ref(x_ref, add_remaining_self_loops(edge_index, num_nodes=x.size(0))[0])
    assert torch.allclose(out, out_ref, atol=1e-5, rtol=1e-5)
    w = torch.randn(out.shape, generator=torch.Generator().manual_seed(5))
    (out * w).sum().backward()
    (out_ref * w).sum().backward()
    assert torch.allclose(xg.grad, x_ref.grad, atol=1e-5, rtol=1e-4)
    # d loss / d theta = d loss / d theta' * D (the reparameterisation's chain rule)
    g_theta = ref.nn[0].weight.grad[:, F_IN:] * layer.offset_scale  # float32 sums over all edges:
    atol = 1e-5 * float(g_theta.abs().max())  # the tolerance relative to the largest entry
    assert torch.allclose(layer.conv.nn[0].weight.grad[:, F_IN:], g_theta, atol=atol, rtol=1e-4)
    assert torch.allclose(layer.conv.nn[1].running_mean, ref.nn[1].running_mean, atol=1e-6)


def test_scale_is_fixed_after_the_first_batch_and_restored_from_a_checkpoint():
    x, edge_index = cloud(80, 2)
    x2, edge_index2 = cloud(90, 3)
    model = DGCNN(F_IN, 3, k=4, conv_channels=(8, 6), head_channels=(8,), dropout=0.0, offset_norm=True)
    first = model.convs[0]
    assert first.offset_norm and not model.convs[1].offset_norm
    model(Data(x=x, edge_index=edge_index))
    scale = first.offset_scale.clone()
    model(Data(x=2.0 * x2, edge_index=edge_index2))  # other offsets: the scale stays
    assert torch.equal(first.offset_scale, scale)
    data = Batch.from_data_list([Data(x=x, edge_index=edge_index)])
    model.eval()
    out = model(data)
    again = DGCNN(F_IN, 3, k=4, conv_channels=(8, 6), head_channels=(8,), dropout=0.0, offset_norm=True)
    again.load_state_dict(model.state_dict())
    again.eval()
    assert bool(again.convs[0].offset_scale_set)
    assert torch.equal(again(data), out)
    assert "offset_norm=True" in repr(model) and "offset_norm" not in repr(model.convs[1])


def test_an_untrained_layer_in_eval_is_plain_eq_5_7():
    x, edge_index = cloud(60, 4)
    batch = torch.zeros(60, dtype=torch.long)
    normed = EdgeConvLayer(F_IN, 8, graph="given", offset_norm=True).eval()
    plain = EdgeConvLayer(F_IN, 8, graph="given").eval()
    plain.load_state_dict(normed.state_dict(), strict=False)
    assert torch.equal(normed(x, batch, edge_index=edge_index), plain(x, batch, edge_index=edge_index))
    assert not bool(normed.offset_scale_set)  # eval never sets it


def test_the_per_edge_reference_equals_the_fused_layer_and_serves_a_replaced_mlp():
    x, edge_index = cloud(70, 5)
    batch = torch.zeros(70, dtype=torch.long)
    layer = EdgeConvLayer(F_IN, 8, graph="given", offset_norm=True)
    layer(x, batch, edge_index=edge_index)  # sets the scale
    layer.eval()
    loops = add_remaining_self_loops(edge_index, num_nodes=70)[0]
    fused = layer(x, batch, edge_index=edge_index)
    torch.testing.assert_close(layer.reference(x, loops), fused, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(theta_scaled_reference(layer).eval()(x, loops), fused, rtol=1e-5, atol=1e-5)
    layer.conv.nn = nn.Sequential(nn.Linear(2 * F_IN, 8), nn.Tanh())  # not fusable: the per-edge path
    torch.testing.assert_close(
        layer(x, batch, edge_index=edge_index), theta_scaled_reference(layer)(x, loops), rtol=1e-5, atol=1e-6
    )


def test_a_non_boolean_offset_norm_is_a_one_line_error():
    for build, owner in (
        (lambda: EdgeConvLayer(F_IN, 8, offset_norm="yes"), "EdgeConvLayer"),
        (lambda: DGCNN(F_IN, 3, offset_norm=1), "DGCNN"),
        (lambda: RadGT(F_IN, 3, offset_norm="true"), "RadGT"),
    ):
        with pytest.raises(ValueError, match=f"^{owner}: .*offset_norm=.* must be true or false$"):
            build()


def test_a_loaded_checkpoint_is_not_rescaled_by_the_next_training_batch():
    x, edge_index = cloud(50, 6)
    batch = torch.zeros(50, dtype=torch.long)
    trained = EdgeConvLayer(F_IN, 8, graph="given", offset_norm=True)
    trained(x, batch, edge_index=edge_index)
    fresh = EdgeConvLayer(F_IN, 8, graph="given", offset_norm=True)
    fresh(2.0 * x, batch, edge_index=edge_index)  # its own first batch: another scale
    fresh.load_state_dict(trained.state_dict())  # e.g. resuming from a checkpoint
    fresh(3.0 * x, batch, edge_index=edge_index)
    assert torch.equal(fresh.offset_scale, trained.offset_scale)
    untrained = EdgeConvLayer(F_IN, 8, graph="given", offset_norm=True)
    fresh.load_state_dict(untrained.state_dict())  # a state saved before any training batch
    fresh(x, batch, edge_index=edge_index)
    assert torch.allclose(fresh.offset_scale, trained.offset_scale)  # set from this batch

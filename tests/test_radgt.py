"""RadGT (radar_pyg.nn.radgt) and its offset-attention (radar_pyg.nn.attention): the attention
against Eq. 5.1-5.4 by hand, dense against message passing, local graphs, the FAB, the
ablation switches (both off = RADAR-DGCNN), shapes, permutations, training, parameter counts."""

from __future__ import annotations

import pytest
import torch
from torch_geometric.data import Batch, Data

from fixtures_models import IN, TINY_RADGT, C, one_torch_thread, permuted, radar_window, train_steps, windows  # noqa: F401
from radar_pyg.nn import DGCNN, OffsetAttention, RadGT
from radar_pyg.nn.attention import DenseOffsetAttention, complete_graph
from radar_pyg.nn.feature_fusion import ffb_parameters


def tiny(**kw) -> RadGT:
    return RadGT(IN, C, **{**TINY_RADGT, **kw})


def count(model) -> int:
    return sum(p.numel() for p in model.parameters())


# ------------------------------------------------------------------- the attention block
def test_offset_attention_is_eq_5_1_to_5_4_by_hand():
    torch.manual_seed(0)
    block = OffsetAttention(8).eval()
    torch.nn.init.normal_(block.lbr[1].running_mean)
    f = torch.randn(6, 8)
    q, k, v = f @ block.q.weight.T, f @ block.k_proj.weight.T, f @ block.v.weight.T + block.v.bias
    assert q.shape == (6, 2)  # d / 4
    a = torch.empty(6, 6)
    for i in range(6):  # softmax of row i of Q K^T
        e = torch.stack([torch.exp(q[i] @ k[j]) for j in range(6)])
        a[i] = e / e.sum()
    a = a / (1e-9 + a.sum(0, keepdim=True))  # then each column j divided by its sum
    sa = torch.stack([sum(a[i, j] * v[i] for i in range(6)) for j in range(6)])
    expected = block.lbr(f - sa) + f
    batch = torch.zeros(6, dtype=torch.long)
    torch.testing.assert_close(block(f, batch, 1), expected, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(block(f, batch, 1, dense=False), expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("train", [False, True])
def test_dense_attention_equals_message_passing_on_the_complete_graph(train):
    torch.manual_seed(1)
    sizes = [7, 12, 1, 9]
    batch = torch.repeat_interleave(torch.arange(4), torch.tensor(sizes))
    dense, mp = OffsetAttention(16), OffsetAttention(16)
    mp.load_state_dict(dense.state_dict())
    dense.train(train), mp.train(train)
    f1, f2 = (torch.randn(29, 16, generator=torch.Generator().manual_seed(2)).requires_grad_(True) for _ in range(2))
    out1, out2 = dense(f1, batch, 4, dense=True), mp(f2, batch, 4, dense=False)
    torch.testing.assert_close(out1, out2, rtol=1e-5, atol=1e-5)
    out1.square().sum().backward()
    out2.square().sum().backward()
    torch.testing.assert_close(f1.grad, f2.grad, rtol=1e-4, atol=1e-4)
    for (name, p1), p2 in zip(dense.named_parameters(), mp.parameters()):
        torch.testing.assert_close(p1.grad, p2.grad, rtol=1e-4, atol=1e-4, msg=name)
    # equal windows take the view path: the same as padding them
    eq = torch.repeat_interleave(torch.arange(3), 5)
    f = torch.randn(15, 16)
    dense.eval()
    torch.testing.assert_close(dense(f, eq, 3, n=5), dense(f, eq, 3), rtol=1e-6, atol=1e-6)


def test_dense_attention_backward_passes_gradcheck_with_padding():
    g = torch.Generator().manual_seed(4)
    q, k = (torch.randn(2, 5, 3, generator=g, dtype=torch.float64).requires_grad_(True) for _ in range(2))
    v = torch.randn(2, 5, 4, generator=g, dtype=torch.float64).requires_grad_(True)
    keys = torch.tensor([[True] * 5, [True, True, True, False, False]]).unsqueeze(1)
    for mask in (None, keys):
        assert torch.autograd.gradcheck(lambda q, k, v, m=mask: DenseOffsetAttention.apply(q, k, v, m, 1e-9), (q, k, v))
    out = DenseOffsetAttention.apply(q, k, v, keys, 1e-9)
    out[1, :3].sum().backward()
    assert (q.grad[1, 3:] == 0).all() and (v.grad[1, 3:] == 0).all()  # padded points get nothing
    # a shared workspace (reused [B, n, n] matrices) changes nothing, with or without gradients
    grads = [t.grad.clone() for t in (q, k, v)]
    workspace = {}
    for t in (q, k, v):
        t.grad = None
    for _ in range(2):  # the second call reuses the first one's buffers
        DenseOffsetAttention.apply(q, k, v, keys, 1e-9, workspace)[1, :3].sum().backward()
    assert all(torch.allclose(t.grad, 2 * g) for t, g in zip((q, k, v), grads)) and "grad" in workspace
    workspace["grad_enabled"] = False  # as OffsetAttention sets it under torch.no_grad()
    with torch.no_grad():
        again = [DenseOffsetAttention.apply(q, k, v, keys, 1e-9, workspace) for _ in range(2)]
    assert "energy" in workspace and torch.equal(again[0], again[1]) and torch.allclose(again[0], out)


def test_complete_graph_lists_every_pair_of_a_window():
    batch = torch.tensor([0, 0, 0, 2, 2])  # window 1 is empty
    e = complete_graph(batch, 3)
    assert e.size(1) == 9 + 4
    assert sorted(map(tuple, e.t().tolist())) == sorted(
        [(j, i) for i in range(3) for j in range(3)] + [(j, i) for i in (3, 4) for j in (3, 4)]
    )


@pytest.mark.parametrize("graph", ["radius", "knn"])
def test_local_attention_does_not_see_a_far_group_global_attention_does(graph):
    near = torch.rand(10, 2, generator=torch.Generator().manual_seed(3))  # within 1.5 m
    pos = torch.cat([torch.cat([near, near + 50.0]), torch.zeros(20, 1)], 1)
    data = Data(x=torch.randn(20, 16), pos=pos)
    from radar_pyg.transforms import RadiusGraph

    data = RadiusGraph(r=2.0)(data)
    batch = torch.zeros(20, dtype=torch.long)
    changed = data.x.clone()
    changed[10:] += 5.0
    local, complete = OffsetAttention(16, graph=graph, k=6).eval(), OffsetAttention(16).eval()
    complete.load_state_dict(local.state_dict())
    run = lambda m, f: m(f, batch, 1, edge_index=data.edge_index, pos=data.pos)  # noqa: E731
    torch.testing.assert_close(run(local, data.x)[:10], run(local, changed)[:10])
    assert not torch.allclose(run(complete, data.x)[:10], run(complete, changed)[:10], atol=1e-4)
    edges = local.build_graph(batch, 1, data.edge_index, data.pos)
    assert bool((edges[0] == edges[1]).any())  # self-loops: every point attends to itself
    if graph == "knn":
        assert torch.equal(torch.bincount(edges[1], minlength=20), torch.full((20,), 6))


# ------------------------------------------------------------------- the model
def test_output_shape_for_windows_of_different_sizes_under_every_switch():
    data = windows([30, 12, 1, 45])
    for gfsm in (True, False):
        for tsm in (True, False):
            model = tiny(gfsm=gfsm, tsm=tsm)
            out = model(data)
            assert out.shape == (88, C) and torch.isfinite(out).all(), (gfsm, tsm)
            assert model.eval()(data).shape == (88, C)
    for graph in ("radius", "knn"):
        assert tiny(attention_graph=graph).eval()(data).shape == (88, C)


def test_permuting_a_window_permutes_its_logits():
    model = tiny().eval()
    a, b = radar_window(40, 8), radar_window(20, 9)
    perm = torch.randperm(40, generator=torch.Generator().manual_seed(1))
    out = model(Batch.from_data_list([a, b]))
    out_perm = model(Batch.from_data_list([permuted(a, perm), b]))
    torch.testing.assert_close(out_perm[:40], out[:40][perm], rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(out_perm[40:], out[40:], rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("offset_norm", [False, True])
def test_fused_model_equals_the_plain_pyg_model(offset_norm):
    data = windows([25, 18, 30], seed=4)
    torch.manual_seed(0)
    for gfsm in (True, False):
        model = tiny(gfsm=gfsm, offset_norm=offset_norm)
        torch.nn.init.normal_(model.fab.transform.weight, std=0.1) if gfsm else None
        plain = tiny(gfsm=gfsm, fused=False, offset_norm=offset_norm)
        if offset_norm:  # the scale the first training batch sets, given to both
            first = model.fab.edge if gfsm else model.convs[0]
            first.offset_scale.copy_(torch.linspace(0.5, 4.0, IN))
            first.offset_scale_set.fill_(True)
        plain.load_state_dict(model.state_dict())
        out1, out2 = model(data), plain(data)  # train mode: BatchNorm on batch statistics
        torch.testing.assert_close(out1, out2, rtol=1e-4, atol=1e-4)
        out1.square().sum().backward()
        out2.square().sum().backward()
        for (name, p1), p2 in zip(model.named_parameters(), plain.parameters()):  # atol relative to the
            scale = max(1.0, float(p2.grad.abs().max()))  # largest entry: float32 sums over all edges
            torch.testing.assert_close(p1.grad, p2.grad, rtol=1e-3, atol=1e-4 * scale, msg=name)
        model.eval(), plain.eval()
        torch.testing.assert_close(model(data), plain(data), rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("offset_norm", [False, True])
def test_both_switches_off_is_radar_dgcnn(offset_norm):
    data = windows([30, 22])
    dgcnn = DGCNN(IN, C, k=4, conv_channels=(8, 8, 6), head_channels=(16,), dropout=0.0, offset_norm=offset_norm)
    dgcnn(data)  # a training forward: sets the offset scale where offset_norm
    dgcnn.eval()
    baseline = tiny(gfsm=False, tsm=False, offset_norm=offset_norm).eval()
    baseline.load_state_dict(dgcnn.state_dict())  # the same modules, the same names
    torch.testing.assert_close(baseline(data), dgcnn(data), rtol=0, atol=0)
    assert count(RadGT(8, 6, gfsm=False, tsm=False)) == count(DGCNN(8, 6)) == 513_670


def test_the_switches_change_the_parameter_count_as_expected():
    full = count(RadGT(8, 6))
    fab = (16 * 64 + 128) + (64 * 128 + 256) + (128 * 64 + 64) + (64 * 64 + 64)
    gfsm = fab + ffb_parameters(8, 64) + ffb_parameters(64, 64) + ffb_parameters(64, 128)
    attention = 4 * (2 * 128 * 32 + 128 * 128 + 128 + 128 * 128 + 256)
    embed = lambda f: f * 128 + 256  # noqa: E731  (LBR F_g -> F_g')
    tail = 512 * 256 + 2 * 256 + 256 * 6 + 6  # head's second layer and the classifier
    head = lambda per_point, glob: (per_point + glob) * 512 + 2 * 512 + tail  # noqa: E731
    assert full == gfsm + embed(256) + attention + head(256 + 512, 256) == 944_902
    assert count(RadGT(8, 6, tsm=False)) == gfsm + head(256, 256)  # RADAR-PointNGCNN + FAB
    dgcnn = (16 * 128 + 256) + (256 * 128 + 256) + (256 * 64 + 128)
    assert count(RadGT(8, 6, gfsm=False)) == dgcnn + embed(320) + attention + head(320 + 512, 256)
    assert count(RadGT(8, 6, gfsm=False, tsm=False)) == dgcnn + head(320, 320)


def test_the_feature_alignment_starts_as_the_identity_and_learns():
    data = windows([30, 20], seed=5)
    model = tiny()
    a = model.fab.matrices(data.x, data.batch, 2, data.edge_index)
    torch.testing.assert_close(a, torch.eye(IN).expand(2, IN, IN))
    train_steps(model, data, steps=3)
    assert not torch.allclose(model.fab.matrices(data.x, data.batch, 2, data.edge_index), a, atol=1e-4)


def test_a_few_optimiser_steps_lower_the_loss():
    torch.manual_seed(0)
    data = windows([64, 48], seed=7)
    losses = train_steps(tiny(), data, steps=15)
    assert losses[-1] < 0.5 * losses[0], losses


def test_bad_arguments_and_inputs_raise_one_line_errors():
    for kw, match in (
        (dict(attention_graph="sparse"), "attention_graph"),
        (dict(gfsm="yes"), "gfsm"),
        (dict(partition="cubes"), "partition"),
        (dict(dropout=1.5), "dropout"),
        (dict(attention_blocks=0), "attention_blocks"),
    ):
        with pytest.raises(ValueError, match=match) as info:
            tiny(**kw)
        assert "\n" not in str(info.value)
    data = windows([10])
    del data.edge_index
    for gfsm in (True, False):
        with pytest.raises(ValueError, match="edge_index"):
            tiny(gfsm=gfsm)(data)
    with pytest.raises(ValueError, match="AssembleFeatures"):
        tiny()(Data(pos=torch.zeros(3, 3)))
    assert "gfsm=True, tsm=True" in repr(tiny()) and "OffsetAttention(16, qk_channels=4" in repr(tiny())

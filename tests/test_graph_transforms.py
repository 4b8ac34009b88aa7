"""RadiusGraph, NodeDegree and GraphFourierFeatures against dense numpy references."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch_geometric.transforms as T
from torch_geometric.data import Batch, Data

from radar_pyg.transforms.degree import NodeDegree
from radar_pyg.transforms.gft import GraphFourierFeatures
from radar_pyg.transforms.radius_graph import RadiusGraph

R, SIGMA, TAU, EIG_TOL = 1.0, 0.5, 0.5, 1e-8


# ------------------------------------------------------------------------ data and references
def scene(seed: int = 0, duplicates: bool = False) -> np.ndarray:
    """Points [N, 3], shuffled: 10 components (blob, its twin, chain, grid, 2 pairs, 4 isolated).

    ``duplicates``: also exact copies of points (as FixedPoints makes them): a blob point
    three more times, a chain point, an isolated point (a pair of twins) and one point of
    a pair twice (a 3 + 1 twin structure)."""
    rng = np.random.default_rng(seed)
    blob = rng.uniform(-0.35, 0.35, (10, 2))  # diameter < 1 m: a complete graph
    grid = np.stack(np.meshgrid(np.arange(4.0), np.arange(4.0)), -1).reshape(-1, 2) * 0.6
    parts = [
        blob,
        blob + [0.0, 30.0],  # identical component
        np.stack([np.linspace(0.0, 6.0, 16), rng.normal(0, 0.1, 16)], 1) + [20.0, 0.0],
        grid + rng.uniform(-0.05, 0.05, grid.shape) + [-20.0, 5.0],  # a sparser cluster
        [[40.0, 40.0], [40.6, 40.0]],
        [[50.0, 50.0], [50.3, 50.2]],  # size-2 components
        [[-40.0, -40.0], [40.0, -40.0], [-40.0, 40.0], [10.0, -45.0]],  # isolated points
    ]
    xy = np.concatenate([np.asarray(p, dtype=np.float64) for p in parts])
    if duplicates:  # rows: blob 0, chain 20+3, isolated 56, pair point 52
        xy = np.concatenate([xy, xy[[0, 0, 0, 23, 56, 52, 52]]])
    xy = xy[rng.permutation(len(xy))]
    return np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)


def make_data(pos: np.ndarray, seed: int = 1, dtype=torch.float64) -> Data:
    rng = np.random.default_rng(seed)
    n = len(pos)
    return Data(
        pos=torch.tensor(pos, dtype=dtype),
        rcs=torch.tensor(rng.normal(5, 10, n), dtype=dtype),
        vr_compensated=torch.tensor(rng.normal(0, 3, n), dtype=dtype),
    )


def dense_weights(pos: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    return np.where((d < R) & ~np.eye(len(pos), dtype=bool), np.exp(-(d**2) / (2 * SIGMA**2)), 0.0)


def dense_eigh(pos: np.ndarray):
    w = dense_weights(pos)
    return np.linalg.eigh(np.diag(w.sum(1)) - w)  # ONE eigen-decomposition of the full N x N L


def spectrum_rule(lam: np.ndarray, u: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Slot i: ||P x|| over the eigenspace starting at eigenvalue i, 0 inside it (docs/gsp_features.md)."""
    coef = u.T @ x
    first = np.r_[True, np.diff(lam) > EIG_TOL * max(1.0, lam.max())]
    group = np.cumsum(first) - 1
    out = np.zeros_like(coef)
    out[first] = np.sqrt(np.bincount(group, weights=coef**2))
    return out


def filter_ref(lam, u, x, response="lowpass"):
    h = np.exp(-TAU * lam) if response == "lowpass" else 1 - np.exp(-TAU * lam)
    return u @ (h * (u.T @ x))


def chain(method="chebyshev", **kw):
    return T.Compose(
        [
            RadiusGraph(R, SIGMA),
            NodeDegree(),
            GraphFourierFeatures(("rcs", "vr_compensated"), method=method, tau=TAU, **kw),
        ]
    )


def components(data: Data) -> int:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    ei = data.edge_index.numpy()
    return connected_components(coo_matrix((np.ones(ei.shape[1]), (ei[0], ei[1])), shape=(data.num_nodes,) * 2))[0]


# --------------------------------------------------------------------------------- RadiusGraph
def test_radius_graph_matches_brute_force_edges_and_weights():
    pos = scene()
    data = RadiusGraph(R, SIGMA)(make_data(pos))
    w = dense_weights(pos)
    dense = np.zeros_like(w)
    ei = data.edge_index.numpy()
    dense[ei[1], ei[0]] = data.edge_weight.numpy()
    assert ei.shape[1] == np.count_nonzero(w) and ei.shape[1] > 0
    np.testing.assert_allclose(dense, w, rtol=1e-12, atol=0)
    assert components(data) == 10  # blob, twin, chain, cluster, 2 pairs, 4 isolated


def test_radius_graph_is_strict_and_exact_without_cap():
    # a point exactly at r is no neighbour (Eq. 5.2: d < r); 60 points within r all connect
    data = RadiusGraph(r=1.0)(Data(pos=torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 0.999]])))
    assert sorted(map(tuple, data.edge_index.t().tolist())) == [(0, 2), (2, 0)]
    assert data.edge_weight[0].item() == pytest.approx(np.exp(-(0.999**2) / 0.5))
    dense = Data(pos=torch.rand(60, 2) * 0.5)
    assert RadiusGraph()(dense).edge_index.size(1) == 60 * 59


def test_radius_graph_batch_loop_and_errors():
    a, b = make_data(scene(0)), make_data(scene(0))  # same coordinates: only the batch separates
    batch = RadiusGraph()(Batch.from_data_list([a, b]))
    single = RadiusGraph()(a)
    assert batch.edge_index.size(1) == 2 * single.edge_index.size(1)
    assert bool((batch.batch[batch.edge_index[0]] == batch.batch[batch.edge_index[1]]).all())
    looped = RadiusGraph(loop=True)(a)
    assert looped.edge_index.size(1) == single.edge_index.size(1) + a.num_nodes
    assert torch.all(looped.edge_weight[looped.edge_index[0] == looped.edge_index[1]] == 1)
    assert repr(RadiusGraph()) == "RadiusGraph(r=1.0, sigma=0.5, loop=False)"
    for kwargs in ({"r": 0}, {"r": float("nan")}, {"sigma": -1}, {"loop": "yes"}):
        with pytest.raises(ValueError):
            RadiusGraph(**kwargs)
    with pytest.raises(ValueError, match="data.pos"):
        RadiusGraph()(Data(x=torch.zeros(3, 1)))


def test_radius_graph_weights_are_those_of_the_edge_lengths():
    # the search returns d2; the weights must equal exp(-|p_i - p_j|^2 / (2 sigma^2)) recomputed,
    # bit for bit in float32, and stay differentiable when pos requires grad
    pos = torch.tensor(scene(2), dtype=torch.float32)
    data = RadiusGraph(R, SIGMA)(Data(pos=pos))
    diff = pos[data.edge_index[0]] - pos[data.edge_index[1]]
    assert torch.equal(data.edge_weight, torch.exp((diff * diff).sum(-1) * (-0.5 / SIGMA**2)))
    grad_pos = pos.clone().requires_grad_(True)
    weighted = RadiusGraph(R, SIGMA)(Data(pos=grad_pos))
    assert weighted.edge_weight.requires_grad and torch.equal(weighted.edge_weight.detach(), data.edge_weight)


# ---------------------------------------------------------------------------------- NodeDegree
def test_node_degree_counts_and_weighted_sums():
    pos = scene()
    w = dense_weights(pos)
    data = T.Compose([RadiusGraph(R, SIGMA), NodeDegree()])(make_data(pos))
    assert data.deg.dtype == torch.float64
    np.testing.assert_array_equal(data.deg.numpy(), (w > 0).sum(1))
    weighted = NodeDegree(weighted=True, attr="deg_w")(data)
    np.testing.assert_allclose(weighted.deg_w.numpy(), w.sum(1), rtol=1e-12)
    looped = NodeDegree()(RadiusGraph(loop=True)(make_data(pos)))  # self-loops never count
    np.testing.assert_array_equal(looped.deg.numpy(), data.deg.numpy())
    assert repr(NodeDegree()) == "NodeDegree(weighted=False, attr='deg')"
    with pytest.raises(ValueError, match="RadiusGraph"):
        NodeDegree()(Data(pos=torch.zeros(3, 3)))
    with pytest.raises(ValueError):
        NodeDegree(weighted=1)


# ------------------------------------------------------------------------ GraphFourierFeatures
@pytest.mark.parametrize("seed,duplicates", [(0, False), (1, False), (2, True), (3, True)])
def test_spectrum_equals_dense_reference(seed, duplicates):
    pos = scene(seed, duplicates)
    data = chain("spectrum")(make_data(pos, seed))
    lam, u = dense_eigh(pos)
    assert np.sum(lam < 1e-9) == 10  # ten components: a ten-fold zero eigenvalue
    for field in ("rcs", "vr_compensated"):
        ref = spectrum_rule(lam, u, data[field].numpy())
        np.testing.assert_allclose(data[f"gft_{field}"].numpy(), ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    # the ten-fold zero eigenspace: ||P_0 x||^2 = sum over components of (sum x)^2 / size
    assert np.count_nonzero(data.gft_rcs.numpy() == 0) >= 9


@pytest.mark.parametrize("response,duplicates", [("lowpass", False), ("highpass", False), ("lowpass", True)])
def test_exact_filter_and_chebyshev_against_dense_filter(response, duplicates):
    pos = scene(3, duplicates)
    lam, u = dense_eigh(pos)
    exact = chain("exact_filter", response=response)(make_data(pos))
    cheb = chain("chebyshev", response=response)(make_data(pos))
    for field in ("rcs", "vr_compensated"):
        x = exact[field].numpy()
        ref = filter_ref(lam, u, x, response)
        np.testing.assert_allclose(exact[f"gft_{field}"].numpy(), ref, rtol=0, atol=1e-10 * np.abs(x).max())
        err = np.abs(cheb[f"gft_{field}"].numpy() - ref).max()
        assert err <= 1e-6 * np.linalg.norm(x)  # the documented bound tol * ||x||_2
        assert err <= 1e-6 * np.abs(x).max()  # and in practice well inside it
    # fewer terms are worse: the tolerance rule matters
    few = chain("chebyshev", response=response, K=4)(make_data(pos))
    assert np.abs(few.gft_rcs.numpy() - filter_ref(lam, u, exact.rcs.numpy(), response)).max() > 10 * err


def test_chebyshev_float32_and_too_small_max_order_warns():
    pos = scene(4)
    lam, u = dense_eigh(pos)
    data = chain()(make_data(pos, dtype=torch.float32))
    assert data.gft_rcs.dtype == torch.float32
    ref = filter_ref(lam, u, data.rcs.double().numpy())
    assert np.abs(data.gft_rcs.double().numpy() - ref).max() < 1e-5 * np.abs(ref).max()
    with pytest.warns(RuntimeWarning, match="max_order"):
        chain(max_order=3)(make_data(pos))


def test_chebyshev_is_permutation_equivariant_spectrum_is_not():
    pos = scene(5)
    data = make_data(pos)
    perm = torch.from_numpy(np.random.default_rng(9).permutation(len(pos)))
    permuted = Data(pos=data.pos[perm], rcs=data.rcs[perm], vr_compensated=data.vr_compensated[perm])
    a, b = chain()(data), chain()(permuted)
    torch.testing.assert_close(b.gft_rcs, a.gft_rcs[perm], rtol=0, atol=1e-10)
    torch.testing.assert_close(b.gft_vr_compensated, a.gft_vr_compensated[perm], rtol=0, atol=1e-10)
    # spectrum: slot i holds the i-th frequency whatever point sits there -> same vector, unpermuted
    s, sp = chain("spectrum")(data), chain("spectrum")(permuted)
    torch.testing.assert_close(sp.gft_rcs, s.gft_rcs, rtol=0, atol=1e-9)
    assert not torch.allclose(sp.gft_rcs, s.gft_rcs[perm])


def test_repeated_points_are_deflated_exactly():
    # one reflection repeated 150 times (FixedPoints(fill="one")) next to a small cluster
    rng = np.random.default_rng(13)
    xy = np.concatenate([rng.uniform(0, 1.5, (12, 2)), np.repeat([[0.7, 0.7]], 150, axis=0)])
    pos = np.column_stack([xy, np.zeros(len(xy))])
    data = make_data(pos, seed=4)
    from radar_pyg.transforms.gft import twin_classes

    graph = RadiusGraph(R, SIGMA)(data)
    ei, w = graph.edge_index.numpy(), graph.edge_weight.numpy()
    assert np.bincount(twin_classes(ei[0], ei[1], w, len(pos))).max() == 150
    lam, u = dense_eigh(pos)
    spec, exact = chain("spectrum")(data), chain("exact_filter")(data)
    for field in ("rcs", "vr_compensated"):
        x = data[field].numpy()
        ref = spectrum_rule(lam, u, x)
        np.testing.assert_allclose(spec[f"gft_{field}"].numpy(), ref, atol=1e-9 * np.abs(ref).max())
        np.testing.assert_allclose(exact[f"gft_{field}"].numpy(), filter_ref(lam, u, x), atol=1e-9 * np.abs(x).max())


@pytest.mark.parametrize("seed,duplicates", [(0, False), (3, True)])
def test_tridiagonal_route_equals_dense(monkeypatch, seed, duplicates):
    # every component of >= 3 nodes through dsytrd + dormqr + dstevd (U never formed),
    # including two identical components (blob and its twin) and the deflated twins
    from radar_pyg.transforms import _spectral

    monkeypatch.setattr(_spectral, "TRIDIAGONAL_MIN_SIZE", 3)
    pos = scene(seed, duplicates)
    data = make_data(pos, seed)
    lam, u = dense_eigh(pos)
    spec, exact = chain("spectrum")(data), chain("exact_filter", response="highpass")(data)
    for field in ("rcs", "vr_compensated"):
        x = data[field].numpy()
        ref = spectrum_rule(lam, u, x)
        np.testing.assert_allclose(spec[f"gft_{field}"].numpy(), ref, rtol=0, atol=1e-9 * np.abs(ref).max())
        np.testing.assert_allclose(
            exact[f"gft_{field}"].numpy(), filter_ref(lam, u, x, "highpass"), rtol=0, atol=1e-10 * np.abs(x).max()
        )


def test_large_component_spectrum_and_filter_equal_dense():
    # a wall of 150 points chained within 1 m: one component above TRIDIAGONAL_MIN_SIZE
    from radar_pyg.transforms._spectral import TRIDIAGONAL_MIN_SIZE

    rng = np.random.default_rng(21)
    xy = np.stack([np.linspace(0, 30, 150) + rng.uniform(-0.05, 0.05, 150), rng.normal(0, 0.2, 150)], 1)
    pos = np.column_stack([np.concatenate([xy, [[60.0, 0.0], [60.4, 0.0]]]), np.zeros(152)])
    data = make_data(pos, seed=5)
    assert components(RadiusGraph(R, SIGMA)(data)) == 2 and 150 >= TRIDIAGONAL_MIN_SIZE
    lam, u = dense_eigh(pos)
    spec, exact = chain("spectrum")(data), chain("exact_filter")(data)
    for field in ("rcs", "vr_compensated"):
        x = data[field].numpy()
        ref = spectrum_rule(lam, u, x)
        np.testing.assert_allclose(spec[f"gft_{field}"].numpy(), ref, rtol=0, atol=1e-9 * np.abs(ref).max())
        np.testing.assert_allclose(
            exact[f"gft_{field}"].numpy(), filter_ref(lam, u, x), rtol=0, atol=1e-10 * np.abs(x).max()
        )


def test_spectrum_rule_is_basis_and_sign_free():
    pos = scene(6)
    data = chain("spectrum")(make_data(pos))
    x = data.rcs.numpy()
    lam, u = dense_eigh(pos)
    rng = np.random.default_rng(0)
    flipped = u * rng.choice([-1.0, 1.0], size=len(lam))  # arbitrary eigenvector signs
    zero = np.flatnonzero(lam < 1e-9)  # rotate inside the zero eigenspace
    q, _ = np.linalg.qr(rng.normal(size=(zero.size, zero.size)))
    rotated = flipped.copy()
    rotated[:, zero] = flipped[:, zero] @ q
    base = spectrum_rule(lam, u, x)
    assert np.abs(u.T @ x - rotated.T @ x).max() > 1e-3  # the raw coefficients do change
    for basis in (flipped, rotated):
        np.testing.assert_allclose(spectrum_rule(lam, basis, x), base, atol=1e-10 * np.abs(base).max())
    np.testing.assert_allclose(data.gft_rcs.numpy(), base, atol=1e-9 * np.abs(base).max())


@pytest.mark.parametrize("method", ["chebyshev", "spectrum", "exact_filter"])
def test_batch_equals_graph_by_graph(method):
    graphs = [make_data(scene(s), s) for s in (7, 8)]
    single = [chain(method)(g) for g in graphs]
    batched = chain(method)(Batch.from_data_list(graphs))
    for field in ("gft_rcs", "gft_vr_compensated", "deg"):
        torch.testing.assert_close(batched[field], torch.cat([s[field] for s in single]), rtol=0, atol=1e-9)


def test_plain_data_with_only_pos_and_a_signal():
    # not radar: 3-D points, a made-up signal name, no edge weights (unit weights) allowed too
    rng = np.random.default_rng(11)
    pos = torch.tensor(rng.uniform(0, 4, (80, 3)), dtype=torch.float64)
    data = Data(pos=pos, temperature=torch.tensor(rng.normal(size=80)))
    out = T.Compose(
        [
            RadiusGraph(r=0.9, sigma=0.45),
            GraphFourierFeatures("temperature", method="spectrum"),
            GraphFourierFeatures("temperature", prefix="smooth_"),
        ]
    )(data)
    assert out.gft_temperature.shape == (80,) and out.smooth_temperature.shape == (80,)
    d = np.linalg.norm(pos.numpy()[:, None] - pos.numpy()[None], axis=-1)
    w = np.where((d < 0.9) & (d > 0), np.exp(-(d**2) / (2 * 0.45**2)), 0.0)
    lam, u = np.linalg.eigh(np.diag(w.sum(1)) - w)
    x = data.temperature.numpy()
    np.testing.assert_allclose(out.gft_temperature.numpy(), spectrum_rule(lam, u, x), atol=1e-9)
    np.testing.assert_allclose(out.smooth_temperature.numpy(), filter_ref(lam, u, x), atol=1e-6)
    unweighted = GraphFourierFeatures("temperature", method="exact_filter")(
        Data(pos=pos, temperature=data.temperature, edge_index=out.edge_index)
    )
    a = (w > 0).astype(float)
    lam1, u1 = np.linalg.eigh(np.diag(a.sum(1)) - a)
    np.testing.assert_allclose(unweighted.gft_temperature.numpy(), filter_ref(lam1, u1, x), atol=1e-10)


@pytest.mark.parametrize("method", ["chebyshev", "spectrum", "exact_filter"])
def test_repeated_edges_add_their_weights(method):
    data = RadiusGraph()(make_data(scene(14)))
    split = data.clone()  # every edge twice with half its weight: the same W
    split.edge_index = torch.cat([data.edge_index, data.edge_index.flip(1)], dim=1)
    split.edge_weight = torch.cat([data.edge_weight, data.edge_weight.flip(0)]) / 2
    a = GraphFourierFeatures(method=method)(data)
    b = GraphFourierFeatures(method=method)(split)
    torch.testing.assert_close(b.gft_rcs, a.gft_rcs, rtol=0, atol=1e-9)


def test_gft_repr_and_errors():
    assert repr(GraphFourierFeatures()) == (
        "GraphFourierFeatures(fields=('rcs', 'vr_compensated'), "
        "method='chebyshev', response='lowpass', tau=0.5, K=None, tol=1e-06, "
        "max_order=256, eig_tol=1e-08, prefix='gft_')"
    )
    for kwargs in (
        {"method": "dense"},
        {"response": "band"},
        {"tau": 0},
        {"K": 0},
        {"fields": ()},
        {"fields": ("not a name",)},
        {"eig_tol": -1},
        {"tol": float("inf")},
    ):
        with pytest.raises(ValueError):
            GraphFourierFeatures(**kwargs)
    data = RadiusGraph()(make_data(scene()))
    with pytest.raises(ValueError, match="data.vr "):
        GraphFourierFeatures(("rcs", "vr"))(data)
    with pytest.raises(ValueError, match="RadiusGraph"):
        GraphFourierFeatures()(make_data(scene()))
    directed = data.clone()
    directed.edge_index, directed.edge_weight = data.edge_index[:, ::2], data.edge_weight[::2]
    with pytest.raises(ValueError, match="undirected"):
        GraphFourierFeatures()(directed)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_chebyshev_on_cuda_matches_cpu():
    data = make_data(scene(12), dtype=torch.float32)
    cpu = chain()(data)
    gpu = chain()(data.to("cuda"))
    assert gpu.gft_rcs.is_cuda
    torch.testing.assert_close(gpu.gft_rcs.cpu(), cpu.gft_rcs, rtol=1e-4, atol=1e-4)

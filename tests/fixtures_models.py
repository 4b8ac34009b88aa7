"""Windows for the model tests (import: ``from fixtures_models import ...``).

- :func:`radar_window` / :func:`windows` (``tests/test_pointngcnn.py``, ``tests/test_radgt.py``):
  flat (z = 0) clutter of class 0 spread over 40 m x 20 m, and objects of classes 1..C-1,
  each a blob of 3 to 12 detections whose spread, RCS and radial velocity depend on the
  class, so that the label is learnable from the features and the neighbourhood. ``x`` is
  (x, y, z, rcs, v) scaled to about unit range; ``edge_index`` / ``edge_weight``: the 1 m
  radius graph with the Gaussian weights of Eq. 5.3 (the RadiusGraph transform).
- :func:`random_window` / :func:`random_batch` (``tests/test_pointnet2.py``,
  ``tests/test_pointgnn.py``): clustered points with random features (and, with ``repeats``,
  exact copies of some detections, as FixedPoints makes them); :func:`simulated_windows`
  reads windows of a simulated RadarScenes drive through the data module's own per-window
  transforms, features standardised by their statistics.
"""

from __future__ import annotations

import pytest
import torch
from torch_geometric.data import Batch, Data
from torch_geometric.transforms import Compose

from radar_pyg.neighbors import radius_graph
from radar_pyg.transforms import AssembleFeatures, DropEdges, FixedPoints, NodeDegree, RadiusGraph, feature_statistics

IN, C = 5, 4
TINY_RADGT = dict(
    gfsm_channels=(8, 8, 12),
    dgcnn_channels=(8, 8, 6),
    k=4,
    attention_channels=16,
    attention_blocks=2,
    head_channels=(16,),
    dropout=0.0,
)
"""RadGT's sizes in the tests (``RadGT(IN, C, **TINY_RADGT)``): every block, a few channels."""


@pytest.fixture(autouse=True)
def one_torch_thread():
    """One torch thread (import into a test module to use): on the 2 shared cores two
    contending OpenMP threads made these tests up to 10x slower (tests/conftest.py, cli_env)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def radar_window(n: int, seed: int, num_classes: int = C, flat: bool = True) -> Data:
    g = torch.Generator().manual_seed(seed)
    pos, cls = [], []
    while sum(len(p) for p in pos) < n:
        c = int(torch.randint(1, num_classes, (1,), generator=g))
        m = int(torch.randint(3, 13, (1,), generator=g))
        centre = torch.rand(1, 2, generator=g) * torch.tensor([40.0, 20.0])
        pos.append(centre + torch.randn(m, 2, generator=g) * (0.15 * c))
        cls.append(torch.full((m,), c))
        clutter = int(torch.randint(2, 10, (1,), generator=g))
        pos.append(torch.rand(clutter, 2, generator=g) * torch.tensor([40.0, 20.0]))
        cls.append(torch.zeros(clutter, dtype=torch.long))
    xy, y = torch.cat(pos)[:n], torch.cat(cls)[:n]
    z = torch.zeros(n, 1) if flat else torch.rand(n, 1, generator=g) * 2.0
    rcs = y.float() * 3.0 + torch.randn(n, generator=g) * 2.0
    v = torch.where(y > 0, 1.0 + y.float(), torch.zeros(n)) + torch.randn(n, generator=g) * 0.3
    p = torch.cat([xy, z], 1)
    x = torch.cat([p / torch.tensor([20.0, 10.0, 1.0]) - torch.tensor([1.0, 1.0, 0.0]), (rcs / 5).unsqueeze(1)], 1)
    data = Data(x=torch.cat([x, (v / 2).unsqueeze(1)], 1), pos=p, y=y)
    return RadiusGraph()(data)


def windows(sizes, seed: int = 0, **kw) -> Batch:
    return Batch.from_data_list([radar_window(n, seed + i, **kw) for i, n in enumerate(sizes)])


def permuted(data: Data, perm: torch.Tensor) -> Data:
    """The same window with its points in the order ``perm`` (graph rebuilt by RadiusGraph)."""
    out = Data(x=data.x[perm], pos=data.pos[perm], y=data.y[perm])
    return RadiusGraph()(out)


def train_steps(model, batch, steps: int, lr: float = 1e-2) -> list[float]:
    """Adam steps on one batch; the cross-entropy of every step (train mode)."""
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    model.train()
    losses = []
    for _ in range(steps):
        opt.zero_grad()
        loss = torch.nn.functional.cross_entropy(model(batch), batch.y)
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return losses


def random_window(n: int, seed: int, channels: int, classes: int = 4, repeats: int = 0, extent: float = 12.0) -> Data:
    """``n`` points in clusters of about 2 m on an ``extent``-metre square (z = 0), random ``x``,
    the 1 m radius graph; the last ``repeats`` points are copies of random earlier ones."""
    g = torch.Generator().manual_seed(seed)
    base = n - repeats
    centres = torch.rand(max(1, base // 6), 2, generator=g) * extent
    xy = centres[torch.randint(0, centres.size(0), (base,), generator=g)] + torch.randn(base, 2, generator=g)
    pos = torch.cat([xy, torch.zeros(base, 1)], dim=1)
    x = torch.randn(base, channels, generator=g)
    y = torch.randint(0, classes, (base,), generator=g)
    if repeats:
        src = torch.randint(0, base, (repeats,), generator=g)
        pos, x, y = torch.cat([pos, pos[src]]), torch.cat([x, x[src]]), torch.cat([y, y[src]])
    return Data(x=x, pos=pos, y=y, edge_index=radius_graph(pos, r=1.0))


def random_batch(sizes, channels: int, seed: int = 0, **kw) -> Batch:
    return Batch.from_data_list([random_window(n, seed + i, channels, **kw) for i, n in enumerate(sizes)])


def simulated_windows(root, features: str, num_points: int = 256, count: int = 6) -> list[Data]:
    """The first ``count`` 500 ms windows of ``sequence_1`` of a simulated RadarScenes root,
    as the data module serves them: (radius graph + degree on the whole window) ->
    FixedPoints(``num_points``) -> radius graph -> AssembleFeatures(``features``), standardised."""
    from radar_pyg.io.radarscenes import iter_windows
    from radar_pyg.io.window import window_to_data

    cached = Compose([RadiusGraph(r=1.0), NodeDegree(), DropEdges()])
    access = Compose([FixedPoints(num_points, seed=0), RadiusGraph(r=1.0)])
    windows = []
    for i, w in enumerate(iter_windows(root, "sequence_1", window_ms=500, mapping="radarscenes_thesis")):
        if i >= count:
            break
        windows.append(access(cached(window_to_data(w))))
    mean, std = feature_statistics(windows, features)
    assemble = AssembleFeatures(features, mean=mean, std=std)
    return [assemble(w) for w in windows]

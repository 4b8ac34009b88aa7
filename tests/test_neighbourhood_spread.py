"""NeighbourhoodSpread against a brute-force reference over all pairs."""

from __future__ import annotations

import pytest
import torch
from torch_geometric.data import Batch, Data

from radar_pyg.transforms.radius_graph import RadiusGraph


def test_neighbourhood_spread_is_the_rms_distance_of_the_closed_neighbourhood():
    from radar_pyg.transforms import NeighbourhoodSpread

    gen = torch.Generator().manual_seed(3)
    pos = torch.rand(300, 3, generator=gen, dtype=torch.float64) * torch.tensor([12.0, 12.0, 0.0], dtype=torch.float64)
    pos[7] = torch.tensor([50.0, 50.0, 0.0], dtype=torch.float64)  # isolated
    r = 1.0
    data = NeighbourhoodSpread()(RadiusGraph(r=r, loop=True)(Data(pos=pos.clone())))
    # brute force over all pairs: j in N(i) iff |p_i - p_j| < r (i itself included)
    d = torch.cdist(pos, pos)
    expected = []
    for i in range(len(pos)):
        members = pos[d[i] < r]
        centroid = members.mean(0)
        expected.append(((members - centroid) ** 2).sum(1).mean().sqrt())
    assert torch.allclose(data.spread, torch.stack(expected), atol=1e-12)
    assert data.spread[7] == 0.0 and data.spread.dtype == torch.float64
    # self loops or not, the same; a Batch equals the windows one by one
    plain = NeighbourhoodSpread()(RadiusGraph(r=r)(Data(pos=pos.clone())))
    assert torch.allclose(plain.spread, data.spread, atol=1e-12)
    other = pos[:100] + 100.0
    batch = Batch.from_data_list([Data(pos=pos.clone()), Data(pos=other.clone())])
    batch = NeighbourhoodSpread()(RadiusGraph(r=r)(batch))
    alone = NeighbourhoodSpread()(RadiusGraph(r=r)(Data(pos=other.clone())))
    assert torch.allclose(batch.spread[:300], data.spread) and torch.allclose(batch.spread[300:], alone.spread)
    assert repr(NeighbourhoodSpread(attr="s")) == "NeighbourhoodSpread(attr='s')"
    with pytest.raises(ValueError, match="apply RadiusGraph first"):
        NeighbourhoodSpread()(Data(pos=pos))
